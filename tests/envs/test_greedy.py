"""The greedy baseline (docs/protocol.md 7) collects food on every static scenario, batched and through
PettingZoo's dict interface alike.

Measured (20 episodes, seeds 0-19, static physics, greedy as in baselines/greedy.py):
- 1 arm: 100% of the food (all 20 items in 20/20 episodes, terminated after 33-42 steps);
- 2 arms: ~48% (mean 9.65, 6-13 of 20 items; all 20 episodes truncated at 180 steps: the paper's
  rule crawls every arm without reachable food, and the arena stops the head);
- 4 arms: 100% (all 40 items in 20/20 episodes, terminated after 105-152 steps; at most one arm
  crawls per step, towards the nearest item).
"""

from __future__ import annotations

import numpy as np
import pytest

from baselines.greedy import GreedyPolicy
from octobench.bench.core.baselines import act_on_dict
from octobench.envs import EnvInfo, make, make_batch

SEEDS = list(range(20))
STATIC_HIERARCHICAL = ["octobench/forage-1arm-v0", "octobench/forage-2arm-v0",
                       "octobench/forage-4arm-v0"]


def greedy_food(env_id: str, seeds: list[int]) -> tuple[np.ndarray, np.ndarray]:
    """(food collected, steps) per episode of a batched greedy rollout."""
    batch = make_batch(env_id, len(seeds))
    batch.reset(seeds=seeds)
    policy = GreedyPolicy(EnvInfo.of(env_id))
    ended = np.zeros(len(seeds), dtype=bool)
    food = np.zeros(len(seeds))
    steps = np.zeros(len(seeds), dtype=int)
    while not ended.all():
        out = batch.step(policy.act(batch.observations()))
        food += out.collected.sum(axis=1) * ~ended
        steps += ~ended
        ended |= out.terminated | out.truncated
    assert np.array_equal(food, batch.task.episode["food_collected"])
    return food, steps


@pytest.mark.parametrize("env_id", STATIC_HIERARCHICAL)
def test_greedy_collects_food_on_every_static_scenario(env_id):
    food, steps = greedy_food(env_id, SEEDS)
    n_food = EnvInfo.of(env_id).config.n_food
    assert food.mean() > 0
    assert (food > 0).all()
    assert (food <= n_food).all()
    assert (steps <= 180).all()


def test_greedy_clears_the_1arm_band_in_most_episodes():
    food, steps = greedy_food("octobench/forage-1arm-v0", SEEDS)
    assert (food == 20).sum() >= 15  # measured 20 / 20
    assert (steps[food == 20] < 180).all()  # those episodes terminated


def test_greedy_through_pettingzoo_matches_the_batch():
    env_id = "octobench/forage-4arm-v0"
    policy = GreedyPolicy(EnvInfo.of(env_id))
    food, _ = greedy_food(env_id, [5])
    env = make(env_id)
    obs, _ = env.reset(seed=5)
    total = 0
    while env.agents:
        obs, rewards, terminations, truncations, infos = env.step(act_on_dict(policy, obs, env.agents))
        total += sum(info["collected"] for info in infos.values())
    assert total == food[0]
    assert infos["arm_0"]["episode_food_collected"] == food[0]
