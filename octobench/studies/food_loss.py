"""``octobench reflex losses``: where the food goes among obstacles (docs/model.md 6), measured
by taking the obstacles' effects away one at a time.

An obstacle costs food in three ways: a crawl into its footprint is cancelled (where
``footprints_block_crawls``), the items behind it are hidden from the observation
(``obstacles_hide_food``), and an arm gets stuck on it (contact; the reflex's target). Each unit
(a policy, one training seed) is evaluated on the same episode seeds under :data:`ABLATIONS`,
``make_batch`` overrides of the obstacle id, and the food it loses to each effect is the food
that taking that effect away gives back:

- ``blocked_crawls`` = food(crawls not blocked) - food(obstacles);
- ``hidden_food`` = food(food not hidden) - food(obstacles);
- ``contact`` = food(no obstacles) - food(neither): what is left when the obstacles neither
  block nor hide, the loss to stuck reaches (and to reaches they change on the way);
- ``interaction`` = the total loss minus those three (the effects overlap: a blocked crawl
  may also keep an arm away from an item it would have got stuck on).

All are means over episodes of food collected, % points. **Decision: per unit, not per policy**:
the trained baselines are their training seed 0 (the shipped checkpoint), which keeps the cost
at 5 evaluations of 100 episodes per row.
"""

from __future__ import annotations

import time

import numpy as np
import pandas as pd

import octobench.envs
from octobench.bench.core.runner import eval_unit, evaluate_detailed
from octobench.provenance import git_info

#: Name -> ``make_batch`` overrides of the obstacle id, in the order they are run.
ABLATIONS: dict[str, dict[str, object]] = {
    "no obstacles": {"n_obstacles": 0},
    "obstacles": {},
    "crawls not blocked": {"footprints_block_crawls": False},
    "food not hidden": {"obstacles_hide_food": False},
    "neither": {"footprints_block_crawls": False, "obstacles_hide_food": False},
}
#: The losses (% points of food) in the order of the table.
LOSSES = ("total", "blocked_crawls", "hidden_food", "contact", "interaction")


def food_losses(env_id: str, policies: list[str], episodes: int = 100, batch_size: int = 100,
                progress: bool = True, overrides: dict | None = None) -> pd.DataFrame:
    """One row per policy: food collected (mean %) under each ablation, the losses of the
    module docstring, its wall time and the commit that measured it, for ``env_id`` (an obstacle
    id) on episode seeds 0..episodes-1; ``overrides`` (``make_batch``'s) apply under every
    ablation (tests shorten episodes)."""
    if not octobench.envs.spec(env_id).config().n_obstacles:
        raise ValueError(f"env_id = {env_id!r} is invalid: expected an obstacle id "
                         f"(n_obstacles > 0)")
    config = octobench.envs.spec(env_id).config()
    git = git_info()
    commit = f"{git['commit']}{'-dirty' if git['dirty'] else ''}"
    seeds = list(range(episodes))
    rows = []
    for policy in policies:
        unit = eval_unit(policy, env_id, seed=0)
        start = time.perf_counter()
        food: dict[str, float] = {}
        runs: dict[tuple, float] = {}  # an ablation the id already has (v1 crawls) is not rerun
        for name, ablation in ABLATIONS.items():
            changes = tuple(sorted((k, v) for k, v in ablation.items() if getattr(config, k) != v))
            if changes not in runs:
                records, _ = evaluate_detailed(unit, seeds, batch_size,
                                               {**(overrides or {}), **dict(changes)})
                runs[changes] = float(np.mean([r["food_collected_pct"] for r in records]))
            food[name] = runs[changes]
            if progress:
                print(f"{policy} on {env_id}, {name}: {food[name]:.2f}% food", flush=True)
        total = food["no obstacles"] - food["obstacles"]
        losses = {"total": total,
                  "blocked_crawls": food["crawls not blocked"] - food["obstacles"],
                  "hidden_food": food["food not hidden"] - food["obstacles"],
                  "contact": food["no obstacles"] - food["neither"]}
        losses["interaction"] = total - sum(losses[k] for k in LOSSES[1:4])
        rows.append({"env_id": env_id, "policy": policy,
                     "train_seed": unit.train_seed, "episodes": episodes,
                     **{f"food_{k.replace(' ', '_')}": round(v, 2) for k, v in food.items()},
                     **{f"loss_{k}": round(v, 2) for k, v in losses.items()},
                     "wall_s": round(time.perf_counter() - start, 1), "commit": commit})
    return pd.DataFrame(rows)
