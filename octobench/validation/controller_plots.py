"""Figures of the NN-ES evaluation (the paper's arm-level figure, panels b-d).

Each function takes tidy DataFrames built by :mod:`octobench.validation.controller` and returns a
matplotlib ``Figure`` (no pyplot state; save with ``fig.savefig``). No computation happens here:
the functions only lay out and draw what the tables hold. Positions are in arm lengths L0, arm
frame (x forward, y up).
"""

from __future__ import annotations

import warnings

import pandas as pd
import seaborn as sns
from matplotlib.axes import Axes
from matplotlib.colors import Normalize
from matplotlib.figure import Figure

#: seaborn "colorblind" colours; the box plots follow the paper (orange median, purple boxes).
_BLUE, _ORANGE, _GREEN, _PURPLE, _GREY = "#0173b2", "#de8f05", "#029e73", "#cc78bc", "#555555"
_METRICS = {
    "tip_error_L0": ("tip-to-target distance (L0)", True),
    "energy": ("activation energy", False),
    "similarity_D": ("similarity D to the reference ES", False),
    "ms_per_solution": ("wall time per solution (ms, single call)", True),
}


def _outline(ax: Axes, outline: pd.DataFrame, **style: object) -> None:
    """Draw the W outline (columns line, x_L0, y_L0)."""
    for k, (_, line) in enumerate(outline.groupby("line", sort=True)):
        ax.plot(line["x_L0"], line["y_L0"], label="workspace W" if k == 0 else None, **style)


def _arm_axes(ax: Axes) -> None:
    ax.plot([0.0], [0.0], "o", color="black", ms=5)
    ax.set(xlabel="x (L0)", ylabel="y (L0)", aspect="equal")
    ax.grid(True, color="#e5e5e5", lw=0.6)
    ax.set_axisbelow(True)


def energy_map_figure(cells: pd.DataFrame, outline: pd.DataFrame) -> Figure:
    """NN-ES activation energy over W from each start (paper Fig. low-level b).

    ``cells``: columns start, x_L0, y_L0 (grid points inside W), energy; one panel per start in
    order of appearance, sharing one colour scale. ``outline``: columns line, x_L0, y_L0."""
    starts = list(dict.fromkeys(cells["start"]))
    fig = Figure(figsize=(5.2, 3.6 * len(starts)), layout="constrained")
    axes = fig.subplots(len(starts), 1, squeeze=False, sharex=True)[:, 0]
    norm = Normalize(vmin=0.0, vmax=float(cells["energy"].max()))
    mesh = None
    for ax, start in zip(axes, starts, strict=True):
        grid = cells[cells["start"] == start].pivot(index="y_L0", columns="x_L0", values="energy")
        mesh = ax.pcolormesh(grid.columns, grid.index, grid.to_numpy(), shading="nearest",
                             cmap="viridis", norm=norm, rasterized=True)
        _outline(ax, outline, color="black", lw=1.0)
        _arm_axes(ax)
        ax.set_title(f"NN-ES energy cost, {start} start")
    fig.colorbar(mesh, ax=list(axes), label="activation energy (integral of |alpha - alpha0|^2 ds / L0)",
                 shrink=0.8)
    return fig


def arm_shapes_figure(shapes: pd.DataFrame, targets: pd.DataFrame, outline: pd.DataFrame) -> Figure:
    """Equilibrium shapes of NN-ES and ES for a few targets (paper Fig. low-level c).

    ``shapes``: columns target, method, s_L0, x_L0, y_L0 (one centreline per target and method);
    ``targets``: columns target, start, x_L0, y_L0, similarity_D; ``outline`` as in
    :func:`energy_map_figure`."""
    methods = list(dict.fromkeys(shapes["method"]))
    colours = dict(zip(methods, (_BLUE, _ORANGE, _GREEN, _PURPLE), strict=False))
    n = len(targets)
    fig = Figure(figsize=(3.2 * n, 3.6), layout="constrained")
    axes = fig.subplots(1, n, squeeze=False, sharex=True, sharey=True)[0]
    for ax, target in zip(axes, targets.itertuples(index=False), strict=True):
        _outline(ax, outline, color=_GREY, lw=0.8, alpha=0.6)
        for method in methods:
            arm = shapes[(shapes["target"] == target.target) & (shapes["method"] == method)]
            ax.plot(arm["x_L0"], arm["y_L0"], color=colours[method], lw=2.0, label=method)
        ax.plot([target.x_L0], [target.y_L0], marker="*", ms=11, color="crimson", ls="none",
                label="target")
        _arm_axes(ax)
        ax.set_title(f"target {target.target} ({target.start} start): D = {target.similarity_D:.3f}",
                     fontsize=9)
    axes[0].legend(loc="lower left", fontsize=7, frameon=False)
    return fig


def method_boxplots_figure(metrics: pd.DataFrame) -> Figure:
    """Box plots per method of tip error, energy, similarity D and wall time (paper Fig.
    low-level c-d): orange median, purple inter-quartile box, whiskers at min and max.

    ``metrics``: long table with columns method, metric, value; metrics among tip_error_L0,
    energy, similarity_D, ms_per_solution; methods in order of appearance."""
    order = list(dict.fromkeys(metrics["method"]))
    present = [m for m in _METRICS if m in set(metrics["metric"])]
    fig = Figure(figsize=(3.4 * len(present), 3.8), layout="constrained")
    axes = fig.subplots(1, len(present), squeeze=False)[0]
    for ax, metric in zip(axes, present, strict=True):
        label, log = _METRICS[metric]
        data = metrics[metrics["metric"] == metric]
        with warnings.catch_warnings():  # seaborn 0.13.2 passes matplotlib 3.11's deprecated `vert`
            warnings.filterwarnings("ignore", message=".*vert: bool", category=DeprecationWarning)
            sns.boxplot(data=data, x="method", y="value",
                        order=[m for m in order if m in set(data["method"])], ax=ax, whis=(0, 100),
                        width=0.6, color=_PURPLE, linecolor="#333333",
                        medianprops={"color": _ORANGE, "linewidth": 2.0}, log_scale=log)
        ax.set(xlabel="", ylabel=label)
        ax.tick_params(axis="x", labelrotation=35, labelsize=8)
        ax.grid(True, axis="y", color="#e5e5e5", lw=0.6)
        ax.set_axisbelow(True)
    fig.suptitle("NN-ES against iterative ES and L-BFGS-B")
    return fig
