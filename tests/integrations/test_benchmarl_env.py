"""The env of BenchMARL's octobench tasks (``OctobenchTaskClass.get_env_fun``): one vectorised
torchrl env of ``num_envs`` episodes, as VMAS's, with the specs BenchMARL reads; step by step the
PettingZoo env's episodes for the same seeds and actions, through the transforms BenchMARL adds,
with per-arm rewards that sum to the team reward."""

from __future__ import annotations

import numpy as np
import pytest

import octobench

torch = pytest.importorskip("torch")
pytest.importorskip("benchmarl", reason="BenchMARL is not installed (benchmarl extra)")

from torchrl.envs import Compose, TransformedEnv  # noqa: E402

from octobench.integrations import benchmarl as bm  # noqa: E402
from octobench.integrations.torchrl import TRAIN_SEED_BASE, OctobenchTorchRLEnv  # noqa: E402

pytestmark = pytest.mark.filterwarnings("ignore::DeprecationWarning")  # torchrl's SyncDataCollector
ENV_ID = "octobench/forage-2arm-v1"


def task_env(rows: int, seed: int, **overrides):
    task = bm.make_task(ENV_ID, **overrides)
    return task, task.get_env_fun(num_envs=rows, continuous_actions=False, seed=seed, device="cpu")()


def test_the_task_env_is_one_vectorised_env_with_the_specs_benchmarl_reads():
    task, env = task_env(3, seed=0)
    pz = octobench.make(ENV_ID)
    d = pz.observation_space("arm_0").shape[0]
    assert isinstance(env, OctobenchTorchRLEnv) and env.batch_size == torch.Size([3])
    assert task.group_map(env) == {"arm": list(pz.possible_agents)} == {"arm": ["arm_0", "arm_1"]}
    assert task.observation_spec(env)["arm", "observation"].shape == (2, d)
    assert set(task.observation_spec(env)["arm"].keys()) == {"observation"}
    assert task.state_spec(env)["state"].shape == (2 * d,)
    action = task.action_spec(env)["arm", "action"]
    assert action.shape == (2,) and action.space.n == 2 and action.dtype == torch.int64
    _, infos = pz.reset(seed=0)
    assert set(task.info_spec(env)["arm", "info"].keys()) == {
        k for k in infos["arm_0"] if k.startswith("episode_")}
    # the reward group: one reward per arm, in the group, no team reward beside it
    assert env.reward_keys == [("arm", "reward")]
    assert env.full_reward_spec_unbatched["arm", "reward"].shape == (2, 1)
    assert task.max_steps(env) == pz.config.max_steps == 180
    # every call builds the same seeded rows; the rows draw different episodes
    again = task.get_env_fun(num_envs=3, continuous_actions=False, seed=0, device="cpu")()
    first = env.reset()["arm", "observation"]
    assert torch.equal(first, again.reset()["arm", "observation"])
    assert not torch.equal(first[0], first[1])
    with pytest.raises(ValueError, match="continuous ones are not offered"):
        task.get_env_fun(num_envs=3, continuous_actions=True, seed=0, device="cpu")
    with pytest.raises(ValueError, match=r"\['episode_dict'\] belong to octobench.make"):
        bm.make_task(ENV_ID, episode_dict=True)


def test_the_task_trains_on_the_team_reward_when_asked():
    """``make_task(id, reward="team")``: every arm's reward in the task env is the team's (the
    sum of the shares the default task gives) for the same seeds and actions."""
    (_, own), (_, team) = task_env(2, seed=1), task_env(2, seed=1, reward="team")
    assert team.reward == "team" and own.reward == "own"
    a, b = own.reset(), team.reset()
    for step in range(6):
        action = torch.tensor([[step % 2, 1], [1, 0]])
        a["arm", "action"], b["arm", "action"] = action, action.clone()
        a, b = own.step(a)["next"], team.step(b)["next"]
        shares = a["arm", "reward"][..., 0]
        assert torch.allclose(b["arm", "reward"][..., 0], shares.sum(-1, keepdim=True).expand(2, 2),
                              rtol=0, atol=1e-5)
        assert torch.equal(a["arm", "observation"], b["arm", "observation"])
    with pytest.raises(ValueError, match=r"reward = 'mean' is invalid: expected one of"):
        bm.make_task(ENV_ID, reward="mean")


def test_benchmarls_experiment_steps_the_env_itself_not_a_serial_env_of_copies(tmp_path):
    from benchmarl.algorithms import MappoConfig
    from benchmarl.experiment import Experiment, ExperimentConfig
    from benchmarl.models import MlpConfig

    config = ExperimentConfig.get_from_yaml()
    for name, value in {**bm.FIXED, "save_folder": str(tmp_path), "on_policy_n_envs_per_worker": 4,
                        "on_policy_collected_frames_per_batch": 8, "evaluation_episodes": 2}.items():
        setattr(config, name, value)
    experiment = Experiment(task=bm.make_task(ENV_ID), algorithm_config=MappoConfig.get_from_yaml(),
                            model_config=MlpConfig.get_from_yaml(), seed=0, config=config,
                            critic_model_config=MlpConfig.get_from_yaml())
    try:
        env = experiment.env_func()
        assert isinstance(env, TransformedEnv) and isinstance(env.base_env, OctobenchTorchRLEnv)
        assert env.batch_size == torch.Size([4])
        assert experiment.test_env.batch_size == torch.Size([2])
        assert experiment.state_spec["state"].shape == (2 * env.base_env.batch.observation_space.shape[0],)
    finally:
        experiment.close()


def test_the_task_env_plays_the_pettingzoo_env_step_by_step():
    """Row k of the task's env seeded s plays ``octobench.make(id)`` reset with seed
    TRAIN_SEED_BASE (s + 1) + k, then reset without a seed: observations, state, per-arm
    rewards, done / terminated / truncated (group and root), for the same actions, over every
    row's first whole episode and into its second; BenchMARL's episode reward (its RewardSum
    transform) is each arm's running return, and the arms' rewards sum to the team reward."""
    rows, seed = 3, 7
    task, base = task_env(rows, seed)
    env = TransformedEnv(base, Compose(*task.get_env_transforms(base),
                                       task.get_reward_sum_transform(base)))
    twins = [octobench.make(ENV_ID) for _ in range(rows)]
    seeds = [TRAIN_SEED_BASE * (seed + 1) + k for k in range(rows)]
    pz_obs = [twin.reset(seed=s)[0] for twin, s in zip(twins, seeds, strict=True)]
    agents = twins[0].possible_agents
    returns = torch.zeros((rows, len(agents)), dtype=torch.float32)
    episodes = np.zeros(rows, dtype=int)
    rng = np.random.default_rng(0)
    td, step = env.reset(), 0
    while episodes.min() < 1 or step < task.max_steps(base) + 5:
        for k, twin in enumerate(twins):
            assert np.array_equal(td["arm", "observation"][k].numpy(),
                                  np.stack([pz_obs[k][a] for a in agents])), (k, step)
            assert np.array_equal(td["state"][k].numpy(), twin.state()), (k, step)
        actions = rng.integers(0, 2, (rows, len(agents)))
        td["arm", "action"] = torch.from_numpy(actions)
        out, td = env.step_and_maybe_reset(td)
        nxt = out["next"]
        for k, twin in enumerate(twins):
            obs, rewards, terms, truncs, infos = twin.step(
                {a: int(actions[k, i]) for i, a in enumerate(agents)})
            where = f"row {k} step {step}"
            assert np.array_equal(nxt["arm", "observation"][k].numpy(),
                                  np.stack([obs[a] for a in agents])), where
            reward = torch.tensor([rewards[a] for a in agents], dtype=torch.float32)
            assert torch.equal(nxt["arm", "reward"][k, :, 0], reward), where
            assert float(reward.double().sum()) == pytest.approx(infos[agents[0]]["team_reward"],
                                                                 abs=1e-5), where
            returns[k] += reward
            assert torch.equal(nxt["arm", "episode_reward"][k, :, 0], returns[k]), where
            flags = {"terminated": [terms[a] for a in agents], "truncated": [truncs[a] for a in agents]}
            flags["done"] = [t or u for t, u in zip(flags["terminated"], flags["truncated"], strict=True)]
            for key, values in flags.items():
                assert nxt["arm", key][k, :, 0].tolist() == values, (where, key)
                assert nxt[key][k, 0].item() == values[0], (where, key)
            if flags["done"][0]:
                assert nxt["arm", "info", "episode_return"][k, 0].item() == pytest.approx(
                    infos[agents[0]]["episode_return"])
                episodes[k] += 1
                returns[k] = 0
                pz_obs[k] = twin.reset()[0]
            else:
                pz_obs[k] = obs
        step += 1
    assert episodes.min() >= 1 and step > task.max_steps(base)
