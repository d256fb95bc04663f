"""`ArmBatch.advance_until_settled`: the sampled advance the dynamic reach primitive runs on."""

import numpy as np
import pytest

from octobench.sim import ArmBatch, ArmConfig, SimulationDivergedError

CONFIG = ArmConfig()


def _reaching_pair() -> ArmBatch:
    arms = ArmBatch(CONFIG, n_arms=2)
    alpha = np.zeros((2, 3, CONFIG.n_voronoi))
    alpha[0, 0] = 0.4
    alpha[1, 2] = 0.8
    arms.set_activations(alpha)
    return arms


def test_it_equals_a_loop_of_advance_calls_bit_for_bit():
    a, b = _reaching_pair(), _reaching_pair()
    tips, elapsed = a.advance_until_settled(0.5, 0.01, settle_speed=0.0)  # never settles
    np.testing.assert_allclose(elapsed, 0.5)
    assert tips.shape == (50, 2, 2)
    for k in range(50):
        b.advance(0.01)
        np.testing.assert_array_equal(tips[k], b.tip_positions)
    for x, y in zip(a.state, b.state, strict=True):
        np.testing.assert_array_equal(x, y)
    np.testing.assert_allclose(a.time, b.time)


def test_it_stops_once_every_node_is_slower_than_the_settle_speed():
    arms = _reaching_pair()
    tips, elapsed = arms.advance_until_settled(8.0, 0.005, settle_speed=0.002, min_duration=0.1)
    assert np.all((0.1 <= elapsed) & (elapsed < 8.0)) and len(tips) == round(elapsed.max() / 0.005)
    assert np.sqrt((arms.velocities**2).sum(axis=1)).max() <= 0.002
    np.testing.assert_allclose(arms.time, elapsed)
    # a second call, from (nearly) rest, ends soon: the speed test is instantaneous, so an arm
    # caught at a turning point of its last slow swing may swing on a little
    _, again = arms.advance_until_settled(8.0, 0.005, settle_speed=0.002, min_duration=0.0)
    assert again.max() <= 0.1


def test_each_arm_stops_on_its_own_so_its_motion_ignores_the_batch():
    alone = ArmBatch(CONFIG, n_arms=1)
    alpha = np.zeros((3, CONFIG.n_voronoi))
    alpha[0] = 0.4
    alone.set_activations(alpha)
    pair = _reaching_pair()  # arm 0 is the same reach; arm 1 settles later
    tips_alone, t_alone = alone.advance_until_settled(8.0, 0.005, 0.002, 0.1)
    tips_pair, t_pair = pair.advance_until_settled(8.0, 0.005, 0.002, 0.1)
    assert t_pair[1] != t_pair[0] and t_pair[0] == t_alone[0]
    np.testing.assert_array_equal(tips_pair[-1, 0], tips_alone[-1, 0])
    for x, y in zip(alone.state, pair.state, strict=True):
        np.testing.assert_array_equal(x[0], y[0])


def test_divergence_restores_state_time_and_ramp():
    arms = ArmBatch(CONFIG.replace(dt=3e-3), n_arms=2)
    arms.set_activations(np.full((3, CONFIG.n_voronoi), 0.3))
    arms.advance(0.003)
    before, t_before = arms.state, arms.time
    with pytest.raises(SimulationDivergedError):
        arms.advance_until_settled(1.0, 0.03, settle_speed=0.0)
    for saved, now in zip(before, arms.state, strict=True):
        np.testing.assert_array_equal(saved, now)
    np.testing.assert_array_equal(arms.time, t_before)


@pytest.mark.parametrize("name, value", [("max_duration", -1.0), ("sample_every", float("nan")),
                                         ("settle_speed", -0.1)])
def test_bad_arguments_name_themselves(name, value):
    kwargs = {"max_duration": 1.0, "sample_every": 0.01, "settle_speed": 0.01, name: value}
    with pytest.raises(ValueError, match=name):
        ArmBatch(CONFIG).advance_until_settled(**kwargs)
