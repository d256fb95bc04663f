"""`ArmBatch.advance_until_settled`: the sampled advance the dynamic reach primitive runs on."""

import math

import numpy as np
import pytest

from octobench.sim import ArmBatch, ArmConfig, SimulationDivergedError
from octobench.sim.profiles import smooth_random_activations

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


# ---- the compiled call against the sample-by-sample loop it replaced ----------------------------
def _loop_until_settled(arms: ArmBatch, max_duration, sample_every, settle_speed, min_duration=0.0):
    """The reference: one compiled call per sample, the settle test in numpy between them."""
    n_samples = max(1, math.ceil(max_duration / sample_every - 1e-9))
    tips = np.empty((n_samples, arms.n_arms, 2))
    elapsed = np.zeros(arms.n_arms)
    active = np.ones(arms.n_arms, dtype=np.bool_)
    backup = arms._backup()
    for k in range(n_samples):
        arms._integrate(sample_every, backup, active)
        elapsed[active] += sample_every
        tips[k] = arms.tip_positions
        if (k + 1) * sample_every >= min_duration - 1e-12:
            v = arms.velocities
            active &= np.sqrt(v[:, 0] ** 2 + v[:, 1] ** 2).max(axis=1) > settle_speed
            if not active.any():
                return tips[: k + 1], elapsed
    return tips, elapsed


def _four_reaches(seed: int, obstacles: bool) -> ArmBatch:
    """Four arms with random smooth activations, two of them under an obstacle with the reflex."""
    rng = np.random.default_rng(seed)
    arms = ArmBatch(CONFIG, n_arms=4)
    if obstacles:
        y = CONFIG.node_radii[40] + 0.002
        arms.set_obstacles(np.array([[2, 0.08, 0.12, y, y + 0.05]]), indices=[0, 1])
        arms.set_reflex(True, 0.5, 0.5, indices=[1])
    arms.set_activations(smooth_random_activations(rng, 4, CONFIG.n_voronoi))
    return arms


@pytest.mark.parametrize("seed, obstacles", [(0, False), (1, True), (2, True)])
def test_the_compiled_settle_equals_the_sample_loop_bit_for_bit(seed, obstacles):
    """Three motor steps in a row (each from where the last one left), as the reach primitive
    runs them: tips, elapsed times, states, clocks and contact statistics all bit for bit."""
    new, old = _four_reaches(seed, obstacles), _four_reaches(seed, obstacles)
    rng = np.random.default_rng(100 + seed)
    for motor_step in range(3):
        if motor_step:
            alpha = smooth_random_activations(rng, 2, CONFIG.n_voronoi)
            for arms in (new, old):
                arms.set_activations(alpha, indices=[motor_step % 4, (motor_step + 2) % 4])
                arms.reset_contact_stats()
        got = new.advance_until_settled(8.0, 0.005, 0.002, 0.1)
        want = _loop_until_settled(old, 8.0, 0.005, 0.002, 0.1)
        for x, y in zip(got, want, strict=True):
            np.testing.assert_array_equal(x, y)
        for x, y in zip(new.state, old.state, strict=True):
            np.testing.assert_array_equal(x, y)
        np.testing.assert_array_equal(new.time, old.time)
        for key, value in new.contact_stats.items():
            np.testing.assert_array_equal(value, old.contact_stats[key])


def test_the_compiled_settle_diverges_like_the_sample_loop():
    """Same arm, time, quantity and value in the error, and the same restored state."""
    errors, states = [], []
    for settle in (ArmBatch.advance_until_settled, _loop_until_settled):
        arms = ArmBatch(CONFIG.replace(dt=3e-3), n_arms=3)
        alpha = np.zeros((3, 3, CONFIG.n_voronoi))
        alpha[1] = 0.3
        alpha[2, 0] = 0.9
        arms.set_activations(alpha)
        with pytest.raises(SimulationDivergedError) as info:
            settle(arms, 1.0, 0.03, 0.0)
        errors.append(str(info.value))
        states.append(arms.state)
    assert errors[0] == errors[1]
    for x, y in zip(*states, strict=True):
        np.testing.assert_array_equal(x, y)
