"""Tests of octobench.bench's results layer; `synthetic_records` builds episode records with numpy."""

from __future__ import annotations

from typing import Any

import numpy as np

from octobench.bench.core.metrics import episode_metrics

N_FOOD = 10
GAMMA = 5.0


def synthetic_records(
    env_ids: tuple[str, ...] = ("octobench/forage-1arm-v0",),
    policies: dict[str, tuple[int, ...]] | None = None,
    episodes: int = 20,
    seed: int = 0,
) -> list[dict[str, Any]]:
    """Episode records for each env, policy (-> its training seeds) and episode seed 0..episodes-1.

    Policies get different skill levels so their summaries differ; some episodes collect nothing
    (NaN steps_per_food).
    """
    policies = policies if policies is not None else {"random": (-1,), "greedy": (-1,), "ppo": (0, 1, 2)}
    rng = np.random.default_rng(seed)
    records = []
    for env_id in env_ids:
        for skill, (policy, train_seeds) in enumerate(policies.items()):
            for train_seed in train_seeds:
                for episode_seed in range(episodes):
                    food = int(rng.binomial(N_FOOD, min(0.2 + 0.25 * skill, 0.95)))
                    steps = int(rng.integers(50, 200))
                    metrics = episode_metrics(
                        food_collected=food, n_food=N_FOOD, muscle_energy=float(rng.uniform(1.0, 20.0)),
                        steps=steps, crawl_steps=int(rng.integers(0, steps)), ret=float(rng.normal()),
                        gamma=GAMMA, wall_time_s=float(rng.uniform(0.1, 1.0)),
                    )
                    records.append({"env_id": env_id, "policy": policy, "train_seed": train_seed,
                                    "episode_seed": episode_seed, **metrics})
    return records
