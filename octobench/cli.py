"""The ``octobench`` command line.

    octobench speed sim [--json]        simulator throughput, side by side with PyElastica
    octobench validate sim [--json]     validation figures (static map, dt, PyElastica)
    octobench demo sim [--out FILE]     one arm reaching; saves a PNG of its centreline over time
    octobench control workspace         rebuild the shipped workspace W (and plot W and V)
    octobench control basis             rebuild the shipped activation basis from ES solutions
    octobench control train-nnes        retrain the shipped NN-ES weights (deterministic from --seed)
    octobench control eval [--json]     NN-ES against iterative ES and L-BFGS-B (docs/model.md 3.4)
    octobench envs [--json]             every registered env id: scenario, control, physics, spaces
    octobench render ID [--policy random|greedy] [--seed S] [--out FILE.gif|.mp4] [--max-steps N]
                                        one episode rendered to an animation (.mp4 needs ffmpeg)
    octobench speed env [--json]        env throughput: batched, PettingZoo, dynamic reach/episode
    octobench bench [--envs ...] [--policies ...] [--episodes N] [--seeds ...] [--resume]
                                        the benchmark: tables, plots and results/<run id>/
    octobench train POLICY ID --seed S  train a trainable baseline (--ship: into its shipped checkpoints)
    octobench eval POLICY ID [--checkpoint FILE] [--episodes N] [--run-id RUN]
                                        one policy on one env id: a registered baseline, or an
                                        outside policy's import path module:factory
    octobench table|plot RUN            the tables / figures of a run
    octobench leaderboard update RUN    leaderboards/<env id>.csv and .md from a run
    octobench leaderboard compare RUN   a run's outside policies beside the committed leaderboards
    octobench check [--update] [--only UNIT ...] [--set FIELD=VALUE ...]
                                        CI regression of metrics against leaderboards/reference.json

Arm parameters are overridden with ``--set FIELD=VALUE`` (fields of ``ArmConfig``), e.g.
``octobench demo sim --set damping_rate=5 --set drag=true``.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
from pathlib import Path

from octobench.sim import ArmConfig


def parse_overrides(cls: type, items: list[str]) -> dict[str, object]:
    """``["dt=1e-4", "drag=true"]`` -> typed keyword arguments for the frozen config ``cls``."""
    types = {f.name: f.type for f in dataclasses.fields(cls)}
    out: dict[str, object] = {}
    for item in items:
        name, sep, text = item.partition("=")
        if not sep:
            raise SystemExit(f"--set {item!r}: expected FIELD=VALUE")
        if name not in types:
            raise SystemExit(f"--set {name}: {cls.__name__} has no such field; fields are "
                             f"{sorted(types)}")
        kind = str(types[name])
        try:
            if kind == "bool":
                if text.lower() not in ("true", "false", "1", "0"):
                    raise ValueError(text)
                out[name] = text.lower() in ("true", "1")
            elif kind == "int":
                out[name] = int(text)
            else:
                out[name] = float(text)
        except ValueError:
            raise SystemExit(f"--set {name}={text!r}: expected a value of type {kind}") from None
    return out


def _arm_config(args: argparse.Namespace) -> ArmConfig:
    try:
        return ArmConfig(**parse_overrides(ArmConfig, args.set))
    except ValueError as exc:
        raise SystemExit(str(exc)) from None


def _print(result: dict, as_json: bool) -> None:
    if as_json:
        print(json.dumps(result, indent=2))
        return
    for key, value in result.items():
        if isinstance(value, dict):
            print(f"{key}:")
            for k, v in value.items():
                print(f"  {k:<40} {_fmt(v)}")
        else:
            print(f"{key:<42} {_fmt(value)}")


def _fmt(value: object) -> str:
    if isinstance(value, float):
        return f"{value:.4g}"
    if isinstance(value, dict):
        return ", ".join(f"{k}={_fmt(v)}" for k, v in value.items())
    return str(value)


def _speed(args: argparse.Namespace) -> None:
    if args.target == "env":
        from octobench.bench.env_commands import speed_env

        _print(speed_env(num_envs=args.batch_size, quick=args.quick), args.json)
        return
    from octobench.validation.sim_report import speed_sim

    _print(speed_sim(_arm_config(args)), args.json)


def _validate(args: argparse.Namespace) -> None:
    from octobench.validation.sim_report import validate_sim

    _print(validate_sim(_arm_config(args), seed=args.seed), args.json)


def _demo(args: argparse.Namespace) -> None:
    from octobench.validation.sim_report import demo_sim

    result = demo_sim(Path(args.out), _arm_config(args))
    if args.json:
        print(json.dumps(result, indent=2))
        return
    print(f"{'t (s)':>7} {'tip x/L0':>9} {'tip y/L0':>9}")
    for t, (x, y) in zip(result["times_s"], result["tips_L0"], strict=True):
        print(f"{t:7.2f} {x:9.4f} {y:9.4f}")
    print(f"final distance to the static map: {result['final_err_vs_static_L0']:.2e} L0")
    print(f"saved {result['png']}")


def _control(args: argparse.Namespace) -> None:
    from octobench.bench import control_commands

    result = control_commands.run(args.action, args, _arm_config(args))
    _print(result, args.json)


def _add_control(commands: argparse._SubParsersAction) -> None:
    sub = commands.add_parser("control", help="the arm-level controller: artifacts and evaluation")
    actions = sub.add_subparsers(dest="action", required=True)
    for name, help_text in (
        ("workspace", "rebuild the workspace W (octobench/data/workspace.npz)"),
        ("basis", "rebuild the activation basis (octobench/data/basis.npz)"),
        ("train-nnes", "retrain NN-ES (octobench/data/nnes.pt)"),
        ("eval", "evaluate NN-ES against ES and L-BFGS-B"),
    ):
        act = actions.add_parser(name, help=help_text)
        act.add_argument("--seed", type=int, default=0, help="seed of the build or evaluation")
        act.add_argument("--json", action="store_true", help="print one JSON object")
        act.add_argument("--set", action="append", default=[], metavar="FIELD=VALUE",
                         help="override an ArmConfig field (repeatable)")
        if name in ("workspace", "basis", "train-nnes"):
            act.add_argument("--out", default=None, help="file to write (default: the shipped one)")
        if name == "workspace":
            act.add_argument("--samples", type=int, default=None, help="activation samples")
            act.add_argument("--plot", default=None, help="PNG of W and V to write")
        if name == "train-nnes":
            act.add_argument("--steps", type=int, default=None, help="Adam steps (default: config)")
        if name == "eval":
            act.add_argument("--targets", type=int, default=100, help="evaluation targets")
            act.add_argument("--plots", default=None, help="directory for the paper-style figures")
        act.set_defaults(handler=_control)


def _space_summary(space: object) -> dict:
    """``Discrete(2)`` -> {"type": "Discrete", "n": 2}; a Box -> its shape and dtype."""
    n = getattr(space, "n", None)
    if n is not None:
        return {"type": type(space).__name__, "n": int(n), "text": f"{type(space).__name__}({n})"}
    shape = list(getattr(space, "shape", None) or ())
    dtype = str(getattr(space, "dtype", ""))
    return {"type": type(space).__name__, "shape": shape, "dtype": dtype,
            "text": f"{type(space).__name__}({', '.join(map(str, shape))},) {dtype}"}


def _envs(args: argparse.Namespace) -> None:
    import octobench.envs

    result = {}
    for env_id, spec in octobench.envs.REGISTRY.items():
        env = octobench.envs.make(env_id)
        agent = env.possible_agents[0]
        result[env_id] = {"scenario": spec.scenario, "control": spec.control,
                          "physics": env.config.physics, "agents": len(env.possible_agents),
                          "observation_space": _space_summary(env.observation_space(agent)),
                          "action_space": _space_summary(env.action_space(agent)),
                          "state_space": _space_summary(env.state_space),
                          "description": spec.description}
        env.close()
    if args.json:
        print(json.dumps(result, indent=2))
        return
    header = ("id", "scenario", "control", "physics", "agents", "observation", "action", "state")
    rows = [(env_id, r["scenario"], r["control"], r["physics"], str(r["agents"]),
             r["observation_space"]["text"], r["action_space"]["text"], r["state_space"]["text"])
            for env_id, r in result.items()]
    widths = [max(len(row[k]) for row in [header, *rows]) for k in range(len(header))]
    for row in [header, *rows]:
        print("  ".join(cell.ljust(w) for cell, w in zip(row, widths, strict=True)).rstrip())


def _render(args: argparse.Namespace) -> None:
    from octobench.bench.render_command import render_episode

    if args.env_id == "reflex-demo":
        from octobench.bench.reflex_demo import render_reflex_demo

        try:
            result = render_reflex_demo(Path(args.out or "results/render/reflex-demo.gif"))
        except ValueError as exc:
            raise SystemExit(_message(exc)) from None
        _print(result, args.json)
        return
    out = args.out or f"results/render/{args.env_id.rpartition('/')[2]}-{args.policy}-seed{args.seed}.gif"
    try:
        result = render_episode(args.env_id, args.policy, args.seed, Path(out),
                                max_steps=args.max_steps, fps=args.fps)
    except (KeyError, ValueError) as exc:
        raise SystemExit(_message(exc)) from None
    _print(result, args.json)


def _add_env_commands(commands: argparse._SubParsersAction) -> None:
    sub = commands.add_parser("envs", help="list the registered env ids with their spaces")
    sub.add_argument("--json", action="store_true", help="print one JSON object")
    sub.set_defaults(handler=_envs)
    sub = commands.add_parser("render", help="render one episode of an env id to a .gif or .mp4")
    sub.add_argument("env_id", metavar="ID", help="a registered env id (see: octobench envs), or "
                     "reflex-demo: one arm reaching past an obstacle without and with the reflex")
    sub.add_argument("--policy", default="random", help="baseline to act: random or greedy "
                     "(greedy: hierarchical ids only)")
    sub.add_argument("--seed", type=int, default=0, help="reset seed (and the random policy's)")
    sub.add_argument("--out", default=None, help="file to write, .gif or .mp4 (default: "
                     "results/render/<name>-<policy>-seed<S>.gif)")
    sub.add_argument("--max-steps", type=int, default=None, help="stop after N steps")
    sub.add_argument("--fps", type=float, default=4.0, help="frames per second")
    sub.add_argument("--json", action="store_true", help="print one JSON object")
    sub.set_defaults(handler=_render)


def _message(exc: Exception) -> str:
    """The text of an error for the user (KeyError's str() adds quotes; OSError's args[0] is
    the errno)."""
    return str(exc.args[0]) if isinstance(exc, KeyError) and exc.args else str(exc)


def _bench(args: argparse.Namespace) -> None:
    from octobench.bench import bench_commands
    from octobench.bench.runner import BenchConfig

    try:
        kwargs = {k: tuple(v) for k, v in (("envs", args.envs), ("policies", args.policies),
                                           ("train_seeds", args.seeds)) if v}
        config = BenchConfig(episodes=args.episodes, **kwargs)
        print(bench_commands.bench(config, run_id=args.run_id, resume=args.resume))
    except (KeyError, ValueError, FileExistsError) as exc:
        raise SystemExit(_message(exc)) from None


def _bench_action(args: argparse.Namespace) -> None:
    from octobench.bench import bench_commands as bc

    try:
        if args.command == "train":
            out = Path(args.out) if args.out else None
            print(bc.train(args.policy, args.env_id, args.seed, args.iterations, out, args.ship))
        elif args.command == "eval":
            print(bc.eval_policy(args.policy, args.env_id, args.checkpoint, args.episodes, args.seed,
                                 run_id=args.run_id, resume=args.resume))
        elif args.command == "table":
            print(bc.table(args.run))
        elif args.command == "plot":
            print(bc.plot(args.run))
        elif args.command == "leaderboard" and args.action == "compare":
            print(bc.leaderboard_compare(args.run))
        elif args.command == "leaderboard":
            print(bc.leaderboard_update(args.run))
        elif args.command == "check":
            from octobench.bench.check import check, parse_overrides

            text, ok = check(update=args.update, only=args.only,
                             overrides=parse_overrides(args.set))
            print(text)
            if not ok:
                raise SystemExit(1)
    except (KeyError, ValueError, FileNotFoundError, FileExistsError) as exc:
        raise SystemExit(_message(exc)) from None


def _add_bench_commands(commands: argparse._SubParsersAction) -> None:
    sub = commands.add_parser("bench", help="evaluate policies on env ids; tables, plots, results/RUN")
    sub.add_argument("--envs", nargs="+", help="env ids (default: the static benchmark ids)")
    sub.add_argument("--policies", nargs="+", help="registered baselines and outside policies "
                     "(module:factory) (default: every registered baseline, where compatible)")
    sub.add_argument("--episodes", type=int, default=100, help="episodes per (env, policy, seed)")
    sub.add_argument("--seeds", nargs="+", type=int, help="training seeds (default: all shipped)")
    sub.add_argument("--run-id", default=None, help="results/<run-id> (default: a timestamp)")
    sub.add_argument("--resume", action="store_true", help="continue an interrupted run")
    sub.set_defaults(handler=_bench)
    sub = commands.add_parser("train", help="train a baseline that trains (octobench's: ppo-central, "
                              "ppo-decentral, e2e)")
    sub.add_argument("policy", help="a registered baseline with a train function")
    sub.add_argument("env_id", metavar="ID")
    sub.add_argument("--seed", type=int, default=0)
    sub.add_argument("--iterations", type=int, default=None,
                     help="the training budget (default: the baseline's; PPO: 500 iterations)")
    sub.add_argument("--out", default=None, help="run directory (default: results/train/...)")
    sub.add_argument("--ship", action="store_true", help="copy into the shipped checkpoints")
    sub.set_defaults(handler=_bench_action)
    sub = commands.add_parser("eval", help="evaluate one policy on one env id")
    sub.add_argument("policy", help="a registered baseline, or module:factory: a callable that "
                     "returns an object with act (called with the checkpoint path, or none)")
    sub.add_argument("env_id", metavar="ID")
    sub.add_argument("--checkpoint", default=None, help="checkpoint (default: the shipped one; an "
                     "outside policy's factory is given it)")
    sub.add_argument("--episodes", type=int, default=100)
    sub.add_argument("--seed", type=int, default=0, help="training seed of the checkpoint")
    sub.add_argument("--run-id", default=None, help="also store the records in results/<run-id> "
                     "(as `bench --envs ID --policies POLICY` would)")
    sub.add_argument("--resume", action="store_true", help="with --run-id: continue that run")
    sub.set_defaults(handler=_bench_action)
    for name, help_text in (("table", "print the tables of a run"),
                            ("plot", "write the box plots and learning curves of a run")):
        sub = commands.add_parser(name, help=help_text)
        sub.add_argument("run", metavar="RUN", help="results/<RUN> or a run directory")
        sub.set_defaults(handler=_bench_action)
    sub = commands.add_parser("leaderboard", help="update: leaderboards/<env>.csv and .md from a "
                              "run; compare: a run's outside policies beside them")
    sub.add_argument("action", choices=["update", "compare"])
    sub.add_argument("run", metavar="RUN")
    sub.set_defaults(handler=_bench_action)
    sub = commands.add_parser("check", help="re-evaluate shipped baselines against the references")
    sub.add_argument("--update", action="store_true", help="rewrite the reference values")
    sub.add_argument("--only", nargs="+", metavar="UNIT",
                     help="units whose key env|policy|seed matches (glob or substring)")
    sub.add_argument("--set", action="append", default=[], metavar="FIELD=VALUE",
                     help="mutate a ForagingConfig field (arm.FIELD: ArmConfig) for this run")
    sub.set_defaults(handler=_bench_action)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="octobench", description=__doc__.split("\n")[0])
    commands = parser.add_subparsers(dest="command", required=True)
    for name, handler, help_text in (
        ("speed", _speed, "throughput benchmarks, side by side with the reference"),
        ("validate", _validate, "validation figures"),
        ("demo", _demo, "demonstrations that save a figure"),
    ):
        sub = commands.add_parser(name, help=help_text)
        sub.add_argument("target", choices=["sim", "env"] if name == "speed" else ["sim"],
                         help="what to run it on")
        sub.add_argument("--json", action="store_true", help="print one JSON object")
        sub.add_argument("--set", action="append", default=[], metavar="FIELD=VALUE",
                         help="override an ArmConfig field (repeatable)")
        if name == "validate":
            sub.add_argument("--seed", type=int, default=0, help="seed of the random profiles")
        if name == "demo":
            sub.add_argument("--out", default="results/demo-sim.png", help="PNG to write")
        if name == "speed":
            sub.add_argument("--batch-size", type=int, default=256, help="env: batch of episodes")
            sub.add_argument("--quick", action="store_true", help="env: a seconds-long smoke run")
        sub.set_defaults(handler=handler)
    _add_control(commands)
    _add_env_commands(commands)
    _add_bench_commands(commands)
    return parser


def main(argv: list[str] | None = None) -> None:
    args = build_parser().parse_args(argv)
    args.handler(args)


if __name__ == "__main__":
    main(sys.argv[1:])
