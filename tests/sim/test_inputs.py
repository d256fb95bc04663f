"""Bad input raises clear errors that name the argument, and leaves the batch untouched."""

import numpy as np
import pytest

from octobench.sim import ArmBatch, ArmConfig, static_map


@pytest.mark.parametrize(
    ("field", "value", "allowed"),
    [
        ("length", -0.2, "> 0"),
        ("length", float("nan"), "> 0"),
        ("n_elements", 2, "[3, 10000]"),
        ("n_elements", 50.5, "integer"),
        ("tip_radius", 0.02, "at most base_radius"),
        ("density", 0.0, "> 0"),
        ("damping_rate", -1.0, ">= 0"),
        ("poisson_ratio", 0.7, "(-1, 0.5]"),
        ("muscle_offset_ratio", 1.5, "[0, 1]"),
        ("dt", 0.0, "> 0"),
        ("drag", "yes", "True or False"),
        ("lm_max_force", 10.0, "small enough"),
    ],
)
def test_invalid_config_names_the_field_the_value_and_the_range(field, value, allowed):
    with pytest.raises(ValueError) as info:
        ArmConfig(**{field: value})
    message = str(info.value)
    assert f"ArmConfig.{field}" in message and repr(value) in message and allowed in message


def test_replace_rejects_unknown_fields_by_name():
    with pytest.raises(TypeError, match="no field.*'lenght'"):
        ArmConfig().replace(lenght=1.0)


def _fresh_batch() -> ArmBatch:
    arms = ArmBatch(ArmConfig(), n_arms=2)
    alpha = np.zeros((2, 3, 99))
    alpha[:, 0] = 0.2
    arms.set_activations(alpha)
    arms.advance(0.05)
    return arms


def _assert_unchanged(arms: ArmBatch, before) -> None:
    state, activations = before
    for saved, now in zip(state, arms.state, strict=True):
        np.testing.assert_array_equal(saved, now)
    np.testing.assert_array_equal(activations, arms.activations)


@pytest.mark.parametrize(
    ("activations", "match"),
    [
        (np.zeros((2, 3, 98)), r"activations has shape \(2, 3, 98\); expected \(2, 3, 99\)"),
        (np.zeros((3, 3, 99)), r"expected \(2, 3, 99\)"),
        (np.zeros((2, 2, 99)), r"activations has shape \(2, 2, 99\)"),
        (np.full((2, 3, 99), np.nan), r"activations\[0, 0, 0\] = nan; activations must be finite"),
        (np.full((2, 3, 99), 1.5), r"activations\[0, 0, 0\] = .*1\.5.* outside the allowed range \[0, 1\]"),
        (np.full((2, 3, 99), -0.1), r"outside the allowed range \[0, 1\]"),
        ("high", r"activations must be a numeric array"),
    ],
)
def test_bad_activations_raise_and_leave_the_batch_unchanged(activations, match):
    arms = _fresh_batch()
    before = (arms.state, arms.activations)
    with pytest.raises((ValueError, TypeError), match=match):
        arms.set_activations(activations)
    _assert_unchanged(arms, before)


def test_static_map_rejects_bad_activations_by_name():
    with pytest.raises(ValueError, match="activations has shape"):
        static_map(ArmConfig(), np.zeros((3, 10)))
    with pytest.raises(ValueError, match="outside the allowed range"):
        static_map(ArmConfig(), np.full((3, 99), 2.0))


@pytest.mark.parametrize(
    ("call", "match"),
    [
        (lambda a: a.set_tip_force(np.array([[np.inf, 0.0], [0.0, 0.0]])), r"force\[0, 0\] = inf"),
        (lambda a: a.set_tip_force(np.zeros((2, 3))), r"force has shape \(2, 3\)"),
        (lambda a: a.set_clamped_end("middle"), r"end = 'middle' is invalid"),
        (lambda a: a.advance(-1.0), r"duration = -1.0 is invalid"),
        (lambda a: a.advance(float("nan")), r"duration = nan is invalid"),
        (lambda a: a.set_activations(np.zeros((3, 99)), indices=[5]), r"indices = \[5\] out of range"),
        (lambda a: a.reset(indices=[0], base_angle=np.nan), r"base_angle\[0\] = nan"),
    ],
)
def test_other_bad_inputs_raise_and_leave_the_batch_unchanged(call, match):
    arms = _fresh_batch()
    before = (arms.state, arms.activations)
    with pytest.raises((ValueError, IndexError, TypeError), match=match):
        call(arms)
    _assert_unchanged(arms, before)


def test_bad_batch_size_and_config_type():
    with pytest.raises(ValueError, match="n_arms = 0 is invalid"):
        ArmBatch(ArmConfig(), n_arms=0)
    with pytest.raises(TypeError, match="config must be an ArmConfig"):
        ArmBatch({"length": 0.2})
