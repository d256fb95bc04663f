"""Obstacle contact and the sensory reflex (docs/model.md 6): `octobench.sim.contact` through `ArmBatch`
and `Reacher.dynamic`.

Geometry: the arm starts straight along +x from (0, 0), so full LM1 curls it up (+y); an
obstacle is placed just above its middle (x 0.08..0.12 m, 2 mm above the top surface there).
"""

import numpy as np
import pytest

from octobench.control.primitives import Reacher
from octobench.envs.core import shipped_controller
from octobench.sim import LM1, LM2, TM, ArmBatch, ArmConfig, RodState
from octobench.sim.contact import CIRCLE, NO_SECTION, RECTANGLE, reflex_activation, section_distance

CONFIG = ArmConfig()
N = CONFIG.n_elements
L = CONFIG.length
RADII = CONFIG.node_radii

#: Deepest overlap allowed at any instant while full LM1 curls the arm into an obstacle (m).
#: 0.5 mm is under 10% of the radius at mid-arm (6.5 mm) and of the radius where the arm first
#: touches (nodes 43-54, 6.1-7.3 mm). Measured (default config, dt 2e-4 s, omega_c 2000 rad/s):
#: 0.312 mm for the rectangle and 0.204 mm for the circle, both at the *tip* node (r = 1 mm) as
#: the curling tip whips into the obstacle, i.e. 31% and 20% of the tip's own radius.
PENETRATION_TOL_M = 0.5e-3
#: Overlap allowed on any node after 2 s of pushing, when the arm has come (nearly) to rest
#: pressed against the obstacle (m). Measured: 0.050 mm (rectangle, node 67, r = 4.6 mm, 1%)
#: and 0.078 mm (circle, tip node, r = 1 mm, 8%).
RESTING_PENETRATION_TOL_M = 0.2e-3
#: 3 s after the contact ends (the obstacle moved away or removed), the arm is back at the settled
#: shape of its prescribed activation within this distance (L0). Measured: 2e-5 L0 either way.
RELEASE_TOL_L0 = 1e-3

_Y_TOP = RADII[40] + 0.002  # 2 mm above the arm's top surface over x = 0.08..0.12 m (nodes 40-60)
RECT = np.array([RECTANGLE, 0.08, 0.12, _Y_TOP, _Y_TOP + 0.05])
CIRC = np.array([CIRCLE, 0.10, _Y_TOP + 0.02, 0.02, 0.0])  # its bottom touches y = _Y_TOP
FAR = np.array([CIRCLE, 5.0, 5.0, 0.1, 0.0])  # 25 arm lengths away: never touched

FULL_LM1 = np.zeros((3, CONFIG.n_voronoi))
FULL_LM1[LM1] = 1.0
MIXED = np.zeros((3, CONFIG.n_voronoi))
MIXED[LM1] = 0.5
MIXED[TM, :50] = 0.3


def _batch(sections=None, reflex=None, alpha=FULL_LM1, n_arms=1) -> ArmBatch:
    arms = ArmBatch(CONFIG, n_arms)
    if sections is not None:
        arms.set_obstacles(np.atleast_2d(sections))
    if reflex is not None:
        arms.set_reflex(*reflex)
    arms.set_activations(alpha)
    return arms


def _distances(row: np.ndarray, centreline: np.ndarray) -> np.ndarray:
    """Signed distance (m) of every node (2, N+1) to the section's surface."""
    return np.array([section_distance(row, centreline[0, i], centreline[1, i])[0]
                     for i in range(centreline.shape[1])])


@pytest.fixture(scope="module")
def pushed():
    """Full LM1 for 2 s into the rectangle (arm 0) and the circle (arm 1), no reflex."""
    arms = ArmBatch(CONFIG, n_arms=2)
    arms.set_obstacles(RECT[None], indices=[0])
    arms.set_obstacles(CIRC[None], indices=[1])
    arms.set_activations(FULL_LM1)
    arms.advance(2.0)
    return arms


@pytest.fixture(scope="module")
def reacher():
    return Reacher(shipped_controller(CONFIG), CONFIG)


# ---- 1. no penetration ------------------------------------------------------------------------
@pytest.mark.parametrize("arm, row", [(0, RECT), (1, CIRC)], ids=["rectangle", "circle"])
def test_pushing_into_an_obstacle_penetrates_less_than_the_tolerance(pushed, arm, row):
    stats = pushed.contact_stats
    assert stats["contact_steps"][arm] > 0
    assert 0.0 < stats["max_penetration_m"][arm] < PENETRATION_TOL_M
    assert stats["max_force_n"][arm] > 0.0
    assert 0 < stats["first_contact_node"][arm] <= N  # it touched
    gap = _distances(row, pushed.centrelines[arm]) - RADII
    assert gap.min() >= -RESTING_PENETRATION_TOL_M
    assert gap.min() < 0.0  # still pressed against it at the end


def test_without_an_obstacle_the_same_activation_passes_through_that_space():
    """The obstacles of the test above are in the way: unobstructed, the arm crosses them."""
    arms = _batch()
    deepest = np.zeros(2)
    for _ in range(20):
        arms.advance(0.1)
        for k, row in enumerate((RECT, CIRC)):
            deepest[k] = max(deepest[k], (RADII - _distances(row, arms.centrelines[0])).max())
    assert (deepest > 10 * PENETRATION_TOL_M).all()


# ---- 2. no force without contact --------------------------------------------------------------
@pytest.mark.parametrize("sections", [None, FAR[None], np.zeros((2, 5))],
                         ids=["none", "far", "kind-0"])
def test_no_contact_means_no_force_and_no_statistics(sections):
    arms = _batch(sections, alpha=MIXED)
    arms.advance(1.0)
    assert np.abs(arms.centrelines[0, :, -1] - [L, 0.0]).max() > 0.05 * L  # it moved
    forces = arms.contact_forces()
    assert forces.shape == (1, 2, N + 1)
    np.testing.assert_array_equal(forces, 0.0)
    stats = arms.contact_stats
    assert stats["contact_steps"][0] == 0 and stats["reflex_steps"][0] == 0
    assert stats["max_penetration_m"][0] == 0.0 and stats["max_force_n"][0] == 0.0
    assert stats["first_contact_node"][0] == N + 1


@pytest.mark.parametrize("sections", [FAR[None], np.zeros((3, 5))], ids=["far", "kind-0"])
def test_an_untouched_obstacle_leaves_the_trajectory_bit_for_bit(sections):
    free, obstructed = _batch(alpha=MIXED), _batch(sections, alpha=MIXED)
    for _ in range(4):
        free.advance(0.25)
        obstructed.advance(0.25)
        for x, y in zip(free.state, obstructed.state, strict=True):
            np.testing.assert_array_equal(x, y)
    np.testing.assert_array_equal(obstructed.contact_stats["contact_steps"], 0)


def test_an_untouched_obstacle_leaves_the_trajectory_unchanged_with_the_reflex_on():
    free = _batch(reflex=(True, 0.5, 0.5), alpha=MIXED)
    obstructed = _batch(FAR[None], reflex=(True, 0.5, 0.5), alpha=MIXED)
    free.advance(0.5)
    obstructed.advance(0.5)
    assert obstructed.contact_stats["contact_steps"][0] == 0
    np.testing.assert_allclose(obstructed.centrelines, free.centrelines, rtol=0, atol=1e-9 * L)


# ---- 3. the force is normal and outward -------------------------------------------------------
def _straight_arm_against(row: np.ndarray, velocity: np.ndarray | None = None) -> ArmBatch:
    arms = ArmBatch(CONFIG)
    arms.set_obstacles(row[None])
    if velocity is not None:
        s = arms.state
        moving = np.zeros_like(s.velocity)
        moving[0] = velocity[:, None]
        arms.set_state(RodState(s.position, moving, s.theta, s.omega))
    return arms


CENTRE = np.array([0.1, RADII[50] + 0.01 - 0.001])  # a 1 cm circle overlapping node 50 by 1 mm
OVERLAPPING_CIRCLE = np.array([CIRCLE, *CENTRE, 0.01, 0.0])


def test_the_contact_force_pushes_each_overlapping_node_out_along_the_normal():
    arms = _straight_arm_against(OVERLAPPING_CIRCLE)
    x = arms.centrelines[0]
    force = arms.contact_forces()[0]
    outward = x - CENTRE[:, None]
    overlap = RADII + 0.01 - np.hypot(*outward)
    touching = overlap > 0
    assert 3 <= touching.sum() <= 20 and touching[50] and not touching[0] and not touching[-1]
    np.testing.assert_array_equal(force[:, ~touching], 0.0)
    f, o = force[:, touching], outward[:, touching]
    cross = f[0] * o[1] - f[1] * o[0]
    np.testing.assert_allclose(cross, 0.0, atol=1e-12 * np.hypot(*f).max())
    assert ((f * o).sum(axis=0) > 0).all()
    assert (f[1] < 0).all()  # the circle is above the arm: it pushes the nodes down
    # at rest, the penalty is the spring alone: k_i * overlap_i
    np.testing.assert_allclose(np.hypot(*f), arms.params.contact_stiffness[touching]
                               * overlap[touching], rtol=1e-9)


def test_the_rectangle_pushes_out_through_its_nearest_face():
    below = np.array([RECTANGLE, 0.09, 0.11, -0.05, -RADII[50] + 0.001])  # under nodes 45-55
    arms = _straight_arm_against(below)
    x = arms.centrelines[0]
    force = arms.contact_forces()[0]
    # independent geometry: the offset from the nearest point of the box (the node is outside)
    offset = np.stack([x[0] - np.clip(x[0], 0.09, 0.11), x[1] - np.clip(x[1], -0.05, below[4])])
    dist = np.hypot(*offset)
    touching = RADII > dist
    over_face = (x[0] >= 0.09) & (x[0] <= 0.11)
    assert over_face[46:55].all() and touching[over_face].all()
    assert touching[~over_face].any()  # nodes just beyond the ends touch through the corners
    np.testing.assert_array_equal(force[:, ~touching], 0.0)
    np.testing.assert_array_equal(force[0, over_face], 0.0)  # the top face's normal is +y
    expected = arms.params.contact_stiffness * (RADII - dist) * offset / dist
    np.testing.assert_allclose(force[:, touching], expected[:, touching], rtol=1e-9,
                               atol=1e-12 * np.abs(expected).max())
    assert (force[1, touching] > 0).all()


def test_the_damper_adds_to_the_spring_but_never_pulls():
    at_rest = _straight_arm_against(OVERLAPPING_CIRCLE).contact_forces()[0]
    # moving into the circle (up) by 0.1 m/s: stronger push
    into = _straight_arm_against(OVERLAPPING_CIRCLE, np.array([0.0, 0.1])).contact_forces()[0]
    touching = np.hypot(*at_rest) > 0
    assert (np.hypot(*into)[touching] > np.hypot(*at_rest)[touching]).all()
    # leaving it (down) at 5 m/s: c v_n > k overlap, and the force is clipped to 0, not a pull
    away = _straight_arm_against(OVERLAPPING_CIRCLE, np.array([0.0, -5.0])).contact_forces()[0]
    np.testing.assert_array_equal(away, 0.0)


# ---- 4. the reflex ----------------------------------------------------------------------------
@pytest.fixture(scope="module")
def reflexes():
    """2 s of full LM1 into the rectangle: (reflex on, reflex off)."""
    on, off = _batch(RECT, (True, 0.5, 0.5)), _batch(RECT, (False,))
    on.advance(2.0)
    off.advance(2.0)
    return on, off


def test_the_reflex_fires_on_contact_and_only_when_enabled(reflexes):
    on, off = reflexes
    s_on, s_off = on.contact_stats, off.contact_stats
    assert s_on["contact_steps"][0] > 0 and s_off["contact_steps"][0] > 0
    assert 0 < s_on["reflex_steps"][0] <= s_on["contact_steps"][0]
    assert s_off["reflex_steps"][0] == 0
    # it acts: relaxing the distal muscles leaves a different, far less curled shape
    assert np.abs(on.centrelines - off.centrelines).max() > 0.1 * L


def test_the_reflex_side_follows_the_obstacle():
    """Mirroring the scene (obstacle below, LM2 instead of LM1) mirrors the motion: the reflex
    must pick LM2 as the contact side."""
    mirrored_rect = np.array([RECTANGLE, RECT[1], RECT[2], -RECT[4], -RECT[3]])
    lm2 = FULL_LM1[[LM2, LM1, TM]]
    up = _batch(RECT, (True, 0.5, 0.5), alpha=FULL_LM1 * 0.6)
    down = _batch(mirrored_rect, (True, 0.5, 0.5), alpha=lm2 * 0.6)
    up.advance(1.0)
    down.advance(1.0)
    assert up.contact_stats["reflex_steps"][0] > 0
    np.testing.assert_array_equal(up.contact_stats["reflex_steps"],
                                  down.contact_stats["reflex_steps"])
    a, b = up.centrelines[0], down.centrelines[0]
    np.testing.assert_allclose(b[0], a[0], rtol=0, atol=1e-9 * L)
    np.testing.assert_allclose(b[1], -a[1], rtol=0, atol=1e-9 * L)


@pytest.fixture(scope="module")
def settled_free():
    arms = _batch()
    arms.advance(2.0)
    arms.advance_until_settled(10.0, 0.01, 1e-4)
    return arms.centrelines


@pytest.mark.parametrize("release", [FAR[None], np.zeros((1, 5))], ids=["moved-away", "removed"])
def test_the_reflex_releases_after_contact(settled_free, release):
    arms = _batch(RECT, (True, 0.5, 0.5))
    arms.advance(2.0)
    assert arms.contact_stats["reflex_steps"][0] > 0
    assert np.abs(arms.centrelines - settled_free).max() > 0.1 * L  # held off by the reflex
    arms.set_obstacles(release)
    arms.reset_contact_stats()
    arms.advance(3.0)  # within 2e-5 L0 after 2 s (the removed case keeps a ~1e-4 m/s flutter)
    assert arms.contact_stats["contact_steps"][0] == 0
    np.testing.assert_allclose(arms.centrelines, settled_free, rtol=0, atol=RELEASE_TOL_L0 * L)


def test_reflex_activation_kernel():
    rng = np.random.default_rng(3)
    alpha = rng.uniform(0.0, 1.0, (3, 8))
    alpha[LM1, 0] = 0.9  # 0.9 + 0.5 is capped at 1
    out = np.full_like(alpha, -1.0)
    reflex_activation(alpha, -1, LM1, 0.5, out)
    np.testing.assert_array_equal(out, alpha)
    for side, other in ((LM1, LM2), (LM2, LM1)):
        for first in (0, 1, 4, 9):  # contact at node `first`; Voronoi point k sits at node k+1
            out = np.full_like(alpha, -1.0)
            reflex_activation(alpha, first, side, 0.5, out)
            proximal = np.arange(8) + 1 < first
            np.testing.assert_array_equal(out[:, ~proximal], 0.0)  # distal, s_c included
            np.testing.assert_array_equal(out[side, proximal],
                                          np.minimum(1.0, alpha[side, proximal] + 0.5))
            np.testing.assert_array_equal(out[other, proximal], 0.0)
            np.testing.assert_array_equal(out[TM, proximal], 0.0)
    out = np.zeros_like(alpha)
    reflex_activation(alpha, 9, LM1, 0.5, out)
    assert out[LM1, 0] == 1.0 and out[LM1, 1] == min(1.0, alpha[LM1, 1] + 0.5)


# ---- 5. the fixed scenario through Reacher.dynamic --------------------------------------------
SCENARIO_TARGETS = np.array([[[0.5, 0.5]]])
SCENARIO_OBSTACLES = np.array([[[CIRCLE, 0.8, 0.28, 0.1, 0.0]]])  # L0


def _reach(reacher, **kwargs):
    return reacher.dynamic(SCENARIO_TARGETS, np.ones((1, 1), bool), capture_radius=0.05,
                           budget_s=8.0, settle_speed=0.01, **kwargs)


def test_the_obstacle_blocks_the_reach_without_the_reflex(reacher):
    out = _reach(reacher, obstacles=SCENARIO_OBSTACLES, reflex=False)
    assert not out.captured[0, 0]
    assert out.contact.encounters[0] >= 1 and out.contact.overcome[0] == 0
    assert not out.contact.reflex[0] and out.contact.force[0] > 0
    assert np.isfinite(out.contact.contact_s[0]) and 0.0 <= out.contact.contact_s[0] <= 1.0


def test_the_reflex_gets_the_arm_past_the_obstacle(reacher):
    out = _reach(reacher, obstacles=SCENARIO_OBSTACLES, reflex=True, reflex_increase=0.5,
                 reflex_time=0.5)
    assert out.captured[0, 0]
    assert out.contact.reflex[0] and out.contact.encounters[0] >= 1
    assert out.contact.overcome[0] == out.contact.encounters[0]
    assert np.isfinite(out.contact.contact_s[0]) and 0.0 <= out.contact.contact_s[0] <= 1.0


def test_the_target_is_reachable_without_the_obstacle(reacher):
    out = _reach(reacher)
    assert out.captured[0, 0] and out.contact is None


# ---- 6. bad input -----------------------------------------------------------------------------
@pytest.mark.parametrize("sections, message", [
    (np.zeros((2, 4)), "shape"),
    (np.zeros(5), "shape"),
    (np.zeros((2, 1, 5)), "shape"),  # two sets for a one-arm batch
    (np.zeros((1, 1, 1, 5)), "shape"),
    (np.array([[3.0, 0.1, 0.1, 0.01, 0.0]]), "kind"),
    (np.array([[-1.0, 0.1, 0.1, 0.01, 0.0]]), "kind"),
    (np.array([[CIRCLE, 0.1, 0.1, -0.01, 0.0]]), "radius"),
    (np.array([[CIRCLE, 0.1, 0.1, 0.0, 0.0]]), "radius"),
    (np.array([[RECTANGLE, 0.12, 0.08, 0.01, 0.05]]), "x_max <= x_min"),
    (np.array([[RECTANGLE, 0.08, 0.08, 0.01, 0.05]]), "x_max <= x_min"),
    (np.array([[RECTANGLE, 0.08, 0.12, 0.05, 0.01]]), "y_max <= y_min"),
    (np.array([[CIRCLE, np.nan, 0.1, 0.01, 0.0]]), "finite"),
    (np.array([[RECTANGLE, 0.08, np.inf, 0.01, 0.05]]), "finite"),
    (np.array([[np.nan, 0.08, 0.12, 0.01, 0.05]]), "finite"),
    (np.vstack([CIRC, [RECTANGLE, 0.12, 0.08, 0.01, 0.05]]), "x_max <= x_min"),  # one bad row
], ids=lambda v: v if isinstance(v, str) else None)
def test_bad_sections_raise_and_change_nothing(sections, message):
    arms = ArmBatch(CONFIG)
    arms.set_obstacles(np.vstack([RECT, CIRC]))
    before = arms.obstacles
    with pytest.raises(ValueError, match=message):
        arms.set_obstacles(sections)
    np.testing.assert_array_equal(arms.obstacles, before)


@pytest.mark.parametrize("kwargs, message", [
    ({"enabled": True, "increase": 1.5}, "increase"),
    ({"enabled": True, "increase": -0.1}, "increase"),
    ({"enabled": True, "increase": float("nan")}, "increase"),
    ({"enabled": "yes"}, "enabled"),
    ({"enabled": 1}, "enabled"),
    ({"enabled": True, "muscle_time": -1.0}, "muscle_time"),
])
def test_bad_reflex_settings_raise(kwargs, message):
    with pytest.raises(ValueError, match=message):
        ArmBatch(CONFIG).set_reflex(**kwargs)


def test_obstacles_are_per_arm_and_pad_with_empty_rows():
    arms = ArmBatch(CONFIG, n_arms=2)
    arms.set_obstacles(RECT[None], indices=[0])
    arms.set_obstacles(np.vstack([CIRC, FAR]), indices=[1])
    held = arms.obstacles
    assert held.shape == (2, 2, 5)
    np.testing.assert_array_equal(held[0], [RECT, np.zeros(5)])
    np.testing.assert_array_equal(held[1], [CIRC, FAR])
    assert held[0, 1, 0] == NO_SECTION


# ---- 7. determinism ---------------------------------------------------------------------------
def test_contact_and_reflex_are_deterministic_and_batch_independent():
    runs = [_batch(RECT, (True, 0.5, 0.5)) for _ in range(2)]
    pair = ArmBatch(CONFIG, n_arms=2)  # the same arm beside an unobstructed one
    pair.set_obstacles(RECT[None], indices=[0])
    pair.set_reflex(True, 0.5, 0.5)
    pair.set_activations(np.stack([FULL_LM1, MIXED]))
    for arms in (*runs, pair):
        arms.advance(1.0)
    assert runs[0].contact_stats["reflex_steps"][0] > 0
    for x, y, z in zip(runs[0].state, runs[1].state, pair.state, strict=True):
        np.testing.assert_array_equal(x, y)
        np.testing.assert_array_equal(x[0], z[0])
    for name, value in runs[0].contact_stats.items():
        np.testing.assert_array_equal(value, runs[1].contact_stats[name])
        np.testing.assert_array_equal(value[0], pair.contact_stats[name][0])


def test_an_unstable_contact_spring_is_refused():
    arms = ArmBatch(ArmConfig(dt=6e-4), n_arms=1)  # contact_frequency 2000 rad/s: 1.2 > 1
    with pytest.raises(ValueError, match=r"contact_frequency = 2000.0 is invalid with dt = 0.0006"):
        arms.set_obstacles(np.array([[1.0, 0.1, 0.05, 0.02, 0.0]]))
    assert arms.obstacles.shape[1] == 0
