"""Scores at equal training budgets (docs/protocol.md 7.3): the snapshots a sweep saved on
the way (``octobench sweep --snapshots``, records named ``<policy>@<env steps asked>``) beside
each training's final checkpoint, per env id.

Decisions: a budget is the env steps *asked* (a snapshot is the policy after the first iteration
that reaches them, so PPO's 0.25 M is 251,904 env steps and BenchMARL's 252,000; the table's
``env_steps`` column says what each trained); the final checkpoint's budget is the largest env
steps its trainings record, labelled with three significant digits of millions
(1,024,000 and 1,020,000 are both "1.02M"). The score is the per-seed mean of a metric
(``food_vs_oracle_pct`` by default), summarised over training seeds by its IQM with a 95%
stratified-bootstrap interval (:func:`octobench.bench.report.tables.seed_summary`).
Across ids, each budget gets the aggregates of :mod:`~octobench.bench.report.aggregate` (IQM of
the normalised scores, probability of improvement) over the policies at that budget only, so
no comparison mixes budgets.
"""

from __future__ import annotations

import re
from collections.abc import Mapping, Sequence

import numpy as np
import pandas as pd
import seaborn as sns
from matplotlib.figure import Figure

from octobench.bench.report.aggregate import format_aggregate, improvement_table, iqm_table
from octobench.bench.report.tables import format_number, markdown_table, seed_summary

#: ``ppo-central@250000`` -> ("ppo-central", 250000).
_SNAPSHOT = re.compile(r"(?P<policy>.+)@(?P<steps>\d+)")
BUDGET_COLUMNS = ("env_id", "policy", "budget", "env_steps", "metric", "seeds", "iqm", "iqm_ci_low",
                  "iqm_ci_high", "mean")
DEFAULT_METRICS = ("food_vs_oracle_pct", "net_energy_normalised")


def split_snapshot(name: str) -> tuple[str, int | None]:
    """A records' ``policy`` -> (the policy, the snapshot's asked env steps or None)."""
    match = _SNAPSHOT.fullmatch(name)
    return (match["policy"], int(match["steps"])) if match else (name, None)


def budget_label(env_steps: int) -> str:
    """250000 -> ``0.25M``; 1024000 and 1020000 -> ``1.02M`` (three significant digits)."""
    return f"{env_steps / 1e6:.3g}M"


def _trained(trainings: Sequence[Mapping]) -> dict[tuple[str, str, int | None], list[int]]:
    """(env id, policy, snapshot's asked env steps or None for the final checkpoint) -> the env
    steps each training of it trained."""
    trained: dict[tuple[str, str, int | None], list[int]] = {}
    for t in trainings:
        trained.setdefault((t["env_id"], t["name"], None), []).append(int(t["env_steps"]))
        for snap in t.get("snapshots", []):
            trained.setdefault((t["env_id"], t["name"], int(snap["at"])), []).append(
                int(snap["env_steps"]))
    return trained


def _budget(at: int | None, steps: list[int]) -> str:
    """The budget label of a snapshot asked at ``at`` env steps, or (None) of the final
    checkpoint of trainings of ``steps`` env steps."""
    return budget_label(at if at is not None else max(steps))


def budget_table(df: pd.DataFrame, trainings: Sequence[Mapping],
                 metrics: Sequence[str] = DEFAULT_METRICS) -> pd.DataFrame:
    """Per (env id, policy, budget, metric): the IQM over training seeds of per-seed means.

    Args:
        df: long-format records (with the normalised rows, ``add_normalised``) of sweeps that
            took snapshots.
        trainings: the sweeps' manifests' ``trainings`` (``name``, ``env_id``, ``env_steps``,
            ``snapshots``): what each policy trained.
    """
    trained = _trained(trainings)
    rows = df[df["metric"].isin(metrics)]
    summary = seed_summary(rows)
    out = []
    for r in summary.itertuples(index=False):
        policy, at = split_snapshot(r.policy)
        steps = trained.get((r.env_id, policy, at))
        if steps is None:
            continue  # not a training of these sweeps
        out.append((r.env_id, policy, _budget(at, steps),
                    int(np.median(steps)), r.metric, r.seeds, r.iqm, r.iqm_ci_low, r.iqm_ci_high,
                    r.mean))
    table = pd.DataFrame(out, columns=list(BUDGET_COLUMNS))
    return table.sort_values(["env_id", "policy", "env_steps", "metric"], kind="stable",
                             ignore_index=True)


def budget_aggregates(df: pd.DataFrame, trainings: Sequence[Mapping], n_boot: int = 2000,
                      seed: int = 0) -> tuple[pd.DataFrame, pd.DataFrame]:
    """Per budget, across env ids: :func:`~octobench.bench.report.aggregate.iqm_table` and
    :func:`~octobench.bench.report.aggregate.improvement_table` of the sweeps' trainings at that
    budget (the policies named without their ``@<steps>``), each with a ``budget`` column first.

    Args:
        df, trainings: as :func:`budget_table`.
        n_boot, seed: the bootstrap's, the same for every budget.
    """
    trained = _trained(trainings)
    names = df["policy"].map(split_snapshot)
    label = {key: _budget(key[2], steps) for key, steps in trained.items()}
    budget = [label.get((env_id, policy, at)) for env_id, (policy, at) in zip(df["env_id"], names,
                                                                            strict=True)]
    records = df.assign(policy=[policy for policy, _ in names], budget=budget).dropna(
        subset=["budget"])
    if records.empty:
        raise ValueError("no records of the sweeps' trainings to aggregate at equal budgets")
    iqm, poi = [], []
    for name, group in sorted(records.groupby("budget"), key=lambda g: float(g[0][:-1])):
        iqm.append(iqm_table(group, n_boot=n_boot, seed=seed).assign(budget=name))
        poi.append(improvement_table(group, n_boot=n_boot, seed=seed).assign(budget=name))

    def budget_first(frames: list[pd.DataFrame]) -> pd.DataFrame:
        out = pd.concat(frames, ignore_index=True)
        return out[["budget", *(c for c in out.columns if c != "budget")]]

    return budget_first(iqm), budget_first(poi)


def format_budget_aggregates(iqm: pd.DataFrame, poi: pd.DataFrame) -> str:
    """Markdown: per budget, a heading and
    :func:`~octobench.bench.report.aggregate.format_aggregate` of the policies at it."""
    parts = []
    for name in dict.fromkeys(iqm["budget"]):
        at = [t[t["budget"] == name].drop(columns="budget") for t in (iqm, poi)]
        parts.append(f"## {name} env steps\n\n{format_aggregate(*at)}")
    return "\n\n".join(parts)


def format_budgets(table: pd.DataFrame, env_id: str, metric: str = "food_vs_oracle_pct") -> str:
    """A markdown table of one id: a row per policy, a column per budget ("IQM [95% CI]" over
    training seeds), and the env steps each budget trained."""
    sub = table[(table["env_id"] == env_id) & (table["metric"] == metric)]
    if sub.empty:
        raise ValueError(f"no {metric} rows at equal budgets for env_id {env_id!r}")
    budgets = sorted(set(sub["budget"]), key=lambda b: float(b[:-1]))
    rows = []
    for policy, group in sub.groupby("policy", sort=True):
        cells = {b: "-" for b in budgets}
        steps = []
        for r in group.itertuples(index=False):
            cells[r.budget] = (f"{format_number(r.iqm, 3)} [{format_number(r.iqm_ci_low, 3)}, "
                               f"{format_number(r.iqm_ci_high, 3)}]")
            steps.append(f"{r.env_steps:,}")
        rows.append({"policy": policy, "seeds": int(group["seeds"].max()), **cells,
                     "env steps trained": " / ".join(steps)})
    return markdown_table(pd.DataFrame(rows))


def sample_efficiency(table: pd.DataFrame, metric: str = "food_vs_oracle_pct",
                      panel_size: tuple[float, float] = (4.0, 3.2)) -> Figure:
    """One panel per env id: the IQM over training seeds (its 95% interval shaded) against the
    env steps trained, a line per policy."""
    sub = table[table["metric"] == metric]
    if sub.empty:
        raise ValueError(f"no {metric} rows at equal budgets")
    env_ids = sorted(set(sub["env_id"]))
    fig = Figure(figsize=(panel_size[0] * len(env_ids), panel_size[1]), layout="constrained")
    axes = fig.subplots(1, len(env_ids), squeeze=False, sharey=True)[0]
    policies = sorted(set(sub["policy"]))
    colours = dict(zip(policies, sns.color_palette(n_colors=len(policies)), strict=True))
    for ax, env_id in zip(axes, env_ids, strict=True):
        for policy, group in sub[sub["env_id"] == env_id].groupby("policy", sort=True):
            x = group["env_steps"].to_numpy() / 1e6
            ax.plot(x, group["iqm"], marker="o", label=policy, color=colours[policy])
            ax.fill_between(x, group["iqm_ci_low"], group["iqm_ci_high"], alpha=0.2,
                            color=colours[policy])
        ax.set_title(env_id.split("/")[-1])
        ax.set_xlabel("env steps trained (M)")
    axes[0].set_ylabel(f"{metric} (IQM over seeds)")
    legend = {label: handle for ax in axes for handle, label in zip(*ax.get_legend_handles_labels(),
                                                                    strict=True)}
    fig.legend(list(legend.values()), list(legend), loc="outside right center", fontsize="small")
    return fig
