"""The static map (docs/model.md 1.4) against its reference figures and closed forms."""

import numpy as np
import pytest

from octobench.sim import LM1, LM2, TM, ArmBatch, ArmConfig, static_map

CONFIG = ArmConfig()
L0 = CONFIG.length


def uniform(**levels: float) -> np.ndarray:
    alpha = np.zeros((3, CONFIG.n_voronoi))
    for name, value in levels.items():
        alpha[{"lm1": LM1, "lm2": LM2, "tm": TM}[name]] = value
    return alpha


def test_full_transverse_activation_extends_the_arm_to_the_reference_length():
    tip = static_map(CONFIG, uniform(tm=1.0)).tip[0] / L0
    assert tip[0] == pytest.approx(1.2806, abs=5e-4)
    assert tip[1] == pytest.approx(0.0, abs=1e-15)


def test_full_longitudinal_cocontraction_shortens_the_arm_to_the_reference_length():
    tip = static_map(CONFIG, uniform(lm1=1.0, lm2=1.0)).tip[0] / L0
    assert tip[0] == pytest.approx(0.8206, abs=5e-4)
    assert tip[1] == pytest.approx(0.0, abs=1e-15)


def test_uniform_stretch_matches_the_closed_form_element_by_element():
    """e = 1 / (1 + f / (E A)) with f = -tm_max_force (r / r_base)^2 and the end elements at half."""
    shape = static_map(CONFIG, uniform(tm=0.7))
    f_over_ea = -0.7 * CONFIG.tm_max_force / (CONFIG.youngs_modulus * np.pi * CONFIG.base_radius**2)
    expected = np.full(CONFIG.n_elements, 1.0 / (1.0 + f_over_ea))
    expected[[0, -1]] = 1.0 / (1.0 + 0.5 * f_over_ea)
    np.testing.assert_allclose(shape.dilatation[0], expected, rtol=1e-13)


def test_zero_activation_is_the_straight_rest_arm():
    shape = static_map(CONFIG, np.zeros((3, CONFIG.n_voronoi)))
    np.testing.assert_allclose(shape.centreline[0, 0], np.linspace(0, L0, CONFIG.n_nodes),
                               atol=1e-15)
    assert np.all(shape.centreline[0, 1] == 0.0)
    assert np.all(shape.curvature == 0.0)


def test_lm1_curls_the_arm_up_and_lm2_down():
    up = static_map(CONFIG, uniform(lm1=0.3))
    down = static_map(CONFIG, uniform(lm2=0.3))
    assert up.tip[0, 1] > 0.3 * L0 and np.all(up.curvature > 0)
    assert down.tip[0, 1] < -0.3 * L0 and np.all(down.curvature < 0)


def test_batched_map_equals_one_profile_at_a_time():
    rng = np.random.default_rng(3)
    alpha = rng.uniform(0, 1, size=(7, 3, CONFIG.n_voronoi))
    batch = static_map(CONFIG, alpha).centreline
    for b in range(7):
        np.testing.assert_array_equal(batch[b], static_map(CONFIG, alpha[b]).centreline[0])


def _timoshenko_tip_deflection(config: ArmConfig, force: float) -> float:
    """Small-load closed form for the tapered cantilever: F int (L - s)^2 / (E I) + F / (k G A) ds."""
    s = np.linspace(0.0, config.length, 400_001)
    r = config.base_radius + (config.tip_radius - config.base_radius) * s / config.length
    bend = config.youngs_modulus * np.pi * r**4 / 4
    shear = config.shear_correction * config.shear_modulus * np.pi * r**2
    return float(np.trapezoid(force * (config.length - s) ** 2 / bend + force / shear, s))


@pytest.mark.parametrize("n_elements", [100, 200])
def test_small_tip_load_matches_the_cantilever_closed_form(n_elements):
    config = ArmConfig(n_elements=n_elements)
    force = 1.0e-6  # deflection about 1e-3 L0: the linear regime
    arms = ArmBatch(config, n_arms=1)
    arms.set_tip_force([0.0, -force])
    arms.advance(8.0)
    simulated = -arms.tip_positions[0, 1]
    expected = _timoshenko_tip_deflection(config, force)
    # Measured: 0.36 % at N = 100; the discretisation error shrinks with N.
    assert simulated == pytest.approx(expected, rel=0.01 if n_elements == 100 else 0.003)
