"""The torchrl env over the batched core (``octobench.make_torchrl``,
:mod:`octobench.integrations.torchrl`): torchrl's own spec check on every hierarchical id, row by
row the PettingZoo env's episodes for the same seeds and actions, partial resets that leave the
other rows alone, the training seeds, and errors that name the bad input."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

import octobench

torch = pytest.importorskip("torch")
pytest.importorskip("torchrl", reason="torchrl is not installed (interop extra)")

from torchrl.envs.utils import check_env_specs  # noqa: E402

from octobench.integrations import torchrl as otr  # noqa: E402

HIERARCHICAL = [i for i, s in octobench.REGISTRY.items() if s.control == "hierarchical"]
STATIC_ID, DYNAMIC_ID = "octobench/forage-2arm-v0", "octobench/forage-2arm-dynamic-v1"
E2E_ID = "octobench/forage-1arm-e2e-v0"


def seeds_of(seed: int, rows: int) -> list[int]:
    """The env seeds of rows 0..rows-1 of an env seeded ``seed`` (the training convention)."""
    return [otr.TRAIN_SEED_BASE * (seed + 1) + k for k in range(rows)]


@pytest.mark.parametrize("env_id", HIERARCHICAL)
def test_torchrls_spec_check_passes_on_every_hierarchical_id(env_id):
    env = octobench.make_torchrl(env_id, num_envs=2, seed=0)
    check_env_specs(env)
    n_arms = octobench.envs.spec(env_id).config().n_arms
    assert env.batch_size == torch.Size([2]) and env.n_arms == n_arms
    assert env.full_action_spec["arm", "action"].shape == (2, n_arms)
    # the info leaves are the episode_* keys of the PettingZoo env's infos, no more
    _, infos = octobench.make(env_id).reset(seed=0)
    expected = {k for k in infos["arm_0"] if k.startswith("episode_")}
    assert set(env.observation_spec["arm", "info"].keys()) == expected


def test_one_hot_actions_pass_the_spec_check_and_act_as_integers():
    env = octobench.make_torchrl(STATIC_ID, num_envs=2, seed=3, categorical_actions=False)
    check_env_specs(env)
    env.set_seed(3)  # the spec check played the first episodes
    same = octobench.make_torchrl(STATIC_ID, num_envs=2, seed=3)
    actions = torch.tensor([[0, 1], [1, 1]])
    a, b = env.reset(), same.reset()
    a["arm", "action"] = torch.nn.functional.one_hot(actions, 2)
    b["arm", "action"] = actions
    a, b = env.step(a)["next"], same.step(b)["next"]
    assert torch.equal(a["arm", "observation"], b["arm", "observation"])
    assert torch.equal(a["arm", "reward"], b["arm", "reward"])


@pytest.mark.parametrize("env_id", [STATIC_ID, DYNAMIC_ID])
def test_a_rollout_is_row_by_row_the_pettingzoo_envs(env_id):
    """Row k of an env seeded s plays the PettingZoo env reset with seed TRAIN_SEED_BASE (s + 1)
    + k, then reset without a seed (its generator continues): observations, rewards,
    terminations, truncations, state and the episode totals, over three episodes per row."""
    rows, seed, horizon, steps = 3, 5, 4, 11
    env = octobench.make_torchrl(env_id, num_envs=rows, seed=seed, max_cycles=horizon)
    twins = [octobench.make(env_id, max_cycles=horizon) for _ in range(rows)]
    pz_obs = [twin.reset(seed=s)[0] for twin, s in zip(twins, seeds_of(seed, rows), strict=True)]
    rng = np.random.default_rng(0)
    td = env.reset()
    for step in range(steps):
        for k, twin in enumerate(twins):
            assert np.array_equal(td["arm", "observation"][k].numpy(), np.stack(list(pz_obs[k].values())))
            assert np.array_equal(td["state"][k].numpy(), twin.state())
        actions = rng.integers(0, 2, (rows, env.n_arms))
        td["arm", "action"] = torch.from_numpy(actions)
        out, td = env.step_and_maybe_reset(td)
        nxt = out["next"]
        for k, twin in enumerate(twins):
            obs, rewards, terms, truncs, infos = twin.step(
                {a: int(actions[k, i]) for i, a in enumerate(twin.possible_agents)})
            agents = twin.possible_agents
            where = f"{env_id} row {k} step {step}"
            assert np.array_equal(nxt["arm", "observation"][k].numpy(),
                                  np.stack([obs[a] for a in agents])), where
            assert np.array_equal(nxt["state"][k].numpy(), twin.state()), where
            assert nxt["arm", "reward"][k, :, 0].tolist() == \
                torch.tensor([rewards[a] for a in agents], dtype=torch.float32).tolist(), where
            for key, flags in (("terminated", terms), ("truncated", truncs)):
                assert nxt["arm", key][k, :, 0].tolist() == [flags[a] for a in agents], where
                assert nxt[key][k, 0].item() == flags[agents[0]], where
            assert nxt["done"][k, 0].item() == (terms[agents[0]] or truncs[agents[0]]), where
            for key in env.observation_spec["arm", "info"].keys():
                assert nxt["arm", "info", key][k].tolist() == [infos[a][key] for a in agents], \
                    (where, key)
            pz_obs[k] = twin.reset()[0] if not twin.agents else obs
    assert steps > 2 * horizon  # every row went through two resets of its own generator


def row_state(env, rows) -> list[np.ndarray]:
    """Copies of the core's state of ``rows``: the task's arrays, its stats, the rows' generators."""
    task = env.batch.task
    state = [np.array(a[:, rows] if name == "stats" else a[rows])
             for name, a in task.task_state._asdict().items()]
    state += [np.array(v[rows]) for v in task.extra_stats.values()]
    return state + [np.array([str(task._rngs[r].bit_generator.state) for r in rows])]


@pytest.mark.parametrize("mask_key", ["_reset", ("arm", "_reset")])
def test_a_partial_reset_leaves_the_other_rows_untouched(mask_key):
    rows, seed = 4, 2
    env = octobench.make_torchrl(STATIC_ID, num_envs=rows, seed=seed)
    twin = octobench.make_torchrl(STATIC_ID, num_envs=rows, seed=seed)
    rng = np.random.default_rng(1)
    td, td_twin = env.reset(), twin.reset()
    for _ in range(3):
        actions = torch.from_numpy(rng.integers(0, 2, (rows, env.n_arms)))
        td["arm", "action"] = td_twin["arm", "action"] = actions
        td, td_twin = env.step(td)["next"], twin.step(td_twin)["next"]
    kept, reset = [0, 2, 3], [1]
    before = row_state(env, kept)
    mask = torch.zeros((rows, 1) if mask_key == "_reset" else (rows, env.n_arms, 1), dtype=torch.bool)
    mask[reset] = True
    td[mask_key] = mask
    td = env.reset(td)
    for a, b in zip(before, row_state(env, kept), strict=True):
        assert np.array_equal(a, b)
    # the kept rows read as before; the reset row starts an episode
    for key in (("arm", "observation"), "state", ("arm", "info", "episode_return")):
        assert torch.equal(td[key][kept], td_twin[key][kept]), key
    assert td["arm", "info", "episode_steps"][reset].eq(0).all()
    assert not torch.equal(td["arm", "observation"][reset], td_twin["arm", "observation"][reset])
    # and go on as if nothing happened
    for _ in range(3):
        actions = torch.from_numpy(rng.integers(0, 2, (rows, env.n_arms)))
        td["arm", "action"] = td_twin["arm", "action"] = actions
        td, td_twin = env.step(td)["next"], twin.step(td_twin)["next"]
        for key in (("arm", "observation"), ("arm", "reward"), ("arm", "info", "episode_return")):
            assert torch.equal(td[key][kept], td_twin[key][kept]), key
    assert td["arm", "info", "episode_steps"][:, 0].tolist() == [6, 3, 6, 6]


def test_rollouts_reset_finished_rows_and_log_their_episodes():
    """torchrl's rollout without breaking resets the finished rows through '_reset' (done on
    the step that ends them, the episode's totals in that step's info)."""
    env = octobench.make_torchrl(STATIC_ID, num_envs=2, seed=0, max_cycles=3)
    td = env.rollout(7, break_when_any_done=False)
    done = td["next", "done"][..., 0]
    assert done[:, 2].all() and done[:, 5].all() and done.sum() == 4
    steps = td["next", "arm", "info", "episode_steps"][..., 0]
    assert steps.tolist() == [[1, 2, 3, 1, 2, 3, 1]] * 2
    returns = td["next", "arm", "info", "episode_return"][..., 0]
    rewards = td["next", "arm", "reward"][..., 0].double().sum(-1)  # the team reward
    torch.testing.assert_close(returns[:, 2], rewards[:, :3].sum(1), rtol=0, atol=1e-4)


def test_the_team_reward_puts_the_sum_of_the_shares_on_every_arm():
    """reward="team": each arm's reward is the team's, the sum of the shares the default gives;
    everything else in the rollout is the same."""
    actions = torch.tensor([[0, 1, 1, 0], [1, 1, 0, 0]] * 5).reshape(5, 2, 4)
    rollouts = {}
    for reward in otr.REWARDS:
        env = octobench.make_torchrl("octobench/forage-4arm-v1", num_envs=2, seed=3, reward=reward)
        td, steps = env.reset(), []
        for a in actions:
            td["arm", "action"] = a
            out, td = env.step_and_maybe_reset(td)
            steps.append(out["next"].clone())
        rollouts[reward] = torch.stack(steps)
    own, team = (rollouts[r]["arm", "reward"][..., 0] for r in ("own", "team"))
    assert (own != own[..., :1]).any()  # the shares differ between arms
    torch.testing.assert_close(team, own.sum(-1, keepdim=True).expand_as(own), rtol=0, atol=1e-5)
    for key in (("arm", "observation"), "state", "done", ("arm", "info", "episode_return")):
        assert torch.equal(rollouts["own"][key], rollouts["team"][key])
    with pytest.raises(ValueError, match=r"reward = 'shared' is invalid: expected one of"):
        octobench.make_torchrl(STATIC_ID, reward="shared")


def test_seeds_follow_the_training_convention():
    assert otr.TRAIN_SEED_BASE == 1_000_003
    ppo = pytest.importorskip("baselines.ppo")
    assert otr.TRAIN_SEED_BASE == ppo.TRAIN_SEED_BASE
    env = octobench.make_torchrl(STATIC_ID, num_envs=3)
    assert env.set_seed(4) != 4  # torchrl's next seed for another env
    first = env.reset()["arm", "observation"]
    for k, s in enumerate(seeds_of(4, 3)):
        obs, _ = octobench.make(STATIC_ID).reset(seed=s)
        assert np.array_equal(first[k].numpy(), np.stack(list(obs.values())))
    assert seeds_of(0, 1)[0] > 10**6 and s < seeds_of(5, 1)[0]  # above the evaluation seeds,
    # below the next training seed's rows
    # a later reset continues the generators; set_seed again replays the first episodes
    assert not torch.equal(env.reset()["arm", "observation"], first)
    env.set_seed(4)
    assert torch.equal(env.reset()["arm", "observation"], first)
    # no seed: each row's first episode is drawn from a fresh generator, not an evaluation seed
    eval_obs, _ = octobench.make(STATIC_ID).reset(seed=0)
    unseeded = octobench.make_torchrl(STATIC_ID, num_envs=1).reset()["arm", "observation"][0]
    assert not np.array_equal(unseeded.numpy(), np.stack(list(eval_obs.values())))


def test_tensors_go_to_the_given_device():
    env = octobench.make_torchrl(STATIC_ID, num_envs=2, device="cpu", seed=0)
    assert env.device == torch.device("cpu")
    td = env.rand_step(env.reset())
    assert all(t.device == torch.device("cpu")
               for t in td.values(include_nested=True, leaves_only=True))
    assert env.full_observation_spec["state"].device == torch.device("cpu")


def test_bad_actions_are_named_and_step_nothing():
    env = octobench.make_torchrl(STATIC_ID, num_envs=2, seed=0)
    td = env.reset()
    before = row_state(env, [0, 1])
    bad = {
        "shape": (torch.zeros((2, 2, 1), dtype=torch.int64), r"shape \(2, 2, 1\); expected \(2, 2\)"),
        "value": (torch.tensor([[0, 1], [2, 0]]), r"arm_0 \(episode row 1\) is 2: expected 0 "
                                                 r"\(reach all\) or 1 \(crawl\)"),
        "float": (torch.zeros((2, 2)), r"dtype torch.float32; expected integers"),
        "bool": (torch.zeros((2, 2), dtype=torch.bool), r"dtype torch.bool"),
    }
    for action, message in bad.values():
        step_td = td.clone()
        step_td["arm", "action"] = action
        with pytest.raises(ValueError, match=message):
            env.step(step_td)
    with pytest.raises(KeyError, match=r"no \('arm', 'action'\) entry"):
        env._step(td.exclude(("arm", "action")))
    for a, b in zip(before, row_state(env, [0, 1]), strict=True):
        assert np.array_equal(a, b)
    one_hot = octobench.make_torchrl(STATIC_ID, num_envs=2, seed=0, categorical_actions=False)
    with pytest.raises(ValueError, match=r"arm_1 \(episode row 0\) is \[1, 1\]: expected one-hot"):
        one_hot._actions(torch.tensor([[[1, 0], [1, 1]], [[0, 1], [1, 0]]]))


def test_stepping_a_finished_or_unreset_row_is_refused():
    env = octobench.make_torchrl(STATIC_ID, num_envs=2, seed=0, max_cycles=1)
    td = env.full_action_spec.zero()
    with pytest.raises(RuntimeError, match=r"rows \[0, 1\] have ended \(or were never reset\)"):
        env.step(td)
    td = env.reset()
    td["arm", "action"] = torch.zeros((2, 2), dtype=torch.int64)
    td = env.step(td)["next"]
    td["arm", "action"] = torch.zeros((2, 2), dtype=torch.int64)
    with pytest.raises(RuntimeError, match=r"rows \[0, 1\] have ended"):
        env.step(td)


def test_bad_arguments_are_named():
    with pytest.raises(ValueError, match=r"forage-1arm-e2e-v0.*end-to-end.*hierarchical ids"):
        octobench.make_torchrl(E2E_ID)
    with pytest.raises(KeyError, match="is not registered"):
        octobench.make_torchrl("octobench/forage-3arm-v0")
    with pytest.raises(ValueError, match=r"num_envs = 0 is invalid: expected an integer >= 1"):
        octobench.make_torchrl(STATIC_ID, num_envs=0)
    with pytest.raises(ValueError, match=r"seed = -1 is invalid: expected None or an integer >= 0"):
        octobench.make_torchrl(STATIC_ID, seed=-1)
    with pytest.raises(TypeError, match=r"\['episode_dict'\]: those belong to octobench.make"):
        octobench.make_torchrl(STATIC_ID, episode_dict=True)
    with pytest.raises(TypeError, match="unknown overrides"):
        octobench.make_torchrl(STATIC_ID, n_fod=3)
    env = octobench.make_torchrl(STATIC_ID, seed=0)
    with pytest.raises(TypeError, match="unexpected arguments"):
        env.reset(seed=3)


def test_the_top_level_name_loads_torchrl_only_when_used():
    code = ("import sys, octobench; before = 'torchrl' in sys.modules or 'torch' in sys.modules; "
            "f = octobench.make_torchrl; print(before, 'torchrl' in sys.modules, f.__module__)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["False", "True", "octobench.integrations.torchrl"]
    assert "make_torchrl" in octobench.__all__


def test_a_missing_torchrl_names_the_extra():
    code = ("import sys; sys.modules['torchrl'] = None\n"
            "try:\n    import octobench.integrations.torchrl\n"
            "except ImportError as exc:\n    print(exc)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert "needs torchrl: pip install 'octobench[interop]'" in out.stdout


def test_saved_episodes_continue_on_another_env_of_the_same_id_and_rows():
    """``save_episodes``/``load_episodes`` (what a resumed training restores): an env loaded with
    another's episodes steps as that one does; an env of other rows refuses them, unchanged."""
    envs = [otr.make_torchrl("octobench/forage-2arm-v1", num_envs=3, seed=s, max_cycles=20)
            for s in (5, 9)]
    td = envs[0].reset()
    envs[1].reset()
    crawl = torch.ones((3, 2), dtype=torch.int64)
    for _ in range(3):
        td = envs[0].step_and_maybe_reset(td.set(("arm", "action"), crawl))[1]
    envs[1].load_episodes(envs[0].save_episodes())
    for _ in range(25):  # past the end of the 20-step episodes: the resets continue too
        a, b = (env.step_and_maybe_reset(td.clone().set(("arm", "action"), crawl)) for env in envs)
        assert (a[0]["next"] == b[0]["next"]).all() and (a[1] == b[1]).all()
        td = a[1]
    other = otr.make_torchrl("octobench/forage-2arm-v1", num_envs=2, seed=5, max_cycles=20)
    before = other.save_episodes()
    with pytest.raises(ValueError, match=r"saved episodes \(3 rows\) do not fit this env \(2 "
                                         r"rows of octobench/forage-2arm-v1\)"):
        other.load_episodes(envs[0].save_episodes())
    assert other.save_episodes() == before
