"""`RslRlVecEnv`, the rsl-rl-lib adapter of `ForagingBatch` (API-NOTES "rsl-rl-lib",
docs/protocol.md 5.3-5.5).

Every check compares the adapter with a *twin*: a `make_batch` of the same id reset with seeds
``seed + k`` and stepped with the same actions, its finished rows reset as a trainer would. So the
adapter's rows, rewards, dones, time-outs, auto-resets and episode logs are checked against the
batch core, not against the adapter's own arithmetic.
"""

from __future__ import annotations

import contextlib
import io

import numpy as np
import pytest
import torch
from gymnasium import spaces
from tensordict import TensorDict

from baselines.greedy import GreedyPolicy
from octobench.envs import EnvInfo, make_batch
from octobench.envs.vec_env import RslRlVecEnv
from octobench.tasks import ObservationLayout

IDS = {1: "octobench/forage-1arm-v0", 2: "octobench/forage-2arm-v0", 4: "octobench/forage-4arm-v0"}
E2E = "octobench/forage-1arm-e2e-v0"
LOG_KEYS = {"Episode/food_collected_pct", "Episode/net_energy", "Episode/team_return", "Episode/steps",
            "Episode/muscle_energy", "Episode/food_collected", "Episode/crawl_steps"}
OBSTACLE_LOG_KEYS = {"Episode/obstacle_encounters", "Episode/encounters_overcome",
                     "Episode/stuck_reaches", "Episode/stuck_final_shape"}
B = 4


class Twin:
    """A `make_batch` stepped like the adapter: seeds ``seed + k``, finished rows reset in place."""

    def __init__(self, env_id: str, num_envs: int, seed: int, **overrides: object) -> None:
        self.batch = make_batch(env_id, num_envs, **overrides)
        self.batch.reset(seeds=[seed + k for k in range(num_envs)])

    def step(self, actions: np.ndarray):
        out = self.batch.step(actions)
        done = out.terminated | out.truncated
        if done.any():
            self.batch.reset(indices=np.flatnonzero(done))
        return out


def batch_actions(env: RslRlVecEnv, actions: torch.Tensor) -> np.ndarray:
    """The adapter's (rows, num_actions) actions as the batch's (B, I) or (B, I, width) actions."""
    a = actions.numpy().reshape(env.n_episodes, env.n_arms, env.action_width)
    if env.discrete:
        return a[..., 0].astype(np.int64)
    space = env.batch.action_space
    return np.clip(a.astype(np.float64), space.low, space.high)


def random_actions(env: RslRlVecEnv, rng: np.random.Generator) -> torch.Tensor:
    """Valid actions: 0/1 floats, or uniform Box actions crawling on about a quarter of the arms."""
    if env.discrete:
        return torch.as_tensor(rng.integers(0, 2, (env.num_envs, env.num_actions)), dtype=torch.float32)
    space = env.batch.action_space
    a = rng.uniform(space.low, space.high, (env.n_episodes, env.n_arms, env.action_width))
    a[..., -1] = np.where(rng.random(a.shape[:2]) < 0.25, 0.5, -0.5)
    return torch.as_tensor(a.reshape(env.num_envs, env.num_actions), dtype=torch.float32)


def rows_of(env: RslRlVecEnv, per_episode: np.ndarray) -> np.ndarray:
    return np.repeat(per_episode, env.n_arms, axis=0) if env.per_arm else per_episode


def check_observations(env: RslRlVecEnv, twin: Twin) -> None:
    """The adapter's TensorDict against the twin's observations and state."""
    obs = env.get_observations()
    assert isinstance(obs, TensorDict)
    assert list(obs.batch_size) == [env.num_envs]
    assert set(obs.keys()) == {"policy", "critic"}
    for group in ("policy", "critic"):
        assert obs[group].dtype == torch.float32 and obs[group].ndim == 2
    per_arm, state = twin.batch.observations(), twin.batch.state()      # (B, I, d), (B, I d)
    n_b, n_i, d = per_arm.shape
    policy, critic = obs["policy"].numpy(), obs["critic"].numpy()
    if env.per_arm:
        assert policy.shape == (n_b * n_i, d)
        for e in range(n_b):
            for a in range(n_i):
                np.testing.assert_array_equal(policy[e * n_i + a], per_arm[e, a])
                np.testing.assert_array_equal(critic[e * n_i + a], state[e])
    else:
        assert policy.shape == (n_b, n_i * d)
        np.testing.assert_array_equal(policy, np.concatenate([per_arm[:, a] for a in range(n_i)], axis=1))
        np.testing.assert_array_equal(critic, policy)
    np.testing.assert_array_equal(critic, rows_of(env, state))


# ---- layout ------------------------------------------------------------------------------------
@pytest.mark.parametrize("arms", sorted(IDS))
def test_joint_layout(arms: int) -> None:
    env = RslRlVecEnv(IDS[arms], B, rows="joint", seed=11)
    assert env.num_envs == B and env.n_arms == arms and env.num_actions == arms
    assert env.episode_length_buf.shape == (B,) and not env.episode_length_buf.any()
    assert env.max_episode_length == 180
    twin = Twin(IDS[arms], B, seed=11)
    check_observations(env, twin)
    obs = env.get_observations()
    assert obs["policy"].shape[1] == arms * env.batch.observation_space.shape[0]
    assert obs["critic"].shape[1] == env.batch.state_space.shape[0]
    # The adapter's own batch agrees too, and reading the observation does not change it.
    np.testing.assert_array_equal(obs["policy"].numpy(), env.batch.observations().reshape(B, -1))
    np.testing.assert_array_equal(env.get_observations()["policy"].numpy(), obs["policy"].numpy())


@pytest.mark.parametrize("arms", sorted(IDS))
def test_per_arm_layout(arms: int) -> None:
    env = RslRlVecEnv(IDS[arms], B, rows="per_arm", seed=5)
    assert env.num_envs == B * arms and env.num_actions == 1
    assert env.episode_length_buf.shape == (B * arms,)
    twin = Twin(IDS[arms], B, seed=5)
    check_observations(env, twin)
    obs = env.get_observations()
    own = env.batch.observations()
    for e in range(B):
        for a in range(arms):
            np.testing.assert_array_equal(obs["policy"][e * arms + a].numpy(), own[e, a])
        # Every row of an episode reads that episode's state.
        for a in range(arms):
            np.testing.assert_array_equal(obs["critic"][e * arms + a].numpy(), env.batch.state()[e])


@pytest.mark.parametrize("rows", ["joint", "per_arm"])
def test_e2e_layout(rows: str) -> None:
    env = RslRlVecEnv(E2E, B, rows=rows, seed=2)
    width = env.batch.action_space.shape[0]
    assert not env.discrete and env.num_actions == width and env.num_envs == B
    check_observations(env, Twin(E2E, B, seed=2))


def test_invalid_rows_and_overrides() -> None:
    with pytest.raises(ValueError, match="rows"):
        RslRlVecEnv(IDS[1], B, rows="arm")
    with pytest.raises(TypeError, match="n_fod"):
        RslRlVecEnv(IDS[1], B, n_fod=3)
    env = RslRlVecEnv(IDS[2], B, max_cycles=7, n_food=6)
    assert env.max_episode_length == 7 and env.batch.config.n_food == 6


# ---- step --------------------------------------------------------------------------------------
CASES = [(IDS[1], "joint"), (IDS[2], "joint"), (IDS[4], "joint"), (IDS[1], "per_arm"),
         (IDS[2], "per_arm"), (IDS[4], "per_arm"), (E2E, "joint")]


@pytest.mark.parametrize(("env_id", "rows"), CASES)
def test_step_matches_batch(env_id: str, rows: str) -> None:
    """Rewards, dones, time-outs and next observations against the twin over several episodes."""
    seed = 21
    env = RslRlVecEnv(env_id, B, rows=rows, seed=seed, max_cycles=5)
    twin = Twin(env_id, B, seed=seed, max_cycles=5)
    rng = np.random.default_rng(0)
    for _ in range(12):
        actions = random_actions(env, rng)
        obs, rewards, dones, extras = env.step(actions)
        out = twin.step(batch_actions(env, actions))
        assert rewards.shape == (env.num_envs,) and rewards.dtype == torch.float32
        assert dones.shape == (env.num_envs,) and extras["time_outs"].shape == (env.num_envs,)
        assert extras["time_outs"].dtype == torch.bool
        if env.per_arm:
            np.testing.assert_array_equal(rewards.numpy(), out.rewards.reshape(-1).astype(np.float32))
            np.testing.assert_allclose(rewards.numpy().reshape(B, env.n_arms).sum(axis=1),
                                       out.team_reward, rtol=1e-5, atol=1e-5)
        else:
            np.testing.assert_array_equal(rewards.numpy(), out.team_reward.astype(np.float32))
        done = out.terminated | out.truncated
        np.testing.assert_array_equal(dones.numpy(), rows_of(env, done).astype(np.int64))
        np.testing.assert_array_equal(extras["time_outs"].numpy(), rows_of(env, out.truncated))
        # Per row, yet identical across an episode's rows.
        for flags in (dones.numpy(), extras["time_outs"].numpy()):
            per_episode = flags.reshape(B, -1)
            assert (per_episode == per_episode[:, :1]).all()
        assert isinstance(obs, TensorDict)
        check_observations(env, twin)
        np.testing.assert_array_equal(obs["policy"].numpy(), env.get_observations()["policy"].numpy())


@pytest.mark.parametrize("rows", ["joint", "per_arm"])
@pytest.mark.parametrize("bad", [0.5, 2.0, -1.0, float("nan"), float("inf")])
def test_invalid_discrete_action_values_raise(rows: str, bad: float) -> None:
    env = RslRlVecEnv(IDS[2], B, rows=rows, seed=0)
    before = env.get_observations()
    actions = torch.zeros(env.num_envs, env.num_actions)
    actions[env.num_envs - 1, env.num_actions - 1] = bad
    with pytest.raises(ValueError, match="discrete actions"):
        env.step(actions)
    # Nothing changed: no step was taken.
    assert not env.episode_length_buf.any() and not env.batch.task.steps.any()
    assert (env.get_observations() == before).all()


@pytest.mark.parametrize("rows", ["joint", "per_arm"])
def test_wrong_action_shapes_raise(rows: str) -> None:
    env = RslRlVecEnv(IDS[2], B, rows=rows, seed=0)
    n, k = env.num_envs, env.num_actions
    for shape in [(n,), (n, k + 1), (n + 1, k), (n * k,), (1, n, k)]:
        with pytest.raises(ValueError, match="shape"):
            env.step(torch.zeros(shape))
    assert not env.batch.task.steps.any()


def test_e2e_actions_are_clipped_not_rejected() -> None:
    env = RslRlVecEnv(E2E, B, seed=4)
    twin = Twin(E2E, B, seed=4)
    space = env.batch.action_space
    rng = np.random.default_rng(1)
    for _ in range(6):
        # Far outside the Box in both directions; the crawl score +-3 clips to +-1.
        a = 3.0 * rng.uniform(space.low, space.high, (B, 1, space.shape[0]))
        a[..., -1] = rng.choice([-3.0, 3.0], (B, 1))
        assert ((a < space.low) | (a > space.high)).any()
        with pytest.raises(ValueError):  # the batch core rejects them ...
            twin.batch.check_actions(a)
        # ... the adapter clips them.
        _, rewards, _, _ = env.step(torch.as_tensor(a.reshape(B, -1), dtype=torch.float32))
        clipped = np.clip(a.astype(np.float32), space.low, space.high).astype(np.float64)
        out = twin.step(clipped)
        np.testing.assert_array_equal(rewards.numpy(), out.team_reward.astype(np.float32))
        check_observations(env, twin)


# ---- auto-reset --------------------------------------------------------------------------------
class Tracker:
    """Steps an adapter and its twin together, checking the auto-reset contract on every step."""

    def __init__(self, env_id: str, rows: str, seed: int, **overrides: object) -> None:
        self.env = RslRlVecEnv(env_id, B, rows=rows, seed=seed, **overrides)
        self.twin = Twin(env_id, B, seed=seed, **overrides)
        self.cfg = self.env.batch.config
        self.lengths = np.zeros(B, dtype=np.int64)
        self.returns, self.food, self.energy = np.zeros(B), np.zeros(B), np.zeros(B)
        self.crawls = np.zeros(B)
        self.terminations = self.truncations = 0

    def step(self, actions: torch.Tensor) -> dict:
        env = self.env
        food_before = env.batch.task.food.copy()
        obs, rewards, dones, extras = env.step(actions)
        twin_actions = batch_actions(env, actions)
        out = self.twin.step(twin_actions)
        self.lengths += 1
        self.crawls += (twin_actions == 1 if env.discrete else twin_actions[..., -1] > 0).any(axis=1)
        self.returns += out.team_reward
        self.food += out.collected.sum(axis=1)
        self.energy += out.energy.sum(axis=1)
        done = out.terminated | out.truncated
        np.testing.assert_array_equal(dones.numpy(), rows_of(env, done))
        np.testing.assert_array_equal(extras["time_outs"].numpy(), rows_of(env, out.truncated))
        np.testing.assert_array_equal(extras["time_outs"].numpy()[dones.numpy() == 1],
                                      rows_of(env, out.truncated)[rows_of(env, done)])
        log = extras["log"]
        if not done.any():
            assert log == {}
        else:
            assert set(log) == LOG_KEYS
            finished = np.flatnonzero(done)
            for value in log.values():
                assert isinstance(value, torch.Tensor) and value.shape == (finished.size,)
            np.testing.assert_allclose(log["Episode/steps"].numpy(), self.lengths[finished])
            np.testing.assert_allclose(log["Episode/team_return"].numpy(), self.returns[finished],
                                       rtol=1e-5, atol=1e-4)
            np.testing.assert_allclose(log["Episode/food_collected_pct"].numpy(),
                                       100.0 * self.food[finished] / self.cfg.n_food, rtol=1e-6)
            np.testing.assert_array_equal(log["Episode/food_collected"].numpy(), self.food[finished])
            np.testing.assert_array_equal(log["Episode/crawl_steps"].numpy(), self.crawls[finished])
            np.testing.assert_allclose(log["Episode/muscle_energy"].numpy(), self.energy[finished],
                                       rtol=1e-5, atol=1e-5)
            np.testing.assert_allclose(log["Episode/net_energy"].numpy(),
                                       self.cfg.gamma * self.food[finished] - self.energy[finished],
                                       rtol=1e-5, atol=1e-4)
            self.terminations += int(out.terminated.sum())
            self.truncations += int(out.truncated.sum())
            # The returned observation is already the new episode's first one.
            lay = ObservationLayout(self.cfg.observed_food, self.cfg.n_arms)
            per_arm = obs["policy"].numpy().reshape(B, self.cfg.n_arms, -1)
            assert not per_arm[finished][..., lay.previous_actions].any()
            assert not env.batch.task.steps[finished].any()
            for row in finished:
                assert not np.array_equal(env.batch.task.food[row], food_before[row])
        check_observations(env, self.twin)
        np.testing.assert_array_equal(obs["policy"].numpy(), env.get_observations()["policy"].numpy())
        self.lengths[done] = 0
        self.returns[done] = self.food[done] = self.energy[done] = self.crawls[done] = 0.0
        np.testing.assert_array_equal(env.episode_length_buf.numpy(), rows_of(env, self.lengths))
        return log


@pytest.mark.parametrize(("env_id", "rows"), [(IDS[1], "joint"), (IDS[2], "joint"), (IDS[4], "per_arm"),
                                              (E2E, "joint")])
def test_truncation_auto_resets(env_id: str, rows: str) -> None:
    tracker = Tracker(env_id, rows, seed=30, max_cycles=5)
    env = tracker.env
    rng = np.random.default_rng(3)
    for step in range(1, 16):
        log = tracker.step(random_actions(env, rng))
        if step % 5:
            assert log == {} and (env.episode_length_buf == step % 5).all()
        else:
            assert log["Episode/steps"].tolist() == [5.0] * B  # one value per episode, not per row
            assert not env.episode_length_buf.any()
    assert tracker.truncations == 3 * B and tracker.terminations == 0


@pytest.mark.parametrize("rows", ["joint", "per_arm"])
def test_termination_auto_resets(rows: str) -> None:
    """One food item and the greedy policy on 1 arm: episodes end by collecting everything, at
    different steps in different rows (time_outs False), and the later ones by truncation."""
    env_id, n_food = IDS[1], 1
    tracker = Tracker(env_id, rows, seed=0, n_food=n_food, max_cycles=40)
    greedy = GreedyPolicy(EnvInfo.of(env_id, n_food=n_food))
    first_end = np.zeros(B, dtype=np.int64)
    for step in range(1, 41):
        actions = greedy.act(tracker.env.batch.observations())
        log = tracker.step(torch.as_tensor(actions.reshape(-1, 1), dtype=torch.float32))
        if log:
            pct = log["Episode/food_collected_pct"].numpy()
            assert set(pct.tolist()) <= {0.0, 100.0}
        ended = first_end == 0
        first_end[ended & (tracker.lengths == 0)] = step
    assert tracker.terminations >= B
    assert (first_end > 0).all() and len(set(first_end.tolist())) > 1  # rows end at different steps


def test_obstacle_envs_log_their_encounters() -> None:
    """The obstacle ids add the encounter counts to the log, as the PettingZoo env's infos do,
    and, in dynamic physics, the diverged reaches (every declared stat that applies)."""
    env = RslRlVecEnv("octobench/forage-4arm-obstacles-v0", 1, seed=1, max_cycles=1)
    _, _, dones, extras = env.step(torch.zeros(1, 4))   # every arm reaches; the episode truncates
    assert dones.tolist() == [1] and extras["time_outs"].tolist() == [True]
    assert set(extras["log"]) == LOG_KEYS | OBSTACLE_LOG_KEYS | {"Episode/diverged_reaches"}
    assert all(v.shape == (1,) for v in extras["log"].values())
    assert extras["log"]["Episode/encounters_overcome"] <= extras["log"]["Episode/obstacle_encounters"]
    assert extras["log"]["Episode/stuck_final_shape"] <= extras["log"]["Episode/stuck_reaches"]


# ---- determinism -------------------------------------------------------------------------------
def rollout(env_id: str, rows: str, seed: int, steps: int = 100) -> list[np.ndarray]:
    env = RslRlVecEnv(env_id, B, rows=rows, seed=seed, max_cycles=30)
    rng = np.random.default_rng(99)
    trace = [env.get_observations()["policy"].numpy().copy()]
    for _ in range(steps):
        obs, rewards, dones, extras = env.step(random_actions(env, rng))
        trace += [obs["policy"].numpy().copy(), obs["critic"].numpy().copy(), rewards.numpy().copy(),
                  dones.numpy().copy(), extras["time_outs"].numpy().copy()]
    return trace


@pytest.mark.parametrize(("env_id", "rows"), [(IDS[2], "joint"), (IDS[4], "per_arm"), (E2E, "joint")])
def test_determinism(env_id: str, rows: str) -> None:
    a, b = rollout(env_id, rows, seed=7), rollout(env_id, rows, seed=7)
    assert len(a) == len(b)
    for x, y in zip(a, b, strict=True):
        np.testing.assert_array_equal(x, y)
    c = rollout(env_id, rows, seed=8)
    assert any(not np.array_equal(x, y) for x, y in zip(a, c, strict=True))
    assert not np.array_equal(a[0], c[0])  # different food from the first observation on


def test_row_seeds_are_seed_plus_row() -> None:
    """Row k of an adapter seeded s starts from seed s + k (module docstring), so adapters seeded
    s and s + 1 share all but one row's episodes: seeds of separate runs must be spaced by at
    least num_envs (``baselines.ppo`` uses ``TRAIN_SEED_BASE * (seed + 1)``)."""
    a = RslRlVecEnv(IDS[2], B, seed=7).get_observations()["policy"]
    b = RslRlVecEnv(IDS[2], B, seed=8).get_observations()["policy"]
    assert torch.equal(a[1:], b[:-1]) and not torch.equal(a, b)


# ---- rsl-rl integration ------------------------------------------------------------------------
def train_cfg(distribution: dict, critic_group: str) -> dict:
    """A fresh config (the runner pops keys), as in ``baselines.ppo._train_cfg`` but tiny."""
    return {
        "num_steps_per_env": 8,
        "save_interval": 10**9,
        "obs_groups": {"actor": ["policy"], "critic": [critic_group]},
        "logger": "tensorboard",
        "algorithm": {"class_name": "PPO", "learning_rate": 1e-3, "num_learning_epochs": 2,
                      "num_mini_batches": 2},
        "actor": {"class_name": "MLPModel", "hidden_dims": [16, 16], "activation": "relu",
                  "obs_normalization": True, "distribution_cfg": dict(distribution)},
        "critic": {"class_name": "MLPModel", "hidden_dims": [16, 16], "activation": "relu",
                   "obs_normalization": True},
    }


CATEGORICAL = {"class_name": "baselines.distributions:CategoricalDistribution"}
GAUSSIAN = {"class_name": "GaussianDistribution", "init_std": 1.0}


@pytest.mark.parametrize(("env_id", "rows", "distribution", "critic_group"), [
    (IDS[2], "joint", CATEGORICAL, "policy"),
    (IDS[4], "per_arm", CATEGORICAL, "critic"),
    (E2E, "joint", GAUSSIAN, "critic"),
], ids=["joint-categorical-2arm", "per_arm-categorical-4arm", "e2e-gaussian"])
def test_on_policy_runner_learns(env_id: str, rows: str, distribution: dict, critic_group: str) -> None:
    from rsl_rl.runners import OnPolicyRunner

    torch.manual_seed(0)
    env = RslRlVecEnv(env_id, B, rows=rows, seed=1, max_cycles=6)  # episodes end inside the rollout
    with contextlib.redirect_stdout(io.StringIO()):
        runner = OnPolicyRunner(env, train_cfg(distribution, critic_group), log_dir=None, device="cpu")
        runner.learn(2)
    assert runner.current_learning_iteration == 1
    obs = env.get_observations()
    assert runner.alg.actor.obs_dim == obs["policy"].shape[1]
    assert runner.alg.critic.obs_dim == obs[critic_group].shape[1]
    # The trained policy's actions are accepted by the adapter.
    with torch.inference_mode():
        actions = runner.get_inference_policy()(obs)
    assert actions.shape == (env.num_envs, env.num_actions)
    if isinstance(env.batch.action_space, spaces.Discrete):
        assert set(actions.unique().tolist()) <= {0.0, 1.0}
    env.step(actions)
