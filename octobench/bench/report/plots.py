"""Seaborn figures of long-format results. Each function takes a DataFrame and returns a Figure.

Figures are built with `matplotlib.figure.Figure` (never pyplot), so nothing is registered with a
GUI backend and nothing needs closing; save them with `fig.savefig(path)`.
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence

import numpy as np
import pandas as pd
import seaborn as sns
from matplotlib.figure import Figure

import octobench.envs
from octobench.bench.core.metrics import METRICS_DECLARED, shown_in

BOX_METRICS: tuple[str, ...] = shown_in("box")
BOX_LABELS: dict[str, str] = {m.name: m.label for m in METRICS_DECLARED if m.label}


def box_plots(df: pd.DataFrame, env_id: str, metrics: Sequence[str] = BOX_METRICS,
              order: Sequence[str] | None = None, panel_size: tuple[float, float] = (3.2, 3.0)) -> Figure:
    """The paper's box plots for `env_id`: one panel per metric, policies on the x axis.

    Args:
        df: long-format results (columns env_id, policy, metric, value, ...).
        env_id: the environment whose episodes are shown (all training seeds pooled).
        metrics: one panel each, in this order.
        order: policies left to right (default: order of first appearance).
        panel_size: inches (width, height) per panel.
    """
    sub = df[df["env_id"] == env_id]
    if sub.empty:
        raise ValueError(f"no rows for env_id {env_id!r}")
    policies = list(order) if order is not None else list(dict.fromkeys(sub["policy"]))
    fig = Figure(figsize=(panel_size[0] * len(metrics), panel_size[1]), layout="constrained")
    axes = fig.subplots(1, len(metrics), squeeze=False)[0]
    for ax, metric in zip(axes, metrics, strict=True):
        with warnings.catch_warnings():
            # seaborn 0.13.2 passes `vert=` to Axes.bxp, deprecated in matplotlib 3.11.
            warnings.filterwarnings("ignore", "vert: bool was deprecated", DeprecationWarning)
            panel = sub[(sub["metric"] == metric) & sub["value"].notna()]
            # seaborn cannot draw a category with no finite value (e.g. steps per food of a
            # policy that never collects): such a policy is left out of that panel.
            shown = [p for p in policies if (panel["policy"] == p).any()]
            sns.boxplot(data=panel, x="policy", y="value", order=shown, ax=ax)
        ax.set_title(BOX_LABELS.get(metric, metric))
        ax.set_xlabel("")
        ax.set_ylabel("")
        ax.tick_params(axis="x", labelrotation=30)
    fig.suptitle(env_id)
    return fig


def learning_curves(curves_df: pd.DataFrame, metrics: Sequence[str] | None = None,
                    panel_size: tuple[float, float] = (4.0, 3.0)) -> Figure:
    """Training curves: mean over training seeds with a 95% bootstrap CI band (seaborn, seed 0).

    Args:
        curves_df: columns policy, env_id, train_seed, step, metric, value.
        metrics: panel rows, in this order (default: order of first appearance); envs are columns.
        panel_size: inches (width, height) per panel.
    """
    missing = [c for c in ("policy", "env_id", "train_seed", "step", "metric", "value") if c not in curves_df]
    if missing:
        raise KeyError(f"curves_df lacks columns {missing}")
    rows = list(metrics) if metrics is not None else list(dict.fromkeys(curves_df["metric"]))
    envs = list(dict.fromkeys(curves_df["env_id"]))
    policies = list(dict.fromkeys(curves_df["policy"]))
    fig = Figure(figsize=(panel_size[0] * len(envs), panel_size[1] * len(rows)), layout="constrained")
    axes = fig.subplots(len(rows), len(envs), squeeze=False, sharex="col")
    for i, metric in enumerate(rows):
        for j, env_id in enumerate(envs):
            ax = axes[i, j]
            sub = curves_df[(curves_df["metric"] == metric) & (curves_df["env_id"] == env_id)]
            sns.lineplot(data=sub, x="step", y="value", hue="policy", hue_order=policies,
                         errorbar=("ci", 95), seed=0, ax=ax, legend=(i == 0 and j == 0))
            ax.set_title(env_id if i == 0 else "")
            ax.set_ylabel(metric)
            ax.set_xlabel("step" if i == len(rows) - 1 else "")
    return fig


def obstacle_boxes(df: pd.DataFrame, metric: str = "food_collected_pct",
                   panel_size: tuple[float, float] = (6.4, 3.4)) -> Figure:
    """The paper-style box plot of `metric` per policy under each condition of the obstacle
    experiment present in `df`, one panel per obstacle layout (all episodes of all training
    seeds pooled; the obstacle-free conditions repeated in each panel). The conditions are the
    registry's (``EnvSpec.figure_labels``: env id -> (panel, condition),
    left to right; docs/model.md 6, the paper's Fig. 4arm-demo b)."""
    conditions = octobench.envs.figure_labels()
    sub = df[df["env_id"].isin(conditions) & (df["metric"] == metric)]
    if sub["env_id"].nunique() < 2:
        raise ValueError(f"need at least two of {list(conditions)} in df")
    present = [e for e in conditions if e in set(sub["env_id"])]
    panels = list(dict.fromkeys(conditions[e][0] for e in present if conditions[e][0]))
    panels = panels or [""]
    order = list(dict.fromkeys(conditions[e][1] for e in present))
    fig = Figure(figsize=(panel_size[0], panel_size[1] * len(panels)), layout="constrained")
    axes = np.atleast_1d(fig.subplots(len(panels), 1, sharey=True))
    for ax, panel in zip(axes, panels, strict=True):
        ids = [e for e in present if conditions[e][0] in ("", panel)]
        part = sub[sub["env_id"].isin(ids)]
        part = part.assign(condition=part["env_id"].map({e: c for e, (_, c) in conditions.items()}))
        hue = [c for c in order if c in set(part["condition"])]
        sns.boxplot(data=part, x="policy", y="value", hue="condition", hue_order=hue, ax=ax,
                    fliersize=2)
        ax.set_title(panel, fontsize=9)
        ax.set_ylabel(BOX_LABELS.get(metric, metric))
        ax.set_xlabel("")
        ax.tick_params(axis="x", labelsize=8, labelrotation=12)
        ax.legend(fontsize=7, loc="lower left")
    if metric == "food_collected_pct":
        axes[0].set_ylim(0, 105)
    return fig


def performance_profiles(profile_df: pd.DataFrame, panel_size: tuple[float, float] = (4.0, 3.2)) -> Figure:
    """Performance profiles (rliable): one panel per score kind, per policy the fraction of episodes
    with a normalised score above tau as a line, its bootstrap band shaded.

    Args:
        profile_df: columns policy, kind, tau, fraction, low, high
            (:func:`octobench.bench.report.aggregate.performance_profile`).
        panel_size: inches (width, height) per panel.
    """
    missing = [c for c in ("policy", "kind", "tau", "fraction", "low", "high") if c not in profile_df]
    if missing:
        raise KeyError(f"profile_df lacks columns {missing}")
    kinds = list(dict.fromkeys(profile_df["kind"]))
    policies = list(dict.fromkeys(profile_df["policy"]))
    colours = dict(zip(policies, sns.color_palette(n_colors=len(policies)), strict=True))
    fig = Figure(figsize=(panel_size[0] * len(kinds), panel_size[1]), layout="constrained")
    axes = fig.subplots(1, len(kinds), squeeze=False, sharey=True)[0]
    for ax, kind in zip(axes, kinds, strict=True):
        for policy in policies:
            sub = profile_df[(profile_df["kind"] == kind) & (profile_df["policy"] == policy)]
            if sub.empty:
                continue
            ax.plot(sub["tau"], sub["fraction"], color=colours[policy], label=policy)
            ax.fill_between(sub["tau"], sub["low"], sub["high"], color=colours[policy], alpha=0.2,
                            linewidth=0)
        ax.set_title(kind)
        ax.set_xlabel("normalised score tau")
        ax.set_ylim(-0.02, 1.02)
    axes[0].set_ylabel("fraction of episodes with score > tau")
    axes[0].legend(fontsize=8)
    return fig
