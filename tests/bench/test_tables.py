"""Summary tables and their text rendering."""

import numpy as np
import pandas as pd
import pytest

from octobench.bench.core.metrics import METRIC_NAMES, long_format
from octobench.bench.report import tables
from octobench.bench.report.stats import iqm, stratified_bootstrap_ci
from octobench.bench.report.tables import (
    EPISODE_SUMMARY_COLUMNS,
    SEED_SUMMARY_COLUMNS,
    episode_summary,
    format_table,
    markdown_table,
    seed_summary,
)
from tests.bench import synthetic_records

ENV = "octobench/forage-1arm-v0"


@pytest.fixture(scope="module")
def long() -> pd.DataFrame:
    return long_format(synthetic_records(env_ids=(ENV, "octobench/forage-2arm-v0"), episodes=30))


def test_episode_summary_matches_numpy(long):
    summary = episode_summary(long)
    assert tuple(summary.columns) == EPISODE_SUMMARY_COLUMNS
    assert len(summary) == 2 * 3 * len(METRIC_NAMES)
    assert tuple(summary["metric"].iloc[: len(METRIC_NAMES)]) == METRIC_NAMES
    for metric in ("net_energy", "steps_per_food"):
        row = summary.set_index(["env_id", "policy", "metric"]).loc[(ENV, "ppo", metric)]
        values = long.set_index(["env_id", "policy", "metric"]).loc[(ENV, "ppo", metric), "value"].to_numpy()
        assert row.episodes == 90
        finite = values[~np.isnan(values)]
        assert row.n == len(finite)
        np.testing.assert_allclose(
            [row["median"], row.q25, row.q75, row["min"], row["max"]],
            [np.median(finite), *np.quantile(finite, [0.25, 0.75]), finite.min(), finite.max()])


def test_nan_per_food_is_skipped(long):
    summary = episode_summary(long).set_index(["env_id", "policy", "metric"])
    row = summary.loc[(ENV, "random", "steps_per_food")]
    assert row.n < row.episodes and not np.isnan(row["median"])


def test_seed_summary_only_for_multi_seed_policies(long):
    summary = seed_summary(long, n_boot=200)
    assert tuple(summary.columns) == SEED_SUMMARY_COLUMNS
    assert set(summary.policy) == {"ppo"} and (summary.seeds == 3).all()
    assert len(summary) == 2 * len(METRIC_NAMES)
    row = summary[(summary.env_id == ENV) & (summary.metric == "food_collected_pct")].iloc[0]
    sub = long[(long.env_id == ENV) & (long.policy == "ppo") & (long.metric == "food_collected_pct")]
    per_seed = sub.groupby("train_seed")["value"].mean().to_numpy()
    assert row["mean"] == pytest.approx(per_seed.mean())
    assert row["iqm"] == pytest.approx(iqm(per_seed))
    assert (row.iqm_ci_low, row.iqm_ci_high) == pytest.approx(
        stratified_bootstrap_ci({ENV: per_seed}, iqm, n_boot=200)[1:])
    assert row.mean_ci_low <= row["mean"] <= row.mean_ci_high


def test_seed_summary_empty_without_multi_seed_policies(long):
    summary = seed_summary(long[long.policy != "ppo"])
    assert summary.empty and tuple(summary.columns) == SEED_SUMMARY_COLUMNS


def test_format_table_one_row_per_policy(long, monkeypatch):
    monkeypatch.setattr(tables, "HAS_TABULATE", False)
    text = format_table(episode_summary(long), ENV)
    lines = text.splitlines()
    assert len(lines) == 2 + 3
    header = [c.strip() for c in lines[0].strip("|").split("|")]
    assert header == ["policy", "food_collected_pct", "net_energy", "steps_per_food", "crawl_steps_per_food"]
    assert all(line.startswith("| ") and line.endswith(" |") for i, line in enumerate(lines) if i != 1)
    assert set(lines[1]) <= set("|:-")
    assert len({len(line) for line in lines}) == 1  # fixed width
    ppo = next(line for line in lines if "ppo" in line)
    assert ppo.count("[") == 4 and ppo.count(",") == 4
    with pytest.raises(ValueError, match="no rows"):
        format_table(episode_summary(long), "octobench/nope-v0")


def test_markdown_table_fallback_alignment(monkeypatch):
    monkeypatch.setattr(tables, "HAS_TABULATE", False)
    text = markdown_table(pd.DataFrame({"name": ["a", "bbb"], "x": ["1.5", "-"]}))
    assert text.splitlines() == ["| name |   x |", "|:-----|----:|", "| a    | 1.5 |", "| bbb  |   - |"]


@pytest.mark.parametrize("tabulate", [True, False])
def test_markdown_table_shows_a_missing_number(monkeypatch, tabulate):
    """A policy that met no obstacle has no overcome share (NaN): the table says nan."""
    monkeypatch.setattr(tables, "HAS_TABULATE", tabulate and tables.HAS_TABULATE)
    text = markdown_table(pd.DataFrame({"policy": ["a", "b"], "overcome_pct": [50.0, np.nan]}))
    assert "nan" in text.splitlines()[-1] and "50" in text.splitlines()[-2]


def _obstacle_records(policy: str, seeds, stuck: bool) -> list[dict]:
    from octobench.bench.core.metrics import episode_metrics

    extra = {"stuck_reaches": 3, "stuck_final_shape": 1} if stuck else {}
    return [{"env_id": "obs", "policy": policy, "train_seed": -1, "episode_seed": s,
             **episode_metrics(3, 10, 1.0, 20, 5, 2.0, 1.0, 0.1, 10, 4, **extra)} for s in seeds]


def test_obstacle_totals_gain_the_stuck_reaches_only_when_the_records_have_them():
    old = long_format(_obstacle_records("greedy", range(2), False))
    assert tables.obstacle_totals(old, "obs").columns.tolist() == [
        "policy", "obstacle_encounters", "encounters_overcome", "overcome_pct"]
    new = long_format(_obstacle_records("greedy", range(2), True)
                      + _obstacle_records("mixed", range(2), True)
                      + _obstacle_records("mixed", range(2, 3), False))
    totals = tables.obstacle_totals(new, "obs").set_index("policy")
    assert totals.loc["greedy", ["obstacle_encounters", "overcome_pct"]].tolist() == [20.0, 40.0]
    assert totals.loc["greedy", ["stuck_reaches", "stuck_final_shape", "stuck_path_only"]].tolist() \
        == [6.0, 2.0, 4.0]
    assert totals.loc["mixed", "obstacle_encounters"] == 30.0
    assert totals.loc["mixed", ["stuck_reaches", "stuck_final_shape", "stuck_path_only"]].isna().all()
