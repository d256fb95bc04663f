"""``octobench bench`` and ``octobench eval``: evaluation runs (docs/protocol.md 7-8). Each
returns what it printed, so the tests read the same text a user sees.

New runs go to ``root/<run id>`` (``--results DIR``, by default ``./results`` in the working
directory; a run id is a name, :func:`~octobench.bench.core.results.check_run_id`). What the project
ships (the committed leaderboards, the oracle tables) is found through the package, from any
directory and for an editable install or a wheel
(:func:`~octobench.bench.report.leaderboard.committed_leaderboards`).

Outside policies (``module:factory``) get into a run directory through the runner's resumable
store like the baselines: ``octobench bench --policies module:factory ... --run-id RUN``, or
``octobench eval --policy module:factory --env ID --run-id RUN`` (the same as ``bench --envs ID
--policies module:factory``); ``leaderboard compare RUN`` then sets their rows beside the committed ones.
"""

from __future__ import annotations

import datetime
from pathlib import Path

import pandas as pd

from octobench.bench.commands.summary import format_tables, write_plots
from octobench.bench.core.executors import Executor
from octobench.bench.core.metrics import long_format
from octobench.bench.core.results import RESULTS, check_run_id, export_marl_eval
from octobench.bench.core.runner import BenchConfig, eval_unit, evaluate, run_bench


class RunFailedError(RuntimeError):
    """Units of a run raised; the others are stored. ``text`` is the run's report (its tables and
    the failed units with their errors), printed before the command exits with status 1."""

    def __init__(self, text: str) -> None:
        super().__init__(text)
        self.text = text


def bench(config: BenchConfig, run_id: str | None = None, resume: bool = False,
          root: Path = RESULTS, progress: bool = True, executor: Executor | None = None) -> str:
    """``octobench bench``: the run into ``root/run_id`` on ``executor`` (None: local), then its
    tables and plots. :class:`RunFailedError` when a unit raised."""
    run_id = check_run_id(run_id) if run_id is not None else \
        datetime.datetime.now().strftime("%Y%m%d-%H%M%S")
    run_dir = root / run_id
    store, manifest, skipped = run_bench(config, run_dir, resume=resume, progress=progress,
                                         executor=executor)
    text = report(run_id, run_dir, store.frame(), manifest, skipped)
    if manifest["failed"]:
        raise RunFailedError(text)
    return text


def report(run_id: str, run_dir: Path, df: pd.DataFrame, manifest: dict, skipped: list[str],
           curves: pd.DataFrame | None = None) -> str:
    """What ``bench`` and ``sweep`` print: the tables, what was skipped, the plots written, and
    the units that failed with their errors (also in the manifest's ``failed``)."""
    failed = [f"FAILED: {f['unit']}: {f['error'].rstrip()}" for f in manifest["failed"]]
    if failed:
        failed.append(f"{len(manifest['failed'])} unit(s) failed; the others are stored. Fix the "
                      f"cause and rerun the same command with --run-id {run_id} --resume to "
                      f"compute only what is missing.")
    if df.empty:
        return "\n".join([f"run {run_id}: nothing to evaluate (no compatible policy and env, or no "
                           f"checkpoint)", *[f"skipped: {s}" for s in skipped], *failed])
    export_marl_eval(df, run_dir / "marl_eval.json")
    written = write_plots(df, run_dir / "plots", curves)
    episodes = len(df.drop_duplicates(["env_id", "policy", "train_seed", "episode_seed"]))
    lines = [f"run {run_id}: {episodes} episodes in "
             f"{manifest['wall_time_s']:.1f} s on {manifest['executor']} -> {run_dir}",
             format_tables(df)]
    lines += [f"skipped: {s}" for s in skipped]
    lines += [f"plot: {p}" for p in written]
    return "\n".join(lines + failed)


def eval_policy(policy: str, env_id: str, checkpoint: str | None, episodes: int, seed: int,
                run_id: str | None = None, resume: bool = False, root: Path = RESULTS) -> str:
    """One policy (a registered baseline or ``module:factory``) on one env id; with ``run_id``
    its records go into ``root/run_id`` as ``bench --envs ID --policies NAME`` would put them."""
    if resume and run_id is None:
        raise ValueError("eval --resume continues a run: give its --run-id")
    if run_id is not None:
        check_run_id(run_id)
    unit = eval_unit(policy, env_id, checkpoint, seed)
    if run_id is not None:
        config = BenchConfig(envs=(env_id,), policies=(policy,), episodes=episodes,
                             train_seeds=None if unit.train_seed < 0 else (unit.train_seed,),
                             checkpoints={f"{policy}|{env_id}|{unit.train_seed}": str(checkpoint)}
                             if checkpoint else {})
        return bench(config, run_id=run_id, resume=resume, root=root)
    records = evaluate(unit, BenchConfig(envs=(env_id,), policies=(policy,),
                                         episodes=episodes).episode_seeds)
    return format_tables(long_format(records))
