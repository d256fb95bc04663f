"""Aggregates across env ids (octobench.bench.report.aggregate) on hand-built frames of normalised scores."""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence

import numpy as np
import pandas as pd
import pytest
from matplotlib.figure import Figure

from octobench import cli
from octobench.bench.commands import summary
from octobench.bench.core.results import EpisodeStore
from octobench.bench.report.aggregate import (
    IQM_COLUMNS,
    POI_COLUMNS,
    PROFILE_COLUMNS,
    equal_weight_iqm,
    format_aggregate,
    improvement_table,
    iqm_table,
    mann_whitney,
    performance_profile,
    scores,
)
from octobench.bench.report.plots import performance_profiles
from octobench.bench.report.stats import iqm, stratified_bootstrap_ci
from tests.bench import synthetic_records

FOOD = "food_vs_oracle"
ENERGY = "net_energy_normalised"
A, B = "octobench/a-v0", "octobench/b-v0"


def frame(data: Mapping[tuple[str, str], Sequence[float]], metric: str = "food_vs_oracle_pct",
          train_seed: int = -1) -> pd.DataFrame:
    """Long rows of `metric`: (policy, env_id) -> its episodes' values, episode seeds 0, 1, ..."""
    rows = [{"env_id": env_id, "policy": policy, "train_seed": train_seed, "episode_seed": k,
             "metric": metric, "value": float(v)}
            for (policy, env_id), values in data.items() for k, v in enumerate(values)]
    return pd.DataFrame(rows)


def row(table: pd.DataFrame, **keys: str) -> pd.Series:
    mask = np.logical_and.reduce([table[k] == v for k, v in keys.items()])
    assert mask.sum() == 1, table
    return table[mask].iloc[0]


def test_scores_divide_the_food_percentage_and_keep_the_energy():
    df = pd.concat([frame({("x", A): [50, 100]}), frame({("x", A): [0.25, -1.0]}, ENERGY)])
    np.testing.assert_allclose(scores(df, FOOD)["x"][A], [0.5, 1.0])
    np.testing.assert_allclose(scores(df, ENERGY)["x"][A], [0.25, -1.0])


def test_iqm_of_a_known_set():
    df = frame({("x", A): [10, 20, 30, 40, 50, 60, 70, 80]})
    assert row(iqm_table(df, n_boot=50), policy="x")["iqm"] == pytest.approx(0.45)  # mean(.3,.4,.5,.6)
    # five values, 1/5 each: 0 lies on [0, .6] of the mass, 1 on [.6, .8]; inside [.25, .75]:
    # 0.35 of the mass at 0, 0.15 at 1 -> 0.15 / 0.5 (scipy's whole-value trim would give 1/3)
    assert equal_weight_iqm([0, 0, 0, 1, 10], [5]) == pytest.approx(0.3)
    rng = np.random.default_rng(1)
    x = rng.normal(size=(3, 12))
    np.testing.assert_allclose(equal_weight_iqm(x, [4, 4, 4]), iqm(x, axis=-1))
    np.testing.assert_allclose(equal_weight_iqm(x.T, [4, 4, 4], axis=0), iqm(x, axis=-1))


def test_probability_of_improvement_is_one_when_x_dominates_and_half_for_identical():
    df = frame({("x", A): [60, 70, 80], ("y", A): [10, 20, 50], ("z", A): [10, 20, 50],
                ("x", B): [90, 95], ("y", B): [0, 5, 10, 15], ("z", B): [0, 5, 10, 15]})
    poi = improvement_table(df, n_boot=200)
    assert list(poi.columns) == list(POI_COLUMNS)
    assert len(poi) == 6  # every ordered pair
    xy = row(poi, x="x", y="y")
    assert (xy["poi"], xy["ci_low"], xy["ci_high"]) == (1.0, 1.0, 1.0)
    yx = row(poi, x="y", y="x")
    assert (yx["poi"], yx["ci_low"], yx["ci_high"]) == (0.0, 0.0, 0.0)
    yz = row(poi, x="y", y="z")
    assert yz["poi"] == 0.5 and yz["ci_low"] < 0.5 < yz["ci_high"]
    assert yz["n_ids"] == 2 and yz["env_ids"] == f"{A} {B}"


def test_mann_whitney_with_ties_by_hand():
    # x=1 beats none of (2, 2, 4); x=2 ties two (1/2 each); x=3 beats two: (0 + 1 + 2) / 9
    assert mann_whitney([1, 2, 3], [2, 2, 4]) == pytest.approx(1 / 3)
    assert mann_whitney([1, 2], [1, 2]) == 0.5
    assert mann_whitney([2, 2, 4], [1, 2, 3]) == pytest.approx(2 / 3)
    df = frame({("x", A): [1, 2, 3], ("y", A): [2, 2, 4]})
    poi = improvement_table(df, n_boot=100)
    assert row(poi, x="x", y="y")["poi"] == pytest.approx(1 / 3)
    assert row(poi, x="y", y="x")["poi"] == pytest.approx(2 / 3)


def test_improvement_interval_is_the_stratified_bootstrap_of_the_mean_statistic():
    """The counted bootstrap equals stats.stratified_bootstrap_ci on the resampled scores."""
    rng = np.random.default_rng(0)
    data = {("x", A): rng.integers(0, 5, 7), ("y", A): rng.integers(0, 5, 9),
            ("x", B): rng.integers(0, 5, 4), ("y", B): rng.integers(0, 5, 6)}
    sizes = [(7, 9), (4, 6)]

    def statistic(a: np.ndarray, axis: int = -1) -> np.ndarray:
        values, start = [], 0
        for nx, ny in sizes:
            x = a[..., start:start + nx, None]
            y = a[..., None, start + nx:start + nx + ny]
            values.append(((x > y) + 0.5 * (x == y)).mean(axis=(-2, -1)))
            start += nx + ny
        return np.mean(values, axis=0)

    strata = {f"{e}|{p}": np.asarray(data[(p, e)], dtype=float) / 100 for e in (A, B) for p in "xy"}
    expected = stratified_bootstrap_ci(strata, statistic, n_boot=500, seed=3)
    got = row(improvement_table(frame(data), n_boot=500, seed=3), x="x", y="y")
    np.testing.assert_allclose([got["poi"], got["ci_low"], got["ci_high"]], expected, rtol=1e-12)


def test_profile_fraction_at_a_tau():
    df = frame({("x", A): [10, 50, 90, 90], ("x", B): [60, 70, 10]})
    profile = performance_profile(df, taus=[0.5, 0.9], n_boot=100)
    assert list(profile.columns) == list(PROFILE_COLUMNS)
    # A: 2 of 4 above 0.5, B: 2 of 3 -> (1/2 + 2/3) / 2; nothing is strictly above 0.9
    np.testing.assert_allclose(profile["fraction"], [7 / 12, 0.0])
    assert (profile["low"] <= profile["fraction"]).all() and (profile["fraction"] <= profile["high"]).all()
    grid = performance_profile(df, n_boot=10)["tau"]
    assert len(grid) == 101 and grid.iloc[0] == 0.0 and grid.iloc[-1] == 1.0


def test_bootstrap_ci_contains_the_estimate_and_is_deterministic_for_a_seed():
    rng = np.random.default_rng(4)
    df = frame({(p, e): rng.uniform(0, 100, size=30) for p in ("x", "y") for e in (A, B)})
    first = iqm_table(df, n_boot=300, seed=7)
    assert list(first.columns) == list(IQM_COLUMNS)
    assert ((first["ci_low"] <= first["iqm"]) & (first["iqm"] <= first["ci_high"])).all()
    assert (first["ci_low"] < first["ci_high"]).all()
    pd.testing.assert_frame_equal(first, iqm_table(df, n_boot=300, seed=7))
    assert not first["ci_low"].equals(iqm_table(df, n_boot=300, seed=8)["ci_low"])
    poi = improvement_table(df, n_boot=300, seed=7)
    assert ((poi["ci_low"] <= poi["poi"]) & (poi["poi"] <= poi["ci_high"])).all()
    pd.testing.assert_frame_equal(poi, improvement_table(df, n_boot=300, seed=7))
    pd.testing.assert_frame_equal(performance_profile(df, n_boot=300, seed=7),
                                  performance_profile(df, n_boot=300, seed=7))


def test_ids_weigh_the_same_whatever_their_episode_counts():
    # x: 10 episodes of 0 on A, 100 of 1 on B; pooled episodes would give B 10/11 of the weight
    df = frame({("x", A): [0] * 10, ("x", B): [100] * 100,
                ("y", A): [50] * 10, ("y", B): [50] * 100})
    assert row(iqm_table(df, n_boot=50), policy="x")["iqm"] == pytest.approx(0.5)
    profile = performance_profile(df, taus=[0.5], n_boot=50)
    assert row(profile, policy="x")["fraction"] == pytest.approx(0.5)
    # y beats x on A, loses on B: 1/2 with equal weights (pooled: 10/110)
    assert row(improvement_table(df, n_boot=50), x="y", y="x")["poi"] == pytest.approx(0.5)


def test_a_policy_missing_on_an_id_is_compared_on_the_shared_ids_only():
    df = frame({("x", A): [80, 90], ("y", A): [10, 20], ("x", B): [0, 0]})
    poi = improvement_table(df, n_boot=50)
    xy = row(poi, x="x", y="y")
    assert xy["poi"] == 1.0 and xy["n_ids"] == 1 and xy["env_ids"] == A
    table = iqm_table(df, n_boot=50)
    assert row(table, policy="x")["env_ids"] == f"{A} {B}" and row(table, policy="x")["n_ids"] == 2
    assert row(table, policy="y")["env_ids"] == A
    only_b = frame({("x", B): [10], ("y", A): [20]})
    assert np.isnan(row(improvement_table(only_b, n_boot=10), x="x", y="y")["poi"])


def test_bad_inputs_raise_naming_the_argument_and_the_allowed_values():
    df = frame({("x", A): [10, 20]})
    allowed = r"\['food_vs_oracle', 'net_energy_normalised'\]"
    with pytest.raises(ValueError, match=rf"kind must be one of {allowed}, got 'food'"):
        iqm_table(df, kinds=["food"])
    with pytest.raises(ValueError, match="kind must be one of"):
        scores(df, "return")
    plain = frame({("x", A): [10, 20]}, metric="food_collected_pct")
    for function in (iqm_table, improvement_table, performance_profile):
        with pytest.raises(ValueError, match=r"df holds no normalised scores: it needs rows of metric in "
                                             r"\['food_vs_oracle_pct', 'net_energy_normalised'\]"):
            function(plain)
    with pytest.raises(ValueError, match="df has no 'net_energy_normalised' rows"):
        improvement_table(df, kinds=[ENERGY])
    with pytest.raises(ValueError, match="n_boot must be >= 1"):
        iqm_table(df, n_boot=0)
    with pytest.raises(ValueError, match="taus must be a non-empty 1-D array"):
        performance_profile(df, taus=[])


def test_profile_figure_and_report_text(tmp_path):
    df = pd.concat([frame({("x", A): [10, 60, 90], ("y", A): [20, 30], ("x", B): [50], ("z", B): [40]}),
                    frame({("x", A): [0.1, 0.9, 1.2], ("y", A): [-0.5, 0.0]}, ENERGY)])
    fig = performance_profiles(performance_profile(df, n_boot=50))
    assert isinstance(fig, Figure) and [ax.get_title() for ax in fig.axes] == [FOOD, ENERGY]
    assert fig.axes[0].get_xlabel() == "normalised score tau"
    assert fig.axes[0].get_ylabel() == "fraction of episodes with score > tau"
    assert len(fig.axes[0].lines) == 3 and len(fig.axes[0].collections) == 3  # a line + band each
    fig.savefig(tmp_path / "profile.png")
    text = format_aggregate(iqm_table(df, n_boot=50), improvement_table(df, n_boot=50))
    lines = text.splitlines()
    assert any(line.startswith("| x ") and "food_vs_oracle" in line and "a-v0, b-v0" in line
               for line in lines)
    assert "probability of improvement, net_energy_normalised" in text
    # food: the pairs' ids differ (x-y on a, x-z on b, y-z on none), so each pair's are listed
    assert "- x vs y: a-v0" in lines and "- x vs z: b-v0" in lines and "- y vs z: -" in lines
    with pytest.raises(KeyError, match="profile_df lacks"):
        performance_profiles(pd.DataFrame({"policy": []}))


def fake_normalised(df: pd.DataFrame) -> pd.DataFrame:
    """Stand-in for octobench.bench.report.normalised.add_normalised: oracle = 10 food, random = 0 energy."""
    food = df[df["metric"] == "food_collected_pct"].assign(metric="food_vs_oracle_pct")
    energy = df[df["metric"] == "net_energy"].assign(metric=ENERGY)
    energy = energy.assign(value=energy["value"] / 50.0)
    return pd.concat([df, food, energy], ignore_index=True)


def test_table_aggregate_through_the_cli(tmp_path, monkeypatch, capsys):
    run_dir = tmp_path / "results" / "r1"
    EpisodeStore(run_dir).append(synthetic_records(env_ids=(A, B), episodes=6))
    (run_dir / "manifest.json").write_text(json.dumps({"run_id": "r1"}))
    monkeypatch.setattr(summary, "add_normalised", fake_normalised)
    monkeypatch.chdir(tmp_path)
    cli.main(["table", "--aggregate", "r1"])
    out = capsys.readouterr().out
    assert "IQM of normalised scores over env ids" in out and "P(row > column)" in out
    for name in ("aggregate.csv", "probability-of-improvement.csv", "performance-profile.png"):
        assert f"wrote {run_dir.relative_to(tmp_path) / name}" in out
        assert (run_dir / name).is_file()
    assert (run_dir / "performance-profile.png").read_bytes().startswith(b"\x89PNG")
    written = pd.read_csv(run_dir / "aggregate.csv")
    assert sorted(written["policy"].unique()) == ["greedy", "ppo", "random"]
    assert set(written["env_ids"]) == {f"{A} {B}"}
    assert not [p for p in run_dir.iterdir() if p.name.startswith(".")]  # no temp file left
