"""Cross-validation against PyElastica 1.0.0: the same tapered arm under the same loads settles
to the same shape in PyElastica, in our dynamic ArmBatch and (muscles only) in our static map.

The acceptance bound is 1% L0 (max over nodes). The models are matched term for term, so the
measured differences are far smaller (about 1e-8 L0 or below, limited by how far the transients
have died out); MATCH_TOL_L0 guards that, so a sign or frame slip cannot hide under the 1%.
"""

import numpy as np
import pytest

pytest.importorskip("elastica")

from octobench.sim import ArmBatch, ArmConfig, rod_parameters, static_map  # noqa: E402
from octobench.validation.elastica_reference import build_elastica_arm, settle_elastica  # noqa: E402

ACCEPT_TOL_L0 = 1e-2
MATCH_TOL_L0 = 1e-4
ELASTICA_DT = 1e-4
CONFIG = ArmConfig()
L0 = CONFIG.length
N = CONFIG.n_elements
S = np.linspace(0.0, 1.0, N + 1)[1:-1]  # arc length of the Voronoi points / L0


def _ramp_lm1_tm():
    alpha = np.zeros((3, N - 1))
    alpha[0] = 0.3 * S * (3.0 - 2.0 * S) * S  # smooth ramp 0 -> 0.3
    alpha[2] = 0.2
    return alpha


def _bump_lm2():
    alpha = np.zeros((3, N - 1))
    alpha[1] = 0.5 * np.sin(np.pi * S) ** 2
    alpha[0] = 0.1 * S
    return alpha


def _ours_settled(activations=None, tip_force=None, duration=3.0):
    arms = ArmBatch(CONFIG, 1)
    if activations is not None:
        arms.set_activations(activations)
    if tip_force is not None:
        arms.set_tip_force(np.asarray(tip_force, dtype=float))
    arms.advance(duration)
    return arms.centrelines[0]


def _err(a, b):
    return float(np.abs(a - b).max() / L0)


def test_rod_parameters_match_pyelastica():
    rod = build_elastica_arm(CONFIG, dt=ELASTICA_DT).rod
    p = rod_parameters(CONFIG)
    np.testing.assert_allclose(rod.rest_lengths, p.rest_length, rtol=1e-12)
    np.testing.assert_allclose(rod.rest_voronoi_lengths, p.rest_voronoi_length, rtol=1e-12)
    # PyElastica recomputes the radius from the volume with lengths + 1e-14 m (its ghost-node
    # guard), which shifts it by about 2.5e-12 relative.
    np.testing.assert_allclose(rod.radius, p.element_radius, rtol=1e-10)
    np.testing.assert_allclose(rod.mass, 1.0 / p.inv_mass, rtol=1e-12)
    np.testing.assert_allclose(rod.shear_matrix[2, 2], p.axial_stiffness, rtol=1e-12)
    np.testing.assert_allclose(rod.shear_matrix[0, 0], p.shear_stiffness, rtol=1e-12)
    np.testing.assert_allclose(rod.shear_matrix[1, 1], p.shear_stiffness, rtol=1e-12)
    np.testing.assert_allclose(  # alpha_c = 27/28 in both
        rod.shear_matrix[0, 0] / (CONFIG.shear_modulus * np.pi * CONFIG.element_radii**2),
        27.0 / 28.0, rtol=1e-12)
    # in-plane bending is about d2 = +z (local component 1)
    np.testing.assert_allclose(rod.bend_matrix[1, 1], p.bend_stiffness, rtol=1e-12)
    np.testing.assert_allclose(rod.mass_second_moment_of_inertia[1, 1], p.inertia, rtol=1e-12)
    np.testing.assert_allclose(rod.director_collection[1], np.tile([[0.0], [0.0], [1.0]], N),
                               atol=1e-15)


@pytest.mark.parametrize("tip_force", [(0.0, -2e-3), (0.0, 2e-3), (2e-3, 0.0)],
                         ids=["down", "up", "pull"])
def test_tip_force_matches_pyelastica(tip_force):
    duration = 3.0
    ours = _ours_settled(tip_force=tip_force, duration=duration)
    theirs = settle_elastica(CONFIG, tip_force=tip_force, duration=duration, dt=ELASTICA_DT)
    err = _err(theirs, ours)
    msg = f"tip force {tip_force} N: PyElastica vs ArmBatch max node error {err:.3e} L0"
    assert err < ACCEPT_TOL_L0, msg
    assert err < MATCH_TOL_L0, msg
    if tip_force[1] != 0:  # the tip moves with the force
        assert np.sign(theirs[1, -1]) == np.sign(tip_force[1]), msg


@pytest.mark.parametrize("make_alpha, tip_sign", [(_ramp_lm1_tm, 1.0), (_bump_lm2, -1.0)],
                         ids=["lm1-ramp+tm", "lm2-bump"])
def test_muscles_match_pyelastica_and_static_map(make_alpha, tip_sign):
    alpha = make_alpha()
    duration = 5.0  # the slowest (overdamped) mode decays at about 2 1/s
    ours = _ours_settled(activations=alpha, duration=duration)
    theirs = settle_elastica(CONFIG, activations=alpha, duration=duration, dt=ELASTICA_DT)
    static = static_map(CONFIG, alpha).centreline[0]
    err_dyn = _err(theirs, ours)
    err_static = _err(theirs, static)
    msg = (f"{make_alpha.__name__}: PyElastica vs ArmBatch {err_dyn:.3e} L0, "
           f"PyElastica vs static_map {err_static:.3e} L0, "
           f"ArmBatch vs static_map {_err(ours, static):.3e} L0")
    for err in (err_dyn, err_static):
        assert err < ACCEPT_TOL_L0, msg
        assert err < MATCH_TOL_L0, msg
    assert np.sign(theirs[1, -1]) == tip_sign, msg  # LM1 curls up, LM2 down


@pytest.mark.parametrize("ramp", ["default", "step"])
def test_undamped_trajectory_matches_pyelastica_step_for_step(ramp):
    """With damping off the two integrators are the same discrete scheme, so whole trajectories
    agree to round-off (with damping they differ at O(dt): PyElastica damps after the kick, we
    split the factor around it). Muscles and a tip force together exercise every load term,
    including the muscle force-pair couple dx x f a, which vanishes at equilibrium."""
    config = CONFIG.replace(damping_rate=0.0, dt=ELASTICA_DT)
    if ramp == "step":
        config = config.replace(activation_ramp_time=0.0)
    alpha = _ramp_lm1_tm()
    tip_force = (0.0, -1e-3)
    arms = ArmBatch(config, 1)
    arms.set_activations(alpha)
    arms.set_tip_force(np.asarray(tip_force))
    arm = build_elastica_arm(config, activations=alpha, tip_force=tip_force, dt=ELASTICA_DT)
    errs = []
    for _ in range(4):
        arms.advance(0.05)
        arm.step(round(0.05 / ELASTICA_DT))
        errs.append(_err(arm.centreline, arms.centrelines[0]))
    moved = _err(arms.centrelines[0][:, -1:], np.array([[L0], [0.0]]))
    msg = f"undamped trajectory ({ramp} ramp): max error {max(errs):.3e} L0 (tip moved {moved:.3f} L0)"
    assert moved > 0.05, msg
    assert max(errs) < 1e-9, msg
