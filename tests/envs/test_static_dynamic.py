"""Static and dynamic physics agree on the food greedy collects (docs/protocol.md 5.6: the static map is the
settled shape of the simulated arm, so a reach judged statically should also succeed when run).

Greedy's actions depend on the state, so two comparisons:
- replay: the static run's action sequence, step for step, in the dynamic env (same decisions;
  only the physics of each reach differs);
- closed loop: greedy in both envs (decisions follow each env's own outcomes).

MEASURED_* below hold what this file's rollouts gave (4-arm scenario, seeds as listed); the
margins are chosen from them.
"""

from __future__ import annotations

import numpy as np
import pytest

from baselines.greedy import GreedyPolicy
from octobench.envs import EnvInfo, make_batch

STATIC_ID = "octobench/forage-4arm-v0"
DYNAMIC_ID = "octobench/forage-4arm-dynamic-v0"

#: Short check (default suite): seeds 0, 1 for 40 steps: static 17 + 13 = 30 items, replay
#: 17 + 13 = 30, closed loop 17 + 13 = 30 (5 s on 2 idle cores, up to 30 s when they are busy).
MEASURED_SHORT = {"static": 30, "replay": 30, "closed_loop": 30}
#: Long check (slow): seeds 0-7, full episodes: static 40 of 40 items in every episode (320, all
#: terminated within 152 steps), replay 320, closed loop 320. The whole check takes 20 s on 2
#: idle cores but 3-4 min when other jobs share them (the static run alone: 0.4 s), hence slow.
MEASURED_LONG = {"static": 320, "replay": 320, "closed_loop": 320}
#: Dynamic physics must collect at least this fraction of what static collects in total.
MARGIN = 0.9


def rollout(env_id: str, seeds: list[int], max_steps: int,
            replay: list[np.ndarray] | None = None) -> tuple[np.ndarray, list[np.ndarray]]:
    """(food collected per episode, actions per step) of greedy, or of ``replay``'s actions.
    Rows that finished reach all (a no-op without food) until every row has finished."""
    batch = make_batch(env_id, len(seeds))
    batch.reset(seeds=seeds)
    policy = GreedyPolicy(EnvInfo.of(STATIC_ID))
    ended = np.zeros(len(seeds), dtype=bool)
    food = np.zeros(len(seeds))
    actions_taken = []
    steps = len(replay) if replay is not None else max_steps
    for k in range(steps):
        if ended.all():
            break
        actions = replay[k] if replay is not None else policy.act(batch.observations())
        actions = np.where(ended[:, None], 0, actions)
        actions_taken.append(actions)
        out = batch.step(actions)
        food += out.collected.sum(axis=1) * ~ended
        ended |= out.terminated | out.truncated
    return food, actions_taken


def compare(seeds: list[int], max_steps: int) -> dict[str, np.ndarray]:
    static, actions = rollout(STATIC_ID, seeds, max_steps)
    replay, _ = rollout(DYNAMIC_ID, seeds, max_steps, replay=actions)
    closed, _ = rollout(DYNAMIC_ID, seeds, max_steps)
    return {"static": static, "replay": replay, "closed_loop": closed}


def check(result: dict[str, np.ndarray], measured: dict[str, int]) -> None:
    static = result["static"].sum()
    assert static > 0
    for mode in ("replay", "closed_loop"):
        assert result[mode].sum() >= MARGIN * static, (mode, result, measured)
        # Dynamic physics never finds food the static map misses by much either.
        assert result[mode].sum() <= static / MARGIN, (mode, result, measured)


def test_static_and_dynamic_agree_briefly():
    check(compare([0, 1], max_steps=40), MEASURED_SHORT)


@pytest.mark.slow
def test_static_and_dynamic_agree_over_full_episodes():
    result = compare(list(range(8)), max_steps=180)
    check(result, MEASURED_LONG)
    # Per episode as well: no episode loses more than a tenth of its food.
    for mode in ("replay", "closed_loop"):
        assert (result[mode] >= MARGIN * result["static"]).all(), (mode, result)
