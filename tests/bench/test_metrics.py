"""Per-episode metrics and the long/wide tables."""

import math

import numpy as np
import pandas as pd
import pytest

from octobench.bench.core.metrics import (
    KEY_COLUMNS,
    LONG_COLUMNS,
    METRIC_NAMES,
    METRICS,
    episode_metrics,
    long_format,
    wide_format,
)
from tests.bench import synthetic_records


def test_metrics_are_unique_snake_case_with_descriptions():
    assert len(set(METRIC_NAMES)) == len(METRICS)
    for m in METRICS:
        assert m.name == m.name.lower() and " " not in m.name and m.description
    assert {m.name for m in METRICS if m.higher_is_better} == {
        "net_energy", "food_collected", "food_collected_pct", "return"}


def test_episode_metrics_values():
    m = episode_metrics(food_collected=4, n_food=8, muscle_energy=3.5, steps=100, crawl_steps=30, ret=1.25,
                        gamma=2.0, wall_time_s=0.5)
    assert tuple(m) == METRIC_NAMES
    assert m["net_energy"] == pytest.approx(2.0 * 4 - 3.5)
    assert m["food_collected_pct"] == pytest.approx(50.0)
    assert m["steps_per_food"] == pytest.approx(25.0)
    assert m["crawl_steps_per_food"] == pytest.approx(7.5)
    assert (m["steps"], m["crawl_steps"], m["return"], m["wall_time_s"]) == (100, 30, 1.25, 0.5)


def test_nothing_collected_gives_nan_per_food():
    m = episode_metrics(food_collected=0, n_food=5, muscle_energy=2.0, steps=40, crawl_steps=10, ret=0.0,
                        gamma=1.0, wall_time_s=0.1)
    assert math.isnan(m["steps_per_food"]) and math.isnan(m["crawl_steps_per_food"])
    assert m["net_energy"] == -2.0 and m["food_collected_pct"] == 0.0


@pytest.mark.parametrize("kwargs, word", [
    ({"n_food": 0}, "n_food"), ({"food_collected": 6}, "food_collected"), ({"steps": -1}, "steps"),
    ({"muscle_energy": -0.1}, "muscle_energy"), ({"muscle_energy": float("nan")}, "muscle_energy"),
])
def test_episode_metrics_rejects_bad_inputs(kwargs, word):
    args = dict(food_collected=1, n_food=5, muscle_energy=1.0, steps=10, crawl_steps=2, ret=0.0, gamma=1.0,
                wall_time_s=0.1) | kwargs
    with pytest.raises(ValueError, match=word):
        episode_metrics(**args)


def test_long_format_shape_and_order():
    records = synthetic_records(episodes=5)
    long = long_format(records)
    assert tuple(long.columns) == LONG_COLUMNS
    assert len(long) == len(records) * len(METRIC_NAMES)
    assert long["train_seed"].dtype == np.int64 and long["value"].dtype == np.float64
    first = long.iloc[: len(METRIC_NAMES)]
    assert tuple(first["metric"]) == METRIC_NAMES and first[list(KEY_COLUMNS)].nunique().max() == 1
    assert not long.duplicated([*KEY_COLUMNS, "metric"]).any()


def test_wide_format_inverts_long_format():
    records = synthetic_records(episodes=4)
    long = long_format(records)
    wide = wide_format(long)
    assert tuple(wide.columns) == (*KEY_COLUMNS, *METRIC_NAMES)
    assert len(wide) == len(records)
    pd.testing.assert_frame_equal(long_format(wide.to_dict("records")), long)
    expected = pd.DataFrame(records).sort_values(list(KEY_COLUMNS)).reset_index(drop=True)
    np.testing.assert_allclose(wide[list(METRIC_NAMES)].to_numpy(), expected[list(METRIC_NAMES)].to_numpy())


def test_long_format_rejects_missing_unknown_and_duplicate():
    record = synthetic_records(episodes=1)[0]
    with pytest.raises(KeyError, match="net_energy"):
        long_format([{k: v for k, v in record.items() if k != "net_energy"}])
    with pytest.raises(KeyError, match="extra"):
        long_format([record | {"extra": 1}])
    with pytest.raises(TypeError, match="train_seed"):
        long_format([record | {"train_seed": 1.5}])
    with pytest.raises(ValueError, match="duplicate"):
        long_format([record, record])


def test_long_format_of_nothing_is_empty_with_columns():
    empty = long_format([])
    assert tuple(empty.columns) == LONG_COLUMNS and empty.empty


def test_every_view_derives_its_metrics_from_the_declarations():
    from octobench.bench.commands import check
    from octobench.bench.core import metrics
    from octobench.bench.report import plots, tables

    # the lists the views had before they were derived, with the oracle-normalised scores each
    # beside its raw metric
    assert tables.TABLE_METRICS == ("food_collected_pct", "food_vs_oracle_pct", "net_energy",
                                    "net_energy_normalised", "steps_per_food",
                                    "crawl_steps_per_food")
    assert plots.BOX_METRICS == ("net_energy", "steps_per_food", "crawl_steps_per_food",
                                 "food_collected_pct")
    assert metrics.shown_in("leaderboard") == (
        "food_collected_pct", "food_vs_oracle_pct", "net_energy", "net_energy_normalised",
        "steps_per_food", "crawl_steps_per_food", "muscle_energy")
    assert metrics.shown_in("seeds") == ("food_collected_pct", "food_vs_oracle_pct", "net_energy",
                                         "net_energy_normalised")
    # derived metrics are never record keys
    assert not set(metrics.DERIVED_METRIC_NAMES) & set(metrics.RECORD_KEYS)
    assert set(check.CHECKED) == {m.name for m in metrics.METRICS if m.checked}
    with pytest.raises(ValueError, match="view 'poster'"):
        metrics.shown_in("poster")


def test_the_dynamic_counts_are_optional_metrics():
    """``diverged_reaches`` is in the records of dynamic ids made since it was added, on its
    own: records without it (the check's references, the committed runs) still validate."""
    from octobench.bench.core.metrics import OPTIONAL_METRIC_NAMES, episode_metrics, validate_record

    assert "diverged_reaches" in OPTIONAL_METRIC_NAMES
    values = episode_metrics(3, 10, 1.0, 20, 5, 2.0, 1.0, 0.1, 2, 1, diverged_reaches=2)
    assert values["diverged_reaches"] == 2 and values["obstacle_encounters"] == 2
    assert "diverged_reaches" not in episode_metrics(3, 10, 1.0, 20, 5, 2.0, 1.0, 0.1)
    keys = {"env_id": "e", "policy": "p", "train_seed": -1, "episode_seed": 0}
    assert validate_record({**keys, **values})["diverged_reaches"] == 2.0
    values.pop("diverged_reaches")
    assert "diverged_reaches" not in validate_record({**keys, **values})
    with pytest.raises(TypeError, match="unknown counts"):
        episode_metrics(3, 10, 1.0, 20, 5, 2.0, 1.0, 0.1, stuck=1)


def test_the_stuck_reaches_are_optional_obstacle_metrics():
    """``stuck_reaches`` and ``stuck_final_shape`` (docs/model.md 6) are in the records of
    obstacle ids made since they were added: not among the metrics every obstacle record holds
    (the committed leaderboard-v3 records lack them), each optional, listed after the others."""
    from octobench.bench.core.metrics import (
        METRIC_BY_NAME,
        OBSTACLE_METRIC_NAMES,
        OPTIONAL_METRIC_NAMES,
        episode_metrics,
        long_format,
        validate_record,
    )

    assert OBSTACLE_METRIC_NAMES == ("obstacle_encounters", "encounters_overcome")
    assert {"stuck_reaches", "stuck_final_shape"} <= set(OPTIONAL_METRIC_NAMES)
    assert all("obstacles" in METRIC_BY_NAME[n].applies for n in ("stuck_reaches", "stuck_final_shape"))
    values = episode_metrics(3, 10, 1.0, 20, 5, 2.0, 1.0, 0.1, 7, 1, diverged_reaches=0,
                             stuck_reaches=4, stuck_final_shape=1)
    assert (values["stuck_reaches"], values["stuck_final_shape"]) == (4, 1)
    assert "stuck_reaches" not in episode_metrics(3, 10, 1.0, 20, 5, 2.0, 1.0, 0.1, 7, 1)
    assert list(values)[-3:] == ["diverged_reaches", "stuck_reaches", "stuck_final_shape"]
    keys = {"env_id": "e", "policy": "p", "train_seed": -1}
    new = validate_record({**keys, "episode_seed": 0, **values})
    assert new["stuck_reaches"] == 4.0
    old = {k: v for k, v in values.items() if not k.startswith("stuck")}
    assert "stuck_reaches" not in validate_record({**keys, "episode_seed": 1, **old})
    long = long_format([{**keys, "episode_seed": 0, **values}, {**keys, "episode_seed": 1, **old}])
    stuck = long[long["metric"] == "stuck_reaches"]
    assert stuck["episode_seed"].tolist() == [0] and stuck["value"].tolist() == [4.0]
