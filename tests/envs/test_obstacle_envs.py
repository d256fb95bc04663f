"""The obstacle ids (docs/model.md 6) as environments: same food as without obstacles, contact in the infos,
the reflex getting greedy past an obstacle that stops it without, determinism over a whole
episode. (The PettingZoo API tests cover these ids through the registry.)"""

from __future__ import annotations

import copy

import numpy as np
import pytest

import octobench.envs
from baselines.greedy import GreedyPolicy
from octobench.bench.core.baselines import act_on_dict
from octobench.envs import EnvInfo, make
from octobench.envs.parallel import NO_CONTACT_S
from tests.envs import assert_dicts_equal

PLAIN, REFLEX = "octobench/forage-4arm-obstacles-v0", "octobench/forage-4arm-obstacles-reflex-v0"
#: Greedy on this seed touches an obstacle from step 90 on: stuck without the reflex (27 food,
#: 46 arm-steps in contact), past it with the reflex (all 40 food).
SEED = 1
CONTACT_KEYS = {"contact", "contact_s", "contact_force", "reflex", "encounters", "overcome",
                "stuck", "stuck_final_shape"}


def _episode(env_id: str, seed: int = SEED) -> tuple[list, dict]:
    env = make(env_id)
    policy = GreedyPolicy(EnvInfo.of(env_id))
    obs, _ = env.reset(seed=seed)
    record, totals = [], {"food": 0, "contact": 0, "reflex": 0}
    while env.agents:
        obs, rewards, terms, truncs, infos = env.step(act_on_dict(policy, obs, env.agents))
        record += [{a: o.copy() for a, o in obs.items()}, rewards, infos]
        for info in infos.values():
            totals["food"] += info["collected"]
            totals["contact"] += info["contact"]
            totals["reflex"] += info["reflex"]
    totals["last_info"] = infos["arm_0"]
    return record, totals


@pytest.fixture(scope="module")
def runs() -> dict:
    return {"plain": _episode(PLAIN), "reflex": _episode(REFLEX), "reflex_again": _episode(REFLEX)}


def test_same_seed_same_food_with_and_without_obstacles():
    with_obstacles, without = make(PLAIN), make("octobench/forage-4arm-dynamic-v0")
    with_obstacles.reset(seed=5)
    without.reset(seed=5)
    np.testing.assert_array_equal(with_obstacles.batch.task.food, without.batch.task.food)
    assert with_obstacles.batch.task.obstacles.centre.shape == (1, 8, 3)


def test_the_reflex_gets_greedy_past_the_obstacle_that_stops_it(runs):
    plain, reflex = runs["plain"][1], runs["reflex"][1]
    assert plain["contact"] > 10 and plain["reflex"] == 0
    assert reflex["reflex"] >= 1
    assert plain["food"] < 40 == reflex["food"]
    assert plain["last_info"]["episode_obstacle_encounters"] >= plain["contact"]
    assert reflex["last_info"]["episode_encounters_overcome"] >= 1


def test_greedy_stuck_on_one_item_is_one_stuck_reach(runs):
    """Greedy at seed 1 without the reflex tries the same item from the same head 46 times (its
    opposite crawls cancel): 46 encounters, one distinct stuck reach, reported once."""
    plain = runs["plain"]
    last = plain[1]["last_info"]
    assert last["episode_obstacle_encounters"] == 46 and last["episode_encounters_overcome"] == 0
    assert last["episode_stuck_reaches"] == 1 == last["episode_stuck_final_shape"]
    infos = [item for item in plain[0] if isinstance(item, dict) and "arm_0" in item
             and isinstance(item["arm_0"], dict)]
    assert sum(i["stuck"] for step in infos for i in step.values()) == 1
    reflex = runs["reflex"][1]["last_info"]
    assert reflex["episode_stuck_reaches"] <= (reflex["episode_obstacle_encounters"]
                                               - reflex["episode_encounters_overcome"])


def test_contact_infos(runs):
    infos = [item for item in runs["plain"][0] if isinstance(item, dict)
             and "arm_0" in item and isinstance(item["arm_0"], dict)]
    touched = [i for step in infos for i in step.values() if i["contact"]]
    assert touched and all(CONTACT_KEYS <= set(i) for step in infos for i in step.values())
    assert all(0.0 <= i["contact_s"] <= 1.0 and i["contact_force"] > 0 and i["encounters"] >= 1
               for i in touched)
    untouched = [i for step in infos for i in step.values() if not i["contact"]]
    assert all(i["contact_s"] == NO_CONTACT_S == -1.0 and i["contact_force"] == 0.0 for i in untouched)


def test_a_whole_obstacle_episode_is_deterministic(runs):
    first, second = runs["reflex"][0], runs["reflex_again"][0]
    assert len(first) == len(second)
    for a, b in zip(first, second, strict=True):
        assert_dicts_equal(a, b)


def test_a_diverging_arm_fails_its_reach_and_the_episode_goes_on():
    """A sphere put across arm i's resting line (the only arm with food in W at seed 0) makes its
    simulation diverge: the step returns, arm i alone is ``diverged`` and collected nothing, the
    running total and the episode stats count it, and the next step runs."""
    env = make(PLAIN, max_cycles=3)
    env.reset(seed=0)
    task = env.batch.task
    candidates = task.reach_candidates(np.ones((1, 4), bool))
    i = int(candidates.arm[np.argmax(candidates.valid.sum(axis=1))])
    x, z = task.head[0] + 0.5 * env.config.directions[i]
    task.obstacles.shape[0, 0] = 0  # a sphere of radius 0.1 L0 centred 0.1 L0 above the arm
    task.obstacles.centre[0, 0] = [x, 0.1, z]
    task.obstacles.half_size[0, 0] = 0.1
    _, _, _, _, infos = env.step(dict.fromkeys(env.agents, 0))
    assert [infos[a]["diverged"] for a in env.possible_agents] == [k == i for k in range(4)]
    assert infos[f"arm_{i}"]["collected"] == 0
    assert all(info["episode_diverged_reaches"] == 1 for info in infos.values())
    assert env.batch.episode_stats()["diverged_reaches"][0] == 1
    _, _, _, _, infos = env.step(dict.fromkeys(env.agents, 1))  # the episode goes on
    assert not any(info["diverged"] for info in infos.values())
    assert infos["arm_0"]["episode_diverged_reaches"] == 1


def _stuck_scene(batch, rows) -> None:
    """In ``rows`` of an obstacle batch, one item at the reflex demo's target (0.5, 0.5) in
    arm 0's frame and one sphere in arm 0's plane: row 0 the demo's circle (path only), row 1 a
    circle over the static shape of the activation for the target (final-shape blocked); the
    other spheres far above. Without the reflex both arms stay stuck."""
    task, d = batch.task, batch.config.directions[0]
    shape = batch.reacher.static(np.array([[[0.5, 0.5]]]), np.ones((1, 1), bool),
                                 batch.config.capture_radius).centreline[0]
    on_shape = shape[:, 3 * (shape.shape[1] - 1) // 4]
    circles = [(0.8, 0.28, 0.1), (on_shape[0] + 0.03, on_shape[1], 0.05)]
    for row in rows:
        head = task.head[row]
        task.alive[row] = False
        task.alive[row, 0] = True
        task.food[row, 0] = [head[0] + 0.5 * d[0], 0.5, head[1] + 0.5 * d[1]]
        forward, height, radius = circles[row]
        x, z = head + forward * d
        task.obstacles.shape[row] = 0
        task.obstacles.centre[row] = [x, 50.0, z]
        task.obstacles.half_size[row] = 0.01
        task.obstacles.centre[row, 0] = [x, height, z]
        task.obstacles.half_size[row, 0] = radius


def test_a_retried_stuck_reach_counts_once_until_its_row_is_reset():
    """The same item tried again by the same arm from the same head (after crawling away and
    back too, which changes the crawl counts) is one stuck reach; a copy of the batch keeps its
    rows' stuck reaches as its own; a reset of a row clears that row's only."""
    batch = octobench.envs.make_batch(PLAIN, 2)
    batch.reset(seeds=[0, 0])
    _stuck_scene(batch, (0, 1))
    reach = np.zeros((2, 4), np.int64)
    out = batch.step(reach)
    assert out.stuck.tolist() == [[1, 0, 0, 0], [1, 0, 0, 0]]
    assert out.stuck_final_shape.tolist() == [[0, 0, 0, 0], [1, 0, 0, 0]]
    assert out.contact.touched[:, 0, 0].all() and out.contact.final_blocked[:, 0, 0].tolist() \
        == [False, True]
    away, back = np.array([[0, 1, 0, 0]] * 2), np.array([[0, 0, 0, 1]] * 2)  # arms 1, 3 crawl
    head = batch.task.head.copy()
    for actions in (reach, away, back, reach):
        out = batch.step(actions)
        assert not out.stuck.any() and not out.stuck_final_shape.any()
    assert batch.task.crawl_counts.tolist() == [[0, 1, 0, 1]] * 2  # away and back again
    np.testing.assert_allclose(batch.task.head, head, atol=1e-12)
    assert (out.episode["obstacle_encounters"] >= 4).all()
    assert out.episode["stuck_reaches"].tolist() == [1.0, 1.0]
    assert out.episode["stuck_final_shape"].tolist() == [0.0, 1.0]
    twin = copy.deepcopy(batch)
    assert not twin.step(reach).stuck.any()
    batch.reset(indices=[1], seeds=[0])
    _stuck_scene(batch, (1,))
    assert batch.episode_stats()["stuck_reaches"].tolist() == [1.0, 0.0]
    out = batch.step(reach)
    assert out.stuck.tolist() == [[0, 0, 0, 0], [1, 0, 0, 0]]
    assert out.episode["stuck_reaches"].tolist() == [1.0, 1.0]
    assert not twin.step(reach).stuck.any()  # the copy's rows were not reset
