"""The ``octobench`` command line.

    octobench speed sim [--json]        simulator throughput, side by side with PyElastica
    octobench validate sim [--json]     validation figures (static map, dt, PyElastica)
    octobench demo sim [--out FILE]     one arm reaching; saves a PNG of its centreline over time
    octobench control workspace         rebuild the shipped workspace W (and plot W and V)
    octobench control basis             rebuild the shipped activation basis from ES solutions
    octobench control train-nnes        retrain the shipped NN-ES weights (deterministic from --seed)
    octobench control eval [--json]     NN-ES against iterative ES and L-BFGS-B (SPEC 3.4)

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
    from octobench.bench.sim_commands import speed_sim

    _print(speed_sim(_arm_config(args)), args.json)


def _validate(args: argparse.Namespace) -> None:
    from octobench.bench.sim_commands import validate_sim

    _print(validate_sim(_arm_config(args), seed=args.seed), args.json)


def _demo(args: argparse.Namespace) -> None:
    from octobench.bench.sim_commands import demo_sim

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


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="octobench", description=__doc__.split("\n")[0])
    commands = parser.add_subparsers(dest="command", required=True)
    for name, handler, help_text in (
        ("speed", _speed, "throughput benchmarks, side by side with the reference"),
        ("validate", _validate, "validation figures"),
        ("demo", _demo, "demonstrations that save a figure"),
    ):
        sub = commands.add_parser(name, help=help_text)
        sub.add_argument("target", choices=["sim"], help="what to run it on")
        sub.add_argument("--json", action="store_true", help="print one JSON object")
        sub.add_argument("--set", action="append", default=[], metavar="FIELD=VALUE",
                         help="override an ArmConfig field (repeatable)")
        if name == "validate":
            sub.add_argument("--seed", type=int, default=0, help="seed of the random profiles")
        if name == "demo":
            sub.add_argument("--out", default="results/demo-sim.png", help="PNG to write")
        sub.set_defaults(handler=handler)
    _add_control(commands)
    return parser


def main(argv: list[str] | None = None) -> None:
    args = build_parser().parse_args(argv)
    args.handler(args)


if __name__ == "__main__":
    main(sys.argv[1:])
