"""``octobench envs`` and ``render``: the registered ids and episode animations."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from octobench.cli.common import add_env, add_policy, add_seed, message, print_result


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
    """Every registered id; a legacy one is marked with the id that replaces it (its column
    says so, and building it here does not warn)."""
    import warnings

    import octobench.envs

    result = {}
    for env_id, spec in octobench.envs.REGISTRY.items():
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", octobench.envs.LegacyIdWarning)
            env = octobench.envs.make(env_id)
        agent = env.possible_agents[0]
        result[env_id] = {"scenario": spec.scenario, "control": spec.control,
                          "physics": env.config.physics, "agents": len(env.possible_agents),
                          "observation_space": _space_summary(env.observation_space(agent)),
                          "action_space": _space_summary(env.action_space(agent)),
                          "state_space": _space_summary(env.state_space),
                          "description": spec.description,
                          "superseded_by": spec.superseded_by or None}
        env.close()
    if args.json:
        print(json.dumps(result, indent=2))
        return
    header = ("id", "scenario", "control", "physics", "agents", "observation", "action", "state",
              "legacy")
    rows = [(env_id, r["scenario"], r["control"], r["physics"], str(r["agents"]),
             r["observation_space"]["text"], r["action_space"]["text"], r["state_space"]["text"],
             f"-> {r['superseded_by']}" if r["superseded_by"] else "")
            for env_id, r in result.items()]
    widths = [max(len(row[k]) for row in [header, *rows]) for k in range(len(header))]
    for row in [header, *rows]:
        print("  ".join(cell.ljust(w) for cell, w in zip(row, widths, strict=True)).rstrip())


def _default_out(args: argparse.Namespace) -> str:
    """results/render/<name>-<policy>[-train<S>]-episode<S>.gif (a policy's ':' and '/' as '-')."""
    from octobench.bench.core.outside import resolve

    policy = args.policy.replace(":", "-").replace("/", "-")
    try:
        trained = resolve(args.policy).trains and not args.checkpoint
    except (KeyError, ValueError):
        trained = False   # render_episode names the error
    train = f"-train{args.train_seed}" if trained else ""
    return f"results/render/{args.env.rpartition('/')[2]}-{policy}{train}-episode{args.episode_seed}.gif"


def _render(args: argparse.Namespace) -> None:
    from octobench.studies.episode_render import render_episode

    if args.env == "reflex-demo":
        from octobench.validation.reflex_demo import render_reflex_demo

        try:
            result = render_reflex_demo(Path(args.out or "results/render/reflex-demo.gif"))
        except ValueError as exc:
            raise SystemExit(message(exc)) from None
        print_result(result, args.json)
        return
    out = args.out or _default_out(args)
    try:
        result = render_episode(args.env, args.policy, args.episode_seed, Path(out),
                                max_steps=args.max_steps, fps=args.fps, train_seed=args.train_seed,
                                checkpoint=Path(args.checkpoint) if args.checkpoint else None)
    except (KeyError, ValueError, FileNotFoundError) as exc:
        raise SystemExit(message(exc)) from None
    print_result(result, args.json)


def add_parsers(commands: argparse._SubParsersAction) -> None:
    sub = commands.add_parser("envs", help="list the registered env ids with their spaces")
    sub.add_argument("--json", action="store_true", help="print one JSON object")
    sub.set_defaults(handler=_envs)
    sub = commands.add_parser("render", help="render one episode of any policy on an env id to a "
                              ".gif or .mp4")
    add_env(sub, note=", or reflex-demo: one arm reaching past an obstacle without and with the "
            "reflex", positional_alias=True)
    add_policy(sub, default="random", note=", as eval takes it")
    add_seed(sub, "train", note=" (a trained --policy's shipped one)", old_seed=False)
    sub.add_argument("--checkpoint", default=None, help="checkpoint to act from (default: the "
                     "shipped one; an outside policy's factory is given it)")
    add_seed(sub, "episode", note=" (also the policy's own seed)")
    sub.add_argument("--out", default=None, help="file to write, .gif or .mp4 (default: "
                     "results/render/<name>-<policy>[-train<S>]-episode<S>.gif)")
    sub.add_argument("--max-steps", type=int, default=None, help="stop after N steps")
    sub.add_argument("--fps", type=float, default=4.0, help="frames per second")
    sub.add_argument("--json", action="store_true", help="print one JSON object")
    sub.set_defaults(handler=_render)
