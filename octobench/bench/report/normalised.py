"""Oracle-normalised scores (docs/protocol.md 8.1): ``food_vs_oracle_pct`` and ``net_energy_normalised``.

Both are computed from a run's records and the shipped oracle references
(:mod:`octobench.studies.oracle_build`), never stored in the records, so that any run, old or new, gains
them when a table or leaderboard is made:

- ``food_vs_oracle_pct`` = 100 x food collected / the episode's oracle food bound (per episode);
- ``net_energy_normalised`` = (net energy - R) / (O - R), with R the random baseline's and O the
  executed oracle's mean net energy over the reference's episodes (per id, as rliable normalises
  by per-task reference scores). Random is 0 and the oracle 1; a policy may exceed 1 where the
  oracle is a best-known planner and where the oracle does not minimise energy.

**Decision (which reference).** An id uses the reference of its food layout: the id with a
shipped table whose config draws the same food and scores it the same way (:data:`FOOD_FIELDS`).
The dynamic and obstacle ids thus use their static id's of the same release (the food sampler
and seeds are the same; obstacles are drawn after the food): their bound ignores obstacles and is
still an upper bound on food, and their net-energy scale is the obstacle-free, static one.
Episode seeds outside a table get no normalised values. The end-to-end id, which queries no
NN-ES, uses the current release's 1-arm reference (its config keeps the default weights).
"""

from __future__ import annotations

import functools
import importlib.resources
from pathlib import Path

import numpy as np
import pandas as pd

import octobench.envs
from octobench.bench.core.metrics import DERIVED_METRIC_NAMES, KEY_COLUMNS, LONG_COLUMNS, sort_long

#: The config fields that decide an episode's food and how it is scored: the NN-ES weights too,
#: whose reach energy the executed oracle spends (each release's ids have their own tables).
FOOD_FIELDS = ("arm_directions_deg", "n_food", "food_layout", "band_length", "arena", "start",
               "max_steps", "gamma", "crawl_energy", "capture_radius", "plane_tolerance", "arm",
               "nnes_weights")
NORMALISED_METRICS = DERIVED_METRIC_NAMES
#: The columns of a shipped reference (``octobench oracle build``, :mod:`octobench.studies.oracle_build`).
REFERENCE_COLUMNS = ("env_id", "episode_seed", "method", "exact", "food_bound", "coverable",
                     "oracle_food", "oracle_net_energy", "random_net_energy")


def reference_path(env_id: str) -> Path:
    """Where the shipped reference table of ``env_id`` lives (it may not exist)."""
    root = importlib.resources.files("octobench") / "data" / "oracle"
    return Path(str(root / f"{env_id.replace('/', '__')}.csv"))


def _food_key(env_id: str) -> tuple:
    config = octobench.envs.spec(env_id).config()
    return tuple(getattr(config, name) for name in FOOD_FIELDS)


@functools.lru_cache(maxsize=64)
def _table(path: Path) -> pd.DataFrame:
    frame = pd.read_csv(path)
    missing = [c for c in REFERENCE_COLUMNS if c not in frame.columns]
    if missing:
        raise ValueError(f"{path}: the oracle reference lacks columns {missing}; rebuild it with "
                         "`octobench oracle build --envs ID`")
    return frame


def reference_id(env_id: str) -> str | None:
    """The id whose oracle reference ``env_id`` uses (module docstring), or None."""
    key = _food_key(env_id)
    for candidate in sorted(octobench.envs.REGISTRY):
        if reference_path(candidate).is_file() and _food_key(candidate) == key:
            return candidate
    return None


def reference(env_id: str) -> pd.DataFrame | None:
    """The reference table ``env_id`` uses, or None."""
    ref = reference_id(env_id)
    return None if ref is None else _table(reference_path(ref))


def add_normalised(df: pd.DataFrame) -> pd.DataFrame:
    """The long-format results ``df`` with the rows of :data:`NORMALISED_METRICS` added for every
    episode whose id has a reference (module docstring); other rows unchanged."""
    missing = [c for c in LONG_COLUMNS if c not in df.columns]
    if missing:
        raise KeyError(f"long-format table lacks columns {missing}")
    df = df[~df["metric"].isin(NORMALISED_METRICS)]
    added = []
    for env_id in sorted(df["env_id"].unique()):
        table = reference(str(env_id))
        if table is None:
            continue
        rows = df[(df["env_id"] == env_id) & df["metric"].isin(["food_collected", "net_energy"])]
        wide = rows.pivot(index=list(KEY_COLUMNS), columns="metric", values="value").reset_index()
        if not {"food_collected", "net_energy"} <= set(wide.columns):
            continue
        ref = table.set_index("episode_seed")
        bound = ref["food_bound"].reindex(wide["episode_seed"]).to_numpy(dtype=float)
        low, high = ref["random_net_energy"].mean(), ref["oracle_net_energy"].mean()
        with np.errstate(divide="ignore", invalid="ignore"):
            food_pct = np.where(bound > 0, 100.0 * wide["food_collected"].to_numpy() / bound, np.nan)
        scores = {"food_vs_oracle_pct": food_pct,
                  "net_energy_normalised": (wide["net_energy"].to_numpy() - low) / (high - low)}
        keep = np.isfinite(bound)
        for metric, values in scores.items():
            part = wide.loc[keep, list(KEY_COLUMNS)].copy()
            part["metric"] = metric
            part["value"] = values[keep]
            added.append(part)
    if not added:
        return df.reset_index(drop=True)
    return sort_long(pd.concat([df, *added], ignore_index=True)[list(LONG_COLUMNS)])


def normalisation_note(env_ids: list[str]) -> str:
    """Which reference each id uses, for the tables and leaderboards."""
    parts = []
    for env_id in env_ids:
        table = reference(env_id)
        if table is None:
            parts.append(f"{env_id}: no oracle reference")
            continue
        ref = table["env_id"].iloc[0]
        method = "exact DP" if table["method"].iloc[0] == "dp" else "best-known tour planner"
        parts.append(f"{env_id}: oracle of {ref} ({method}, exact on {int(table['exact'].sum())}/"
                     f"{len(table)} episodes; random net energy {table['random_net_energy'].mean():.2f}, "
                     f"oracle {table['oracle_net_energy'].mean():.2f})")
    return "; ".join(parts)
