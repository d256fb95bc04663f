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
    assert elapsed == pytest.approx(0.5) and tips.shape == (50, 2, 2)
    for k in range(50):
        b.advance(0.01)
        np.testing.assert_array_equal(tips[k], b.tip_positions)
    for x, y in zip(a.state, b.state, strict=True):
        np.testing.assert_array_equal(x, y)
    np.testing.assert_allclose(a.time, b.time)


def test_it_stops_once_every_node_is_slower_than_the_settle_speed():
    arms = _reaching_pair()
    tips, elapsed = arms.advance_until_settled(8.0, 0.005, settle_speed=0.002, min_duration=0.1)
    assert 0.1 <= elapsed < 8.0 and len(tips) == round(elapsed / 0.005)
    assert np.sqrt((arms.velocities**2).sum(axis=1)).max() <= 0.002
    # a second call from rest stops after the minimum duration's first sample beyond it
    _, again = arms.advance_until_settled(8.0, 0.005, settle_speed=0.002, min_duration=0.0)
    assert again == pytest.approx(0.005)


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
