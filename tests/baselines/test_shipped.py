"""The shipped checkpoints (PPO and BenchMARL): loadable, described, and rebuilt by the command
they record."""

import dataclasses
import json

import pytest
import torch

from baselines.checkpoints import CHECKPOINTS
from baselines.ppo import PPOConfig, PPOPolicy, load_checkpoint, train
from baselines.registry import OBSTACLE_TRACK
from octobench.bench.baselines import baseline, registered, train_command


def _shipped(benchmarl: bool) -> list[tuple[str, str, int]]:
    """(name, env, seed) of the shipped checkpoints of the PPO baselines or, with True, of the
    BenchMARL ones."""
    return [(name, path.parent.name, int(path.stem.split("_")[1]))
            for name, spec in registered().items()
            if spec.trains and name.startswith("benchmarl-") == benchmarl
            for path in sorted((CHECKPOINTS / name).glob("*/seed_*.pt"))]


SHIPPED = _shipped(False)
SHIPPED_BENCHMARL = _shipped(True)


def checkpoint_path(name: str, env_id: str, seed: int):
    return baseline(name).checkpoint_path(env_id, seed)


def test_the_trained_baselines_ship_into_the_package_checkpoints():
    for name, spec in registered().items():
        if spec.trains:
            assert spec.checkpoints == CHECKPOINTS, name
            assert spec.checkpoint_path("octobench/forage-1arm-v0", 2) == \
                CHECKPOINTS / name / "forage-1arm-v0" / "seed_2.pt"


def test_every_trained_baseline_ships_three_seeds_per_supported_env():
    static = ["forage-1arm-v0", "forage-2arm-v0", "forage-4arm-v0", "forage-8arm-v0",
              "forage-2arm-sparse-v0"]
    expected = {"ppo-central": static, "ppo-decentral": static,
                "e2e": ["forage-1arm-e2e-v0"],
                **dict.fromkeys(OBSTACLE_TRACK, ["forage-4arm-obstacles-static-v1"])}
    for name, envs in expected.items():
        for env in envs:
            assert baseline(name).shipped_seeds(f"octobench/{env}") == [0, 1, 2], (name, env)


@pytest.mark.parametrize(("name", "env", "seed"), SHIPPED)
def test_a_shipped_checkpoint_records_the_command_that_rebuilds_it(name, env, seed):
    env_id = f"octobench/{env}"
    path = checkpoint_path(name, env_id, seed)
    payload = load_checkpoint(path)
    info = json.loads(path.with_suffix(".json").read_text())
    kind = OBSTACLE_TRACK.get(name, name)  # the obstacle-trained track trains its PPO kind
    config = PPOConfig.for_env(kind, env_id, seed=seed, iterations=info["iterations"])
    # the command's config (defaults + SCENARIO_SETTINGS) is the one the weights were trained with
    stored = {k: tuple(v) if isinstance(v, list) else v for k, v in payload["config"].items()}
    current = dataclasses.asdict(config)
    assert {k: current[k] for k in stored} == stored
    # fields added after the checkpoint was trained must default to the behaviour it had
    defaults = {f.name: f.default for f in dataclasses.fields(PPOConfig)}
    assert {k: current[k] for k in current.keys() - stored.keys()} == \
        {k: defaults[k] for k in current.keys() - stored.keys()}
    assert info["command"] == train_command(name, env_id, seed, info["iterations"])
    assert info["env_steps"] == config.iterations * config.num_envs * config.num_steps_per_env
    assert path.with_name(f"seed_{seed}.curves.csv").is_file()
    PPOPolicy(path, env_id)  # loads against its env


@pytest.mark.parametrize(("name", "env", "seed"), SHIPPED_BENCHMARL)
def test_a_shipped_benchmarl_checkpoint_records_its_command_budget_and_curve(name, env, seed):
    from baselines.benchmarl_policy import BenchmarlPolicy

    env_id = f"octobench/{env}"
    path = checkpoint_path(name, env_id, seed)
    info = json.loads(path.with_suffix(".json").read_text())
    algorithm = name.removeprefix("benchmarl-")
    # trained by its own command or by `octobench train`/`sweep` (which record both)
    own = f"python -m octobench.integrations.benchmarl --algorithm {algorithm} --task {env_id} " \
          f"--seed {seed} "
    assert info.get("benchmarl_command", info["command"]).startswith(own)
    if "benchmarl_command" in info:
        assert info["command"].startswith(f"octobench train {name} {env_id} --seed {seed} --iterations ")
    assert (info["algorithm"], info["env_id"], info["seed"]) == (algorithm, env_id, seed)
    # stopped by the env-step budget (then it was reached) or by the clock (then it was not)
    assert info["stopped_by"] in ("max_env_steps", "max_minutes")
    assert (info["env_steps"] >= info["max_env_steps"]) == (info["stopped_by"] == "max_env_steps")
    assert info["git"]["commit"]  # the commit it trained at
    assert path.with_name(f"seed_{seed}.curves.csv").is_file()
    assert BenchmarlPolicy(path, env_id).algorithm == algorithm  # loads against its env


@pytest.mark.slow
def test_retraining_reproduces_a_shipped_checkpoint_bit_for_bit(tmp_path):
    env_id = "octobench/forage-1arm-e2e-v0"
    shipped = load_checkpoint(checkpoint_path("e2e", env_id, 0))
    result = train(PPOConfig.for_env("e2e", env_id, seed=0, iterations=shipped["stats"]["iterations"]),
                   tmp_path, progress=False)
    again = load_checkpoint(result.checkpoint)["actor_state_dict"]
    for key, value in shipped["actor_state_dict"].items():
        assert torch.equal(value, again[key]), key
