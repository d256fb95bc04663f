"""Per-episode metrics of the evaluation protocol (docs/protocol.md 8) and the long/wide result tables.

An *episode record* is a flat mapping with the key columns `env_id`, `policy`, `train_seed` (-1 for
untrained policies), `episode_seed` and one value per metric of `METRICS`. The long format (GUIDE
"Results and leaderboards") has one row per (env_id, policy, train_seed, episode_seed, metric).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd


@dataclass(frozen=True, slots=True)
class Metric:
    """One per-episode metric.

    Attributes:
        name: snake_case column name.
        description: one line, with units.
        higher_is_better: whether a larger value is a better result.
    """

    name: str
    description: str
    higher_is_better: bool


METRICS: tuple[Metric, ...] = (
    Metric("net_energy", "gamma x food collected - muscle energy spent (energy units)", True),
    Metric("food_collected", "food items collected in the episode (count)", True),
    Metric("food_collected_pct", "food items collected, % of the items in the scenario", True),
    Metric("steps", "decision steps until the episode ended", False),
    Metric("steps_per_food", "steps / food collected; NaN when nothing was collected", False),
    Metric("crawl_steps", "decision steps spent crawling (summed over arms)", False),
    Metric("crawl_steps_per_food", "crawl steps / food collected; NaN when nothing was collected", False),
    Metric("muscle_energy", "muscle energy spent over the episode (energy units)", False),
    Metric("return", "undiscounted sum of team rewards", True),
    Metric("wall_time_s", "wall-clock time of the episode (s)", False),
)
#: Metrics only the obstacle envs have (docs/model.md 6); a record holds both or neither.
OBSTACLE_METRICS: tuple[Metric, ...] = (
    Metric("obstacle_encounters", "motor steps in which an arm touched an obstacle (count)", False),
    Metric("encounters_overcome", "of those, motor steps that still captured their target (count)",
           True),
)
METRIC_NAMES: tuple[str, ...] = tuple(m.name for m in METRICS)
OBSTACLE_METRIC_NAMES: tuple[str, ...] = tuple(m.name for m in OBSTACLE_METRICS)
METRIC_BY_NAME: dict[str, Metric] = {m.name: m for m in (*METRICS, *OBSTACLE_METRICS)}
KEY_COLUMNS: tuple[str, ...] = ("env_id", "policy", "train_seed", "episode_seed")
LONG_COLUMNS: tuple[str, ...] = (*KEY_COLUMNS, "metric", "value")
RECORD_KEYS: tuple[str, ...] = (*KEY_COLUMNS, *METRIC_NAMES)


def episode_metrics(
    food_collected: int,
    n_food: int,
    muscle_energy: float,
    steps: int,
    crawl_steps: int,
    ret: float,
    gamma: float,
    wall_time_s: float,
) -> dict[str, float | int]:
    """The metrics of one episode, keyed by `METRIC_NAMES`.

    `steps_per_food` and `crawl_steps_per_food` are NaN when `food_collected` is 0 (undefined, and
    the aggregations in `stats`/`tables` skip NaN rather than count it as 0 or infinity).

    Args:
        food_collected: items collected, 0 <= food_collected <= n_food.
        n_food: items in the scenario, > 0.
        muscle_energy: muscle energy spent, >= 0.
        steps: decision steps, >= 0.
        crawl_steps: decision steps spent crawling, >= 0.
        ret: episode return.
        gamma: energy value of one food item (the reward's gamma).
        wall_time_s: wall-clock seconds, >= 0.
    """
    if n_food <= 0:
        raise ValueError(f"n_food must be > 0, got {n_food}")
    if not 0 <= food_collected <= n_food:
        raise ValueError(f"food_collected must be in [0, n_food={n_food}], got {food_collected}")
    for name, value in (("muscle_energy", muscle_energy), ("steps", steps), ("crawl_steps", crawl_steps),
                        ("wall_time_s", wall_time_s)):
        if not value >= 0:
            raise ValueError(f"{name} must be >= 0, got {value}")
    per_food = (lambda n: float(n) / food_collected) if food_collected > 0 else (lambda n: math.nan)
    return {
        "net_energy": float(gamma) * food_collected - float(muscle_energy),
        "food_collected": int(food_collected),
        "food_collected_pct": 100.0 * food_collected / n_food,
        "steps": int(steps),
        "steps_per_food": per_food(steps),
        "crawl_steps": int(crawl_steps),
        "crawl_steps_per_food": per_food(crawl_steps),
        "muscle_energy": float(muscle_energy),
        "return": float(ret),
        "wall_time_s": float(wall_time_s),
    }


def validate_record(record: Mapping[str, Any]) -> dict[str, Any]:
    """A checked copy of an episode record with plain Python types; raises naming the bad key."""
    missing = [k for k in RECORD_KEYS if k not in record]
    if missing:
        raise KeyError(f"episode record lacks {missing} (has {sorted(record)})")
    unknown = sorted(set(record) - set(RECORD_KEYS) - set(OBSTACLE_METRIC_NAMES))
    if unknown:
        raise KeyError(f"episode record has unknown keys {unknown}; allowed: {list(RECORD_KEYS)} "
                       f"and, in obstacle envs, {list(OBSTACLE_METRIC_NAMES)}")
    optional = [k for k in OBSTACLE_METRIC_NAMES if k in record]
    if optional and len(optional) != len(OBSTACLE_METRIC_NAMES):
        raise KeyError(f"episode record has {optional} but not all of {list(OBSTACLE_METRIC_NAMES)}")
    out: dict[str, Any] = {}
    for key in ("env_id", "policy"):
        if not isinstance(record[key], str) or not record[key]:
            raise TypeError(f"episode record {key} must be a non-empty str, got {record[key]!r}")
        out[key] = record[key]
    for key in ("train_seed", "episode_seed"):
        value = record[key]
        if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
            raise TypeError(f"episode record {key} must be an int, got {value!r}")
        out[key] = int(value)
    for key in (*METRIC_NAMES, *optional):
        try:
            out[key] = float(record[key])
        except (TypeError, ValueError) as err:
            raise TypeError(f"episode record metric {key} must be a number, got {record[key]!r}") from err
    return out


def _metric_order(column: pd.Series) -> pd.Series:
    """Sort key: metrics in `METRICS` order, any other column unchanged."""
    if column.name != "metric":
        return column
    order = {name: i for i, name in enumerate((*METRIC_NAMES, *OBSTACLE_METRIC_NAMES))}
    return column.map(lambda m: order.get(m, len(order)))


def sort_long(df: pd.DataFrame, by: Iterable[str] = (*KEY_COLUMNS, "metric")) -> pd.DataFrame:
    """Rows sorted by `by`, metrics in `METRICS` order, with a fresh index."""
    return df.sort_values(list(by), key=_metric_order, kind="stable").reset_index(drop=True)


def long_format(records: Iterable[Mapping[str, Any]]) -> pd.DataFrame:
    """Episode records as the long table: columns `LONG_COLUMNS`, one row per metric, sorted."""
    rows = [validate_record(r) for r in records]
    if not rows:
        return pd.DataFrame({
            "env_id": pd.Series(dtype=str), "policy": pd.Series(dtype=str),
            "train_seed": pd.Series(dtype="int64"), "episode_seed": pd.Series(dtype="int64"),
            "metric": pd.Series(dtype=str), "value": pd.Series(dtype="float64"),
        })
    optional = [k for k in OBSTACLE_METRIC_NAMES if any(k in r for r in rows)]
    wide = pd.DataFrame(rows, columns=[*RECORD_KEYS, *optional])
    if wide.duplicated(list(KEY_COLUMNS)).any():
        dup = wide.loc[wide.duplicated(list(KEY_COLUMNS)), list(KEY_COLUMNS)].iloc[0].tolist()
        raise ValueError(f"duplicate episode record for {dup}")
    long = wide.melt(id_vars=list(KEY_COLUMNS), value_vars=[*METRIC_NAMES, *optional],
                     var_name="metric")
    if optional:  # records of envs without obstacles have none
        long = long[~(long["metric"].isin(optional) & long["value"].isna())]
    long = long.astype({"train_seed": "int64", "episode_seed": "int64", "value": "float64"})
    return sort_long(long[list(LONG_COLUMNS)])


def wide_format(df: pd.DataFrame) -> pd.DataFrame:
    """The inverse of `long_format`: one row per episode, key columns then metrics in `METRICS` order."""
    missing = [c for c in LONG_COLUMNS if c not in df.columns]
    if missing:
        raise KeyError(f"long-format table lacks columns {missing}")
    wide = df.pivot(index=list(KEY_COLUMNS), columns="metric", values="value")
    metrics = [m for m in METRIC_NAMES if m in wide.columns] + sorted(set(wide.columns) - set(METRIC_NAMES))
    wide = wide[metrics].reset_index()
    wide.columns.name = None
    return wide.sort_values(list(KEY_COLUMNS), kind="stable").reset_index(drop=True)
