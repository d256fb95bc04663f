"""The infos follow the conventions outside clients rely on (docs/environments.md "Info keys"; the interop
tests drive the real clients): flat, with the same keys and Python types from ``reset()`` and from every
``step()`` (the last step too, by default); with ``episode_dict=True`` Gymnasium's ``episode`` =
{r, l} on the last step only, matching the rewards and steps; the running ``episode_*`` totals
equal the batch's episode statistics at every step; and two runs of a seed return equal infos
(PettingZoo's seed test compares them with ``==``)."""

from __future__ import annotations

import numpy as np
import pytest
from pettingzoo.test import parallel_seed_test

from baselines.greedy import GreedyPolicy
from octobench.bench.core.baselines import act_on_dict
from octobench.envs import EnvInfo, make
from octobench.envs.core import STUCK_STATS
from octobench.envs.parallel import (
    DYNAMIC_SUMMARY_TYPES,
    NO_CONTACT_S,
    OBSTACLE_SUMMARY_TYPES,
    SUMMARY_TYPES,
    OctopusParallelEnv,
)
from octobench.tasks import EPISODE_STATS
from tests.envs import random_actions

STATIC, E2E = "octobench/forage-2arm-v0", "octobench/forage-1arm-e2e-v0"
OBSTACLE = "octobench/forage-4arm-obstacles-v0"
#: The table of docs/environments.md "Info keys", by group.
PER_STEP = {"collected": int, "energy": float, "team_reward": float, "phi": bool, "cancelled": bool}
CONTACT = {"contact": bool, "contact_s": float, "contact_force": float, "reflex": bool,
           "encounters": int, "overcome": int, "stuck": int, "stuck_final_shape": int}
TOTALS = {"episode_return": float, "episode_arm_return": float, "episode_food_collected": int,
          "episode_muscle_energy": float, "episode_crawl_steps": int, "episode_steps": int}
OBSTACLE_TOTALS = {"episode_obstacle_encounters": int, "episode_encounters_overcome": int,
                   "episode_stuck_reaches": int, "episode_stuck_final_shape": int}
#: Dynamic physics (the obstacle envs too).
DYNAMIC = {"diverged": bool}
DYNAMIC_TOTALS = {"episode_diverged_reaches": int}


def signature(info: dict) -> dict[str, type]:
    return {key: type(value) for key, value in info.items()}


def expected_signature(env) -> dict[str, type]:
    if env.config.n_obstacles:
        return {**PER_STEP, **CONTACT, **DYNAMIC, **TOTALS, **OBSTACLE_TOTALS, **DYNAMIC_TOTALS}
    if env.config.physics == "dynamic":
        return {**PER_STEP, **DYNAMIC, **TOTALS, **DYNAMIC_TOTALS}
    return {**PER_STEP, **TOTALS}


def assert_totals_match_the_batch(env, infos: dict) -> None:
    episode, arm_returns = env.batch.episode_stats(), env.batch.task.arm_returns
    for i, agent in enumerate(env.possible_agents):
        info = infos[agent]
        for name in (*EPISODE_STATS, *STUCK_STATS):
            if f"episode_{name}" in info:
                assert info[f"episode_{name}"] == episode[name][0], (agent, name)
        assert info["episode_arm_return"] == arm_returns[0, i]


@pytest.mark.parametrize(("env_id", "max_cycles", "episodes"),
                         [(STATIC, 180, 2), (E2E, 12, 1), (OBSTACLE, 2, 1),
                          ("octobench/forage-1arm-dynamic-v0", 2, 1)])
def test_reset_and_step_infos_have_the_same_keys_and_types(env_id, max_cycles, episodes):
    """Every agent, at reset and at every step of whole episodes, the last one included (the
    default has no ``episode`` dict); the running totals equal the batch's statistics all
    along, 0 at reset."""
    env = make(env_id, max_cycles=max_cycles)
    rng = np.random.default_rng(0)
    for episode in range(episodes):
        _, infos = env.reset(seed=10 + episode)
        expected = expected_signature(env)
        assert set(infos) == set(env.possible_agents)
        for info in infos.values():
            assert signature(info) == expected
            assert not any(info[k] for k in (*PER_STEP, *TOTALS) if k in info)
            if env.config.n_obstacles:
                assert info["contact_s"] == NO_CONTACT_S and not info["contact"]
        assert_totals_match_the_batch(env, infos)
        while env.agents:
            _, _, terminations, truncations, infos = env.step(random_actions(env, rng))
            for info in infos.values():
                assert all(type(v) in (int, float, bool) for v in info.values())
                assert signature(info) == expected
            assert_totals_match_the_batch(env, infos)
        assert all(truncations.values()) or all(terminations.values())


def test_summary_types_cover_the_episode_stats():
    groups = (SUMMARY_TYPES, OBSTACLE_SUMMARY_TYPES, DYNAMIC_SUMMARY_TYPES)
    assert set().union(*groups) == {*EPISODE_STATS, *STUCK_STATS}
    assert sum(map(len, groups)) == len(EPISODE_STATS) + len(STUCK_STATS)


@pytest.mark.parametrize(("env_id", "overrides", "greedy"), [
    ("octobench/forage-1arm-v0", {"n_food": 2}, True),   # terminates: all food collected
    (STATIC, {}, False),                                  # truncates at 180 steps
])
def test_episode_dict_on_the_last_step_only(env_id, overrides, greedy):
    """``r`` is each agent's own return (its rewards summed, as a per-agent learner sees them),
    ``l`` the steps; the arms' r sum to the team return."""
    env = make(env_id, episode_dict=True, **overrides)
    policy = GreedyPolicy(EnvInfo.of(env_id, **overrides)) if greedy else None
    rng = np.random.default_rng(1)
    obs, _ = env.reset(seed=4)
    returns, steps = dict.fromkeys(env.possible_agents, 0.0), 0
    while env.agents:
        actions = act_on_dict(policy, obs, env.agents) if greedy else random_actions(env, rng)
        obs, rewards, terminations, truncations, infos = env.step(actions)
        steps += 1
        for agent, reward in rewards.items():
            returns[agent] += reward
        if env.agents:
            assert not any("episode" in info for info in infos.values())
    assert all(terminations.values()) if greedy else all(truncations.values())
    assert steps < 180 if greedy else steps == 180
    for agent, info in infos.items():
        episode = info["episode"]
        assert set(episode) == {"r", "l"}
        assert type(episode["r"]) is float and type(episode["l"]) is int
        assert episode["r"] == returns[agent] == info["episode_arm_return"]
        assert episode["l"] == steps == info["episode_steps"]
    team = infos[env.possible_agents[0]]["episode_return"]
    assert sum(info["episode"]["r"] for info in infos.values()) == pytest.approx(team, abs=1e-9)
    assert team == pytest.approx(sum(returns.values()), abs=1e-9)


def test_the_flat_infos_are_the_default_and_the_episode_dict_an_option():
    """By default (``make`` and the class; what torchrl takes) the last step's infos have exactly
    the reset's keys; ``episode_dict`` (argument or attribute) adds the dict."""
    env = make(STATIC, max_cycles=4)
    other = OctopusParallelEnv(env.config)
    switched = make(STATIC, max_cycles=4)
    switched.episode_dict = True
    rng = np.random.default_rng(2)
    for e in (env, other, switched):
        _, reset_infos = e.reset(seed=0)
        while e.agents:
            _, _, _, _, infos = e.step(random_actions(e, rng))
        flat = {a: {k: v for k, v in i.items() if k != "episode"} for a, i in infos.items()}
        assert {a: signature(i) for a, i in flat.items()} == \
            {a: signature(i) for a, i in reset_infos.items()}
        assert all(("episode" in i) == (e is switched) for i in infos.values())
        assert infos["arm_0"]["episode_steps"] == 4
    assert not env.episode_dict and not other.episode_dict
    with pytest.raises(TypeError, match="episode_dict"):
        OctopusParallelEnv(env.config, episode_dict="no")


def test_pettingzoo_seed_test_passes_on_an_obstacle_id():
    """Equal infos from reset on, contact or not (a NaN "no contact" would fail it at reset; the
    static ids run it in test_registration)."""
    parallel_seed_test(lambda: make(OBSTACLE, max_cycles=1), num_cycles=2)
