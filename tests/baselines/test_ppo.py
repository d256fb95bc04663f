"""The PPO baselines (docs/protocol.md 7): the categorical distribution, tiny training runs, checkpoints, the
trained policy's sampling and the learning curves."""

from __future__ import annotations

import math
import subprocess
import sys

import numpy as np
import pytest
import torch
from torch.distributions import Categorical

import baselines.ppo as ppo
import octobench.envs
from baselines.distributions import CategoricalDistribution
from baselines.ppo import PPOConfig, PPOPolicy, load_checkpoint, read_curves, train

ONE, TWO, E2E = "octobench/forage-1arm-v0", "octobench/forage-2arm-v0", "octobench/forage-1arm-e2e-v0"
TINY = {"iterations": 2, "num_envs": 4, "num_steps_per_env": 8}
CASES = {"ppo-central": ONE, "ppo-decentral": TWO, "e2e": E2E}


@pytest.fixture(scope="module", autouse=True)
def _one_thread_no_git_diff():
    """rsl-rl's logger runs ``git status`` and ``git diff`` on the repository around its own
    install (here the octobench checkout) on every run; keep the tests off git."""
    from rsl_rl.utils.logger import Logger

    threads = torch.get_num_threads()
    torch.set_num_threads(1)  # train() is documented deterministic on one thread (and is 7x faster)
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(Logger, "_store_code_state", lambda self: [])
        yield
    torch.set_num_threads(threads)


# ---- CategoricalDistribution -------------------------------------------------------------------

def _logits(batch: int = 6, heads: int = 3, seed: int = 0) -> torch.Tensor:
    """MLP output (batch, categories, heads), as the distribution's ``input_dim`` asks."""
    return torch.randn(batch, 2, heads, generator=torch.Generator().manual_seed(seed))


def test_categorical_shapes_and_input_dim():
    dist = CategoricalDistribution(3)
    assert dist.input_dim == [2, 3]
    dist.update(_logits())
    sample = dist.sample()
    assert sample.shape == (6, 3) and sample.dtype == torch.float32
    assert set(sample.unique().tolist()) <= {0.0, 1.0}
    assert dist.log_prob(sample).shape == (6,)
    assert dist.entropy.shape == (6,)
    assert dist.mean.shape == dist.std.shape == (6, 3)
    assert len(dist.params) == 1 and dist.params[0].shape == (6, 3, 2)


def test_categorical_log_prob_matches_torch_distributions():
    raw = _logits(heads=4)
    dist = CategoricalDistribution(4)
    dist.update(raw)
    torch.manual_seed(1)
    sample = dist.sample()
    got = dist.log_prob(sample)
    assert torch.isfinite(got).all()
    reference = Categorical(logits=raw.transpose(1, 2)).log_prob(sample.long()).sum(dim=-1)
    torch.testing.assert_close(got, reference)
    # by hand: log softmax over the two categories, picked and summed over heads
    logp = torch.log_softmax(raw, dim=1)                         # (batch, categories, heads)
    by_hand = logp.gather(1, sample.long()[:, None, :]).squeeze(1).sum(dim=-1)
    torch.testing.assert_close(got, by_hand)


def test_categorical_mean_and_std_are_those_of_the_crawl_probability():
    raw = _logits()
    dist = CategoricalDistribution(3)
    dist.update(raw)
    p = torch.softmax(raw, dim=1)[:, 1, :]
    torch.testing.assert_close(dist.mean, p)
    torch.testing.assert_close(dist.std, torch.sqrt(p * (1 - p)))


def test_categorical_entropy_of_uniform_logits_is_heads_log_2():
    dist = CategoricalDistribution(5)
    dist.update(torch.zeros(3, 2, 5))
    torch.testing.assert_close(dist.entropy, torch.full((3,), 5 * math.log(2.0)))


def test_categorical_kl_is_zero_for_itself_and_positive_otherwise():
    dist = CategoricalDistribution(3)
    dist.update(_logits(seed=0))
    p = dist.params
    dist.update(_logits(seed=1))
    q = dist.params
    torch.testing.assert_close(dist.kl_divergence(p, p), torch.zeros(6))
    kl = dist.kl_divergence(p, q)
    assert kl.shape == (6,) and (kl > 0).all()


def test_categorical_deterministic_output_is_the_argmax():
    raw = _logits(batch=20)
    dist = CategoricalDistribution(3)
    expected = raw.argmax(dim=1).to(torch.float32)
    torch.testing.assert_close(dist.deterministic_output(raw), expected)
    torch.testing.assert_close(dist.as_deterministic_output_module()(raw), expected)


def test_categorical_init_starts_near_fifty_fifty():
    mlp = torch.nn.Sequential(torch.nn.Linear(4, 8), torch.nn.ReLU(), torch.nn.Linear(8, 6))
    CategoricalDistribution(3).init_mlp_weights(mlp)
    assert torch.count_nonzero(mlp[2].bias) == 0
    dist = CategoricalDistribution(3)
    dist.update(mlp(torch.randn(10, 4)).reshape(10, 2, 3))
    assert ((dist.mean - 0.5).abs() < 0.05).all()


# ---- tiny training runs ------------------------------------------------------------------------

@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    """policy -> checkpoint path of a tiny run."""
    out = {}
    for policy, env_id in CASES.items():
        result = train(PPOConfig(policy=policy, env_id=env_id, **TINY),
                       tmp_path_factory.mktemp(policy), progress=False)
        out[policy] = result
    return out


@pytest.mark.parametrize("policy", list(CASES))
def test_tiny_train_writes_a_checkpoint_that_acts(trained, policy):
    result = trained[policy]
    env_id = CASES[policy]
    assert result.checkpoint.is_file() and result.checkpoint.name == "checkpoint.pt"
    assert (result.checkpoint.parent / "tensorboard").is_dir()
    assert result.env_steps == TINY["iterations"] * TINY["num_steps_per_env"] * TINY["num_envs"]
    payload = load_checkpoint(result.checkpoint)
    assert payload["env_id"] == env_id and payload["config"]["policy"] == policy
    batch = octobench.envs.make_batch(env_id, 5)
    batch.reset(seeds=list(range(5)))
    actions = PPOPolicy(result.checkpoint, env_id, seed=0).act(batch.observations())
    n_arms = batch.n_arms
    if policy == "e2e":
        assert actions.shape == (5, n_arms, batch.action_space.shape[0])
        assert np.issubdtype(actions.dtype, np.floating) and np.isfinite(actions).all()
    else:
        assert actions.shape == (5, n_arms) and actions.dtype == np.int64
        assert set(np.unique(actions)) <= {0, 1}
        batch.step(actions)  # the env accepts them


def test_e2e_policy_actions_lie_in_the_action_box(trained):
    batch = octobench.envs.make_batch(E2E, 64)
    batch.reset(seeds=list(range(64)))
    actions = PPOPolicy(trained["e2e"].checkpoint, E2E, seed=0).act(batch.observations())
    space = batch.action_space
    assert (actions >= space.low).all() and (actions <= space.high).all()
    batch.step(actions)


def test_e2e_checkpoint_evaluates_through_the_runner(trained):
    from octobench.bench.core.runner import Unit, evaluate

    records = evaluate(Unit(E2E, "e2e", 0, trained["e2e"].checkpoint), [0, 1], batch_size=2)
    assert len(records) == 2


@pytest.mark.parametrize("policy", ["ppo-central", "ppo-decentral"])
def test_discrete_checkpoints_evaluate_through_the_runner(trained, policy):
    from octobench.bench.core.runner import Unit, evaluate

    unit = Unit(CASES[policy], policy, 0, trained[policy].checkpoint)
    records = evaluate(unit, [0, 1], batch_size=2)
    assert [r["episode_seed"] for r in records] == [0, 1]
    assert all(r["policy"] == policy and r["train_seed"] == 0 for r in records)
    again = evaluate(unit, [0, 1], batch_size=2)   # sampled with a generator seeded 0: repeats
    assert [r["net_energy"] for r in records] == [r["net_energy"] for r in again]


@pytest.mark.parametrize("policy", ["ppo-central", "ppo-decentral"])
def test_deterministic_policy_acts_with_the_mode(trained, policy):
    env_id = CASES[policy]
    batch = octobench.envs.make_batch(env_id, 8)
    batch.reset(seeds=list(range(8)))
    obs = batch.observations()
    a = PPOPolicy(trained[policy].checkpoint, env_id, deterministic=True)
    b = PPOPolicy(trained[policy].checkpoint, env_id, seed=123, deterministic=True)
    np.testing.assert_array_equal(a.act(obs), a.act(obs))
    np.testing.assert_array_equal(a.act(obs), b.act(obs))


@pytest.mark.parametrize("policy", list(CASES))
def test_sampling_repeats_from_its_seed_and_differs_with_another(trained, policy):
    env_id = CASES[policy]
    batch = octobench.envs.make_batch(env_id, 64)
    batch.reset(seeds=list(range(64)))
    obs = batch.observations()
    ckpt = trained[policy].checkpoint
    first = [PPOPolicy(ckpt, env_id, seed=3).act(obs) for _ in range(2)]
    np.testing.assert_array_equal(*first)
    other = PPOPolicy(ckpt, env_id, seed=4).act(obs)
    assert not np.array_equal(first[0], other)
    # a policy's successive draws differ (its generator advances)
    policy_ = PPOPolicy(ckpt, env_id, seed=3)
    assert not np.array_equal(policy_.act(obs), policy_.act(obs))


def test_same_config_trains_bit_identical_actors(tmp_path):
    config = PPOConfig(policy="ppo-central", env_id=ONE, seed=5, **TINY)
    a = load_checkpoint(train(config, tmp_path / "a", progress=False).checkpoint)["actor_state_dict"]
    b = load_checkpoint(train(config, tmp_path / "b", progress=False).checkpoint)["actor_state_dict"]
    assert a.keys() == b.keys()
    assert all(torch.equal(a[k], b[k]) for k in a)
    other = PPOConfig(policy="ppo-central", env_id=ONE, seed=6, **TINY)
    c = load_checkpoint(train(other, tmp_path / "c", progress=False).checkpoint)["actor_state_dict"]
    assert not all(torch.equal(a[k], c[k]) for k in a)


def test_decentral_training_is_deterministic(tmp_path):
    config = PPOConfig(policy="ppo-decentral", env_id=TWO, seed=1, **TINY)
    a = load_checkpoint(train(config, tmp_path / "a", progress=False).checkpoint)["actor_state_dict"]
    b = load_checkpoint(train(config, tmp_path / "b", progress=False).checkpoint)["actor_state_dict"]
    assert all(torch.equal(a[k], b[k]) for k in a)


def test_a_snapshot_is_the_policy_a_shorter_training_ends_with(tmp_path):
    """``snapshot_at``: the policy after the first iteration reaching the asked env steps (32
    per iteration here: 33 -> after 2 of 3 iterations), the weights a 2-iteration run ends with;
    the final checkpoint is the 3-iteration run's, unchanged by taking snapshots."""
    config = PPOConfig(policy="ppo-decentral", env_id=TWO, seed=2, **{**TINY, "iterations": 3})
    result = train(config, tmp_path / "snap", progress=False, snapshot_at=(33,))
    [(at, steps, path)] = result.snapshots
    assert (at, steps, path.name) == (33, 64, "snapshot_33.pt")
    shorter = train(PPOConfig(policy="ppo-decentral", env_id=TWO, seed=2, **TINY),
                    tmp_path / "short", progress=False)
    snap, two = (load_checkpoint(p) for p in (path, shorter.checkpoint))
    assert snap["stats"]["env_steps"] == 64 and snap["stats"]["iterations"] == 2
    assert all(torch.equal(v, two["actor_state_dict"][k]) for k, v in snap["actor_state_dict"].items())
    plain = train(config, tmp_path / "plain", progress=False)
    final, again = (load_checkpoint(p)["actor_state_dict"] for p in (result.checkpoint, plain.checkpoint))
    assert all(torch.equal(v, again[k]) for k, v in final.items())
    with pytest.raises(ValueError, match=r"snapshot_at = 96 is invalid: the training's 3 iterations "
                                         r"of 32 env steps end at 96"):
        train(config, tmp_path / "late", progress=False, snapshot_at=(96,))


def test_the_first_training_in_a_process_trains_what_a_later_one_does(tmp_path):
    """In a fresh process (where the env's NN-ES is loaded for the first time, after the seed),
    two trainings of one config give the same weights: a run does not depend on what the
    process did before (a sweep's Ray worker trains several)."""
    script = f"""
import torch
from rsl_rl.utils.logger import Logger
Logger._store_code_state = lambda self: []
torch.set_num_threads(1)
from baselines.ppo import PPOConfig, train, load_checkpoint
config = PPOConfig(policy="ppo-decentral", env_id="octobench/forage-2arm-v1", seed=2, **{TINY!r})
a, b = (load_checkpoint(train(config, r"{tmp_path}" + f"/{{i}}", progress=False).checkpoint)
        ["actor_state_dict"] for i in range(2))
print(all(torch.equal(a[k], b[k]) for k in a))
"""
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                          timeout=300, check=True)
    assert done.stdout.strip().splitlines()[-1] == "True"


def _spy_share_trunk(monkeypatch) -> list:
    seen = []
    original = ppo._share_trunk

    def spy(alg, *args, **kwargs):
        original(alg, *args, **kwargs)
        seen.append(alg)

    monkeypatch.setattr(ppo, "_share_trunk", spy)
    return seen


def test_shared_trunk_shares_the_first_two_linear_layers(tmp_path, monkeypatch):
    seen = _spy_share_trunk(monkeypatch)
    train(PPOConfig(policy="ppo-central", env_id=TWO, **TINY), tmp_path, progress=False)
    assert len(seen) == 1
    alg = seen[0]
    actor = [m for m in alg.actor.mlp if isinstance(m, torch.nn.Linear)]
    critic = [m for m in alg.critic.mlp if isinstance(m, torch.nn.Linear)]
    assert [m.out_features for m in actor] == [32, 32, 16, 2 * 2]
    assert [m.out_features for m in critic] == [32, 32, 16, 1]
    for k in range(2):
        assert critic[k] is actor[k]
        assert critic[k].weight is actor[k].weight and critic[k].bias is actor[k].bias
    assert critic[2] is not actor[2] and critic[3] is not actor[3]
    optimised = [p for group in alg.optimizer.param_groups for p in group["params"]]
    assert len({id(p) for p in optimised}) == len(optimised)        # each parameter once
    every = {id(p) for p in [*alg.actor.parameters(), *alg.critic.parameters()]}
    assert {id(p) for p in optimised} == every


def test_shared_trunk_is_not_applied_off_ppo_central(tmp_path, monkeypatch):
    seen = _spy_share_trunk(monkeypatch)
    train(PPOConfig(policy="ppo-decentral", env_id=TWO, **TINY), tmp_path / "d", progress=False)
    train(PPOConfig(policy="ppo-central", env_id=ONE, shared_trunk=False, **TINY), tmp_path / "c",
          progress=False)
    assert seen == []


def test_on_one_arm_ppo_central_with_its_own_critic_trains_ppo_decentrals_weights(tmp_path):
    # One arm: the joint row is the arm's row and state() is its observation, so the two
    # adapters must feed rsl-rl the same data and train bit-identical actors.
    central = train(PPOConfig(policy="ppo-central", env_id=ONE, shared_trunk=False, **TINY),
                    tmp_path / "c", progress=False)
    decentral = train(PPOConfig(policy="ppo-decentral", env_id=ONE, **TINY), tmp_path / "d",
                      progress=False)
    a = load_checkpoint(central.checkpoint)["actor_state_dict"]
    b = load_checkpoint(decentral.checkpoint)["actor_state_dict"]
    assert a.keys() == b.keys()
    for key in a:
        assert torch.equal(a[key], b[key]), key


@pytest.mark.parametrize(("policy", "env_id"), [("ppo-central", E2E), ("ppo-decentral", E2E), ("e2e", ONE)])
def test_training_rejects_a_policy_the_env_does_not_support_before_it_starts(policy, env_id, tmp_path):
    config = PPOConfig(policy=policy, env_id=env_id, **TINY)   # the config alone is fine
    with pytest.raises(ValueError, match=f"{policy} does not support {env_id}"):
        train(config, tmp_path / "run", progress=False)
    assert not (tmp_path / "run").exists()


def test_building_a_ppo_config_builds_no_env(monkeypatch):
    def refuse(*args, **kwargs):
        raise AssertionError("PPOConfig built an env")

    monkeypatch.setattr(octobench.envs, "make", refuse)
    monkeypatch.setattr(octobench.envs, "make_batch", refuse)
    PPOConfig(policy="e2e", env_id=E2E)
    PPOConfig.for_env("ppo-central", TWO)


def test_ppo_config_validation():
    with pytest.raises(ValueError, match="policy"):
        PPOConfig(policy="ppo")
    with pytest.raises(ValueError, match="iterations"):
        PPOConfig(iterations=0)
    with pytest.raises(ValueError, match="num_envs"):
        PPOConfig(num_envs=1.5)


# ---- learning curves ---------------------------------------------------------------------------

def test_read_curves_of_a_tiny_run_has_the_columns(trained):
    frame = read_curves(trained["ppo-central"].checkpoint.parent / "tensorboard")
    assert list(frame.columns) == ["step", "metric", "value"]
    assert set(frame["metric"]) <= set(ppo.CURVE_TAGS.values())


def test_read_curves_keeps_the_curve_tags_under_their_metric_names(tmp_path):
    from torch.utils.tensorboard import SummaryWriter

    writer = SummaryWriter(str(tmp_path))
    for step in range(3):
        writer.add_scalar("Episode/food_collected_pct", 10.0 * step, step)
        writer.add_scalar("Train/mean_reward", -1.0 - step, step)
        writer.add_scalar("Loss/value", 0.5, step)
    writer.close()
    frame = read_curves(tmp_path)
    assert list(frame.columns) == ["step", "metric", "value"]
    assert sorted(set(frame["metric"])) == ["food_collected_pct", "mean_reward"]
    food = frame[frame["metric"] == "food_collected_pct"].sort_values("step")
    assert food["step"].tolist() == [0, 1, 2]
    np.testing.assert_allclose(food["value"], [0.0, 10.0, 20.0])


def test_read_curves_of_a_run_with_finished_episodes(tmp_path):
    # 2 x 91 steps > 180 (the 1-arm episode length): each row finishes an episode in iteration 2
    config = PPOConfig(policy="ppo-central", env_id=ONE, iterations=2, num_envs=2, num_steps_per_env=91,
                       num_learning_epochs=1, num_mini_batches=1)
    result = train(config, tmp_path, progress=False)
    frame = read_curves(tmp_path / "tensorboard")
    assert {"food_collected_pct", "net_energy", "mean_reward"} <= set(frame["metric"])
    assert result.checkpoint.is_file()


# ---- checkpoints -------------------------------------------------------------------------------

def test_corrupt_checkpoints_raise_value_error_naming_the_file(trained, tmp_path):
    good = trained["ppo-central"].checkpoint.read_bytes()
    files = {"random.pt": np.random.default_rng(0).bytes(4096), "truncated.pt": good[: len(good) // 2],
             "empty.pt": b""}
    for name, data in files.items():
        (tmp_path / name).write_bytes(data)
    torch.save({"weights": torch.zeros(3), "epoch": 4}, tmp_path / "other.pt")
    payload = load_checkpoint(trained["ppo-central"].checkpoint)
    torch.save({**payload, "format_version": 99}, tmp_path / "future.pt")
    torch.save({k: v for k, v in payload.items() if k != "obs_dim"}, tmp_path / "lacking.pt")
    for name in [*files, "other.pt", "future.pt", "lacking.pt", "missing.pt"]:
        path = tmp_path / name
        with pytest.raises(ValueError, match=name.replace(".", r"\.")):
            load_checkpoint(path)
        with pytest.raises(ValueError, match=name.replace(".", r"\.")):
            PPOPolicy(path, ONE)


def test_weights_that_do_not_fit_the_config_raise_value_error(trained, tmp_path):
    payload = load_checkpoint(trained["ppo-central"].checkpoint)
    payload["config"] = {**payload["config"], "actor_hidden": [8, 8]}
    torch.save(payload, tmp_path / "misfit.pt")
    with pytest.raises(ValueError, match="misfit"):
        PPOPolicy(tmp_path / "misfit.pt", ONE)


def test_checkpoint_loaded_for_another_env_id_raises(trained):
    with pytest.raises(ValueError, match="forage-1arm-v0"):
        PPOPolicy(trained["ppo-central"].checkpoint, TWO)
    assert PPOPolicy(trained["ppo-central"].checkpoint).env_id == ONE  # no env id: no check


def test_checkpoint_round_trips_the_config(trained):
    policy = PPOPolicy(trained["ppo-decentral"].checkpoint, TWO)
    assert policy.config == PPOConfig(policy="ppo-decentral", env_id=TWO, **TINY)
    assert policy.stats["iterations"] == TINY["iterations"]
