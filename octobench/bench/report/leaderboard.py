"""Leaderboards `leaderboards/<env-id>.csv` (+ rendered `.md`): fixed schema, merged row by row.

One row per (env_id, policy). Every row names the run it came from (`run_id`, whose
`results/<run_id>/manifest.json` holds the full provenance) and the commit of that run.
"""

from __future__ import annotations

import importlib.resources
import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from octobench.bench.core.metrics import LONG_COLUMNS, shown_in
from octobench.bench.core.results import committed_results
from octobench.bench.report.normalised import normalisation_note
from octobench.bench.report.tables import (
    episode_summary,
    format_iqr,
    format_number,
    markdown_table,
    seed_summary,
)
from octobench.files import atomic_write_text

#: The median [IQR] columns and, of those, the IQM-over-seeds columns (Metric.shown).
IQR_METRICS: tuple[str, ...] = shown_in("leaderboard")
SEED_METRICS: tuple[str, ...] = shown_in("seeds")
STRING_COLUMNS: tuple[str, ...] = ("env_id", "policy", "checkpoints", "run_id", "commit", "episode_seeds")


def _metric_columns() -> list[str]:
    """The metric columns of a board, from the declared metrics (``Metric.shown``)."""
    columns = []
    seeds = shown_in("seeds")
    for metric in shown_in("leaderboard"):
        columns += [f"{metric}_median", f"{metric}_q25", f"{metric}_q75"]
        if metric in seeds:
            columns += [f"{metric}_iqm", f"{metric}_ci_low", f"{metric}_ci_high"]
    return columns


LEADERBOARD_COLUMNS: tuple[str, ...] = (
    "env_id", "policy", "checkpoints", "episodes", *_metric_columns(), "run_id", "commit", "episode_seeds",
)
FLOAT_COLUMNS: tuple[str, ...] = tuple(_metric_columns())
RANK_BY = "net_energy_median"  # leaderboard order: best first (higher is better), ties by policy


class LeaderboardSchemaError(ValueError):
    """A leaderboard file does not have the fixed schema; the message names the file and the column."""


def committed_leaderboards() -> Path:
    """The committed leaderboards and check references (the top-level ``leaderboards/``)
    through the package: ``octobench/data/leaderboards`` links to it, and a wheel holds copies
    of its ``.csv`` files and ``reference.json`` (pyproject.toml package-data), so an editable
    install and a wheel read the same files from any working directory."""
    return Path(str(importlib.resources.files("octobench") / "data" / "leaderboards")).resolve()


def committed_run(env_id: str, policy: str | None = None) -> Path:
    """The committed run directory (``results/<run_id>/``, through :func:`committed_results`) whose
    records produced ``env_id``'s committed leaderboard, as its rows' ``run_id`` names it; with
    ``policy``, the run of that policy's row. FileNotFoundError when the id has no committed
    board, ValueError when the rows name several runs (pass ``policy``) or the policy has no row.
    A wheel holds each committed run's manifest only, a source checkout its episodes too."""
    path = leaderboard_file(committed_leaderboards(), env_id)
    if not path.is_file():
        boards = sorted(p.stem.replace("__", "/") for p in path.parent.glob("*.csv"))
        raise FileNotFoundError(f"{env_id} has no committed leaderboard {path.name}; the committed "
                                f"boards are {boards}")
    board = validate_leaderboard(path)
    rows = board if policy is None else board[board["policy"] == policy]
    if rows.empty:
        raise ValueError(f"{path.name} has no row of policy {policy!r}; its policies are "
                         f"{sorted(board['policy'])}")
    runs = sorted(set(rows["run_id"]))
    if len(runs) > 1:
        raise ValueError(f"the rows of {path.name} name several runs {runs}; pass the policy")
    return committed_results() / runs[0]


def leaderboard_file(directory: str | os.PathLike[str], env_id: str) -> Path:
    """`directory/<env id with "/" replaced by "__">.csv`."""
    return Path(directory) / f"{env_id.replace('/', '__')}.csv"


def compact_ranges(values: Any) -> str:
    """Sorted distinct integers as ranges: [0, 1, 2, 5, 7, 8] -> "0-2,5,7-8"; "-" when empty."""
    ints = sorted({int(v) for v in values})
    parts: list[str] = []
    start = prev = None
    for v in [*ints, None]:
        if v is not None and prev is not None and v == prev + 1:
            prev = v
            continue
        if start is not None:
            parts.append(str(start) if start == prev else f"{start}-{prev}")
        start = prev = v
    return ",".join(parts) if parts else "-"


def _count(ranges: str) -> int:
    """How many integers :func:`compact_ranges` text names: "0-2,5,7-8" -> 6."""
    parts = [p.split("-") for p in ranges.split(",") if p and p != "-"]
    return sum(int(p[-1]) - int(p[0]) + 1 for p in parts)


def _commit(manifest: Mapping[str, Any]) -> str:
    git = manifest.get("git") or {}
    commit = git.get("commit")
    if not commit:
        return "unknown"
    return f"{commit}-dirty" if git.get("dirty") else str(commit)


def leaderboard_rows(df: pd.DataFrame, manifest: Mapping[str, Any], n_boot: int = 2000,
                     seed: int = 0) -> pd.DataFrame:
    """One leaderboard row per (env_id, policy) of long-format results `df` from the run `manifest`.

    Medians and quartiles pool all episodes of all training seeds; IQM and 95% CI are over training
    seeds of the per-seed episode means (`tables.seed_summary`), NaN for fewer than 2 seeds.
    """
    missing = [c for c in LONG_COLUMNS if c not in df.columns]
    if missing:
        raise KeyError(f"long-format table lacks columns {missing}")
    if "run_id" not in manifest:
        raise KeyError("manifest lacks 'run_id'")
    summary = episode_summary(df).set_index(["env_id", "policy", "metric"])
    seeds = seed_summary(df[df["metric"].isin(SEED_METRICS)], n_boot=n_boot, seed=seed)
    seeds = seeds.set_index(["env_id", "policy", "metric"])
    rows = []
    for (env_id, policy), group in df.groupby(["env_id", "policy"], sort=True):
        train_seeds = sorted({int(s) for s in group["train_seed"]} - {-1})
        row: dict[str, Any] = {
            "env_id": env_id, "policy": policy,
            "checkpoints": f"seeds {','.join(map(str, train_seeds))}" if train_seeds else "-",
            "episodes": len(group[["train_seed", "episode_seed"]].drop_duplicates()),
        }
        for metric in IQR_METRICS:
            key = (env_id, policy, metric)
            have = key in summary.index
            for stat in ("median", "q25", "q75"):
                row[f"{metric}_{stat}"] = float(summary.loc[key, stat]) if have else np.nan
            if metric in SEED_METRICS:
                have = key in seeds.index
                for stat, column in (("iqm", "iqm"), ("ci_low", "iqm_ci_low"), ("ci_high", "iqm_ci_high")):
                    row[f"{metric}_{stat}"] = float(seeds.loc[key, column]) if have else np.nan
        row.update(run_id=str(manifest["run_id"]), commit=_commit(manifest),
                   episode_seeds=compact_ranges(group["episode_seed"]))
        rows.append(row)
    return _typed(pd.DataFrame(rows, columns=list(LEADERBOARD_COLUMNS)))


def _typed(frame: pd.DataFrame) -> pd.DataFrame:
    return frame.astype({"episodes": "int64", **{c: "float64" for c in FLOAT_COLUMNS},
                         **{c: str for c in STRING_COLUMNS}})


def _ranked(frame: pd.DataFrame) -> pd.DataFrame:
    return frame.sort_values([RANK_BY, "policy"], ascending=[False, True], na_position="last",
                             kind="stable").reset_index(drop=True)


def board_table(board: pd.DataFrame) -> pd.DataFrame:
    """The rendered columns of leaderboard rows (in their order): rank, policy, checkpoints,
    episodes, median [IQR] and IQM [95% CI] cells, run id, commit, episode seeds."""
    table = pd.DataFrame({"rank": range(1, len(board) + 1), "policy": board["policy"].to_numpy(),
                          "checkpoints": board["checkpoints"].to_numpy(),
                          "episodes": board["episodes"].to_numpy()})
    def cells(metric: str, stats: tuple[str, str, str]) -> list[str]:
        columns = [f"{metric}_{stat}" for stat in stats]
        return [format_iqr(*values) for values in board[columns].itertuples(index=False)]

    for metric in IQR_METRICS:
        table[f"{metric} median [IQR]"] = cells(metric, ("median", "q25", "q75"))
        if metric in SEED_METRICS:
            table[f"{metric} IQM [95% CI]"] = cells(metric, ("iqm", "ci_low", "ci_high"))
    table["run_id"] = board["run_id"].to_numpy()
    table["commit"] = [c[:12] + ("-dirty" if c.endswith("-dirty") else "") for c in board["commit"]]
    table["episode seeds"] = board["episode_seeds"].to_numpy()
    return table


def render_markdown(board: pd.DataFrame, env_id: str) -> str:
    """The human-readable leaderboard of one env: medians [IQR], IQM [95% CI] over seeds, provenance."""
    table = board_table(board)
    return (f"# Leaderboard: {env_id}\n\n"
            f"Ranked by {RANK_BY} (higher is better). Median [q25, q75] over all evaluation episodes; "
            "IQM [95% stratified-bootstrap CI] over training seeds of per-seed means. "
            "food_vs_oracle_pct: % of the episode's oracle food bound; net_energy_normalised: "
            "random = 0, oracle = 1 (docs/protocol.md 8.1). Normalised by: "
            f"{normalisation_note([env_id])}. "
            f"Generated from `{leaderboard_file('.', env_id).name}`; provenance in "
            "`results/<run_id>/manifest.json`.\n\n"
            f"{markdown_table(table)}\n")


def update_leaderboard(directory: str | os.PathLike[str], rows: pd.DataFrame) -> list[Path]:
    """Merge `rows` into each env's leaderboard CSV (same (env_id, policy) replaced) and re-render its .md.

    Both files are written atomically; returns the CSV paths written.
    """
    missing = [c for c in LEADERBOARD_COLUMNS if c not in rows.columns]
    if missing:
        raise LeaderboardSchemaError(f"new leaderboard rows lack column {missing[0]!r}")
    if rows.duplicated(["env_id", "policy"]).any():
        raise ValueError("new leaderboard rows repeat an (env_id, policy)")
    written = []
    for env_id, new in _typed(rows[list(LEADERBOARD_COLUMNS)]).groupby("env_id", sort=True):
        path = leaderboard_file(directory, str(env_id))
        if path.exists():
            old = validate_leaderboard(path)
            old = old[~old["policy"].isin(set(new["policy"]))]
            board = pd.concat([old, new], ignore_index=True) if len(old) else new
        else:
            board = new
        board = _ranked(_typed(board))
        atomic_write_text(path, board.to_csv(index=False))
        atomic_write_text(path.with_suffix(".md"), render_markdown(board, str(env_id)))
        written.append(path)
    return written


def write_leaderboards(directory: str | os.PathLike[str], rows: pd.DataFrame) -> list[Path]:
    """Each env's leaderboard CSV (and its .md) in `directory` written anew from `rows` alone,
    ranked, atomically (what :func:`update_leaderboard` merges into); returns the CSV paths."""
    missing = [c for c in LEADERBOARD_COLUMNS if c not in rows.columns]
    if missing:
        raise LeaderboardSchemaError(f"leaderboard rows lack column {missing[0]!r}")
    if rows.duplicated(["env_id", "policy"]).any():
        raise ValueError("leaderboard rows repeat an (env_id, policy)")
    written = []
    for env_id, board in _typed(rows[list(LEADERBOARD_COLUMNS)]).groupby("env_id", sort=True):
        path = leaderboard_file(directory, str(env_id))
        board = _ranked(board)
        atomic_write_text(path, board.to_csv(index=False))
        atomic_write_text(path.with_suffix(".md"), render_markdown(board, str(env_id)))
        written.append(path)
    return written


def cited_rows(directory: str | os.PathLike[str]) -> pd.DataFrame:
    """(env_id, policy, run_id) of every row of the leaderboard CSVs in `directory`, read
    without the schema check (a board of an older schema names its runs too)."""
    frames = [pd.read_csv(path, dtype=str, keep_default_na=False,
                          usecols=["env_id", "policy", "run_id"])
              for path in sorted(Path(directory).glob("*.csv"))]
    if not frames:
        return pd.DataFrame(columns=["env_id", "policy", "run_id"])
    return pd.concat(frames, ignore_index=True)


def validate_leaderboard(path: str | os.PathLike[str]) -> pd.DataFrame:
    """Read a leaderboard CSV and check its schema; LeaderboardSchemaError names the file and the column."""
    path = Path(path)
    try:
        raw = pd.read_csv(path, dtype=str, keep_default_na=False)
    except (pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError) as err:
        raise LeaderboardSchemaError(f"{path}: not a readable CSV ({err})") from err
    columns = list(raw.columns)
    for column in LEADERBOARD_COLUMNS:
        if column not in columns:
            raise LeaderboardSchemaError(f"{path}: missing column {column!r}")
    for column in columns:
        if column not in LEADERBOARD_COLUMNS:
            raise LeaderboardSchemaError(f"{path}: unexpected column {column!r}")
    if columns != list(LEADERBOARD_COLUMNS):
        first = next(c for c, want in zip(columns, LEADERBOARD_COLUMNS, strict=True) if c != want)
        raise LeaderboardSchemaError(f"{path}: column {first!r} is out of order; "
                                     f"expected {list(LEADERBOARD_COLUMNS)}")
    board = raw.copy()
    for column in ("episodes", *FLOAT_COLUMNS):
        try:
            board[column] = pd.to_numeric(raw[column].replace({"": np.nan}), errors="raise")
        except (ValueError, TypeError) as err:
            raise LeaderboardSchemaError(f"{path}: column {column!r} is not numeric ({err})") from err
    if board["episodes"].isna().any() or (board["episodes"] % 1 != 0).any():
        raise LeaderboardSchemaError(f"{path}: column 'episodes' must hold integers")
    for column in ("env_id", "policy", "run_id"):
        if (raw[column] == "").any():
            raise LeaderboardSchemaError(f"{path}: column {column!r} has an empty cell")
    expected = {leaderboard_file(path.parent, e).name for e in raw["env_id"]}
    if expected - {path.name}:
        raise LeaderboardSchemaError(f"{path}: column 'env_id' holds ids of another file: {sorted(expected)}")
    if raw.duplicated(["env_id", "policy"]).any():
        raise LeaderboardSchemaError(f"{path}: column 'policy' repeats a policy")
    return _typed(board)


#: The columns of a narrow ``leaderboard compare`` table (medians over episodes): its label, and
#: the leaderboard column it shows. ``--wide`` shows every column of the board instead.
NARROW_COLUMNS = {"food %": "food_collected_pct_median", "net energy": "net_energy_median",
                  "net energy normalised": "net_energy_normalised_median"}


def _narrow(board: pd.DataFrame, table: pd.DataFrame) -> pd.DataFrame:
    """``table``'s rank, policy and episodes with the medians of :data:`NARROW_COLUMNS`."""
    narrow = table[["rank", "policy", "episodes"]].copy()
    for label, column in NARROW_COLUMNS.items():
        narrow[label] = [format_number(v, 4) for v in board[column]]
    return narrow


def compare_rows(rows: pd.DataFrame, directory: str | os.PathLike[str], run_id: str,
                 wide: bool = False) -> str:
    """Leaderboard rows of a run (``leaderboard_rows``) ranked among each env's committed rows in
    ``directory``, one markdown table per env id, headed by its ranking key; a ``from`` column
    tells them apart, and a note says when the run's episode seeds differ from the board's. The
    table shows the medians of :data:`NARROW_COLUMNS` (it fits 120 columns for policy names of
    up to about 38 characters); ``wide``: every column of the board."""
    out = []
    for env_id, new in _typed(rows[list(LEADERBOARD_COLUMNS)]).groupby("env_id", sort=True):
        path = leaderboard_file(directory, str(env_id))
        old = validate_leaderboard(path) if path.is_file() else new.iloc[0:0]
        old = old[~old["policy"].isin(set(new["policy"]))]
        board = _ranked(_typed(pd.concat([old, new], ignore_index=True) if len(old) else new))
        table = board_table(board) if wide else _narrow(board, board_table(board))
        table.insert(2, "from", ["run " + run_id if p in set(new["policy"]) else "leaderboard"
                                 for p in board["policy"]])
        out.append(f"## {env_id}\n\nranked by {RANK_BY} (higher is better)"
                   + ("" if wide else "; medians over episodes (--wide: every column)") + "\n")
        if not path.is_file():
            out.append(f"(no committed leaderboard {path}: the run's rows alone)\n")
        out.append(markdown_table(table))
        seeds = set(old["episode_seeds"]) - set(new["episode_seeds"])
        if seeds:
            counts = sorted({_count(s) for s in seeds})
            out.append(f"\nnote: the run's rows are over episode seeds "
                       f"{', '.join(sorted(set(new['episode_seeds'])))}, the leaderboard's over "
                       f"{', '.join(sorted(seeds))}: compare like with like (--episodes "
                       f"{' or '.join(map(str, counts))})")
        out.append("")
    return "\n".join(out).rstrip()

