"""Aggregates across env ids, as rliable recommends (Agarwal et al. 2021), in numpy only.

rliable and marl-eval are not used (they do not install on numpy 2 / pandas 3); the bootstrap is
:func:`octobench.bench.report.stats.stratified_bootstrap_ci`.

Decisions:
    Scores: two normalised score kinds (:data:`SCORE_KINDS`): ``food_vs_oracle`` is
        ``food_vs_oracle_pct / 100`` (1 = the episode's oracle bound) and ``net_energy_normalised``
        is net energy normalised per env id (random = 0, oracle = 1). Their rows come from
        ``octobench.bench.report.normalised.add_normalised``; NaN scores are dropped.
    Unit: one evaluation episode, each (train_seed, episode_seed) of a policy on an id. The strata
        are env ids: the bootstrap resamples a policy's episodes with replacement within each id,
        never across ids.
    Weights: each id has equal weight, whatever its episode count. Every aggregate is a statistic
        of the mixture of the ids' episode distributions, each of weight 1 / ids: the IQM is that
        mixture's mean between its 25% and 75% quantiles (:func:`equal_weight_iqm`), the profile
        the mean over ids of each id's fraction, the probability of improvement the mean over ids
        of each id's Mann-Whitney statistic.
    Ids: a policy's IQM and profile are taken over the ids it has scores on (the ``env_ids``
        column says which); a pair's probability of improvement over the ids both have (its
        ``env_ids``), so no comparison uses an id one of the two lacks.
"""

from __future__ import annotations

from collections.abc import Sequence
from functools import partial

import numpy as np
import pandas as pd
from numpy.typing import ArrayLike

from octobench.bench.report.stats import stratified_bootstrap_ci
from octobench.bench.report.tables import format_number, markdown_table

#: Score kind -> (the long table's metric, the factor that makes it a normalised score).
SCORE_KINDS: dict[str, tuple[str, float]] = {
    "food_vs_oracle": ("food_vs_oracle_pct", 0.01),
    "net_energy_normalised": ("net_energy_normalised", 1.0),
}
IQM_COLUMNS: tuple[str, ...] = ("policy", "kind", "iqm", "ci_low", "ci_high", "n_ids", "episodes",
                                "env_ids")
POI_COLUMNS: tuple[str, ...] = ("kind", "x", "y", "poi", "ci_low", "ci_high", "n_ids", "env_ids")
PROFILE_COLUMNS: tuple[str, ...] = ("policy", "kind", "tau", "fraction", "low", "high")
#: policy -> env id -> that policy's episode scores on that id.
Scores = dict[str, dict[str, np.ndarray]]


def _check_kind(kind: str) -> None:
    if kind not in SCORE_KINDS:
        raise ValueError(f"kind must be one of {list(SCORE_KINDS)}, got {kind!r}")


def _check_bootstrap(n_boot: int, confidence: float) -> None:
    if n_boot < 1:
        raise ValueError(f"n_boot must be >= 1, got {n_boot}")
    if not 0.0 < confidence < 1.0:
        raise ValueError(f"confidence must be in (0, 1), got {confidence}")


def score_kinds(df: pd.DataFrame, kinds: Sequence[str] | None = None) -> list[str]:
    """The checked ``kinds``, or (None) the kinds of :data:`SCORE_KINDS` whose metric `df` holds."""
    if "metric" not in df.columns or "value" not in df.columns:
        raise ValueError(f"df must be a long-format table (columns metric, value, ...), has "
                         f"{list(df.columns)}")
    if kinds is None:
        kinds = [k for k, (metric, _) in SCORE_KINDS.items() if (df["metric"] == metric).any()]
        if not kinds:
            metrics = [metric for metric, _ in SCORE_KINDS.values()]
            raise ValueError(f"df holds no normalised scores: it needs rows of metric in {metrics} "
                             f"(octobench.bench.report.normalised.add_normalised adds them)")
    for kind in kinds:
        _check_kind(kind)
    return list(kinds)


def scores(df: pd.DataFrame, kind: str) -> Scores:
    """The normalised scores of `kind`: policy -> env id -> scores ordered by (train_seed,
    episode_seed), NaN dropped; policies and ids sorted."""
    _check_kind(kind)
    score_kinds(df, [kind])
    metric, factor = SCORE_KINDS[kind]
    sub = df[(df["metric"] == metric) & df["value"].notna()]
    if sub.empty:
        raise ValueError(f"df has no {metric!r} rows with a value, which score kind {kind!r} "
                         f"needs (octobench.bench.report.normalised.add_normalised adds them)")
    sub = sub.sort_values(["policy", "env_id", "train_seed", "episode_seed"], kind="stable")
    out: Scores = {}
    for (policy, env_id), group in sub.groupby(["policy", "env_id"], sort=True):
        out.setdefault(str(policy), {})[str(env_id)] = group["value"].to_numpy(np.float64) * factor
    return out


def equal_weight_iqm(x: ArrayLike, sizes: Sequence[int], axis: int = -1) -> np.ndarray | float:
    """Interquartile mean of ids' scores with each id weighted equally.

    The ids' scores, concatenated along `axis` in the order of `sizes`, form a mixture in which an
    episode of id t weighs 1 / (len(sizes) * sizes[t]); the result is the mean of the mixture
    between its 25% and 75% quantiles, an episode straddling a quantile counted by its share
    inside. With equal sizes whose total is a multiple of 4 it is `stats.iqm` (scipy's
    ``trim_mean(x, 0.25)``, rliable's IQM) of the pooled scores.

    Args:
        x: scores, ``sum(sizes)`` of them along `axis`, no NaN.
        sizes: episodes of each id, each >= 1.
        axis: the axis of the scores; the others are kept (e.g. bootstrap replicates).
    """
    a = np.moveaxis(np.asarray(x, dtype=np.float64), axis, -1)
    if not sizes or min(sizes) < 1 or a.shape[-1] != sum(sizes):
        raise ValueError(f"sizes must be >= 1 each and sum to the {a.shape[-1]} scores, got {sizes}")
    weight = np.concatenate([np.full(n, 1.0 / (len(sizes) * n)) for n in sizes])
    order = np.argsort(a, axis=-1, kind="stable")
    w = weight[order]
    upper = np.cumsum(w, axis=-1)
    inside = np.clip(np.minimum(upper, 0.75) - np.maximum(upper - w, 0.25), 0.0, None)
    out = (inside * np.take_along_axis(a, order, axis=-1)).sum(axis=-1) / inside.sum(axis=-1)
    return float(out) if out.ndim == 0 else out


def mann_whitney(x: ArrayLike, y: ArrayLike) -> float:
    """P(X > Y) + P(X = Y) / 2 of two samples: the Mann-Whitney U / (n_x n_y), ties counting 1/2."""
    return float(_beats(np.asarray(x, dtype=np.float64), np.asarray(y, dtype=np.float64)).mean())


def _beats(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """(n_x, n_y): 1 where x_i > y_j, 1/2 where they tie, else 0."""
    return (x[:, None] > y[None, :]) + 0.5 * (x[:, None] == y[None, :])


def _draw_counts(rng: np.random.Generator, n: int, n_boot: int) -> np.ndarray:
    """(n_boot, n): how often each of n episodes is drawn in each replicate, from the draws of
    :func:`stats.stratified_bootstrap_ci` (``rng.integers(0, n, size=(n_boot, n))``)."""
    index = rng.integers(0, n, size=(n_boot, n)) + n * np.arange(n_boot)[:, None]
    return np.bincount(index.reshape(-1), minlength=n_boot * n).reshape(n_boot, n)


def _interval(boot: np.ndarray, confidence: float) -> tuple[np.ndarray, np.ndarray]:
    """The [(1 - c) / 2, (1 + c) / 2] percentiles of the replicates (axis 0), as `stats` takes them."""
    tail = 100.0 * (1.0 - confidence) / 2.0
    low, high = np.percentile(boot, [tail, 100.0 - tail], axis=0)
    return low, high


def iqm_table(df: pd.DataFrame, kinds: Sequence[str] | None = None, n_boot: int = 2000,
              confidence: float = 0.95, seed: int = 0) -> pd.DataFrame:
    """Per score kind and policy: the equal-weight IQM over the ids it has, with a `confidence`
    stratified-bootstrap CI (`seed` for every row). Columns :data:`IQM_COLUMNS`; ``env_ids`` the
    ids, space-separated."""
    _check_bootstrap(n_boot, confidence)
    rows = []
    for kind in score_kinds(df, kinds):
        for policy, by_id in scores(df, kind).items():
            ids = sorted(by_id)
            sizes = [by_id[i].size for i in ids]
            ci = stratified_bootstrap_ci({i: by_id[i] for i in ids}, partial(equal_weight_iqm, sizes=sizes),
                                         n_boot, confidence, seed)
            rows.append((policy, kind, *ci, len(ids), sum(sizes), " ".join(ids)))
    return pd.DataFrame(rows, columns=list(IQM_COLUMNS))


def improvement_table(df: pd.DataFrame, kinds: Sequence[str] | None = None, n_boot: int = 2000,
                      confidence: float = 0.95, seed: int = 0) -> pd.DataFrame:
    """Probability of improvement P(X > Y) for every ordered pair of policies, per score kind.

    Per id the Mann-Whitney statistic of X's and Y's episode scores (ties count 1/2), averaged over
    the ids both have. The CI resamples each policy's episodes within each id: the draws and
    percentiles of :func:`stats.stratified_bootstrap_ci` with strata (id, x), (id, y) in id order,
    counted on the episodes' pairwise comparisons instead of re-ranking every replicate (the same
    interval, about 3x faster). Each unordered pair is bootstrapped once (x before y in sorted
    order); its reverse is the complement (P(Y > X) = 1 - P(X > Y), interval [1 - high, 1 - low]).
    A pair with no id in common has NaN. Columns :data:`POI_COLUMNS`.
    """
    _check_bootstrap(n_boot, confidence)
    rows = []
    for kind in score_kinds(df, kinds):
        s = scores(df, kind)
        for i, x in enumerate(s):
            for y in list(s)[i + 1:]:
                shared = sorted(set(s[x]) & set(s[y]))
                p = low = high = float("nan")
                if shared:
                    rng = np.random.default_rng(seed)
                    boot = np.zeros(n_boot)
                    beats = [_beats(s[x][e], s[y][e]) for e in shared]
                    for matrix in beats:  # U of a replicate: x's counts . beats . y's counts
                        counts_x = _draw_counts(rng, matrix.shape[0], n_boot)
                        counts_y = _draw_counts(rng, matrix.shape[1], n_boot)
                        boot += ((counts_x @ matrix) * counts_y).sum(axis=-1) / matrix.size
                    p = float(np.mean([matrix.mean() for matrix in beats]))
                    low, high = (float(v) for v in _interval(boot / len(shared), confidence))
                ids = " ".join(shared)
                rows.append((kind, x, y, p, low, high, len(shared), ids))
                rows.append((kind, y, x, 1.0 - p, 1.0 - high, 1.0 - low, len(shared), ids))
    out = pd.DataFrame(rows, columns=list(POI_COLUMNS))
    return out.sort_values(["kind", "x", "y"], kind="stable").reset_index(drop=True)


def performance_profile(df: pd.DataFrame, kinds: Sequence[str] | None = None,
                        taus: ArrayLike | None = None, n_boot: int = 2000, confidence: float = 0.95,
                        seed: int = 0) -> pd.DataFrame:
    """Per score kind, policy and threshold tau: the fraction of episode scores > tau, averaged
    over the ids the policy has, with a `confidence` percentile band of the stratified bootstrap.

    Args:
        df: long-format results holding normalised score rows.
        kinds: score kinds (default: those `df` holds).
        taus: thresholds (default: 101 from min(0, lowest score) to max(1, highest score) of the kind).
        n_boot, confidence, seed: as :func:`stats.stratified_bootstrap_ci`, whose draws these are
            (per id in sorted order, ``rng.integers(0, episodes, size=(n_boot, episodes))``).

    Returns:
        Columns :data:`PROFILE_COLUMNS` (low, high: the band).
    """
    _check_bootstrap(n_boot, confidence)
    frames = []
    for kind in score_kinds(df, kinds):
        s = scores(df, kind)
        if taus is None:
            every = np.concatenate([v for by_id in s.values() for v in by_id.values()])
            grid = np.linspace(min(0.0, every.min()), max(1.0, every.max()), 101)
        else:
            grid = np.asarray(taus, dtype=np.float64)
            if grid.ndim != 1 or grid.size == 0:
                raise ValueError(f"taus must be a non-empty 1-D array, got shape {grid.shape}")
        for policy, by_id in s.items():
            rng = np.random.default_rng(seed)
            fraction = np.zeros(grid.size)
            boot = np.zeros((n_boot, grid.size))
            for env_id in sorted(by_id):
                above = (by_id[env_id][:, None] > grid).astype(np.float64)
                fraction += above.mean(axis=0)
                boot += _draw_counts(rng, above.shape[0], n_boot) @ above / above.shape[0]
            low, high = _interval(boot / len(by_id), confidence)
            frames.append(pd.DataFrame({"policy": policy, "kind": kind, "tau": grid,
                                        "fraction": fraction / len(by_id), "low": low, "high": high}))
    return pd.concat(frames, ignore_index=True)[list(PROFILE_COLUMNS)]


def _cell(estimate: float, low: float, high: float, digits: int) -> str:
    if np.isnan(estimate):
        return "-"
    return (f"{format_number(estimate, digits)} [{format_number(low, digits)}, "
            f"{format_number(high, digits)}]")


def _short(env_ids: str) -> str:
    return ", ".join(e.split("/", 1)[-1] for e in env_ids.split()) or "-"


def format_aggregate(iqm: pd.DataFrame, poi: pd.DataFrame, confidence: float = 0.95,
                     digits: int = 3) -> str:
    """Markdown: the IQM table (policy, kind, IQM [CI], ids, episodes) and, per score kind, the
    matrix of P(row > column) [CI] with the ids of each pair where they are not all the same."""
    pct = f"{100 * confidence:g}%"
    table = pd.DataFrame({
        "policy": iqm["policy"], "score": iqm["kind"],
        f"IQM [{pct} CI]": [_cell(*r, digits) for r in iqm[["iqm", "ci_low", "ci_high"]].to_numpy()],
        "env ids": iqm["env_ids"].map(_short), "episodes": iqm["episodes"],
    })
    out = [f"IQM of normalised scores over env ids (each id equal weight; {pct} stratified bootstrap "
           f"CI, episodes resampled within ids):\n", markdown_table(table)]
    for kind, sub in poi.groupby("kind", sort=False):
        policies = sorted(set(sub["x"]))
        cells = {(r.x, r.y): _cell(r.poi, r.ci_low, r.ci_high, digits) for r in sub.itertuples()}
        matrix = pd.DataFrame({"P(row > column)": policies,
                               **{y: [cells.get((x, y), "-") for x in policies] for y in policies}})
        out += [f"\nprobability of improvement, {kind} (over the ids both have):\n", markdown_table(matrix)]
        if sub["env_ids"].nunique() > 1:
            out += [f"- {r.x} vs {r.y}: {_short(r.env_ids)}" for r in sub.itertuples() if r.x < r.y]
    return "\n".join(out)
