"""Real outside clients on ``octobench.make(id)``, no mocks (the lock installs them; a test skips
only when its library is missing):

- SuperSuit -> stable-baselines3 PPO, PettingZoo's documented way to train SB3 on a ParallelEnv:
  PPO learns, and SB3's episode statistics (``ep_info_buffer``, ``rollout/ep_rew_mean``) are the
  per-agent returns octobench computed: through SB3's ``VecMonitor`` over the default env (the
  README's snippet), and from the env's own Gymnasium dict (``episode_dict=True``).
- torchrl's ``PettingZooWrapper`` (what BenchMARL builds on) over a plain ``octobench.make(id)``:
  ``check_env_specs`` passes, a whole episode's rollout carries the info keys, equal to what
  octobench reported, and rollouts run episode after episode.
- Both again on an obstacle id (dynamic physics, contact, the distinct stuck reaches). torchrl
  takes the default flat infos only (OctopusParallelEnv docstring, "Info"); a canary checks that
  it still crashes on ``episode_dict=True``, so we notice if it ever takes the dict.

Run with ``-s`` to see SB3's ``ep_rew_mean`` and torchrl's info keys.
"""

from __future__ import annotations

import csv
import time

import numpy as np
import pytest
import torch
from pettingzoo.utils import BaseParallelWrapper

import octobench

#: id -> SuperSuit copies, so that both run 4 SB3 rows (one per agent per copy).
SB3_IDS = {"octobench/forage-1arm-v1": 4, "octobench/forage-2arm-v1": 2}
#: Steps per row per PPO rollout: 4 rows x 256 = 1,024, so learn(2,048) is two rollouts, and each
#: row (512 steps) finishes at least two episodes of at most 180 steps.
N_STEPS = 256
TORCHRL_IDS = ["octobench/forage-1arm-v1", "octobench/forage-2arm-v1"]
#: An obstacle id (contact, reflex-free, dynamic physics), its shortened horizon and the env seed
#: whose random rollout (torch seed 0) meets obstacles: 5 encounters, 3 distinct stuck reaches.
OBSTACLE_ID, OBSTACLE_STEPS, OBSTACLE_SEED = "octobench/forage-4arm-obstacles-v2", 100, 0
#: torchrl 0.11 warns that it was tested with PettingZoo 1.24.3 (we run 1.28).
TORCHRL_VERSION_WARNING = "ignore:PettingZoo in TorchRL is tested:UserWarning"


@pytest.fixture
def one_thread():
    """The small PPO networks are fastest on one thread (and leave the other core alone)."""
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)


class EpisodeRecorder(BaseParallelWrapper):
    """Passes the env through unchanged and keeps, per finished episode, what octobench reported
    to each agent on the last step (before SuperSuit merges the next reset's infos over it), and
    the agent's rewards summed here."""

    def __init__(self, env) -> None:
        super().__init__(env)
        self.episodes: dict[str, list[dict]] = {a: [] for a in env.possible_agents}
        self.sums: dict[str, float] = {}

    def reset(self, seed=None, options=None):
        self.sums = dict.fromkeys(self.env.possible_agents, 0.0)
        return self.env.reset(seed=seed, options=options)

    def step(self, actions):
        out = self.env.step(actions)
        _, rewards, _, _, infos = out
        for agent, reward in rewards.items():
            self.sums[agent] += reward
        if not self.env.agents:
            for agent, info in infos.items():
                self.episodes[agent].append({"episode": info.get("episode"),
                                             "arm_return": info["episode_arm_return"],
                                             "team_return": info["episode_return"],
                                             "steps": info["episode_steps"],
                                             "stuck": info.get("episode_stuck_reaches"),
                                             "summed": self.sums[agent]})
        return out


@pytest.mark.parametrize("env_id", sorted(SB3_IDS))
def test_sb3_ppo_through_supersuit_logs_octobench_returns(env_id, tmp_path, one_thread):
    ss = pytest.importorskip("supersuit", reason="SuperSuit is not installed (interop extra)")
    pytest.importorskip("stable_baselines3", reason="stable-baselines3 is not installed (interop extra)")
    from stable_baselines3 import PPO
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.logger import configure
    from stable_baselines3.common.utils import set_random_seed

    class SeenBySB3(BaseCallback):
        """Per row, SB3's own sum of the rewards it received, and the ``episode`` it got."""

        def _on_training_start(self) -> None:
            self.sums = np.zeros(self.training_env.num_envs)
            self.episodes: dict[int, list] = {i: [] for i in range(self.training_env.num_envs)}

        def _on_step(self) -> bool:
            self.sums += self.locals["rewards"]
            for row in np.flatnonzero(self.locals["dones"]):
                self.episodes[row].append((float(self.sums[row]), self.locals["infos"][row]["episode"]))
                self.sums[row] = 0.0
            return True

    start = time.perf_counter()
    copies = SB3_IDS[env_id]
    # SB3 reads the env's own Gymnasium dict here (the README wraps the default env in VecMonitor)
    venv = ss.pettingzoo_env_to_vec_env_v1(EpisodeRecorder(octobench.make(env_id, episode_dict=True)))
    venv = ss.concat_vec_envs_v1(venv, copies, num_cpus=0, base_class="stable_baselines3")
    # PPO(..., seed=0) raises AttributeError here: SB3 2.9 seeds through VecEnv.seed, which
    # SuperSuit 3.11's ConcatVecEnv lacks (PettingZoo's SB3 tutorial passes no seed). So seed SB3
    # and the env copies (copy k: seed k; later resets continue each copy's generator) apart.
    set_random_seed(0)
    venv.venv.reset(seed=0)
    model = PPO("MlpPolicy", venv, n_steps=N_STEPS, batch_size=256, n_epochs=2, device="cpu")
    model.set_logger(configure(str(tmp_path), ["csv"]))
    seen = SeenBySB3()
    model.learn(2048, callback=seen)
    assert model.num_timesteps == 2048

    # What octobench computed, from each SuperSuit copy of the env (row = copy * arms + arm).
    recorders = [sub.par_env for sub in venv.venv.vec_envs]
    assert len(recorders) == copies and all(isinstance(r, EpisodeRecorder) for r in recorders)
    agents = recorders[0].possible_agents
    rows = {k * len(agents) + i: recorder.episodes[agent]
            for k, recorder in enumerate(recorders) for i, agent in enumerate(agents)}
    assert all(len(episodes) >= 2 for episodes in rows.values())
    for row, episodes in rows.items():
        assert len(seen.episodes[row]) == len(episodes)
        for (sb3_sum, sb3_episode), ours in zip(seen.episodes[row], episodes, strict=True):
            # SB3 gets octobench's own summary: r = the agent's own return, l = the steps.
            assert sb3_episode == ours["episode"] == {"r": ours["arm_return"], "l": ours["steps"]}
            assert ours["arm_return"] == ours["summed"]            # its rewards, summed exactly
            assert sb3_sum == pytest.approx(ours["arm_return"], abs=1e-3)  # SuperSuit's float32 rewards
            assert ours["steps"] <= 180
    for recorder in recorders:  # the arms' returns sum to the team return
        for same_episode in zip(*recorder.episodes.values(), strict=True):
            assert sum(e["arm_return"] for e in same_episode) == \
                pytest.approx(same_episode[0]["team_return"], abs=1e-9)

    # SB3's buffer holds exactly those episodes, and its logged ep_rew_mean is their mean.
    expected = sorted((e["arm_return"], e["steps"]) for episodes in rows.values() for e in episodes)
    assert sorted((e["r"], e["l"]) for e in model.ep_info_buffer) == expected
    with open(tmp_path / "progress.csv", newline="") as f:
        progress = list(csv.DictReader(f))
    ep_rew_mean = [float(row["rollout/ep_rew_mean"]) for row in progress]
    assert len(ep_rew_mean) == 2
    assert ep_rew_mean[-1] == pytest.approx(np.mean([e["r"] for e in model.ep_info_buffer]), rel=1e-6)
    print(f"\n{env_id}: SB3 rollout/ep_rew_mean per PPO iteration {ep_rew_mean}, "
          f"ep_len_mean {[float(row['rollout/ep_len_mean']) for row in progress]}, "
          f"{len(model.ep_info_buffer)} agent-episodes, {time.perf_counter() - start:.1f} s")


def test_sb3_with_vecmonitor_logs_the_envs_episode_returns(one_thread):
    """The README's snippet: SB3's ``VecMonitor`` over SuperSuit's vector env of the default env
    (no ``episode`` dict) logs every finished episode, each row's return the sum of its rewards
    that octobench reports as ``episode_arm_return`` (to float32, VecMonitor's sum)."""
    ss = pytest.importorskip("supersuit", reason="SuperSuit is not installed (interop extra)")
    pytest.importorskip("stable_baselines3", reason="stable-baselines3 is not installed (interop extra)")
    from stable_baselines3 import PPO
    from stable_baselines3.common.utils import set_random_seed
    from stable_baselines3.common.vec_env import VecMonitor

    env_id = "octobench/forage-2arm-v1"
    venv = ss.pettingzoo_env_to_vec_env_v1(EpisodeRecorder(octobench.make(env_id)))
    venv = ss.concat_vec_envs_v1(venv, SB3_IDS[env_id], num_cpus=0, base_class="stable_baselines3")
    set_random_seed(0)
    venv.venv.reset(seed=0)
    model = PPO("MlpPolicy", VecMonitor(venv), n_steps=N_STEPS, batch_size=256, n_epochs=1,
                device="cpu")
    model.learn(2048)
    episodes = [e for sub in venv.venv.vec_envs for agent_episodes in sub.par_env.episodes.values()
                for e in agent_episodes]
    assert len(episodes) == len(model.ep_info_buffer) == 8  # 4 rows x 512 steps, 180 per episode
    assert all(e["episode"] is None for e in episodes)  # the default env has no dict
    logged = sorted((float(e["r"]), int(e["l"])) for e in model.ep_info_buffer)
    ours = sorted((e["arm_return"], e["steps"]) for e in episodes)
    assert [steps for _, steps in logged] == [steps for _, steps in ours] == [180] * 8
    assert [r for r, _ in logged] == pytest.approx([r for r, _ in ours], abs=1e-3)
    assert all(e["arm_return"] == e["summed"] for e in episodes)


def test_sb3_ppo_through_supersuit_trains_on_an_obstacle_id(tmp_path, one_thread):
    """SB3 through SuperSuit on an obstacle id (dynamic physics, the stuck-reach infos): PPO
    runs, and each episode SB3 logs is octobench's, with its distinct stuck reaches an int."""
    ss = pytest.importorskip("supersuit", reason="SuperSuit is not installed (interop extra)")
    pytest.importorskip("stable_baselines3", reason="stable-baselines3 is not installed (interop extra)")
    from stable_baselines3 import PPO
    from stable_baselines3.common.utils import set_random_seed

    venv = ss.pettingzoo_env_to_vec_env_v1(EpisodeRecorder(octobench.make(OBSTACLE_ID, max_cycles=30,
                                                                         episode_dict=True)))
    venv = ss.concat_vec_envs_v1(venv, 1, num_cpus=0, base_class="stable_baselines3")
    set_random_seed(0)
    venv.venv.reset(seed=OBSTACLE_SEED)
    model = PPO("MlpPolicy", venv, n_steps=64, batch_size=64, n_epochs=1, device="cpu")
    model.learn(256)
    (recorder,) = [sub.par_env for sub in venv.venv.vec_envs]  # SuperSuit's copy of the env
    episodes = [e for agent in recorder.possible_agents for e in recorder.episodes[agent]]
    assert model.num_timesteps == 256 and len(episodes) == 4 * 2  # 4 arms, 2 episodes of 30
    assert sorted((e["r"], e["l"]) for e in model.ep_info_buffer) == \
        sorted((e["arm_return"], e["steps"]) for e in episodes)
    assert all(isinstance(e["stuck"], int) and e["stuck"] >= 0 for e in episodes)


def _torchrl_env(env_id: str, seed: int = 0, **overrides):
    pytest.importorskip("torchrl", reason="torchrl is not installed (interop extra)")
    from torchrl.envs import PettingZooWrapper

    base = octobench.make(env_id, **overrides)
    return base, PettingZooWrapper(base, return_state=True, categorical_actions=True, seed=seed)


@pytest.mark.filterwarnings(TORCHRL_VERSION_WARNING)
@pytest.mark.parametrize("env_id", TORCHRL_IDS)
def test_torchrl_rollout_carries_the_info_keys(env_id):
    from torchrl.envs.utils import check_env_specs

    start = time.perf_counter()
    base, env = _torchrl_env(env_id)
    check_env_specs(env)
    td = env.rollout(max_steps=200, break_when_any_done=True)
    info = td["next", "arm", "info"]
    keys = sorted(info.keys())
    print(f"\n{env_id}: torchrl rollout of {td.shape[0]} steps, ('next', 'arm', 'info') keys {keys}, "
          f"{time.perf_counter() - start:.1f} s")
    # One whole episode: done on the last step only, and every value what octobench reported.
    done = td["next", "done"].reshape(-1)
    assert done[-1] and not done[:-1].any()
    n_arms = base.config.n_arms
    episode = base.batch.task.episode  # the rollout's episode (rollout stops without a reset)
    steps = td.shape[0]
    assert info["collected"].shape == (steps, n_arms)
    assert steps == episode["steps"][0] <= 180
    assert info["collected"].sum().item() == episode["food_collected"][0] == \
        info["episode_food_collected"][-1, 0].item()
    team = info["team_reward"]
    assert (team == team[:, :1]).all()  # the same team reward for every arm
    rewards = td["next", "arm", "reward"].reshape(steps, n_arms)
    torch.testing.assert_close(rewards.sum(dim=1), team[:, 0], rtol=1e-5, atol=1e-5)
    assert team[:, 0].double().sum().item() == pytest.approx(episode["return"][0], abs=1e-3)
    assert info["episode_steps"][-1, 0].item() == steps
    # Every flat key of octobench's infos, no more (the spec comes from reset's infos).
    _, reset_infos = base.reset(seed=0)
    assert set(keys) == set(reset_infos[base.possible_agents[0]]) >= {"team_reward", "collected"}


@pytest.mark.filterwarnings(TORCHRL_VERSION_WARNING)
def test_torchrl_runs_episode_after_episode_of_a_plain_make():
    """``PettingZooWrapper(octobench.make(id))``, no argument of ours: a rollout that does not
    stop at episode ends resets the env and goes on, each episode's last step carrying its
    totals."""
    base, env = _torchrl_env("octobench/forage-2arm-v1")
    td = env.rollout(2 * 180 + 20, break_when_any_done=False)
    done = td["next", "done"].reshape(-1)
    assert done.nonzero().reshape(-1).tolist() == [179, 359]
    info = td["next", "arm", "info"]
    team = td["next", "arm", "reward"].reshape(len(done), -1).double().sum(dim=1)
    for start, end in ((0, 179), (180, 359)):
        assert info["episode_steps"][end, 0].item() == 180
        assert info["episode_return"][end, 0].item() == pytest.approx(
            team[start:end + 1].sum().item(), abs=1e-2)  # float32 rewards and infos
    assert info["episode_steps"][-1, 0].item() == 20  # the third episode, under way


@pytest.mark.filterwarnings(TORCHRL_VERSION_WARNING)
def test_torchrl_rollout_of_an_obstacle_id_carries_the_contact_and_stuck_keys():
    """The obstacle ids' extra infos (contact, distinct stuck reaches, divergence) go through
    torchrl's specs, and their per-step values add up to the episode totals octobench keeps."""
    from torchrl.envs.utils import check_env_specs

    base, env = _torchrl_env(OBSTACLE_ID, seed=OBSTACLE_SEED, max_cycles=OBSTACLE_STEPS)
    torch.manual_seed(0)  # torchrl's random actions
    td = env.rollout(max_steps=2 * OBSTACLE_STEPS, break_when_any_done=True)  # the seed's episode
    info = td["next", "arm", "info"]
    assert {"contact", "encounters", "stuck", "stuck_final_shape", "diverged",
            "episode_stuck_reaches", "episode_diverged_reaches"} <= set(info.keys())
    episode = base.batch.task.episode_stats()
    assert td.shape[0] == OBSTACLE_STEPS
    for step_key, total in (("encounters", "obstacle_encounters"), ("stuck", "stuck_reaches"),
                            ("stuck_final_shape", "stuck_final_shape"),
                            ("diverged", "diverged_reaches")):
        assert info[step_key].sum().item() == episode[total][0] == \
            info[f"episode_{total}"][-1, 0].item(), step_key
    assert 0 < episode["stuck_reaches"][0] < episode["obstacle_encounters"][0]
    check_env_specs(env)


@pytest.mark.filterwarnings(TORCHRL_VERSION_WARNING)
def test_torchrl_still_crashes_on_the_nested_episode_dict():
    """Canary for ``episode_dict=True``: if torchrl ever takes a nested info that reset lacks,
    this fails, and the option could be offered to torchrl users too."""
    from torchrl.envs.utils import check_env_specs

    _, env = _torchrl_env("octobench/forage-1arm-v1", episode_dict=True)
    check_env_specs(env)  # three steps: passes
    with pytest.raises(RuntimeError, match="Could not infer dtype of dict"):
        env.rollout(max_steps=200, break_when_any_done=True)
