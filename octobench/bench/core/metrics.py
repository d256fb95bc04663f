"""Per-episode metrics of the evaluation protocol (docs/protocol.md 8) and the long/wide result tables.

An *episode record* is a flat mapping with the key columns `env_id`, `policy`, `train_seed` (-1 for
untrained policies), `episode_seed` and one value per metric of `METRICS`. The long format has
one row per (env_id, policy, train_seed, episode_seed, metric).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pandas as pd

from octobench.tasks import net_energy
from octobench.tasks.stats import FIRST_REVISION, stat

#: Where a metric can appear; a Metric's ``shown`` maps each of its views to its position there.
VIEWS = ("table", "leaderboard", "seeds", "box")

@dataclass(frozen=True, slots=True)
class EpisodeStats:
    """What one finished episode accumulated, plus the scenario's constants the formulas need:
    ``stats[name]`` is the declared episode stat ``name`` (:data:`octobench.tasks.STATS`, its
    row of ``StepOutput.episode``) as its type, for the stats the episode's env has."""

    counts: Mapping[str, float | int]
    wall_time_s: float
    n_food: int
    gamma: float

    def __getitem__(self, name: str) -> float | int:
        return self.counts[name]


def _per_food(count: float, e: EpisodeStats) -> float:
    """NaN when nothing was collected (undefined: the aggregations skip NaN rather than count
    it as 0 or infinity)."""
    return float(count) / e["food_collected"] if e["food_collected"] > 0 else math.nan


@dataclass(frozen=True, slots=True)
class Metric:
    """One per-episode metric, declared once: every consumer (records, tables, leaderboards,
    box plots, ``octobench check``) derives its list from :data:`METRICS`.

    Attributes:
        name: snake_case column name.
        description: one line, with units.
        higher_is_better: whether a larger value is a better result.
        formula: the value of one episode.
        shown: view (of :data:`VIEWS`) -> position in it: the printed table, the leaderboard's
            median [IQR] columns, its IQM over training seeds, the box plot.
        label: short name for figure titles.
        checked: ``octobench check`` compares its mean over a unit's episodes, exactly.
        applies: the conditions (:data:`octobench.tasks.stats.CONDITIONS`) an env must meet
            for its records to hold it: ``("obstacles",)`` the obstacle envs, ``("dynamic",)``
            the dynamic-physics ones; () every env.
        since: the revision of the records it appeared in
            (:data:`octobench.tasks.stats.FIRST_REVISION` for the first): a later one is optional,
            each on its own (older records, the references of ``octobench check`` and the
            committed runs lack it; :data:`OPTIONAL_METRICS`); a first-revision metric of the
            obstacle envs is in all their records or none (:data:`OBSTACLE_METRICS`).
        derived: not in the records: computed from them and the oracle references by
            :func:`octobench.bench.report.normalised.add_normalised` for the tables and leaderboards
            (``formula`` is not used; :data:`DERIVED_METRIC_NAMES`).
    """

    name: str
    description: str
    higher_is_better: bool
    formula: Callable[[EpisodeStats], float]
    shown: Mapping[str, int] = field(default_factory=dict)
    label: str = ""
    checked: bool = False
    applies: tuple[str, ...] = ()
    since: int = FIRST_REVISION
    derived: bool = False

    @property
    def optional(self) -> bool:
        return self.since > FIRST_REVISION

    def applies_to(self, met: Iterable[str]) -> bool:
        """Whether the records of an env that meets ``met`` (:func:`octobench.tasks.conditions`)
        hold it."""
        return not self.derived and set(self.applies) <= set(met)


def _stat(name: str) -> Callable[[EpisodeStats], float]:
    """The formula of a metric that is one episode stat, as its declared type."""
    return lambda e: e[name]


def _derived(e: EpisodeStats) -> float:
    raise TypeError("a derived metric has no formula over one episode's stats (Metric.derived)")


METRICS_DECLARED: tuple[Metric, ...] = (
    Metric("net_energy", "gamma x food collected - muscle energy spent (energy units)", True,
           lambda e: net_energy(e["food_collected"], e["muscle_energy"], e.gamma),
           {"table": 2, "leaderboard": 2, "seeds": 2, "box": 0}, "net energy", True),
    Metric("food_collected", "food items collected in the episode (count)", True,
           _stat("food_collected")),
    Metric("food_collected_pct", "food items collected, % of the items in the scenario", True,
           lambda e: 100.0 * e["food_collected"] / e.n_food,
           {"table": 0, "leaderboard": 0, "seeds": 0, "box": 3}, "% food collected", True),
    Metric("food_vs_oracle_pct", "food items collected, % of the episode's oracle food bound "
           "(docs/protocol.md 8.1)", True, _derived, {"table": 1, "leaderboard": 1, "seeds": 1},
           "% of the oracle's food", derived=True),
    Metric("net_energy_normalised", "net energy on the id's scale random = 0, oracle = 1 "
           "(docs/protocol.md 8.1)", True, _derived, {"table": 3, "leaderboard": 3, "seeds": 3},
           "normalised net energy", derived=True),
    Metric("steps", "decision steps until the episode ended", False, _stat("steps"),
           checked=True),
    Metric("steps_per_food", "steps / food collected; NaN when nothing was collected", False,
           lambda e: _per_food(e["steps"], e), {"table": 4, "leaderboard": 4, "box": 1},
           "steps per food", True),
    Metric("crawl_steps", "decision steps in which some arm crawled", False,
           _stat("crawl_steps"), checked=True),
    Metric("crawl_steps_per_food", "crawl steps / food collected; NaN when nothing was collected",
           False, lambda e: _per_food(e["crawl_steps"], e), {"table": 5, "leaderboard": 5, "box": 2},
           "crawl steps per food"),
    Metric("muscle_energy", "muscle energy spent over the episode (energy units)", False,
           _stat("muscle_energy"), {"leaderboard": 6}, checked=True),
    Metric("return", "undiscounted sum of team rewards", True, _stat("return"),
           checked=True),
    Metric("wall_time_s", "wall-clock time of the episode (s)", False,
           lambda e: float(e.wall_time_s)),
    Metric("obstacle_encounters", "motor steps in which an arm touched an obstacle (count)", False,
           _stat("obstacle_encounters"), checked=True,
           applies=("obstacles",)),
    Metric("encounters_overcome", "of those, motor steps that still captured their target (count)",
           True, _stat("encounters_overcome"), checked=True,
           applies=("obstacles",)),
    Metric("diverged_reaches", "reaches (arm-steps) whose simulation diverged and failed (count)",
           False, _stat("diverged_reaches"), applies=("dynamic",), since=2),
    Metric("stuck_reaches", "distinct stuck reaches: targets whose motor step touched an obstacle "
           "and missed, once per (arm, head position, item) in the episode (count)", False,
           _stat("stuck_reaches"), applies=("obstacles", "dynamic"), since=3),
    Metric("stuck_final_shape", "of those, the ones whose commanded activation's static shape "
           "overlaps an obstacle (final-shape blocked; the rest are path-only) (count)", False,
           _stat("stuck_final_shape"), applies=("obstacles", "dynamic"), since=3),
)
METRICS: tuple[Metric, ...] = tuple(m for m in METRICS_DECLARED
                                    if not (m.applies or m.optional or m.derived))
#: Metrics computed from the records for the tables and leaderboards (:attr:`Metric.derived`).
DERIVED_METRIC_NAMES: tuple[str, ...] = tuple(m.name for m in METRICS_DECLARED if m.derived)
#: Metrics every record of an obstacle env holds (docs/model.md 6); a record holds all or none.
OBSTACLE_METRICS: tuple[Metric, ...] = tuple(m for m in METRICS_DECLARED
                                             if m.applies == ("obstacles",) and not m.optional)
METRIC_NAMES: tuple[str, ...] = tuple(m.name for m in METRICS)
OBSTACLE_METRIC_NAMES: tuple[str, ...] = tuple(m.name for m in OBSTACLE_METRICS)
#: Metrics of a later revision of the records than the first (:attr:`Metric.since`; the
#: divergences of the dynamic envs and the stuck reaches of the obstacle envs among them):
#: optional, each on its own.
OPTIONAL_METRICS: tuple[Metric, ...] = tuple(m for m in METRICS_DECLARED
                                             if m.optional and not m.derived)
OPTIONAL_METRIC_NAMES: tuple[str, ...] = tuple(m.name for m in OPTIONAL_METRICS)
METRIC_BY_NAME: dict[str, Metric] = {m.name: m for m in METRICS_DECLARED}
KEY_COLUMNS: tuple[str, ...] = ("env_id", "policy", "train_seed", "episode_seed")
LONG_COLUMNS: tuple[str, ...] = (*KEY_COLUMNS, "metric", "value")
RECORD_KEYS: tuple[str, ...] = (*KEY_COLUMNS, *METRIC_NAMES)


def shown_in(view: str) -> tuple[str, ...]:
    """The metrics of ``view`` (one of :data:`VIEWS`), in their declared positions."""
    if view not in VIEWS:
        raise ValueError(f"view {view!r} is not one of {VIEWS}")
    shown = [m for m in METRICS_DECLARED if view in m.shown]
    return tuple(m.name for m in sorted(shown, key=lambda m: m.shown[view]))


def record_metrics(counts: Mapping[str, float], n_food: int, gamma: float, wall_time_s: float,
                   met: Iterable[str] = ()) -> dict[str, float | int]:
    """The metrics a record of an env that meets the conditions ``met``
    (:func:`octobench.tasks.conditions`) holds, in declared order, from one episode's stats
    ``counts`` (name -> value, as ``StepOutput.episode``'s row; each taken as its declared type)
    and the scenario's constants; ValueError naming an invalid value."""
    met = tuple(met)
    return _formulas(counts, n_food, gamma, wall_time_s,
                     [m for m in METRICS_DECLARED if m.applies_to(met)])


def _formulas(counts: Mapping[str, float], n_food: int, gamma: float, wall_time_s: float,
              metrics: Iterable[Metric]) -> dict[str, float | int]:
    """The ``metrics``' values of one episode; ValueError naming an invalid value."""
    if n_food <= 0:
        raise ValueError(f"n_food must be > 0, got {n_food}")
    values = {name: stat(name).kind(value) for name, value in counts.items()}
    food = values["food_collected"]
    if not 0 <= food <= n_food:
        raise ValueError(f"food_collected must be in [0, n_food={n_food}], got {food}")
    for name, value in (*((k, values[k]) for k in ("muscle_energy", "steps", "crawl_steps")),
                        ("wall_time_s", wall_time_s)):
        if not value >= 0:
            raise ValueError(f"{name} must be >= 0, got {value}")
    episode = EpisodeStats(values, float(wall_time_s), int(n_food), float(gamma))
    return {m.name: m.formula(episode) for m in metrics}


def episode_metrics(
    food_collected: int,
    n_food: int,
    muscle_energy: float,
    steps: int,
    crawl_steps: int,
    ret: float,
    gamma: float,
    wall_time_s: float,
    obstacle_encounters: int | None = None,
    encounters_overcome: int | None = None,
    **optional_counts: int,
) -> dict[str, float | int]:
    """:func:`record_metrics` with the stats as arguments: keyed by `METRIC_NAMES`, by
    `OBSTACLE_METRIC_NAMES` too when the obstacle counts are given (obstacle envs), and by the
    `OPTIONAL_METRIC_NAMES` given in ``optional_counts``.

    Args:
        food_collected: items collected, 0 <= food_collected <= n_food.
        n_food: items in the scenario, > 0.
        muscle_energy: muscle energy spent, >= 0.
        steps: decision steps, >= 0.
        crawl_steps: decision steps spent crawling, >= 0.
        ret: episode return.
        gamma: energy value of one food item (the reward's gamma).
        wall_time_s: wall-clock seconds, >= 0.
        obstacle_encounters, encounters_overcome: the obstacle counts, both or neither.
        optional_counts: counts of :data:`OPTIONAL_METRIC_NAMES`, by name (e.g.
            ``diverged_reaches``, in obstacle envs ``stuck_reaches``); those given are returned.
    """
    obstacles = (obstacle_encounters, encounters_overcome)
    if (obstacles[0] is None) != (obstacles[1] is None):
        raise ValueError("obstacle_encounters and encounters_overcome go together: give both or neither")
    unknown = sorted(set(optional_counts) - set(OPTIONAL_METRIC_NAMES))
    if unknown:
        raise TypeError(f"episode_metrics got unknown counts {unknown}; optional counts are "
                        f"{list(OPTIONAL_METRIC_NAMES)}")
    counts = {"return": ret, "food_collected": food_collected, "muscle_energy": muscle_energy,
              "crawl_steps": crawl_steps, "steps": steps}
    if obstacles[0] is not None:
        counts.update(obstacle_encounters=obstacles[0], encounters_overcome=obstacles[1])
    counts.update(optional_counts)
    given = {*METRIC_NAMES, *(OBSTACLE_METRIC_NAMES if obstacles[0] is not None else ()),
             *optional_counts}
    return _formulas(counts, n_food, gamma, wall_time_s,
                     [m for m in METRICS_DECLARED if m.name in given])


def validate_record(record: Mapping[str, Any]) -> dict[str, Any]:
    """A checked copy of an episode record with plain Python types; raises naming the bad key."""
    missing = [k for k in RECORD_KEYS if k not in record]
    if missing:
        raise KeyError(f"episode record lacks {missing} (has {sorted(record)})")
    unknown = sorted(set(record) - set(RECORD_KEYS) - set(OBSTACLE_METRIC_NAMES)
                     - set(OPTIONAL_METRIC_NAMES))
    if unknown:
        raise KeyError(f"episode record has unknown keys {unknown}; allowed: {list(RECORD_KEYS)}, "
                       f"in obstacle envs {list(OBSTACLE_METRIC_NAMES)} and, optional, "
                       f"{list(OPTIONAL_METRIC_NAMES)}")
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
    for key in (*METRIC_NAMES, *optional, *(k for k in OPTIONAL_METRIC_NAMES if k in record)):
        try:
            out[key] = float(record[key])
        except (TypeError, ValueError) as err:
            raise TypeError(f"episode record metric {key} must be a number, got {record[key]!r}") from err
    return out


def _metric_order(column: pd.Series) -> pd.Series:
    """Sort key: metrics in `METRICS` order, any other column unchanged."""
    if column.name != "metric":
        return column
    order = {name: i for i, name in enumerate((*METRIC_NAMES, *OBSTACLE_METRIC_NAMES,
                                               *OPTIONAL_METRIC_NAMES, *DERIVED_METRIC_NAMES))}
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
    optional = [k for k in (*OBSTACLE_METRIC_NAMES, *OPTIONAL_METRIC_NAMES)
                if any(k in r for r in rows)]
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
