"""The shipped checkpoints (PPO and BenchMARL): loadable, described, and rebuilt by the command
they record."""

import dataclasses
import json
import shlex
import subprocess
import sys

import pytest
import torch

import octobench
from baselines.checkpoints import CHECKPOINTS
from baselines.ppo import PPOConfig, PPOPolicy, load_checkpoint
from baselines.registry import OBSTACLE_TRACK
from octobench.bench.core.baselines import baseline, registered, train_command
from octobench.numeric_mode import why_not_reproducible
from tests.commands import parsed
from tests.portability import VARIATIONS, variation_env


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
    # recorded before the flag grammar of docs/cli.md: the same command in its old spelling
    assert parsed(info["command"]) == parsed(train_command(name, env_id, seed, info["iterations"]))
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
    own = parsed(info.get("benchmarl_command", info["command"]))
    assert (own["algorithm"], own["env"], own["train_seed"]) == (algorithm, env_id, seed)
    if "benchmarl_command" in info:
        train = parsed(info["command"])
        assert (train["command"], train["policy"], train["env"], train["train_seed"]) == \
            ("train", name, env_id, seed)
    assert (info["algorithm"], info["env_id"], info["seed"]) == (algorithm, env_id, seed)
    # stopped by the env-step budget (then it was reached) or by the clock (then it was not)
    assert info["stopped_by"] in ("max_env_steps", "max_minutes")
    assert (info["env_steps"] >= info["max_env_steps"]) == (info["stopped_by"] == "max_env_steps")
    assert info["git"]["commit"]  # the commit it trained at
    assert path.with_name(f"seed_{seed}.curves.csv").is_file()
    assert BenchmarlPolicy(path, env_id).algorithm == algorithm  # loads against its env


E2E = "octobench/forage-1arm-e2e-v0"


def _retrain_e2e(out, env: dict[str, str] | None = None) -> dict:
    """e2e seed 0 retrained into ``out`` by the command its shipped json records, in a process of
    its own (environment ``env``, default this one's): so in the pinned numeric mode ``octobench
    train`` starts in, whatever code-path variables it is given. Its ``train.json``, with
    ``out``: the run directory."""
    info = json.loads(checkpoint_path("e2e", E2E, 0).with_suffix(".json").read_text())
    words = shlex.split(info["command"])
    assert words[0] == "octobench"
    argv = [w for w in words[1:] if w != "--ship"] + ["--out", str(out)]
    subprocess.run([sys.executable, "-c", "from octobench.cli import main; main()", *argv],
                   check=True, cwd=out, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    return {**json.loads((out / "train.json").read_text()), "out": out}


def _assert_rebuilds_the_shipped_weights(retrained: dict) -> None:
    path = checkpoint_path("e2e", E2E, 0)
    recorded = json.loads(path.with_suffix(".json").read_text()).get("numeric_mode")
    reason = why_not_reproducible(recorded, retrained["numeric_mode"])
    if reason is not None:
        pytest.skip(f"not bit for bit here: {reason} (docs/protocol.md, What rebuilds bit for bit)")
    shipped = load_checkpoint(path)["actor_state_dict"]
    again = load_checkpoint(retrained["out"] / retrained["checkpoint"])["actor_state_dict"]
    assert shipped.keys() == again.keys()
    for key, value in shipped.items():
        assert torch.equal(value, again[key]), key


@pytest.fixture(scope="module")
def retrained_e2e(tmp_path_factory) -> dict:
    return _retrain_e2e(tmp_path_factory.mktemp("e2e-seed-0"))


@pytest.mark.slow
def test_retraining_reproduces_a_shipped_checkpoint_bit_for_bit(retrained_e2e):
    _assert_rebuilds_the_shipped_weights(retrained_e2e)


@pytest.mark.slow
@pytest.mark.parametrize("variation", [name for name in VARIATIONS if name != "host"])
def test_retraining_is_bit_for_bit_under_a_forced_code_path(variation, tmp_path):
    """The pinned mode holds whatever code path the machine would take: about 50 s a path."""
    (tmp_path / "out").mkdir()
    _assert_rebuilds_the_shipped_weights(_retrain_e2e(tmp_path / "out", variation_env(variation, tmp_path)))


#: Episodes each checkpoint of :func:`test_a_retrained_seed_lies_within_the_shipped_seeds_spread`
#: is evaluated on, and the metric it compares.
SPREAD_EPISODES = 20
SPREAD_METRIC = "food_collected_pct"


@pytest.mark.slow
def test_a_retrained_seed_lies_within_the_shipped_seeds_spread(retrained_e2e):
    """The weaker promise, which holds where the bits may not: the retrained seed's mean lies
    within the shipped seeds' range, widened on each side by the range itself."""
    def mean(checkpoint, seed: int) -> float:
        frame = octobench.evaluate("e2e", E2E, SPREAD_EPISODES, checkpoint=str(checkpoint), seed=seed)
        return float(frame.loc[frame["metric"] == SPREAD_METRIC, "value"].mean())

    shipped = [mean(checkpoint_path("e2e", E2E, s), s) for s in baseline("e2e").shipped_seeds(E2E)]
    again = mean(retrained_e2e["out"] / retrained_e2e["checkpoint"], 0)
    low, high = min(shipped), max(shipped)
    width = high - low
    assert low - width <= again <= high + width, (again, shipped)


def test_every_version_of_an_id_trains_with_its_tuned_settings():
    from baselines.ppo_settings import EQUAL_BUDGET_IDS, TUNED, id_name, settings_for

    assert id_name("octobench/forage-4arm-obstacles-static-v2") == "octobench/forage-4arm-obstacles-static"
    pairs = [(old, spec.superseded_by or old.replace("-v0", "-v1"))
             for old, spec in octobench.envs.REGISTRY.items() if old.endswith("-v0")
             and spec.control == "hierarchical" and "obstacles" not in old]
    assert len(pairs) == 8
    for old, new in pairs:
        for policy in ("ppo-central", "ppo-decentral"):
            if (policy, new) in TUNED:  # retuned by the equal tuning protocol
                assert settings_for(policy, new) == {**settings_for(policy, old),
                                                     **TUNED[policy, new]}, (policy, new)
            else:
                assert settings_for(policy, new) == settings_for(policy, old), (policy, new)
    # the protocol's choice for ppo-decentral differs from v0's settings on every campaign id
    assert all(settings_for("ppo-decentral", i) != settings_for("ppo-decentral", i[:-1] + "0")
               for i in EQUAL_BUDGET_IDS)
    assert settings_for("ppo-decentral", "octobench/forage-4arm-obstacles-static-v2") == settings_for(
        "ppo-decentral", "octobench/forage-4arm-obstacles-static-v1") != {}
