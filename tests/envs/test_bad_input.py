"""Bad input raises a message that names what is at fault and what was expected, and changes
nothing: after the error the env (or batch) continues exactly like a twin that never saw it."""

from __future__ import annotations

import math

import numpy as np
import pytest

from octobench.envs import REGISTRY, EnvSpec, make, make_batch, register
from tests.envs import assert_dicts_equal, assert_step_outputs_equal

ENV_ID = "octobench/forage-2arm-v0"
E2E_ID = "octobench/forage-1arm-e2e-v0"
WARMUP = [{"arm_0": 1, "arm_1": 0}, {"arm_0": 0, "arm_1": 1}, {"arm_0": 1, "arm_1": 1}]


def snapshot(batch) -> list[np.ndarray]:
    """Everything a step reads or writes, of a ForagingBatch (or EndToEndBatch)."""
    task = batch.task
    arrays = [task.food, task.alive, task.crawl_counts, task.steps, task.prev_actions,
              batch.shapes, batch.observations(), batch.state(),
              *(task.episode[k] for k in sorted(task.episode))]
    if hasattr(batch, "activation"):
        arrays.append(batch.activation)
    return [np.array(a, copy=True) for a in arrays]


def assert_snapshots_equal(a: list[np.ndarray], b: list[np.ndarray]) -> None:
    assert len(a) == len(b)
    for k, (x, y) in enumerate(zip(a, b, strict=True)):
        assert np.array_equal(x, y), f"array {k} changed"


def twins(env_id: str, warmup: list[dict]):
    envs = [make(env_id), make(env_id)]
    for env in envs:
        env.reset(seed=4)
        for actions in warmup:
            env.step(actions)
    return envs


def assert_twins_continue_alike(env, twin, actions: dict) -> None:
    assert env.agents == twin.agents
    assert_snapshots_equal(snapshot(env.batch), snapshot(twin.batch))
    out_a, out_b = env.step(actions), twin.step(actions)
    for part_a, part_b in zip(out_a, out_b, strict=True):
        assert_dicts_equal(part_a, part_b)
    assert_snapshots_equal(snapshot(env.batch), snapshot(twin.batch))


# ---- PettingZoo env: discrete actions -----------------------------------------------------------
BAD_DISCRETE = [
    pytest.param({"arm_0": 0, "arm_1": 0, "arm_9": 0}, ValueError, ["arm_9", "live agents"],
                 id="unknown-agent"),
    pytest.param({"arm_0": 0}, ValueError, ["arm_1", "missing"], id="missing-agent"),
    pytest.param({"arm_0": 2, "arm_1": 0}, ValueError, ["arm_0", "Discrete(2)"], id="two"),
    pytest.param({"arm_0": 0, "arm_1": -1}, ValueError, ["arm_1", "Discrete(2)"], id="minus-one"),
    pytest.param({"arm_0": 0.5, "arm_1": 0}, ValueError, ["arm_0", "Discrete(2)"], id="half"),
    pytest.param({"arm_0": 0, "arm_1": float("nan")}, ValueError, ["arm_1", "Discrete(2)"],
                 id="nan"),
    pytest.param({"arm_0": True, "arm_1": 0}, ValueError, ["arm_0", "Discrete(2)"], id="bool"),
    pytest.param({"arm_0": np.array([0, 1]), "arm_1": 0}, ValueError, ["arm_0", "Discrete(2)"],
                 id="array"),
    pytest.param({"arm_0": 0, "arm_1": "1"}, ValueError, ["arm_1", "Discrete(2)"], id="string"),
    pytest.param([0, 1], TypeError, ["dict", "list"], id="list-not-dict"),
    pytest.param(np.array([0, 1]), TypeError, ["dict", "ndarray"], id="array-not-dict"),
]


@pytest.mark.parametrize(("actions", "error", "words"), BAD_DISCRETE)
def test_bad_discrete_actions_raise_and_change_nothing(actions, error, words):
    env, twin = twins(ENV_ID, WARMUP)
    with pytest.raises(error) as info:
        env.step(actions)
    for word in words:
        assert word in str(info.value), (word, str(info.value))
    assert_twins_continue_alike(env, twin, {"arm_0": 0, "arm_1": 1})


def test_numpy_integer_actions_are_accepted():
    env, twin = twins(ENV_ID, WARMUP)
    out_a = env.step({"arm_0": np.int64(0), "arm_1": np.int32(1)})
    out_b = twin.step({"arm_0": 0, "arm_1": 1})
    assert out_a[1] == out_b[1]
    assert_snapshots_equal(snapshot(env.batch), snapshot(twin.batch))


def test_step_after_the_episode_ended_raises():
    env = make(ENV_ID, max_cycles=3)
    env.reset(seed=0)
    for _ in range(3):
        env.step({a: 0 for a in env.agents})
    assert env.agents == []
    before = snapshot(env.batch)
    with pytest.raises(RuntimeError, match="reset"):
        env.step({"arm_0": 0, "arm_1": 0})
    with pytest.raises(RuntimeError):
        env.step({})
    assert_snapshots_equal(before, snapshot(env.batch))


def test_step_before_reset_raises():
    with pytest.raises(RuntimeError):
        make(ENV_ID).step({"arm_0": 0, "arm_1": 0})


@pytest.mark.parametrize("seed", [-1, 1.5, "3"])
def test_bad_reset_seed_raises(seed):
    env, twin = twins(ENV_ID, WARMUP)
    with pytest.raises(ValueError, match="seed"):
        env.reset(seed=seed)
    assert_twins_continue_alike(env, twin, {"arm_0": 1, "arm_1": 0})


# ---- PettingZoo env: end-to-end Box actions -----------------------------------------------------
def e2e_action(value: float = 0.0, size: int = 34, dtype=np.float32) -> np.ndarray:
    a = np.full(size, value, dtype=dtype)
    return a


BAD_BOX = [
    pytest.param(e2e_action(size=33), id="short"),
    pytest.param(e2e_action(size=35), id="long"),
    pytest.param(e2e_action()[None], id="two-d"),
    pytest.param(np.r_[e2e_action(size=33), np.nan].astype(np.float32), id="nan-crawl-score"),
    pytest.param(np.r_[np.nan, e2e_action(size=33)].astype(np.float32), id="nan-coefficient"),
    pytest.param(np.r_[np.inf, e2e_action(size=33)].astype(np.float32), id="inf"),
    pytest.param(e2e_action(4.5), id="above-bound"),
    pytest.param(np.r_[e2e_action(size=33), -1.5].astype(np.float32), id="crawl-below"),
    pytest.param(e2e_action(dtype=np.int64), id="integer-dtype"),
    pytest.param(0.0, id="scalar"),
    pytest.param(1, id="discrete-style"),
]


@pytest.mark.parametrize("action", BAD_BOX)
def test_bad_e2e_actions_raise_and_change_nothing(action):
    warmup = [{"arm_0": np.r_[np.full(33, 0.3), -0.5].astype(np.float32)},
              {"arm_0": np.r_[np.zeros(33), 0.5].astype(np.float32)}]
    env, twin = twins(E2E_ID, warmup)
    with pytest.raises(ValueError) as info:
        env.step({"arm_0": action})
    assert "arm_0" in str(info.value) and "Box(" in str(info.value), str(info.value)
    assert_twins_continue_alike(env, twin, {"arm_0": np.r_[np.full(33, -0.2), -0.5].astype(np.float32)})


# ---- make, config and registry ------------------------------------------------------------------
def test_unknown_override_raises_type_error_naming_it():
    with pytest.raises(TypeError, match="n_fod"):
        make(ENV_ID, n_fod=3)
    with pytest.raises(TypeError, match="render"):
        make_batch(ENV_ID, 2, render_mode="rgb_array")


@pytest.mark.parametrize(("field", "value", "shown"), [
    ("n_food", 0, "0"),
    ("n_food", 2.5, "2.5"),
    ("n_food", True, "True"),
    ("physics", "fast", "'fast'"),
    ("gamma", math.nan, "nan"),
    ("gamma", -1.0, "-1.0"),
    ("phi", math.inf, "inf"),
    ("capture_radius", 0.0, "0.0"),
    ("observed_food", 0, "0"),
    ("max_cycles", 0, "0"),
    ("arm_directions_deg", (0.0, 360.0), "(0.0, 360.0)"),
])
def test_invalid_config_values_raise_naming_field_and_value(field, value, shown):
    with pytest.raises(ValueError) as info:
        make(ENV_ID, **{field: value})
    message = str(info.value)
    name = "max_steps" if field == "max_cycles" else field
    assert f"ForagingConfig.{name} = {shown}" in message, message
    assert "expected" in message


def test_too_much_food_for_the_arena_raises():
    with pytest.raises(ValueError, match="n_food"):
        make(ENV_ID, n_food=10_000)


def test_unknown_id_raises_key_error_listing_ids():
    with pytest.raises(KeyError) as info:
        make("octobench/nope-v0")
    message = str(info.value)
    assert "octobench/nope-v0" in message
    for env_id in REGISTRY:
        assert env_id in message
    with pytest.raises(KeyError, match="nope"):
        make_batch("octobench/nope-v0", 2)


@pytest.mark.parametrize(("written", "nearest"), [
    ("forage-2arm-v0", "octobench/forage-2arm-v0"),
    ("octobench/forage-2arms-v0", "octobench/forage-2arm-v0"),
    ("octobench/forage-2arm-v9", "octobench/forage-2arm-v1"),       # the newest of its versions
    ("octobench/forage-4arm-obstacles-v7", "octobench/forage-4arm-obstacles-v2")])
def test_an_id_written_almost_right_is_refused_with_the_nearest_one(written, nearest):
    """Ids are written with their namespace everywhere; a bare or mistyped one is named, a
    version that does not exist by the newest that is not legacy."""
    with pytest.raises(KeyError, match=f"did you mean '{nearest}'"):
        make(written)


def test_registering_a_duplicate_id_raises():
    before = dict(REGISTRY)
    with pytest.raises(ValueError, match="already registered"):
        register(EnvSpec(ENV_ID, "2arm"))
    with pytest.raises(ValueError, match="scenario"):
        register(EnvSpec("octobench/test-only-v0", "9arm"))
    assert REGISTRY == before


def test_e2e_rejects_dynamic_physics():
    with pytest.raises(ValueError, match="physics"):
        make(E2E_ID, physics="dynamic")


# ---- the batched core ---------------------------------------------------------------------------
def batch_twins(env_id: str, n: int = 3):
    batches = [make_batch(env_id, n), make_batch(env_id, n)]
    for b in batches:
        b.reset(seeds=[1, 2, 3][:n])
        for actions in ([[1, 0]] * n, [[0, 1]] * n):
            if env_id == E2E_ID:
                b.step(np.where(np.asarray(actions)[:, :1, None] > 0, 0.5, -0.5)
                       * np.ones((n, 1, 34), np.float32))
            else:
                b.step(np.asarray(actions))
    return batches


BAD_BATCH = [
    pytest.param(np.zeros((3, 3), np.int64), "shape", id="too-many-arms"),
    pytest.param(np.zeros((2, 2), np.int64), "shape", id="too-few-rows"),
    pytest.param(np.zeros(6, np.int64), "shape", id="flat"),
    pytest.param(np.zeros((3, 2)), "dtype", id="float"),
    pytest.param(np.zeros((3, 2), bool), "dtype", id="bool"),
    pytest.param(np.array([[0, 1], [1, 2], [0, 0]]), "arm_1 (episode 1)", id="two"),
    pytest.param(np.array([[0, 1], [1, 1], [-1, 0]]), "arm_0 (episode 2)", id="minus-one"),
    pytest.param(np.array([["0", "1"]] * 3), "dtype", id="strings"),
]


@pytest.mark.parametrize(("actions", "words"), BAD_BATCH)
def test_bad_batch_actions_raise_and_change_nothing(actions, words):
    batch, twin = batch_twins(ENV_ID)
    with pytest.raises(ValueError, match=words.replace("(", r"\(").replace(")", r"\)")):
        batch.step(actions)
    assert_snapshots_equal(snapshot(batch), snapshot(twin))
    good = np.array([[0, 1], [1, 0], [1, 1]])
    assert_step_outputs_equal(batch.step(good), twin.step(good))
    assert_snapshots_equal(snapshot(batch), snapshot(twin))


BAD_E2E_BATCH = [
    pytest.param(np.zeros((3, 1, 33), np.float32), "shape", id="shape"),
    pytest.param(np.zeros((3, 1, 34), np.int64), "dtype", id="integer"),
    pytest.param(np.where(np.arange(34) == 5, np.nan, 0.0)[None, None].repeat(3, 0), "arm_0 (episode 0)",
                 id="nan"),
    pytest.param(np.concatenate([np.zeros((2, 1, 34)), np.full((1, 1, 34), 4.01)]), "arm_0 (episode 2)",
                 id="out-of-bounds"),
]


@pytest.mark.parametrize(("actions", "words"), BAD_E2E_BATCH)
def test_bad_e2e_batch_actions_raise_and_change_nothing(actions, words):
    batch, twin = batch_twins(E2E_ID)
    with pytest.raises(ValueError, match=words.replace("(", r"\(").replace(")", r"\)")):
        batch.step(actions)
    assert_snapshots_equal(snapshot(batch), snapshot(twin))
    good = np.full((3, 1, 34), 0.1, np.float32)
    batch.step(good)
    twin.step(good)
    assert_snapshots_equal(snapshot(batch), snapshot(twin))


@pytest.mark.parametrize(("indices", "seeds"), [
    pytest.param([3], [0], id="index-out-of-range"),
    pytest.param([0.5], [0], id="float-index"),
    pytest.param([0, 1], [0], id="seed-count"),
    pytest.param(np.array([True, False]), [0], id="bool-mask-shape"),
])
def test_bad_batch_reset_raises_and_changes_nothing(indices, seeds):
    batch, twin = batch_twins(ENV_ID)
    with pytest.raises(ValueError):
        batch.reset(indices, seeds)
    assert_snapshots_equal(snapshot(batch), snapshot(twin))


@pytest.mark.parametrize("seeds", [pytest.param([7, -1, 9], id="negative"),
                                   pytest.param([7, 1.5, 9], id="float")])
def test_bad_batch_reset_seed_changes_nothing(seeds):
    batch, twin = batch_twins(ENV_ID)
    with pytest.raises((ValueError, TypeError)):
        batch.reset(seeds=seeds)
    assert_snapshots_equal(snapshot(batch), snapshot(twin))


def test_unshipped_nnes_weights_or_an_unknown_arctangent_are_named():
    with pytest.raises(ValueError, match=r"nnes_weights = 'nnes-v9' is not shipped; expected one of "
                                         r"\['nnes-v0', 'nnes-v1'\]"):
        make(ENV_ID, nnes_weights="nnes-v9")
    with pytest.raises(ValueError, match="ForagingConfig.obstacle_angles = 'libm' is invalid"):
        make(ENV_ID, obstacle_angles="libm")
