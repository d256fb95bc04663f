"""Numerical studies of the simulator, shared by ``octobench validate sim`` and the tests:
settling onto the static map, time-step convergence and the measured stability limit."""

from __future__ import annotations

import numpy as np

from octobench.sim.batch import ArmBatch
from octobench.sim.config import ArmConfig
from octobench.sim.constants import REFERENCE_DT
from octobench.sim.errors import SimulationDivergedError
from octobench.sim.statics import static_map


def convergence_activations(n_points: int) -> np.ndarray:
    """The reach of the convergence study: LM1 ramping up towards the tip plus half TM."""
    s = np.linspace(0.0, 1.0, n_points)
    alpha = np.zeros((3, n_points))
    alpha[0] = np.clip(2.0 * s - 0.5, 0.0, 1.0)
    alpha[2] = 0.5
    return alpha


def settle_error(config: ArmConfig, activations: np.ndarray, duration: float = 6.0) -> np.ndarray:
    """Max node distance (in L0) between the damped simulation, started straight at rest and held
    at ``activations`` (B, 3, N-1) for ``duration`` s, and the static map: one value per arm."""
    arms = ArmBatch(config, n_arms=activations.shape[0])
    arms.set_activations(activations)
    arms.advance(duration)
    static = static_map(arms.params, activations).centreline
    return np.abs(arms.centrelines - static).max(axis=(1, 2)) / config.length


def trajectory(config: ArmConfig, activations: np.ndarray, duration: float,
               sample_every: float) -> np.ndarray:
    """(T, 2, N+1) centrelines of one arm reaching from rest, sampled every ``sample_every`` s."""
    arms = ArmBatch(config, n_arms=1)
    arms.set_activations(activations)
    out = []
    for _ in range(int(round(duration / sample_every))):
        arms.advance(sample_every)
        out.append(arms.centrelines[0])
    return np.array(out)


def dt_convergence_error(config: ArmConfig, duration: float = 2.0, sample_every: float = 0.01,
                         reference_dt: float = REFERENCE_DT) -> float:
    """Max over time and nodes (in L0) between ``config.dt`` and ``reference_dt`` trajectories of
    the convergence reach (:func:`convergence_activations`)."""
    alpha = convergence_activations(config.n_voronoi)
    coarse = trajectory(config, alpha, duration, sample_every)
    fine = trajectory(config.replace(dt=reference_dt), alpha, duration, sample_every)
    return float(np.abs(coarse - fine).max() / config.length)


def stability_limit(config: ArmConfig, low: float = 1.0e-4, high: float = 1.0e-3,
                    resolution: float = 1.0e-5, duration: float = 0.5) -> float:
    """Largest dt (bisection to ``resolution``) at which step activations (no ramp) of full LM1
    and of full TM from a straight arm at rest stay healthy for ``duration`` s."""
    tests = np.zeros((2, 3, config.n_voronoi))
    tests[0, 0] = 1.0
    tests[1, 2] = 1.0

    def stable(dt: float) -> bool:
        arms = ArmBatch(config.replace(dt=dt, activation_ramp_time=0.0), n_arms=2)
        arms.set_activations(tests)
        try:
            arms.advance(duration)
        except SimulationDivergedError:
            return False
        return True

    if not stable(low):
        return low
    while high - low > resolution:
        mid = 0.5 * (low + high)
        low, high = (mid, high) if stable(mid) else (low, mid)
    return low


def step_test_activations(n_points: int) -> np.ndarray:
    """(5, 3, n_points) fixed step activations of the damping study: full LM1, full TM, the
    convergence reach, LM2 at 40 %, and LM1 15 % with TM 30 %."""
    out = np.zeros((5, 3, n_points))
    out[0, 0] = 1.0
    out[1, 2] = 1.0
    out[2] = convergence_activations(n_points)
    out[3, 1] = 0.4
    out[4, 0], out[4, 2] = 0.15, 0.3
    return out


def settle_times(config: ArmConfig, activations: np.ndarray, tolerance_L0: float,
                 duration: float = 6.0, sample_every: float = 0.05) -> np.ndarray:
    """Per arm, the first sampled time (s) after which the simulation, started straight at rest
    and held at ``activations`` (B, 3, N-1), stays within ``tolerance_L0`` of the static map
    (``duration`` where it never does). Raises SimulationDivergedError if an arm diverges."""
    arms = ArmBatch(config, n_arms=activations.shape[0])
    arms.set_activations(activations)
    static = static_map(arms.params, activations).centreline
    last_outside = np.zeros(activations.shape[0])
    for k in range(1, int(round(duration / sample_every)) + 1):
        arms.advance(sample_every)
        err = np.abs(arms.centrelines - static).max(axis=(1, 2)) / config.length
        last_outside[err > tolerance_L0] = k * sample_every
    return last_outside
