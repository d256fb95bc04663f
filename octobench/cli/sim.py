"""``octobench speed sim|env|bench|benchmarl``, ``validate sim``, ``demo sim``: the simulator's (and
the envs', the benchmark's, BenchMARL's) throughput beside the reference, its validation figures, a
demonstration."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from octobench.cli.common import add_seed, add_set, arm_config, print_result


def _speed(args: argparse.Namespace) -> None:
    if args.target == "benchmarl":
        from octobench.studies.speed_benchmarl import speed_benchmarl

        print_result(speed_benchmarl(envs_per_worker=args.envs_per_worker), args.json)
        return
    if args.target == "bench":
        from octobench.studies.speed import speed_bench

        print_result(speed_bench(episodes=args.episodes, num_cpus=args.num_cpus), args.json)
        return
    if args.target == "env":
        from octobench.studies.speed import speed_env

        print_result(speed_env(num_envs=args.batch_size, quick=args.quick), args.json)
        return
    from octobench.validation.sim_report import speed_sim

    print_result(speed_sim(arm_config(args.set)), args.json)


def _validate(args: argparse.Namespace) -> None:
    from octobench.validation.sim_report import validate_sim

    print_result(validate_sim(arm_config(args.set), seed=args.sample_seed), args.json)


def _demo(args: argparse.Namespace) -> None:
    from octobench.validation.sim_report import demo_sim

    result = demo_sim(Path(args.out), arm_config(args.set))
    if args.json:
        print(json.dumps(result, indent=2))
        return
    print(f"{'t (s)':>7} {'tip x/L0':>9} {'tip y/L0':>9}")
    for t, (x, y) in zip(result["times_s"], result["tips_L0"], strict=True):
        print(f"{t:7.2f} {x:9.4f} {y:9.4f}")
    print(f"final distance to the static map: {result['final_err_vs_static_L0']:.2e} L0")
    print(f"saved {result['png']}")


def add_parsers(commands: argparse._SubParsersAction) -> None:
    for name, handler, help_text in (
        ("speed", _speed, "throughput benchmarks, side by side with the reference"),
        ("validate", _validate, "validation figures"),
        ("demo", _demo, "demonstrations that save a figure"),
    ):
        sub = commands.add_parser(name, help=help_text)
        sub.add_argument("target", choices=["sim", "env", "bench", "benchmarl"] if name == "speed"
                         else ["sim"],
                         help="what to run it on")
        sub.add_argument("--json", action="store_true", help="print one JSON object")
        add_set(sub, "override an ArmConfig field")
        if name == "validate":
            add_seed(sub, "sample", note=" (the random activation profiles)")
        if name == "demo":
            sub.add_argument("--out", default="results/demo-sim.png", help="PNG to write")
        if name == "speed":
            sub.add_argument("--batch-size", type=int, default=256, help="env: batch of episodes")
            sub.add_argument("--quick", action="store_true", help="env: a seconds-long smoke run")
            sub.add_argument("--episodes", type=int, default=100,
                             help="bench: episodes per unit of the default benchmark")
            sub.add_argument("--num-cpus", type=int, default=2,
                             help="bench: CPUs of the private Ray cluster")
            sub.add_argument("--envs-per-worker", type=int, default=10,
                             help="benchmarl: envs per collector, both tasks (BenchMARL's default 10)")
        sub.set_defaults(handler=handler)
