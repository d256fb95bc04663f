"""``octobench bench``, ``train``, ``eval``, ``table``, ``plot``, ``leaderboard update|compare``,
``oracle build|show`` and ``check``: the benchmark (octobench.bench.commands, and the oracle build
of octobench.studies) from the command line. Each handler turns its arguments into one typed call
and prints what it returns; a user error exits with its message."""

from __future__ import annotations

import argparse
import contextlib
import sys
from collections.abc import Iterator
from pathlib import Path

from octobench.cli.common import (
    add_env,
    add_envs,
    add_policies,
    add_policy,
    add_seed,
    add_set,
    add_train_seeds,
    message,
)

#: Errors that are the user's to fix: printed as the message alone, exit status 1.
USER_ERRORS = (KeyError, ValueError, FileNotFoundError, FileExistsError)


@contextlib.contextmanager
def _user_errors() -> Iterator[None]:
    from octobench.bench.commands.run import RunFailedError
    from octobench.bench.core.executors import MissingExtraError

    try:
        yield
    except RunFailedError as exc:  # the report (tables and failures), then status 1
        print(exc.text)
        raise SystemExit(1) from None
    except (*USER_ERRORS, MissingExtraError) as exc:
        raise SystemExit(message(exc)) from None
    except KeyboardInterrupt:  # what finished is stored (octobench.bench.core.executors)
        print("interrupted: the finished units are stored; rerun the same command with --resume "
              "to compute only what is missing", file=sys.stderr)
        raise SystemExit(130) from None


@contextlib.contextmanager
def _executor(args: argparse.Namespace) -> Iterator[object]:
    from octobench.bench.core.executors import make_executor

    executor = make_executor(args.executor, args.address, args.num_cpus)
    try:
        yield executor
    finally:
        executor.close()


def _bench(args: argparse.Namespace) -> None:
    from octobench.bench.commands import run
    from octobench.bench.core.runner import BenchConfig

    with _user_errors():
        kwargs = {k: tuple(v) for k, v in (("envs", args.envs), ("policies", args.policies),
                                           ("train_seeds", args.train_seeds)) if v}
        config = BenchConfig(episodes=args.episodes, **kwargs)
        with _executor(args) as executor:
            print(run.bench(config, run_id=args.run_id, resume=args.resume,
                                       root=Path(args.results), executor=executor))


def _sweep(args: argparse.Namespace) -> None:
    from octobench.bench.commands.sweep import SweepConfig, parse_grid, parse_seeds, sweep

    with _user_errors():
        config = SweepConfig(policies=tuple(args.policies), envs=tuple(args.envs),
                             seeds=parse_seeds(args.train_seeds or ["0-2"]),
                             grid=parse_grid(args.set),
                             iterations=args.iterations, episodes=args.episodes,
                             validation=args.validation, snapshots=tuple(args.snapshots))
        with _executor(args) as executor:
            print(sweep(config, run_id=args.run_id, resume=args.resume, ship=args.ship,
                        root=Path(args.results), executor=executor, limit=args.limit))


def _run_name(text: str) -> str:
    """``--run-id``: a name inside the results directory, never a path."""
    from octobench.bench.core.results import check_run_id

    try:
        return check_run_id(text, "run id")
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def _add_run_arguments(sub: argparse.ArgumentParser, default: str = "a timestamp") -> None:
    """``--run-id NAME`` and ``--results DIR`` of the commands that write a run."""
    sub.add_argument("--run-id", default=None, type=_run_name, metavar="NAME",
                     help=f"the run's folder name in the results directory (default: {default}); "
                     "letters, digits, '.', '_', '-'")
    _add_results_argument(sub)


def _add_results_argument(sub: argparse.ArgumentParser) -> None:
    sub.add_argument("--results", default="results", metavar="DIR", help="the results directory, "
                     "where runs are written and read (default: results/ in the working directory)")


def _add_executor_arguments(sub: argparse.ArgumentParser) -> None:
    sub.add_argument("--executor", choices=["local", "ray"], default="local",
                     help="where units run: this process (default), or Ray tasks (octobench[ray])")
    sub.add_argument("--address", default=None, help="ray: join a running cluster (auto, or "
                     "HOST:PORT; default: start a private one on this machine)")
    sub.add_argument("--num-cpus", type=int, default=None,
                     help="ray: CPUs of the private cluster (default: all of this machine's)")


def _train(args: argparse.Namespace) -> None:
    from octobench.bench.commands.sweep import parse_settings
    from octobench.bench.commands.train import train

    with _user_errors():
        out = Path(args.out) if args.out else None
        overrides = parse_settings(args.set)
        print(train(args.policy, args.env, args.train_seed, args.iterations, out, args.ship,
                    overrides=overrides))


def _eval(args: argparse.Namespace) -> None:
    from octobench.bench.commands.run import eval_policy

    with _user_errors():
        print(eval_policy(args.policy, args.env, args.checkpoint, args.episodes, args.train_seed,
                          run_id=args.run_id, resume=args.resume, root=Path(args.results)))


def _table(args: argparse.Namespace) -> None:
    from octobench.bench.commands.summary import aggregate_report, table, tuning_report

    with _user_errors():
        if args.aggregate and args.tuning:
            raise SystemExit("octobench table: --aggregate and --tuning are two different tables; "
                             "give one")
        report = aggregate_report if args.aggregate else tuning_report if args.tuning else table
        print(report(args.run, root=Path(args.results)))


def _plot(args: argparse.Namespace) -> None:
    from octobench.bench.commands.summary import plot

    with _user_errors():
        print(plot(args.run, root=Path(args.results)))


def _leaderboard(args: argparse.Namespace) -> None:
    from octobench.bench.commands.boards import (
        leaderboard_budgets,
        leaderboard_compare,
        leaderboard_rebuild,
        leaderboard_update,
    )

    with _user_errors():
        directory = Path(args.leaderboards) if args.leaderboards else None
        wanted = {"rebuild": "no RUN (it rebuilds from the runs the boards cite)",
                  "budgets": "one RUN or more"}.get(args.action, "one RUN")
        if (len(args.run) == 0) != (args.action == "rebuild") or \
                (len(args.run) > 1 and args.action in ("update", "compare")):
            raise SystemExit(f"octobench leaderboard {args.action} takes {wanted}, got "
                             f"{args.run or 'none'}")
        if args.action == "budgets":
            print(leaderboard_budgets(args.run, root=Path(args.results), directory=directory))
        elif args.action == "rebuild":
            print(leaderboard_rebuild(root=Path(args.results), directory=directory))
        elif args.action == "compare":
            print(leaderboard_compare(args.run[0], root=Path(args.results), directory=directory,
                                      wide=args.wide))
        else:
            print(leaderboard_update(args.run[0], root=Path(args.results), directory=directory,
                                     policies=args.policies))


def _oracle(args: argparse.Namespace) -> None:
    from octobench.bench.report.normalised import reference
    from octobench.studies.oracle_build import reference_summary, write_reference

    with _user_errors():
        if args.action == "build":
            print("\n".join(write_reference(env_id, args.episodes) for env_id in args.envs))
            return
        for env_id in args.envs:
            table = reference(env_id)
            print(f"{env_id}: no oracle reference" if table is None else reference_summary(table))


def _check(args: argparse.Namespace) -> None:
    from octobench.bench.commands.check import check, parse_overrides

    with _user_errors():
        text, ok = check(update=args.update, only=args.only, overrides=parse_overrides(args.set),
                         policies=args.policies, envs=args.envs,
                         reference=Path(args.reference) if args.reference else None)
    print(text)
    if not ok:
        raise SystemExit(1)


def add_parsers(commands: argparse._SubParsersAction) -> None:
    sub = commands.add_parser("bench", help="evaluate policies on env ids; tables, plots, results/RUN")
    add_envs(sub, default="the static benchmark ids")
    add_policies(sub, default="every registered baseline, where compatible")
    sub.add_argument("--episodes", type=int, default=100, help="episodes per (env, policy, seed)")
    add_train_seeds(sub, default="all shipped")
    _add_run_arguments(sub)
    sub.add_argument("--resume", action="store_true", help="continue an interrupted run "
                     "(whichever executor started it)")
    _add_executor_arguments(sub)
    sub.set_defaults(handler=_bench)
    sub = commands.add_parser("sweep", help="train every policy x env x seed x --set combination, "
                              "evaluate each checkpoint; one run in results/RUN")
    add_policies(sub, required=True, note=" (baselines that train)")
    add_envs(sub, required=True)
    add_train_seeds(sub, default="0-2; ranges such as 0-4 are taken", parse=str)
    add_set(sub, "a training setting and the values to sweep, V1,V2 (the grid is the product of "
            "the --set lists)", metavar="FIELD=V1,V2")
    sub.add_argument("--iterations", type=int, default=None,
                     help="training budget (default: the baseline's)")
    sub.add_argument("--episodes", type=int, default=100, help="evaluation episodes per checkpoint")
    sub.add_argument("--snapshots", type=int, nargs="+", default=[], metavar="ENV_STEPS",
                     help="also save and evaluate each training's policy after the first "
                     "iteration reaching these env steps (e.g. 250000 500000)")
    sub.add_argument("--validation", action="store_true", help="evaluate on the validation "
                     "episodes (seeds 100000 + k), not the benchmark's: a tuning sweep")
    _add_run_arguments(sub, "sweep-<timestamp>")
    sub.add_argument("--resume", action="store_true", help="continue an interrupted sweep")
    sub.add_argument("--limit", type=int, default=None, metavar="N", help="train at most N of the "
                     "trainings not yet done (a chunk of a long campaign; evaluation waits for "
                     "the call that finishes the last; continue with --resume)")
    sub.add_argument("--ship", action="store_true", help="copy the checkpoints into the shipped "
                     "ones (only without --set)")
    _add_executor_arguments(sub)
    sub.set_defaults(handler=_sweep)
    sub = commands.add_parser("train", help="train a baseline that trains (octobench's: ppo-central, "
                              "ppo-decentral, e2e)")
    add_policy(sub, note=" (one with a train function)", positional_alias=True)
    add_env(sub, positional_alias=True)
    add_seed(sub, "train")
    sub.add_argument("--iterations", type=int, default=None,
                     help="the training budget (default: the baseline's; PPO: 500 iterations)")
    sub.add_argument("--out", default=None, help="run directory (default: results/train/... in "
                     "the working directory)")
    sub.add_argument("--ship", action="store_true", help="copy into the shipped checkpoints")
    add_set(sub, "a training setting (PPO: a PPOConfig field)")
    sub.set_defaults(handler=_train)
    sub = commands.add_parser("eval", help="evaluate one policy on one env id")
    add_policy(sub, note=" (a callable that returns an object with act, called with the "
               "checkpoint path, or with none)", positional_alias=True)
    add_env(sub, positional_alias=True)
    sub.add_argument("--checkpoint", default=None, help="checkpoint (default: the shipped one; an "
                     "outside policy's factory is given it)")
    sub.add_argument("--episodes", type=int, default=100)
    add_seed(sub, "train", note=" (a trained baseline's shipped one, or what an outside policy's "
             "--checkpoint is recorded as)")
    sub.add_argument("--run-id", default=None, type=_run_name, metavar="NAME",
                     help="also store the records as the run NAME in the results directory (as "
                     "`bench --envs ID --policies NAME` would)")
    _add_results_argument(sub)
    sub.add_argument("--resume", action="store_true", help="with --run-id: continue that run")
    sub.set_defaults(handler=_eval)
    for name, help_text in (("table", "print the tables of a run"),
                            ("plot", "write the box plots and learning curves of a run")):
        sub = commands.add_parser(name, help=help_text)
        sub.add_argument("run", metavar="RUN", help="a run's name in the results directory, or a "
                         "run directory (a path with a '/')")
        _add_results_argument(sub)
        if name == "table":
            sub.add_argument("--aggregate", action="store_true", help="instead of the per-id "
                             "tables: IQM, probability of improvement and performance profiles of "
                             "the normalised scores across env ids (writes aggregate.csv, "
                             "probability-of-improvement.csv, performance-profile.png into RUN)")
            sub.add_argument("--tuning", action="store_true", help="a tuning sweep's cells: mean "
                             "net energy and food per setting, and the chosen one per policy "
                             "(docs/protocol.md 7.2)")
        sub.set_defaults(handler=_table if name == "table" else _plot)
    sub = commands.add_parser("leaderboard", help="update: leaderboards/<env>.csv and .md from a "
                              "run; compare: a run's outside policies beside them; rebuild: every "
                              "board from the runs it cites, in the current columns; budgets: "
                              "scores at equal training budgets of sweeps with snapshots")
    sub.add_argument("action", choices=["update", "compare", "rebuild", "budgets"])
    sub.add_argument("run", metavar="RUN", nargs="*", help="update, compare: a run's name in the "
                     "results directory, or a run directory (a path with a '/'); budgets: the "
                     "sweeps to read")
    _add_results_argument(sub)
    sub.add_argument("--leaderboards", default=None, metavar="DIR", help="the leaderboards to "
                     "update, compare with or rebuild (default: the committed ones, found through the "
                     "package from any directory; update rewrites them only in a source checkout)")
    add_policies(sub, note="; update: only these units of the run (default: all; e.g. a "
                 "sweep's final checkpoints without its <policy>@<steps> snapshots)")
    sub.add_argument("--wide", action="store_true", help="compare: every column of the boards "
                     "(default: the medians of food %%, net energy and its normalised score, a "
                     "table of at most about 120 columns)")
    sub.set_defaults(handler=_leaderboard)
    sub = commands.add_parser("oracle", help="build: the oracle reference of static ids "
                              "(octobench/data/oracle/); show: the reference an id uses")
    sub.add_argument("action", choices=["build", "show"])
    add_envs(sub, required=True, deprecated=("--env",))
    sub.add_argument("--episodes", type=int, default=100, help="build: episode seeds 0..N-1")
    sub.set_defaults(handler=_oracle)
    sub = commands.add_parser("check", help="re-evaluate shipped baselines (or your --policies) "
                              "and compare every metric with the references, exactly")
    sub.add_argument("--update", action="store_true", help="rewrite the reference values (the "
                     "committed ones only in a source checkout; else give --reference)")
    sub.add_argument("--reference", default=None, metavar="PATH", help="the reference file "
                     "(default: the committed leaderboards/reference.json, found through the "
                     "package from any directory); required with --policies")
    add_policies(sub, note=" to check instead of the shipped baselines: pin an outside policy's "
                 "metrics in a reference file of your own")
    add_envs(sub, default="with --policies: the static benchmark ids the policy supports")
    sub.add_argument("--only", nargs="+", metavar="UNIT",
                     help="units whose key env|policy|seed matches (glob or substring)")
    add_set(sub, "mutate a ForagingConfig field for this run (arm.FIELD: ArmConfig; "
            "nnes.PARAM[i,j]=SHIFT: add SHIFT to an NN-ES weight)")
    sub.set_defaults(handler=_check)
