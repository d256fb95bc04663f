"""IQM, NaN-aware mean and the stratified bootstrap against brute-force re-implementations."""

import numpy as np
import pytest

from octobench.bench.report.stats import BootstrapCI, iqm, mean, stratified_bootstrap_ci


def naive_iqm(values) -> float:
    v = sorted(float(x) for x in values if not np.isnan(x))
    cut = len(v) // 4
    kept = v[cut: len(v) - cut]
    return sum(kept) / len(kept) if kept else float("nan")


def test_iqm_of_known_arrays():
    assert iqm([1, 2, 3, 4]) == pytest.approx(2.5)  # drops 1 and 4
    assert iqm(np.arange(8.0)) == pytest.approx(3.5)  # drops 0, 1, 6, 7
    assert iqm([1, 2, 3, 100]) == pytest.approx(2.5)  # robust to the outlier
    assert iqm([5.0]) == 5.0 and iqm([1.0, 3.0, 1000.0]) == pytest.approx(1004 / 3)  # n < 4: plain mean
    assert iqm([1, 2, np.nan, 3, 4]) == pytest.approx(2.5)  # NaN skipped
    assert np.isnan(iqm([np.nan, np.nan])) and np.isnan(iqm([]))


def test_iqm_matches_naive_and_scipy_along_an_axis():
    rng = np.random.default_rng(1)
    x = rng.normal(size=(6, 13))
    x[2, 3] = np.nan
    np.testing.assert_allclose(iqm(x, axis=1), [naive_iqm(row) for row in x])
    np.testing.assert_allclose(iqm(x, axis=0), [naive_iqm(col) for col in x.T])
    stats = pytest.importorskip("scipy.stats")
    y = rng.normal(size=37)
    assert iqm(y) == pytest.approx(stats.trim_mean(y, 0.25))


def test_mean_skips_nan():
    assert mean([1.0, np.nan, 3.0]) == 2.0
    assert np.isnan(mean([np.nan]))
    np.testing.assert_allclose(mean([[1.0, 2.0], [np.nan, 4.0]], axis=1), [1.5, 4.0])


def brute_force_ci(scores: dict, statistic, n_boot: int, confidence: float, seed: int) -> BootstrapCI:
    """Loop-by-loop stratified bootstrap with the draw order documented by stratified_bootstrap_ci."""
    tasks = [np.asarray(v, dtype=float).reshape(len(v), -1) for v in scores.values()]
    point = statistic(np.concatenate([t.ravel() for t in tasks]))
    rng = np.random.default_rng(seed)
    draws = [rng.integers(0, len(t), size=(n_boot, len(t))) for t in tasks]
    boot = []
    for b in range(n_boot):
        values = []
        for t, idx in zip(tasks, draws, strict=True):
            for run in idx[b]:
                values.extend(t[run])
        boot.append(statistic(np.array(values)))
    alpha = (1 - confidence) / 2
    return BootstrapCI(point, *np.percentile(boot, [100 * alpha, 100 * (1 - alpha)]))


def test_bootstrap_matches_brute_force():
    rng = np.random.default_rng(2)
    scores = {"a": rng.normal(size=(5, 3)), "b": rng.normal(1.0, size=(3, 4)), "c": rng.normal(size=7)}
    for fast, slow in ((iqm, naive_iqm), (mean, np.mean)):
        got = stratified_bootstrap_ci(scores, fast, n_boot=300, confidence=0.9, seed=7)
        want = brute_force_ci(scores, slow, n_boot=300, confidence=0.9, seed=7)
        np.testing.assert_allclose(got, want, rtol=1e-12)


def test_ci_contains_estimate_and_is_deterministic():
    x = np.random.default_rng(3).normal(10.0, 2.0, size=(8, 20))
    ci = stratified_bootstrap_ci(x, iqm)
    assert ci.low <= ci.estimate <= ci.high and ci.low < ci.high
    assert ci.estimate == pytest.approx(iqm(x))
    assert stratified_bootstrap_ci(x, iqm) == ci
    assert stratified_bootstrap_ci(x, iqm, seed=1) != ci


def test_ci_shrinks_with_more_runs():
    rng = np.random.default_rng(4)
    few = stratified_bootstrap_ci(rng.normal(size=(5, 1)), mean)
    many = stratified_bootstrap_ci(rng.normal(size=(200, 1)), mean)
    assert many.high - many.low < 0.5 * (few.high - few.low)


def test_resampling_is_within_tasks():
    # Two tasks far apart with one run each: no replicate can mix them, so the interval is the point.
    ci = stratified_bootstrap_ci({"low": [[0.0, 1.0]], "high": [[100.0, 101.0]]}, mean, n_boot=50)
    assert ci == (50.5, 50.5, 50.5)


def test_bootstrap_rejects_bad_arguments():
    with pytest.raises(ValueError, match="n_boot"):
        stratified_bootstrap_ci([1.0, 2.0], n_boot=0)
    with pytest.raises(ValueError, match="confidence"):
        stratified_bootstrap_ci([1.0, 2.0], confidence=1.0)
    with pytest.raises(ValueError, match="'t'"):
        stratified_bootstrap_ci({"t": np.zeros((0, 3))})
