"""The oracle references of a food layout (docs/protocol.md 8.1): ``octobench oracle build``.

For each evaluation episode of a reference id (a static hierarchical id), the oracle plan of
:mod:`octobench.tasks.oracle` gives the episode's food bound, and the plan is then *executed* in
the env itself (NN-ES + static map), which gives the food and net energy an all-knowing planner
achieves. The registered ``random`` baseline on the same episodes gives the other end of the
net-energy scale. The table is shipped as ``octobench/data/oracle/<id>.csv`` (columns
:data:`REFERENCE_COLUMNS`); :mod:`octobench.bench.report.normalised` reads it.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
from tqdm import tqdm

import octobench.envs
from octobench.bench.core.runner import evaluate_policy
from octobench.bench.report.normalised import REFERENCE_COLUMNS, reference_path
from octobench.files import atomic_write_text
from octobench.tasks import net_energy
from octobench.tasks.oracle import OBJECTIVES, OraclePlan, plan

#: The protocol's evaluation episodes (``octobench bench``'s default seeds 0-99).
EPISODES = 100


def execute(env_id: str, seeds: list[int], plans: list[OraclePlan]) -> tuple[np.ndarray, np.ndarray]:
    """(food collected, net energy) per episode of the plans' actions run in the env itself
    (idle reaches after a plan's end: they cost nothing when nothing is in W)."""
    batch = octobench.envs.make_batch(env_id, len(seeds))
    batch.reset(seeds=list(seeds))
    cfg = batch.config
    done = np.zeros(len(seeds), dtype=bool)
    food, energy = np.zeros(len(seeds)), np.zeros(len(seeds))
    for step in range(cfg.max_steps):
        actions = np.zeros((len(seeds), cfg.n_arms), dtype=np.int64)
        for k, p in enumerate(plans):
            if step < len(p.actions) and not done[k]:
                actions[k] = p.actions[step]
        out = batch.step(actions)
        newly = (out.terminated | out.truncated) & ~done
        food[newly] = out.episode["food_collected"][newly]
        energy[newly] = out.episode["muscle_energy"][newly]
        done |= newly
        if done.all():
            break
    return food.astype(int), net_energy(food, energy, cfg.gamma)


def oracle_episodes(env_id: str, seeds: list[int], progress: bool = False) -> pd.DataFrame:
    """The oracle's plans and their execution on each episode seed: columns ``episode_seed``,
    ``method``, ``exact``, ``food_bound``, ``coverable``, ``oracle_food`` (the food plan's),
    ``oracle_net_energy`` (the better of the food and the net-energy plans')."""
    spec = octobench.envs.spec(env_id)
    if spec.control != "hierarchical" or spec.config().physics != "static" or spec.config().n_obstacles:
        raise ValueError(f"env_id {env_id!r} is invalid for the oracle: expected a static "
                         "hierarchical id without obstacles (the references of the other ids are "
                         "their food layout's)")
    batch = octobench.envs.make_batch(env_id, len(seeds))
    batch.reset(seeds=list(seeds))
    cfg, food_items, workspace = batch.config, batch.task.food, batch.task.workspace
    plans = {objective: [plan(cfg, food_items[k], workspace, objective)
                         for k in tqdm(range(len(seeds)), desc=f"oracle {objective} {env_id}",
                                       disable=None if progress else True)]
             for objective in OBJECTIVES}
    food, net = execute(env_id, seeds, plans["food"])
    _, net_of_energy_plan = execute(env_id, seeds, plans["net_energy"])
    plans = plans["food"]
    return pd.DataFrame({
        "episode_seed": [int(s) for s in seeds], "method": [p.method for p in plans],
        "exact": [bool(p.exact) for p in plans], "food_bound": [p.food for p in plans],
        "coverable": [p.coverable for p in plans], "oracle_food": food,
        "oracle_net_energy": np.maximum(net, net_of_energy_plan)})


def build_reference(env_id: str, episodes: int = EPISODES, progress: bool = True) -> pd.DataFrame:
    """The reference table of ``env_id`` over episode seeds 0..episodes-1 (module docstring)."""
    frame = oracle_episodes(env_id, list(range(episodes)), progress)
    random = pd.DataFrame(evaluate_policy("random", env_id, episodes))
    frame["random_net_energy"] = random.set_index("episode_seed")["net_energy"].reindex(
        frame["episode_seed"]).to_numpy()
    frame.insert(0, "env_id", env_id)
    return frame[list(REFERENCE_COLUMNS)]


def write_reference(env_id: str, episodes: int = EPISODES, path: Path | None = None) -> str:
    """Build and write (atomically) the reference table; returns a summary."""
    frame = build_reference(env_id, episodes)
    target = path or reference_path(env_id)
    target.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_text(target, frame.to_csv(index=False))
    return reference_summary(frame) + f"\nwrote {target}"


def reference_summary(frame: pd.DataFrame) -> str:
    """One line per id: the method, how many episodes are exact, and the means."""
    lines = []
    for env_id, rows in frame.groupby("env_id", sort=True):
        lines.append(
            f"{env_id}: {rows['method'].iloc[0]}, exact on {int(rows['exact'].sum())} of "
            f"{len(rows)} episodes; food bound {rows['food_bound'].mean():.2f} items "
            f"(coverable {rows['coverable'].mean():.2f}); executed oracle food "
            f"{rows['oracle_food'].mean():.2f}, net energy {rows['oracle_net_energy'].mean():.2f}; "
            f"random net energy {rows['random_net_energy'].mean():.2f}")
    return "\n".join(lines)
