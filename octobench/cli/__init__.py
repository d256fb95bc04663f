"""The ``octobench`` command line.

    octobench speed sim [--json]        simulator throughput, side by side with PyElastica
    octobench validate sim [--json]     validation figures (static map, dt, PyElastica)
    octobench demo sim [--out FILE]     one arm reaching; saves a PNG of its centreline over time
    octobench control workspace         rebuild the shipped workspace W (and plot W and V)
    octobench control basis             rebuild the shipped activation basis from ES solutions
    octobench control train-nnes        retrain the shipped NN-ES weights (deterministic from --build-seed)
    octobench control eval [--json]     NN-ES against iterative ES and L-BFGS-B (docs/model.md 3.4)
    octobench envs [--json]             every registered env id: scenario, control, physics, spaces
    octobench render --env ID [--policy NAME [--train-seed S]] [--episode-seed S]
                     [--out FILE.gif|.mp4] [--max-steps N]
                                        one episode of any policy rendered to an animation
                                        (.mp4 needs ffmpeg)
    octobench speed env [--json]        env throughput: batched, PettingZoo, dynamic reach/episode
    octobench speed benchmarl [--envs-per-worker N] [--json]
                                        BenchMARL MAPPO on forage-4arm-v1 beside VMAS balance
    octobench bench [--envs ...] [--policies ...] [--episodes N] [--train-seeds S ...] [--resume]
                    [--executor local|ray [--address auto|HOST:PORT] [--num-cpus N]]
                                        the benchmark: tables, plots and results/<run id>/
    octobench sweep --policies ... --envs ... [--train-seeds 0-4] [--set FIELD=V1,V2] [--ship]
                                        train every combination and evaluate each checkpoint
                                        (the executor flags of bench): one run in results/
    octobench speed bench [--json]      the default benchmark locally and on a 2-CPU Ray cluster
    octobench train --policy NAME --env ID --train-seed S
                                        train a trainable baseline (--ship: into its shipped
                                        checkpoints; --set FIELD=VALUE: a training setting)
    octobench eval --policy NAME --env ID [--checkpoint FILE] [--episodes N] [--run-id RUN]
                                        one policy on one env id: a registered baseline, or an
                                        outside policy's import path module:factory
    octobench table|plot RUN            the tables / figures of a run
    octobench leaderboard update RUN    leaderboards/<env id>.csv and .md from a run
    octobench leaderboard compare RUN   a run's outside policies beside the committed leaderboards
    octobench reflex replay [--radius LO HI] [--episodes N] [--sample-seed S] [--json]
                                        the paper's reflex experiment, open loop: PPO's reach-all
                                        batches with one cylinder each, without and with the reflex
    octobench oracle build|show --envs ID ... [--episodes N]
                                        the oracle food bounds of an id (docs/protocol.md 8.1)
    octobench reflex losses --env ID --out CSV
                                        the food lost to each obstacle effect, one at a time
    octobench check [--update] [--only UNIT ...] [--set FIELD=VALUE]
                    [--policies module:factory ... --reference PATH [--envs ID ...]]
                                        CI regression of metrics, exact: against the committed
                                        leaderboards/reference.json, or your policies' own file

Runs are written to ./results/ in the working directory (``--results DIR``: another); ``--run-id``
is a name. The committed leaderboards and references are found through the package.

Progress bars are drawn only on a terminal (a redirected log gets none).

One flag per meaning, the same in every command (docs/cli.md): --env ID / --envs ID ...,
--policy NAME / --policies NAME ..., --train-seed, --episode-seed, --build-seed, --sample-seed, and
--set FIELD=VALUE (repeatable; VALUE is JSON, else a Python literal, else a string). Arm
parameters are overridden with ``--set`` (fields of ``ArmConfig``), e.g.
``octobench demo sim --set damping_rate=5 --set drag=true``.

One module per command group (``sim``, ``control``, ``envs``, ``bench``, ``reflex``), each turning its
arguments into typed calls of the layers below (no ``argparse.Namespace`` below the CLI).
"""

from __future__ import annotations

import argparse
import sys

from octobench import __version__, numeric_mode
from octobench.cli import bench, control, envs, reflex, sim
from octobench.cli.common import Parser, parse_overrides

__all__ = ["build_parser", "main", "parse_overrides"]


def build_parser() -> argparse.ArgumentParser:
    summary, _, commands_and_notes = __doc__.partition("\n")
    parser = Parser(prog="octobench", description=summary, epilog=commands_and_notes,
                    formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--version", action="version", version=f"octobench {__version__}")
    commands = parser.add_subparsers(dest="command", required=True)
    for group in (sim, control, envs, bench, reflex):
        group.add_parsers(commands)
    return parser


#: Commands that train, and so run in the pinned numeric mode (docs/protocol.md, "What rebuilds
#: bit for bit"): the process re-executes itself under it before it loads torch.
PINNED_COMMANDS = ("train", "sweep")


def main(argv: list[str] | None = None) -> None:
    args = build_parser().parse_args(argv)
    if argv is None and args.command in PINNED_COMMANDS:  # a call with argv runs in its caller
        numeric_mode.ensure()
    args.handler(args)


if __name__ == "__main__":
    main(sys.argv[1:])
