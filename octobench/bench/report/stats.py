"""Aggregate statistics: NaN-aware mean and IQM, and a seeded stratified bootstrap (rliable's method).

rliable itself is not used (it cannot be imported with pandas 3 and ignores its seed);
this reimplements its interquartile mean (scipy's `trim_mean(x, 0.25)`) and stratified percentile
bootstrap: runs are resampled with replacement within each task, tasks are never mixed.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike

Statistic = Callable[..., "np.ndarray | float"]


class BootstrapCI(NamedTuple):
    """A point estimate with its percentile bootstrap interval [low, high]."""

    estimate: float
    low: float
    high: float


def _as_last_axis(x: ArrayLike, axis: int | None) -> np.ndarray:
    a = np.asarray(x, dtype=np.float64)
    return a.reshape(-1) if axis is None else np.moveaxis(a, axis, -1)


def mean(x: ArrayLike, axis: int | None = None) -> np.ndarray | float:
    """Mean over `axis` (all elements when None), skipping NaN; NaN where nothing is left."""
    a = _as_last_axis(x, axis)
    finite = ~np.isnan(a)
    count = finite.sum(axis=-1)
    total = np.where(finite, a, 0.0).sum(axis=-1)
    with np.errstate(invalid="ignore", divide="ignore"):
        out = np.where(count > 0, total / np.maximum(count, 1), np.nan)
    return float(out) if out.ndim == 0 else out


def iqm(x: ArrayLike, axis: int | None = None) -> np.ndarray | float:
    """Interquartile mean: the 25% trimmed mean, skipping NaN.

    Of the n non-NaN values, the floor(n / 4) smallest and floor(n / 4) largest are dropped and the
    rest averaged, exactly as `scipy.stats.trim_mean(x, 0.25)` (which rliable's IQM calls).
    """
    a = np.sort(_as_last_axis(x, axis), axis=-1)  # NaN sort last
    n = (~np.isnan(a)).sum(axis=-1, keepdims=True)
    cut = n // 4
    position = np.arange(a.shape[-1])
    keep = (position >= cut) & (position < n - cut)
    count = keep.sum(axis=-1)
    total = np.where(keep, a, 0.0).sum(axis=-1)
    with np.errstate(invalid="ignore", divide="ignore"):
        out = np.where(count > 0, total / np.maximum(count, 1), np.nan)
    return float(out) if out.ndim == 0 else out


def _tasks(scores: Mapping[str, ArrayLike] | ArrayLike) -> list[np.ndarray]:
    items = scores.items() if isinstance(scores, Mapping) else [("scores", scores)]
    tasks = []
    for task, value in items:
        a = np.asarray(value, dtype=np.float64)
        if a.ndim == 1:
            a = a[:, None]
        if a.ndim != 2 or a.shape[0] == 0 or a.shape[1] == 0:
            raise ValueError(f"scores of task {task!r} must be a non-empty (runs, episodes) array, "
                             f"got shape {a.shape}")
        tasks.append(a)
    if not tasks:
        raise ValueError("scores has no tasks")
    return tasks


def stratified_bootstrap_ci(
    scores: Mapping[str, ArrayLike] | ArrayLike,
    statistic: Statistic = iqm,
    n_boot: int = 2000,
    confidence: float = 0.95,
    seed: int = 0,
) -> BootstrapCI:
    """Point estimate and percentile bootstrap CI of `statistic`, resampling runs within each task.

    Args:
        scores: task -> (runs, episodes) array, or one such array (a single task); a 1-D array is
            (runs,) with one score per run. Tasks may differ in runs and episodes.
        statistic: reduces an array along `axis=` (like `np.mean`; `iqm` and `mean` qualify). It is
            applied to all scores of all tasks, flattened and concatenated in the order of `scores`.
        n_boot: bootstrap replicates, >= 1.
        confidence: interval coverage in (0, 1); the interval is the [(1 - c) / 2, (1 + c) / 2]
            percentiles (numpy's linear method) of the replicates.
        seed: seed of `numpy.random.default_rng`. For each task in order, the draws are
            `rng.integers(0, runs, size=(n_boot, runs))`: replicate b keeps the rows idx[b] of that task.
    """
    if n_boot < 1:
        raise ValueError(f"n_boot must be >= 1, got {n_boot}")
    if not 0.0 < confidence < 1.0:
        raise ValueError(f"confidence must be in (0, 1), got {confidence}")
    tasks = _tasks(scores)
    estimate = float(statistic(np.concatenate([t.reshape(-1) for t in tasks]), axis=-1))
    rng = np.random.default_rng(seed)
    replicates = []
    for t in tasks:
        idx = rng.integers(0, t.shape[0], size=(n_boot, t.shape[0]))
        replicates.append(t[idx].reshape(n_boot, -1))
    boot = np.asarray(statistic(np.concatenate(replicates, axis=1), axis=-1), dtype=np.float64)
    boot = boot[~np.isnan(boot)]
    if boot.size == 0:
        return BootstrapCI(estimate, float("nan"), float("nan"))
    tail = 100.0 * (1.0 - confidence) / 2.0
    low, high = np.percentile(boot, [tail, 100.0 - tail])
    return BootstrapCI(estimate, float(low), float(high))
