"""The dynamic simulator: settling onto the static map, dt convergence, stability, divergence,
determinism across threads and processes."""

import hashlib
import subprocess
import sys

import numba
import numpy as np
import pytest

from octobench.sim import (
    DEFAULT_DT,
    ArmBatch,
    ArmConfig,
    SimulationDivergedError,
)
from octobench.sim.constants import DT_CONVERGENCE_TOL_L0, STABILITY_LIMIT_DT
from octobench.sim.profiles import smooth_random_activations
from octobench.validation.sim_studies import dt_convergence_error, settle_error, stability_limit

CONFIG = ArmConfig()


def test_damped_simulation_settles_onto_the_static_map_for_random_smooth_profiles():
    profiles = smooth_random_activations(np.random.default_rng(0), 24, CONFIG.n_voronoi)
    errors = settle_error(CONFIG, profiles, duration=10.0)
    assert errors.max() < 1e-3, f"max settle error {errors.max():.3g} L0 (bound 1e-3 L0)"


def test_default_dt_tracks_the_reference_dt_trajectory():
    err = dt_convergence_error(CONFIG)
    assert err < DT_CONVERGENCE_TOL_L0, f"{err:.3g} L0 vs tolerance {DT_CONVERGENCE_TOL_L0}"


def test_default_dt_sits_safely_below_the_measured_stability_limit():
    limit = stability_limit(CONFIG)
    assert 0.5 <= DEFAULT_DT / limit <= 0.7, (DEFAULT_DT, limit)
    assert abs(limit - STABILITY_LIMIT_DT) < 0.1 * STABILITY_LIMIT_DT, (limit, STABILITY_LIMIT_DT)


def test_a_dt_far_above_the_limit_raises_a_divergence_error_and_restores_the_batch():
    arms = ArmBatch(CONFIG.replace(dt=3e-3), n_arms=2)
    arms.set_activations(np.full((3, CONFIG.n_voronoi), 0.3))
    before = arms.state
    with pytest.raises(SimulationDivergedError) as info:
        arms.advance(0.3)  # 100 steps of 3e-3 s
    err = info.value
    assert err.arm in (0, 1) and 0 < err.time <= 0.3
    assert f"arm {err.arm}" in str(err) and "t = " in str(err) and err.quantity in str(err)
    assert "dt = 0.003 s" in str(err)
    for saved, now in zip(before, arms.state, strict=True):
        np.testing.assert_array_equal(saved, now)
    assert np.all(arms.time == 0.0)


def test_the_error_names_the_arm_that_diverged():
    arms = ArmBatch(CONFIG, n_arms=3)
    state = arms.state
    state.velocity[1, 1, -1] = 300.0  # arm 1's tip kicked at 300 m/s: it cannot stay healthy
    arms.set_state(state)
    with pytest.raises(SimulationDivergedError) as info:
        arms.advance(0.1)
    assert info.value.arm == 1 and "arm 1" in str(info.value)
    arms.set_state(ArmBatch(CONFIG, n_arms=3).state)
    arms.advance(0.1)  # the restored batch runs on


def test_advance_uses_equal_steps_that_cover_the_duration_exactly():
    arms = ArmBatch(CONFIG, n_arms=1)
    arms.advance(0.00123)
    assert arms.time[0] == pytest.approx(0.00123, abs=1e-15)


def _run_fingerprint(threads: int) -> str:
    previous = numba.get_num_threads()
    numba.set_num_threads(threads)
    try:
        arms = ArmBatch(CONFIG, n_arms=6)
        rng = np.random.default_rng(7)
        for _ in range(5):
            arms.set_activations(smooth_random_activations(rng, 6, CONFIG.n_voronoi))
            arms.advance(0.2)
        return hashlib.sha256(arms.centrelines.tobytes() + arms.velocities.tobytes()).hexdigest()
    finally:
        numba.set_num_threads(previous)


def test_results_do_not_depend_on_the_number_of_threads():
    assert _run_fingerprint(1) == _run_fingerprint(numba.config.NUMBA_NUM_THREADS)


def test_same_inputs_give_bit_identical_results_in_another_process():
    code = ("from tests.sim.test_dynamics import _run_fingerprint; "
            "print(_run_fingerprint(1))")
    other = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                           check=True).stdout.strip()
    assert other == _run_fingerprint(1)
