"""The *reach all* primitive (docs/model.md 4.1): batch-independent queries, greedy order, energy (paper
eq. Ereach), capture, static and dynamic physics."""

import numpy as np
import pytest

from octobench.control import default_controller, default_workspace
from octobench.control.cost import activation_energy_weights
from octobench.control.inference import NNESQuery
from octobench.control.primitives import Reacher
from octobench.sim import SimulationDivergedError, rod_parameters, static_map
from octobench.tasks import forage_1arm

S = forage_1arm().crawl_step
RADIUS = 0.05


@pytest.fixture(scope="module")
def controller():
    return default_controller()


@pytest.fixture(scope="module")
def reacher(controller):
    return Reacher(controller)


@pytest.fixture(scope="module")
def weights(controller):
    return activation_energy_weights(rod_parameters(controller.arm))


def solve(controller, targets, alpha0):
    """NN-ES through the fixed-order kernel the reacher uses."""
    return NNESQuery(controller)(np.atleast_2d(targets), np.asarray(alpha0).reshape(-1, 3, 99))


def increase_cost(new, old, weights):
    return float((np.maximum(new - old, 0.0) ** 2 * weights).sum())


def static_tip(controller, alpha):
    return static_map(rod_parameters(controller.arm), alpha).tip / controller.arm.length


# ---- static ------------------------------------------------------------------------------------
def test_one_target_costs_the_activation_integral_from_straight(controller, reacher, weights):
    targets = np.array([[[0.6, 0.4]], [[2 * S, 0.3]], [[S, 0.8]]])
    out = reacher.static(targets, np.ones((3, 1), bool), RADIUS)
    for row in range(3):
        alpha = controller.solve(targets[row, 0], np.zeros((3, 99)))
        integral = float((alpha**2 * weights).sum())
        assert out.energy[row] == pytest.approx(integral, rel=1e-5)
        np.testing.assert_allclose(out.activation[row], alpha, atol=1e-5)
    exact = solve(controller, targets[:, 0], np.zeros((3, 3, 99)))
    np.testing.assert_array_equal(out.activation, exact)
    np.testing.assert_allclose(out.energy, (exact**2 * weights).sum(axis=(1, 2)), rtol=1e-12)
    assert out.captured.all() and np.all(out.sim_time == 0.0)
    np.testing.assert_allclose(out.centreline[:, :, -1], static_tip(controller, out.activation))


def test_capture_is_the_static_tip_within_the_radius(controller, reacher):
    # reachable targets and targets outside W (too far, too high, behind the base)
    targets = np.array([[[0.6, 0.4]], [[0.9, 0.1]], [[1.6, 0.3]], [[0.5, 1.4]], [[-0.9, 0.0]]])
    valid = np.ones((5, 1), bool)
    out = reacher.static(targets, valid, RADIUS)
    miss = np.hypot(*(static_tip(controller, out.activation) - targets[:, 0]).T)
    np.testing.assert_array_equal(out.captured[:, 0], miss <= RADIUS)
    assert out.captured[:2, 0].all() and not out.captured[2:, 0].any()
    # the threshold is the radius itself
    for row in range(5):
        just_in = reacher.static(targets[row:row + 1], valid[:1], miss[row] * (1 + 1e-9))
        just_out = reacher.static(targets[row:row + 1], valid[:1], miss[row] * (1 - 1e-9))
        assert just_in.captured[0, 0] and not just_out.captured[0, 0]


@pytest.mark.parametrize("swap", [False, True])
def test_greedy_takes_the_cheapest_increase_first(controller, reacher, weights, swap):
    q = np.array([[S, 0.3], [3 * S, 0.6]])
    straight = np.zeros((3, 99))
    first = [solve(controller, q[i], straight)[0] for i in range(2)]
    cost_first = [increase_cost(first[i], straight, weights) for i in range(2)]
    cheap = int(np.argmin(cost_first))
    other = 1 - cheap
    assert cost_first[other] > cost_first[cheap] + 0.01      # a clear choice
    second = solve(controller, q[other], first[cheap])[0]
    expected = cost_first[cheap] + increase_cost(second, first[cheap], weights)
    # the other order would cost a different total
    reverse = cost_first[other] + increase_cost(solve(controller, q[cheap], first[other])[0],
                                                first[other], weights)
    assert abs(reverse - expected) > 1e-3

    targets = q[::-1] if swap else q
    out = reacher.static(targets[None], np.ones((1, 2), bool), RADIUS)
    assert out.energy[0] == pytest.approx(expected, rel=1e-9)
    np.testing.assert_array_equal(out.activation[0], second)   # the last target is the other one


def test_relaxing_is_free(controller, reacher, weights):
    q = np.array([[0.5, 0.5], [0.5, -0.5]])      # bend up, then down: LM1 relaxes
    out = reacher.static(q[None], np.ones((1, 2), bool), RADIUS)
    straight = np.zeros((3, 99))
    first = [solve(controller, q[i], straight)[0] for i in range(2)]
    cheap = int(np.argmin([increase_cost(a, straight, weights) for a in first]))
    second = out.activation[0]
    increases = increase_cost(first[cheap], straight, weights) + increase_cost(second, first[cheap], weights)
    decrease = float((np.minimum(second - first[cheap], 0.0) ** 2 * weights).sum())
    assert decrease > 0.005                       # some is relaxed ...
    assert out.energy[0] == pytest.approx(increases, rel=1e-9)   # ... and costs nothing
    assert out.captured.all()


def test_rows_without_valid_targets_cost_nothing(reacher):
    targets = np.array([[[0.6, 0.4], [S, 0.2]], [[0.7, 0.3], [0.0, 0.0]], [[0.0, 0.0], [0.0, 0.0]]])
    valid = np.array([[False, False], [True, False], [False, False]])
    out = reacher.static(targets, valid, RADIUS)
    assert out.energy[0] == 0.0 and out.energy[2] == 0.0 and out.energy[1] > 0.0
    assert not out.activation[[0, 2]].any()
    assert out.captured.tolist() == [[False, False], [True, False], [False, False]]
    np.testing.assert_allclose(out.centreline[0, 0], np.linspace(0, 1, out.centreline.shape[-1]),
                               atol=1e-12)
    np.testing.assert_allclose(out.centreline[0, 1], 0.0, atol=1e-12)
    empty = reacher.static(np.zeros((2, 0, 2)), np.zeros((2, 0), bool), RADIUS)
    assert empty.energy.tolist() == [0.0, 0.0] and empty.captured.shape == (2, 0)
    none = reacher.static(np.zeros((0, 3, 2)), np.zeros((0, 3), bool), RADIUS)
    assert none.energy.shape == (0,) and none.centreline.shape[0] == 0


# ---- dynamic -----------------------------------------------------------------------------------
# Measured on this machine (budget 3 s, settle 0.02 L0/s): all 3 targets the static reach
# captures are captured in the simulator too; the test asks for at least 2 of the 3.
DYN_TARGETS = np.array([[[2 * S, 0.3], [3 * S, 0.5]], [[S, 0.6], [0.0, 0.0]], [[0.0, 0.0], [0.0, 0.0]]])
DYN_VALID = np.array([[True, True], [True, False], [False, False]])
BUDGET, SETTLE = 3.0, 0.02


@pytest.fixture(scope="module")
def dynamic_runs(reacher):
    return [reacher.dynamic(DYN_TARGETS, DYN_VALID, RADIUS, BUDGET, SETTLE) for _ in range(2)]


def test_dynamic_captures_what_static_captures(reacher, dynamic_runs):
    static = reacher.static(DYN_TARGETS, DYN_VALID, RADIUS)
    dynamic = dynamic_runs[0]
    assert static.captured[DYN_VALID].all()
    assert dynamic.captured[DYN_VALID].sum() >= 2
    assert not dynamic.captured[~DYN_VALID].any()
    # the same greedy sequence of commands, so the same energy and final activation
    np.testing.assert_allclose(dynamic.energy, static.energy, rtol=1e-12)
    np.testing.assert_array_equal(dynamic.activation, static.activation)
    # the settled shape is near the static one
    assert np.abs(dynamic.centreline - static.centreline)[:2].max() < 0.05


def test_dynamic_sim_time_is_bounded(dynamic_runs):
    out = dynamic_runs[0]
    n_targets = DYN_VALID.sum(axis=1)
    assert np.all(np.isfinite(out.sim_time))
    assert np.all(out.sim_time <= BUDGET * n_targets + 1e-9)
    assert np.all(out.sim_time[:2] > 0.0) and out.sim_time[2] == 0.0
    assert out.energy[2] == 0.0
    straight = out.centreline[2]
    np.testing.assert_allclose(straight[0], np.linspace(0, 1, straight.shape[-1]), atol=1e-12)
    np.testing.assert_allclose(straight[1], 0.0, atol=1e-12)


def test_dynamic_is_deterministic(dynamic_runs):
    a, b = dynamic_runs
    for name in a._fields:
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)


def test_dynamic_arm_does_not_depend_on_its_batch(reacher, dynamic_runs):
    alone = reacher.dynamic(DYN_TARGETS[:1], DYN_VALID[:1], RADIUS, BUDGET, SETTLE)
    together = dynamic_runs[0]
    np.testing.assert_array_equal(alone.captured[0], together.captured[0])
    assert alone.sim_time[0] == together.sim_time[0]
    np.testing.assert_allclose(alone.centreline[0], together.centreline[0], atol=1e-9)


# ---- dynamic schedules ---------------------------------------------------------------------------
def _reach_problems(seed: int, n_arms: int = 10, n_items: int = 3):
    """Random targets in W, some arms with an obstacle section above them (L0, arm frame)."""
    rng = np.random.default_rng(seed)
    targets = default_workspace().sample_uniform(rng, n_arms * n_items).reshape(n_arms, n_items, 2)
    valid = rng.random((n_arms, n_items)) < 0.7
    valid[0] = False
    obstacles = np.zeros((n_arms, 1, 5))
    obstacles[1::2, 0] = np.column_stack([np.ones(n_arms // 2), rng.uniform(0.2, 0.8, n_arms // 2),
                                          rng.uniform(0.3, 0.5, n_arms // 2),
                                          rng.uniform(0.05, 0.15, n_arms // 2),
                                          np.zeros(n_arms // 2)])
    return targets, valid, obstacles


@pytest.mark.parametrize("seed, reflex", [(0, False), (1, True)])
def test_the_pipelined_schedule_equals_lockstep_bit_for_bit(reacher, seed, reflex):
    targets, valid, obstacles = _reach_problems(seed)
    runs = [reacher._run_reaches(targets, valid, RADIUS, 8.0, 0.01, obstacles, reflex, 0.5, 0.5,
                                 lockstep=lockstep) for lockstep in (False, True)]
    assert runs[0].contact.encounters.sum() > 0
    for name in runs[0]._fields[:-1]:
        if name != "contact":  # field by field below (per-arm and per-target arrays)
            np.testing.assert_array_equal(getattr(runs[0], name), getattr(runs[1], name),
                                          err_msg=name)
    for x, y in zip(runs[0].contact, runs[1].contact, strict=True):
        np.testing.assert_array_equal(x, y)


def _assert_outcomes_equal(x, y, rows=slice(None)):
    for name in x._fields:
        if name == "contact":
            for a, b in zip(x.contact, y.contact, strict=True):
                np.testing.assert_array_equal(a[rows], b, err_msg=name)
        else:
            np.testing.assert_array_equal(getattr(x, name)[rows], getattr(y, name), err_msg=name)


def test_a_diverging_arm_fails_its_own_reach_and_the_others_go_on(reacher):
    """An obstacle overlapping arm 3 at rest makes it diverge in its first motor step: it alone
    captures nothing, keeps its first command's energy and activation and its straight shape,
    and the other arms' outcomes are bit for bit those of a batch without it, in either
    schedule and through the memo."""
    targets, valid, obstacles = _reach_problems(2)
    obstacles[3, 0] = [1.0, 0.5, 0.1, 0.1, 0.0]
    runs = [reacher._run_reaches(targets, valid, RADIUS, 8.0, 0.01, obstacles, False, 0.5, 0.5,
                                 lockstep=lockstep) for lockstep in (False, True)]
    _assert_outcomes_equal(runs[0], runs[1])
    out = runs[0]
    assert out.diverged.tolist() == [i == 3 for i in range(10)]
    assert not out.captured[3].any() and out.sim_time[3] == 0.0 and out.energy[3] > 0
    assert out.contact.encounters[3] == 0
    np.testing.assert_array_equal(out.centreline[3, 1], 0.0)  # straight: no step completed
    keep = np.arange(10) != 3
    without = reacher._run_reaches(targets[keep], valid[keep], RADIUS, 8.0, 0.01, obstacles[keep],
                                   False, 0.5, 0.5, lockstep=False)
    assert not without.diverged.any()
    _assert_outcomes_equal(out, without, keep)
    fresh = Reacher(reacher.controller)
    for _ in range(2):  # simulated, then from the memo
        _assert_outcomes_equal(fresh.dynamic(targets, valid, RADIUS, 8.0, 0.01, obstacles), out)


def test_the_simulator_still_raises_a_divergence(reacher):
    """The error path outside the reacher is unchanged: the batch raises, restored."""
    batch = reacher._batch(1)
    batch.set_obstacles(np.array([[[1.0, 0.5, 0.1, 0.1, 0.0]]]) * [1, *[reacher.arm.length] * 4])
    batch.set_activations(np.full((1, 3, reacher.arm.n_voronoi), 0.5))
    with pytest.raises(SimulationDivergedError):
        batch.advance_until_settled(8.0, 0.005, 0.01 * reacher.arm.length)


# ---- per-target contact: touched and final-shape blocked (docs/model.md 6) ------------------
def test_final_shape_blocked_target_is_not_freed_by_the_reflex_and_a_path_only_one_is(reacher):
    """Two arms go for the reflex demo's target (0.5, 0.5): arm 0 behind the demo's circle (on
    the path only: the reflex frees it), arm 1 with a circle over the static shape of the
    activation commanded for it (final-shape blocked: stuck even with the reflex). Both touch;
    only arm 1's target is flagged; the memo returns the same flags."""
    targets = np.array([[[0.5, 0.5], [0.0, 0.0]]] * 2)
    valid = np.array([[True, False]] * 2)
    alpha = solve(reacher.controller, targets[0, :1], np.zeros((1, 3, 99)))
    shape = static_map(reacher.params, alpha).centreline[0] / reacher.arm.length
    on_shape = shape[:, 3 * (shape.shape[1] - 1) // 4]  # high enough to miss the resting arm
    obstacles = np.zeros((2, 2, 5))  # the second row of each arm: no section
    obstacles[0, 0] = [1.0, 0.8, 0.28, 0.1, 0.0]
    obstacles[1, 0] = [1.0, on_shape[0] + 0.03, on_shape[1], 0.05, 0.0]
    fresh = Reacher(reacher.controller)
    runs = {reflex: fresh.dynamic(targets, valid, RADIUS, 8.0, 0.01, obstacles, reflex, 0.5, 0.5)
            for reflex in (False, True)}
    for reflex, out in runs.items():
        assert out.contact.touched.tolist() == [[True, False], [True, False]], reflex
        assert out.contact.final_blocked.tolist() == [[False, False], [True, False]], reflex
        assert not out.captured[1, 0] and not out.diverged.any()
    assert not runs[False].captured[0, 0] and runs[True].captured[0, 0]
    again = fresh.dynamic(targets, valid, RADIUS, 8.0, 0.01, obstacles, True, 0.5, 0.5)
    _assert_outcomes_equal(again, runs[True])
    padded = fresh.dynamic(targets[:, :1], valid[:, :1], RADIUS, 8.0, 0.01, obstacles, True,
                           0.5, 0.5)  # the same arms from the memo, padded to one target
    np.testing.assert_array_equal(padded.contact.final_blocked, [[False], [True]])


def test_static_physics_misses_a_target_whose_shape_overlaps_an_obstacle(reacher):
    """Static physics with obstacles (the training fidelity, docs/model.md 6): the same scene as
    above; arm 1's final-shape obstacle costs it the target, arm 0's path-only one does not (no
    path in static physics), and without obstacles both capture with the same energy."""
    targets = np.array([[[0.5, 0.5], [2 * S, 0.3]]] * 2)
    valid = np.array([[True, False]] * 2)
    alpha = solve(reacher.controller, targets[0, :1], np.zeros((1, 3, 99)))
    shape = static_map(reacher.params, alpha).centreline[0] / reacher.arm.length
    on_shape = shape[:, 3 * (shape.shape[1] - 1) // 4]
    obstacles = np.zeros((2, 1, 5))
    obstacles[0, 0] = [1.0, 0.8, 0.28, 0.1, 0.0]
    obstacles[1, 0] = [1.0, on_shape[0] + 0.03, on_shape[1], 0.05, 0.0]
    free = reacher.static(targets, valid, RADIUS)
    blocked = reacher.static(targets, valid, RADIUS, obstacles)
    assert free.captured[:, 0].tolist() == [True, True]
    assert blocked.captured[:, 0].tolist() == [True, False]
    np.testing.assert_array_equal(blocked.energy, free.energy)
    np.testing.assert_array_equal(blocked.activation, free.activation)
    assert blocked.contact is None
