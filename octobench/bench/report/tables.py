"""Summary tables of long-format results (pure pandas functions returning DataFrames) and text rendering.

All aggregations skip NaN (`steps_per_food` and `crawl_steps_per_food` of episodes that collected
nothing), so a summary's `n` can be below its `episodes`.
"""

from __future__ import annotations

import importlib.util
from collections.abc import Sequence

import numpy as np
import pandas as pd

from octobench.bench.core.metrics import (
    LONG_COLUMNS,
    METRICS_DECLARED,
    OBSTACLE_METRIC_NAMES,
    shown_in,
    sort_long,
)
from octobench.bench.report.stats import iqm, mean, stratified_bootstrap_ci

TABLE_METRICS: tuple[str, ...] = shown_in("table")
#: The metrics of the tables over training seeds (the leaderboards' IQM columns).
SEED_TABLE_METRICS: tuple[str, ...] = shown_in("seeds")
#: The distinct stuck reaches of :func:`obstacle_totals`: the optional metrics of obstacle envs.
STUCK_METRICS: tuple[str, ...] = tuple(m.name for m in METRICS_DECLARED
                                        if "obstacles" in m.applies and m.optional)
EPISODE_SUMMARY_COLUMNS: tuple[str, ...] = (
    "env_id", "policy", "metric", "episodes", "n", "median", "q25", "q75", "min", "max",
)
SEED_SUMMARY_COLUMNS: tuple[str, ...] = (
    "env_id", "policy", "metric", "seeds", "mean", "mean_ci_low", "mean_ci_high", "iqm", "iqm_ci_low",
    "iqm_ci_high",
)
HAS_TABULATE = importlib.util.find_spec("tabulate") is not None


def _check_long(df: pd.DataFrame) -> None:
    missing = [c for c in LONG_COLUMNS if c not in df.columns]
    if missing:
        raise KeyError(f"expected a long-format table with columns {list(LONG_COLUMNS)}; missing {missing}")


def episode_summary(df: pd.DataFrame) -> pd.DataFrame:
    """Per (env_id, policy, metric), over all episodes of all training seeds pooled.

    Columns `EPISODE_SUMMARY_COLUMNS`: episodes (rows), n (non-NaN values), median, q25, q75 (the
    inter-quartile range, numpy's linear quantiles), min and max.
    """
    _check_long(df)
    groups = df.groupby(["env_id", "policy", "metric"], sort=False)["value"]
    out = pd.DataFrame({
        "episodes": groups.size(),
        "n": groups.count(),
        "median": groups.median(),
        "q25": groups.quantile(0.25),
        "q75": groups.quantile(0.75),
        "min": groups.min(),
        "max": groups.max(),
    }).reset_index()
    return sort_long(out, by=("env_id", "policy", "metric"))[list(EPISODE_SUMMARY_COLUMNS)]


def seed_summary(df: pd.DataFrame, n_boot: int = 2000, confidence: float = 0.95,
                 seed: int = 0) -> pd.DataFrame:
    """Across training seeds, for each (env_id, policy) with >= 2 of them, per metric.

    Each training seed is reduced to its NaN-aware mean over episodes; the table gives the mean and
    the IQM of those per-seed means with `confidence` stratified-bootstrap CIs (`stats`, one task:
    the env; the same `seed` for every row). Columns `SEED_SUMMARY_COLUMNS`.
    """
    _check_long(df)
    per_seed = (
        df.groupby(["env_id", "policy", "metric", "train_seed"], sort=False)["value"]
        .agg(lambda v: mean(v.to_numpy()))
        .reset_index()
    )
    rows = []
    for (env_id, policy, metric), group in per_seed.groupby(["env_id", "policy", "metric"], sort=False):
        if len(group) < 2:
            continue
        values = group.sort_values("train_seed")["value"].to_numpy()
        m = stratified_bootstrap_ci({env_id: values}, mean, n_boot, confidence, seed)
        q = stratified_bootstrap_ci({env_id: values}, iqm, n_boot, confidence, seed)
        rows.append((env_id, policy, metric, len(values), *m, *q))
    out = pd.DataFrame(rows, columns=list(SEED_SUMMARY_COLUMNS))
    out = out.astype({"seeds": "int64", **{c: "float64" for c in SEED_SUMMARY_COLUMNS[4:]}})
    return sort_long(out, by=("env_id", "policy", "metric"))


def _missing(value: object) -> bool:
    return value is None or (isinstance(value, (float, np.floating)) and bool(np.isnan(value)))


def format_number(value: float, digits: int = 4) -> str:
    """`value` with `digits` significant digits ("-" for NaN/None)."""
    if _missing(value):
        return "-"
    return f"{value:.{digits}g}"


def format_iqr(median: float, q25: float, q75: float, digits: int = 4) -> str:
    """'median [q25, q75]'."""
    if _missing(median):
        return "-"
    return f"{format_number(median, digits)} [{format_number(q25, digits)}, {format_number(q75, digits)}]"


def markdown_table(frame: pd.DataFrame) -> str:
    """A pipe table of `frame`'s cells as strings (via tabulate when importable, else fixed-width)."""
    # map(str), not astype(str): pandas 3's string dtype keeps NaN a float
    cells = frame.map(str).apply(lambda column: column.str.replace("|", "\\|"))
    if HAS_TABULATE:
        return cells.to_markdown(index=False)
    header = [str(c) for c in cells.columns]
    body = cells.to_numpy().tolist()
    widths = [max([len(h), *(len(row[i]) for row in body)]) for i, h in enumerate(header)]
    numeric = [bool(body) and all(_numeric_cell(row[i]) for row in body) for i in range(len(header))]

    def line(values: Sequence[str]) -> str:
        padded = [v.rjust(w) if num else v.ljust(w)
                  for v, w, num in zip(values, widths, numeric, strict=True)]
        return "| " + " | ".join(padded) + " |"

    rule = "|" + "|".join(("-" * (w + 1) + ":" if num else ":" + "-" * (w + 1))
                          for w, num in zip(widths, numeric, strict=True)) + "|"
    return "\n".join([line(header), rule, *(line(row) for row in body)])


def _numeric_cell(text: str) -> bool:
    head = text.split(" [")[0]
    try:
        float(head)
    except ValueError:
        return head == "-"
    return True


def format_table(summary: pd.DataFrame, env_id: str, metrics: Sequence[str] = TABLE_METRICS,
                 digits: int = 4) -> str:
    """One row per policy of `env_id` from an `episode_summary`, each metric as 'median [q25, q75]';
    a metric no policy has there (the normalised scores of an id without an oracle reference) is
    left out."""
    sub = summary[summary["env_id"] == env_id]
    if sub.empty:
        known = sorted(summary["env_id"].unique())
        raise ValueError(f"summary has no rows for env_id {env_id!r} (has {known})")
    metrics = [m for m in metrics if (sub["metric"] == m).any()]
    policies = list(dict.fromkeys(sub["policy"]))
    table = pd.DataFrame({"policy": policies})
    for metric in metrics:
        cells = sub[sub["metric"] == metric].set_index("policy")
        table[metric] = [
            format_iqr(*(cells.loc[p, ["median", "q25", "q75"]].astype(float)), digits=digits)
            if p in cells.index else "-"
            for p in policies
        ]
    return markdown_table(table)



def obstacle_totals(df: pd.DataFrame, env_id: str) -> pd.DataFrame:
    """Per policy of ``env_id``: arm-obstacle encounters and those overcome, summed over every
    episode and training seed, and the share overcome (%). When the records have them (those
    made since the metrics were added), the distinct stuck reaches too (docs/model.md 6):
    ``stuck_reaches``, ``stuck_final_shape`` and ``stuck_path_only`` (the difference), NaN for a
    policy some of whose episodes lack them (a partial sum would read as a total)."""
    _check_long(df)
    names = [*OBSTACLE_METRIC_NAMES, *STUCK_METRICS]
    sub = df[(df["env_id"] == env_id) & df["metric"].isin(names)]
    totals = sub.pivot_table(index="policy", columns="metric", values="value", aggfunc="sum",
                             sort=False).reset_index()
    totals.columns.name = None
    totals["overcome_pct"] = (100.0 * totals["encounters_overcome"]
                              / totals["obstacle_encounters"].where(totals["obstacle_encounters"] > 0))
    columns = ["policy", "obstacle_encounters", "encounters_overcome", "overcome_pct"]
    if all(name in totals.columns for name in STUCK_METRICS):
        counts = sub.pivot_table(index="policy", columns="metric", values="value",
                                 aggfunc="count", sort=False)
        whole = (counts[list(STUCK_METRICS)].eq(counts["obstacle_encounters"], axis=0)
                 .all(axis=1).reindex(totals["policy"]).to_numpy())
        for name in STUCK_METRICS:
            totals[name] = totals[name].where(whole)
        totals["stuck_path_only"] = totals["stuck_reaches"] - totals["stuck_final_shape"]
        columns += [*STUCK_METRICS, "stuck_path_only"]
    return totals[columns].round(1)
