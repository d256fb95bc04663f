"""Row k of ``make_batch(id, B)`` is, bit for bit, the PettingZoo env reset with row k's seed and
stepped with row k's actions (the env is a view of a batch of one, so the two must agree, whatever
else shares the batch). Rows that finish are reset with a new seed, as trainers do, and compared
on: every row runs at least one whole episode.
"""

from __future__ import annotations

import numpy as np
import pytest
from gymnasium import spaces

from baselines.greedy import GreedyPolicy
from octobench.bench.core.baselines import compatible
from octobench.envs import REGISTRY, EnvInfo, make, make_batch
from octobench.testing import check_batch_independence

STATIC_IDS = sorted(i for i in REGISTRY if REGISTRY[i].config().physics == "static")
HIERARCHICAL_STATIC_IDS = [i for i in STATIC_IDS if REGISTRY[i].control == "hierarchical"]
SEEDS = [3, 17, 40]


def batch_actions(batch, rng: np.random.Generator, greedy: GreedyPolicy | None,
                  flip_probability: float = 0.2) -> np.ndarray:
    """Greedy with 20% random flips (so food is collected and episodes terminate, yet every
    branch is seen), or uniform Box actions for end-to-end batches."""
    space = batch.action_space
    if isinstance(space, spaces.Box):
        shape = (batch.num_envs, batch.n_arms, space.shape[0])
        actions = rng.uniform(space.low, space.high, shape).astype(np.float32)
        # Crawl on a quarter of the arms so the head moves and the wall flag changes.
        actions[..., -1] = np.where(rng.random(shape[:2]) < 0.25, 0.5, -0.5)
        return actions
    actions = greedy.act(batch.observations()) if greedy is not None else \
        rng.integers(0, 2, (batch.num_envs, batch.n_arms))
    flip = rng.random(actions.shape) < flip_probability
    return np.where(flip, 1 - actions, actions).astype(np.int64)


def compare(env_id: str, seeds: list[int], max_steps: int, episodes_per_row: int = 1,
            greedy: bool = True, check_shapes: bool = False, flip_probability: float = 0.2) -> int:
    """Step a batch and one env per row side by side; returns the number of steps compared."""
    batch = make_batch(env_id, len(seeds))
    batch.reset(seeds=seeds)
    envs = [make(env_id, episode_dict=True) for _ in seeds]
    current_seed = list(seeds)
    for k, (env, seed) in enumerate(zip(envs, seeds, strict=True)):
        obs, _ = env.reset(seed=seed)
        assert np.array_equal(np.stack([obs[a] for a in env.possible_agents]),
                              batch.observations()[k])
    policy = GreedyPolicy(EnvInfo.of(env_id)) if greedy and REGISTRY[env_id].control == \
        "hierarchical" else None
    rng = np.random.default_rng(0)
    finished = np.zeros(len(seeds), dtype=int)
    for step in range(max_steps):
        if (finished >= episodes_per_row).all():
            return step
        actions = batch_actions(batch, rng, policy, flip_probability)
        out = batch.step(actions)
        batch_obs, batch_state = batch.observations(), batch.state()
        done_rows = []
        for k, env in enumerate(envs):
            agents = env.possible_agents
            obs, rewards, terminations, truncations, infos = env.step(
                {a: actions[k, i].item() if actions.ndim == 2 else actions[k, i]
                 for i, a in enumerate(agents)})
            where = f"{env_id} row {k} (seed {current_seed[k]}) step {step}"
            assert np.array_equal(np.stack([obs[a] for a in agents]), batch_obs[k]), where
            assert np.array_equal(env.state(), batch_state[k]), where
            assert np.array_equal(np.array([rewards[a] for a in agents]), out.rewards[k]), where
            assert all(infos[a]["team_reward"] == out.team_reward[k] for a in agents), where
            assert all(infos[a]["collected"] == out.collected[k, i] for i, a in enumerate(agents))
            assert all(terminations[a] == bool(out.terminated[k]) for a in agents), where
            assert all(truncations[a] == bool(out.truncated[k]) for a in agents), where
            if check_shapes:
                assert np.array_equal(env.batch.shapes[0], batch.shapes[k]), where
            for i, a in enumerate(agents):  # the running totals, at every step
                assert all(infos[a][f"episode_{name}"] == batch.task.episode[name][k]
                           for name in ("return", "food_collected", "muscle_energy", "crawl_steps",
                                        "steps")), where
                assert infos[a]["episode_arm_return"] == batch.task.arm_returns[k, i], where
            if out.terminated[k] or out.truncated[k]:
                assert not env.agents
                assert all(infos[a]["episode"]["r"] == batch.task.arm_returns[k, i]
                           and infos[a]["episode"]["l"] == batch.task.episode["steps"][k]
                           for i, a in enumerate(agents)), where
                done_rows.append(k)
            else:
                assert not any("episode" in infos[a] for a in agents), where
        reset_obs = {}
        for k in done_rows:
            finished[k] += 1
            current_seed[k] += 1000
            batch.reset(indices=[k], seeds=[current_seed[k]])
            reset_obs[k], _ = envs[k].reset(seed=current_seed[k])
        for k, obs in reset_obs.items():
            agents = envs[k].possible_agents
            assert np.array_equal(np.stack([obs[a] for a in agents]), batch.observations()[k])
            assert np.array_equal(envs[k].state(), batch.state()[k])
    return max_steps


@pytest.mark.parametrize("env_id", STATIC_IDS)
def test_batch_rows_equal_single_envs_over_whole_episodes(env_id):
    steps = compare(env_id, SEEDS, max_steps=2 * 180 + 1, check_shapes=True)
    assert steps <= 2 * 180  # every row finished its episode inside the loop


@pytest.mark.parametrize("env_id", HIERARCHICAL_STATIC_IDS)
def test_batch_rows_equal_single_envs_under_a_random_policy(env_id):
    compare(env_id, [0, 1], max_steps=181, greedy=False)


def test_a_batch_of_one_equals_a_row_of_a_larger_batch():
    env_id = "octobench/forage-4arm-v0"
    big = make_batch(env_id, 4)
    big.reset(seeds=[1, 2, 3, 4])
    one = make_batch(env_id, 1)
    one.reset(seeds=[3])
    policy = GreedyPolicy(EnvInfo.of(env_id))
    for _ in range(60):
        actions = policy.act(big.observations())
        out_big, out_one = big.step(actions), one.step(actions[2:3])
        assert np.array_equal(out_big.rewards[2], out_one.rewards[0])
        assert np.array_equal(big.observations()[2], one.observations()[0])


@pytest.mark.parametrize("env_id", HIERARCHICAL_STATIC_IDS)
def test_the_deterministic_rules_records_do_not_depend_on_their_batch(env_id):
    # what the rows' equivalence gives the benchmark: greedy's and q-policy's records of a batch
    # are those of one batch per episode (octobench.testing's check, as an outside author runs it)
    for policy in {"greedy", "q-policy"} & set(compatible(env_id)):
        check_batch_independence(policy, env_id)


DYNAMIC_ID = "octobench/forage-4arm-dynamic-v0"


def test_dynamic_batch_rows_equal_single_envs_briefly():
    # Also the arms' final shapes: each arm of the simulator batch settles on its own, so its
    # motion does not depend on the other episodes of the batch. (Before sim.ArmBatch grew
    # advance_until_settled, one motor step ran until the fastest arm of *every* episode had
    # settled, and row 1 here ended 1.1e-3 L0 away from its single-env twin at step 0.)
    compare(DYNAMIC_ID, [0, 1], max_steps=6, check_shapes=True, flip_probability=0.0)
