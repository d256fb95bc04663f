"""``octobench leaderboard update`` and ``leaderboard compare``: a run's rows merged into the
leaderboards, or an outside policy's rows set beside the committed ones (docs/protocol.md 8).
Each returns what it printed.
"""

from __future__ import annotations

from pathlib import Path

from octobench.bench.core.baselines import registered
from octobench.bench.core.results import RESULTS, EpisodeStore, find_run, read_manifest
from octobench.bench.report.leaderboard import (
    committed_leaderboards,
    compare_rows,
    leaderboard_rows,
    update_leaderboard,
)
from octobench.bench.report.normalised import add_normalised
from octobench.provenance import checkout_root


def leaderboard_update(run_id: str, root: Path = RESULTS, directory: Path | None = None) -> str:
    """Merge a run's rows into the leaderboards in ``directory``; None: the committed ones, which
    only a source checkout may rewrite (a wheel's copies are not the repository's files)."""
    if directory is None:
        if checkout_root() is None:
            raise ValueError(f"leaderboard update would rewrite the leaderboards installed with "
                             f"the package ({committed_leaderboards()}), not a checkout's; give "
                             f"the directory to write: --leaderboards DIR")
        directory = committed_leaderboards()
    run_dir = find_run(run_id, root)
    rows = leaderboard_rows(add_normalised(EpisodeStore(run_dir).frame()), read_manifest(run_dir))
    paths = update_leaderboard(directory, rows)
    return "\n".join(f"wrote {p} and {p.with_suffix('.md')}" for p in paths)


def leaderboard_compare(run_id: str, root: Path = RESULTS, directory: Path | None = None,
                        wide: bool = False) -> str:
    """The outside rows of a run (policies that are not registered baselines) beside the rows of
    the leaderboards in ``directory`` (None: the committed ones), per env id: the medians of
    the main metrics, or with ``wide`` every median, IQM and interval of the board."""
    directory = committed_leaderboards() if directory is None else directory
    run_dir = find_run(run_id, root)
    df = EpisodeStore(run_dir).frame()
    outside = sorted(set(df["policy"]) - set(registered()))
    if not outside:
        return (f"run {run_id} holds no outside policy (its policies: {sorted(set(df['policy']))}, "
                f"all registered baselines); put one in with `octobench eval module:factory ID "
                f"--run-id {run_id}` or `octobench bench --policies module:factory --run-id ...`")
    rows = leaderboard_rows(add_normalised(df[df["policy"].isin(outside)]), read_manifest(run_dir))
    return compare_rows(rows, directory, run_id, wide=wide)
