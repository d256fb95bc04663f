"""``octobench leaderboard update`` and ``leaderboard compare``: a run's rows merged into the
leaderboards, or an outside policy's rows set beside the committed ones (docs/protocol.md 8);
``leaderboard budgets``: the scores at equal training budgets of sweeps that took snapshots;
:func:`leaderboard_rebuild`: every board re-aggregated from the committed runs it cites (after
a change of :data:`~octobench.bench.report.leaderboard.LEADERBOARD_COLUMNS`). Each returns
what it printed.
"""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from octobench.bench.core.baselines import registered
from octobench.bench.core.results import RESULTS, EpisodeStore, find_run, read_manifest
from octobench.bench.report import budgets
from octobench.bench.report.leaderboard import (
    cited_rows,
    committed_leaderboards,
    compare_rows,
    leaderboard_rows,
    update_leaderboard,
    write_leaderboards,
)
from octobench.bench.report.normalised import add_normalised
from octobench.files import atomic_path, atomic_write_text
from octobench.provenance import checkout_root

#: Where ``leaderboard budgets`` writes, inside the leaderboards directory (a folder of its own:
#: the boards are the directory's own ``*.csv``).
BUDGETS_DIR = "budgets"


def _writable(directory: Path | None, command: str) -> Path:
    """``directory``, or None: the committed leaderboards, which only a source checkout may
    rewrite (a wheel's copies are not the repository's files)."""
    if directory is not None:
        return directory
    if checkout_root() is None:
        raise ValueError(f"leaderboard {command} would rewrite the leaderboards installed with "
                         f"the package ({committed_leaderboards()}), not a checkout's; give "
                         f"the directory to write: --leaderboards DIR")
    return committed_leaderboards()


def leaderboard_update(run_id: str, root: Path = RESULTS, directory: Path | None = None,
                       policies: list[str] | None = None) -> str:
    """Merge a run's rows into the leaderboards in ``directory``; None: the committed ones, which
    only a source checkout may rewrite (a wheel's copies are not the repository's files).
    ``policies``: only these units of the run (e.g. a sweep's final checkpoints, not its
    snapshots)."""
    directory = _writable(directory, "update")
    run_dir = find_run(run_id, root)
    frame = EpisodeStore(run_dir).frame()
    if policies:
        missing = sorted(set(policies) - set(frame["policy"]))
        if missing:
            raise ValueError(f"run {run_id} has no episodes of --policies {missing}; its policies: "
                             f"{sorted(set(frame['policy']))}")
        frame = frame[frame["policy"].isin(policies)]
    rows = leaderboard_rows(add_normalised(frame), read_manifest(run_dir))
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
                f"all registered baselines); put one in with `octobench eval --policy module:factory "
                f"--env ID --run-id {run_id}` or `octobench bench --policies module:factory --run-id ...`")
    rows = leaderboard_rows(add_normalised(df[df["policy"].isin(outside)]), read_manifest(run_dir))
    return compare_rows(rows, directory, run_id, wide=wide)


def leaderboard_rebuild(root: Path = RESULTS, directory: Path | None = None) -> str:
    """Every leaderboard in ``directory`` (None: the committed ones, in a source checkout)
    written anew in the current schema: each row re-aggregated from the run it cites
    (``run_id``, under ``root``), as ``leaderboard update`` of that run made it. With the schema
    unchanged, the files come out byte for byte as they were."""
    directory = _writable(directory, "rebuild")
    cited = cited_rows(directory)
    rows = []
    for run_id, wanted in cited.groupby("run_id", sort=True):
        run_dir = find_run(str(run_id), root)
        run_rows = leaderboard_rows(add_normalised(EpisodeStore(run_dir).frame()),
                                    read_manifest(run_dir))
        keys = set(zip(wanted["env_id"], wanted["policy"], strict=True))
        found = run_rows[[key in keys for key in zip(run_rows["env_id"], run_rows["policy"],
                                                     strict=True)]]
        lost = sorted(keys - set(zip(found["env_id"], found["policy"], strict=True)))
        if lost:
            raise ValueError(f"run {run_id} has no episodes of {lost}, which the leaderboards "
                             f"in {directory} cite it for")
        rows.append(found)
    if not rows:
        return f"no leaderboard in {directory}"
    paths = write_leaderboards(directory, pd.concat(rows, ignore_index=True))
    return "\n".join(f"wrote {p} and {p.with_suffix('.md')}" for p in paths)


def leaderboard_budgets(run_ids: list[str], root: Path = RESULTS,
                        directory: Path | None = None) -> str:
    """The scores at equal budgets (:mod:`~octobench.bench.report.budgets`) of the sweeps
    ``run_ids`` (each took ``--snapshots``): ``<directory>/budgets/budgets.csv`` (every id,
    policy, budget and score), ``<id>.md`` per id (food vs oracle, IQM over seeds at each
    budget, with the runs it came from), ``sample-efficiency.png``, and the aggregates across
    ids at each budget (``aggregate.csv``, ``probability-of-improvement.csv``, ``aggregate.md``);
    None: the committed leaderboards, in a source checkout."""
    if not run_ids:
        raise ValueError("leaderboard budgets needs the sweeps to read: RUN [RUN ...]")
    out = _writable(directory, "budgets") / BUDGETS_DIR
    frames, trainings = [], []
    for run_id in run_ids:
        run_dir = find_run(run_id, root)
        manifest = read_manifest(run_dir)
        if manifest.get("kind") != "sweep" or not manifest["config"].get("snapshots"):
            raise ValueError(f"run {run_id} is not a sweep that took snapshots "
                             f"(`octobench sweep --snapshots ...`)")
        frames.append(EpisodeStore(run_dir).frame())
        trainings += manifest["trainings"]
    records = add_normalised(pd.concat(frames, ignore_index=True))
    table = budgets.budget_table(records, trainings)
    iqm, poi = budgets.budget_aggregates(records, trainings)
    out.mkdir(parents=True, exist_ok=True)
    written = [atomic_write_text(out / "budgets.csv", table.to_csv(index=False))]
    lines = []
    for env_id in sorted(set(table["env_id"])):
        text = (f"# Equal budgets: {env_id}\n\nfood_vs_oracle_pct (% of the episode's oracle food "
                f"bound): IQM over training seeds of per-seed means [95% stratified-bootstrap CI], "
                f"on the benchmark's episodes, at each budget of env steps (docs/protocol.md "
                f"7.3). From the sweeps {', '.join(run_ids)}.\n\n"
                f"{budgets.format_budgets(table, env_id)}\n")
        written.append(atomic_write_text(out / f"{env_id.replace('/', '__')}.md", text))
        lines.append(text)
    with atomic_path(out / "sample-efficiency.png") as tmp:
        budgets.sample_efficiency(table).savefig(tmp, format="png", dpi=110, bbox_inches="tight")
    written.append(out / "sample-efficiency.png")
    written += [atomic_write_text(out / "aggregate.csv", iqm.to_csv(index=False)),
                atomic_write_text(out / "probability-of-improvement.csv", poi.to_csv(index=False)),
                atomic_write_text(out / "aggregate.md", (
                    f"# Equal budgets: aggregates across env ids\n\nFrom the sweeps "
                    f"{', '.join(run_ids)}; at each budget only the policies trained to it are "
                    f"compared (docs/protocol.md 7.3).\n\n"
                    f"{budgets.format_budget_aggregates(iqm, poi)}\n"))]
    return "\n".join([*lines, *(f"wrote {p}" for p in written)])
