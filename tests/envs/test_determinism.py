"""Same seed, same episode: observations, rewards, infos and episode statistics repeat bit for bit,
within a process and across fresh processes (with different hash seeds); different seeds differ.

PettingZoo 1.27's ``parallel_seed_test`` compares only one step (docs/protocol.md 10), hence this file;
its rollouts are ``octobench.testing``'s (``env_rollout``, ``check_env_seed``), which an env's author
runs the same way.
"""

from __future__ import annotations

import hashlib
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from baselines.greedy import GreedyPolicy
from octobench.bench.core.baselines import act_on_dict
from octobench.envs import REGISTRY, EnvInfo, make
from octobench.testing import assert_same_rollouts, check_env_seed, env_rollout

STATIC_IDS = sorted(i for i in REGISTRY if REGISTRY[i].config().physics == "static")
REPO = Path(__file__).resolve().parents[2]
#: Steps per determinism run (episodes are chained with seed + 1 when one ends before).
N_STEPS = 250


def _stack(env, obs: dict) -> np.ndarray:
    return np.stack([obs[a] for a in env.possible_agents])


@pytest.mark.parametrize("env_id", STATIC_IDS)
def test_same_seed_same_run(env_id):
    first = check_env_seed(env_id, seed=5, steps=N_STEPS, episode_dict=True)
    # The run covered N_STEPS >= 200 steps and ended at least one episode with its stats.
    n_stepped = sum(1 for item in first if isinstance(item, dict) and item  # the reward dicts
                    and all(type(v) is float for v in item.values()))
    assert n_stepped == N_STEPS >= 200
    ends = [info for item in first if isinstance(item, dict) and item
            for info in item.values() if isinstance(info, dict) and "episode" in info]
    assert ends, "no episode ended in the run"


def test_reset_reseeds_the_same_env_object():
    env = make("octobench/forage-2arm-v0")
    obs_a, _ = env.reset(seed=9)
    for _ in range(20):
        env.step({a: 1 for a in env.agents})
    obs_b, _ = env.reset(seed=9)
    for agent in env.possible_agents:
        np.testing.assert_array_equal(obs_a[agent], obs_b[agent])


def test_dynamic_greedy_is_deterministic():
    env_id = "octobench/forage-4arm-dynamic-v0"
    policy = GreedyPolicy(EnvInfo.of(env_id))

    def run() -> list:
        env = make(env_id)
        obs, _ = env.reset(seed=2)
        record: list = [_stack(env, obs)]
        for _ in range(15):
            obs, rewards, terminations, truncations, infos = env.step(
                act_on_dict(policy, obs, env.agents))
            record += [_stack(env, obs), rewards, terminations, truncations, infos, env.state(),
                       env.batch.shapes.copy()]
        return record

    first = run()
    assert sum(info["collected"] for item in first[1:] if isinstance(item, dict)
               for info in item.values() if isinstance(info, dict) and "collected" in info) > 0
    assert_same_rollouts(first, run())


# ---- across processes -------------------------------------------------------------------------
HASH_SCRIPT = """
import hashlib, sys
import numpy as np
from octobench.testing import env_rollout
digest = hashlib.sha256()
for env_id in sys.argv[1:]:
    for item in env_rollout(env_id, seed=5):
        digest.update(repr(item).encode() if not isinstance(item, np.ndarray) else item.tobytes())
print(digest.hexdigest())
"""


def run_hash(env_ids: list[str], hash_seed: str) -> str:
    env = {**os.environ, "PYTHONHASHSEED": hash_seed}
    done = subprocess.run([sys.executable, "-c", HASH_SCRIPT, *env_ids], cwd=REPO, env=env,
                          capture_output=True, text=True, timeout=300, check=False)
    assert done.returncode == 0, done.stderr
    return done.stdout.strip().splitlines()[-1]


def local_hash(env_ids: list[str]) -> str:
    digest = hashlib.sha256()
    for env_id in env_ids:
        for item in env_rollout(env_id, seed=5):
            digest.update(repr(item).encode() if not isinstance(item, np.ndarray) else item.tobytes())
    return digest.hexdigest()


def test_fresh_processes_give_the_same_hash():
    first = run_hash(STATIC_IDS, "1")
    second = run_hash(STATIC_IDS, "2")
    assert first == second
    assert first == local_hash(STATIC_IDS)


# ---- different seeds ----------------------------------------------------------------------------
@pytest.mark.parametrize("env_id", STATIC_IDS)
def test_different_seeds_give_different_food(env_id):
    envs = [make(env_id) for _ in range(3)]
    for seed, env in enumerate(envs):
        env.reset(seed=seed)
    food = [env.batch.task.food[0] for env in envs]
    assert not np.array_equal(food[0], food[1])
    assert not np.array_equal(food[1], food[2])
    assert not np.array_equal(envs[0].state(), envs[1].state())
    # Unseeded resets draw fresh entropy: two fresh envs almost surely differ.
    a, b = make(env_id), make(env_id)
    a.reset()
    b.reset()
    assert not np.array_equal(a.batch.task.food, b.batch.task.food)
