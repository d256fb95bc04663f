"""Every registered id passes PettingZoo's own API checks and keeps its spaces honest.

Parametrised over ``sorted(REGISTRY)``, so a newly registered id is covered without editing this
file. Dynamic-physics ids run fewer cycles (each reach runs in the simulator).
"""

from __future__ import annotations

import gc
import types
import warnings
import weakref

import numpy as np
import pettingzoo
import pytest
from gymnasium import spaces
from pettingzoo.test import api_test, max_cycles_test, parallel_api_test, state_test
from pettingzoo.utils import parallel_to_aec

from octobench.envs import REGISTRY, OctopusParallelEnv, make
from tests.envs import random_actions

ENV_IDS = sorted(REGISTRY)


def is_dynamic(env_id: str) -> bool:
    return REGISTRY[env_id].config().physics == "dynamic"


def cycles(env_id: str) -> int:
    """Cycles of PettingZoo's API tests: a full static episode, a few dynamic steps."""
    return 4 if is_dynamic(env_id) else 200


@pytest.fixture(autouse=True)
def _quiet_unbounded_space_warnings():
    # The 1-arm arena is unbounded, so its "nearest item" bounds are +-inf by design
    # (octobench.envs.spaces.observation_bounds); PettingZoo warns about that.
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=".*infinity.*", category=UserWarning)
        yield


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_parallel_api(env_id):
    parallel_api_test(make(env_id), num_cycles=cycles(env_id))


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_aec_api(env_id):
    api_test(parallel_to_aec(make(env_id)), num_cycles=cycles(env_id))


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_max_cycles(env_id):
    module = types.SimpleNamespace(
        env=lambda max_cycles: parallel_to_aec(make(env_id, max_cycles=max_cycles)),
        parallel_env=lambda max_cycles: make(env_id, max_cycles=max_cycles))
    max_cycles_test(module)


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_state(env_id):
    state_test(parallel_to_aec(make(env_id)), make(env_id), num_cycles=cycles(env_id))


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_pettingzoo_make_builds_the_same_env(env_id):
    assert env_id in pettingzoo.parallel_registry
    env = pettingzoo.make("parallel", env_id)
    assert isinstance(env, OctopusParallelEnv)
    assert env.possible_agents == make(env_id).possible_agents
    ours, theirs = make(env_id), env
    obs_a, _ = ours.reset(seed=3)
    obs_b, _ = theirs.reset(seed=3)
    for agent in ours.possible_agents:
        np.testing.assert_array_equal(obs_a[agent], obs_b[agent])
    # Overrides pass through PettingZoo's make as well.
    short = pettingzoo.make("parallel", env_id, max_cycles=7)
    assert short.max_cycles == 7


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_spaces_are_cached_per_agent(env_id):
    env = make(env_id)
    for agent in env.possible_agents:
        assert env.observation_space(agent) is env.observation_space(agent)
        assert env.action_space(agent) is env.action_space(agent)
    if len(env.possible_agents) > 1:
        a, b = env.possible_agents[:2]
        # Each agent owns its space (seeded separately), equal in value.
        assert env.observation_space(a) is not env.observation_space(b)
        assert env.observation_space(a) == env.observation_space(b)
    with pytest.raises(KeyError, match="arm_99"):
        env.observation_space("arm_99")


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_the_space_dicts_hold_the_agents_own_spaces(env_id):
    """``observation_spaces`` and ``action_spaces``, as PettingZoo's own envs (mpe2) carry them:
    one entry per possible agent, the very objects the methods return."""
    env = make(env_id)
    for spaces_of, space in ((env.observation_spaces, env.observation_space),
                             (env.action_spaces, env.action_space)):
        assert list(spaces_of) == env.possible_agents
        assert all(spaces_of[agent] is space(agent) for agent in env.possible_agents)


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_observations_and_state_stay_in_their_spaces(env_id):
    env = make(env_id)
    obs, infos = env.reset(seed=11)
    assert set(obs) == set(infos) == set(env.possible_agents) == set(env.agents)
    assert isinstance(env.state_space, spaces.Box)
    rng = np.random.default_rng(0)
    n_steps = 3 if is_dynamic(env_id) else 60

    def check(observations):
        for agent, o in observations.items():
            space = env.observation_space(agent)
            assert o.dtype == np.float32, (agent, o.dtype)
            assert o.shape == space.shape
            assert space.contains(o), (agent, o, space)
        state = env.state()
        assert state.dtype == np.float32
        assert state.shape == env.state_space.shape
        assert env.state_space.contains(state), state
        np.testing.assert_array_equal(state, np.concatenate([observations[a] for a in
                                                            env.possible_agents]))

    check(obs)
    for _ in range(n_steps):
        if not env.agents:
            break
        actions = random_actions(env, rng)
        obs, rewards, terminations, truncations, infos = env.step(actions)
        assert all(isinstance(r, float) for r in rewards.values())
        assert sum(rewards.values()) == pytest.approx(infos[env.possible_agents[0]]["team_reward"])
        check(obs)


def test_a_dropped_env_is_garbage_collected():
    env = make("octobench/forage-2arm-v0")
    env.reset(seed=0)
    env.observation_space("arm_0")
    ref = weakref.ref(env)
    del env
    gc.collect()
    assert ref() is None
