"""The octobench arm rebuilt in PyElastica 1.0.0, for cross-validating :mod:`octobench.sim`.

PyElastica is an optional (dev) dependency: import this module only where it is installed
(``pip install pyelastica==1.0.0``). The same tapered arm is built with
``CosseratRod.straight_rod`` (direction +x, normal +y, so d1 = +y, d2 = d3 x d1 = +z, d3 = +x),
clamped at the base with ``OneEndFixedBC``, damped with ``AnalyticalLinearDamper`` (uniform rate
``config.damping_rate``) and stepped by hand with ``PositionVerlet``. Our muscle model (docs/model.md 1.2)
is applied by :class:`MuscleLoads` as external loads, so PyElastica's own constitutive law plus
these loads is term for term the model :mod:`octobench.sim.kernels` integrates:

- muscle tension f_j along the element tangent a_j = d3_j. Ours adds f a_j to the element's
  internal force n_j, which acts +n_j on node j and -n_j on node j+1, so here node j gets
  +f a_j and node j+1 gets -f a_j (f > 0, LM, pulls the two nodes together: compression);
- the couple of that force pair on the element, dx_j x f a_j (ours: dx x n includes the muscle
  part of n);
- the Voronoi muscle couple M_k = -m_k / sqrt(e_v) with m_k = lm_couple_k (alpha_LM1 - alpha_LM2),
  differenced onto the elements like PyElastica's bending couple: element k gets +M_k,
  element k+1 gets -M_k.

Torques are about the lab z axis and PyElastica wants external torques in the director (local)
frame: tau_local = Q tau_lab = M Q[:, 2], which for this planar rod is M on local component 1
(d2 = +z, the in-plane bending axis). PyElastica multiplies the torque by the dilatation when it
computes the angular acceleration (alpha = e J^-1 tau), exactly as ours does, so the couples are
passed unscaled.

Differences that do not change the equilibrium: PyElastica applies the whole damping factor
exp(-zeta dt) after the kick, ours splits it symmetrically around the kick; PyElastica resets the
clamped node and director every step (ours zeroes their rates); PyElastica carries the 3D terms
(kappa x tau, Lagrangian transport), which vanish identically for planar motion.
"""

from __future__ import annotations

import math
import time as _time

import numpy as np
from numba import njit

try:
    import elastica as ea
except ImportError as exc:  # pragma: no cover - depends on the environment
    raise ImportError(
        "octobench.validation.elastica_reference needs PyElastica: pip install pyelastica==1.0.0"
    ) from exc

from octobench.sim.config import ArmConfig
from octobench.sim.muscles import muscle_loads
from octobench.sim.rod import rod_parameters

__all__ = [
    "MuscleLoads", "TipForce", "ElasticaArm", "build_elastica_arm", "settle_elastica",
    "elastica_steps_per_second", "DEFAULT_ELASTICA_DT",
]

#: Time step for settling runs (s): PyElastica's position Verlet on this arm is stable well above
#: it (our identical scheme's limit is about 3.3e-4 s).
DEFAULT_ELASTICA_DT = 1.0e-4


@njit(cache=True)
def _apply_muscle_loads(position, directors, voronoi_dilatation, tension, rest_couple, fraction,
                        external_forces, external_torques):
    """Add ``fraction`` of the muscle loads of docs/model.md 1.2 to a PyElastica rod (forces in the lab
    frame, torques in the local frame)."""
    n = tension.shape[0]
    for j in range(n):
        f = fraction * tension[j]
        fx = f * directors[2, 0, j]
        fy = f * directors[2, 1, j]
        fz = f * directors[2, 2, j]
        external_forces[0, j] += fx
        external_forces[1, j] += fy
        external_forces[2, j] += fz
        external_forces[0, j + 1] -= fx
        external_forces[1, j + 1] -= fy
        external_forces[2, j + 1] -= fz
        dx = position[0, j + 1] - position[0, j]
        dy = position[1, j + 1] - position[1, j]
        dz = position[2, j + 1] - position[2, j]
        tx = dy * fz - dz * fy  # dx_j x f a_j in the lab frame
        ty = dz * fx - dx * fz
        tz = dx * fy - dy * fx
        for i in range(3):  # to the local frame: Q tau
            external_torques[i, j] += (directors[i, 0, j] * tx + directors[i, 1, j] * ty
                                       + directors[i, 2, j] * tz)
    for k in range(n - 1):
        m = -fraction * rest_couple[k] / math.sqrt(voronoi_dilatation[k])  # about lab z
        for i in range(3):
            external_torques[i, k] += m * directors[i, 2, k]
            external_torques[i, k + 1] -= m * directors[i, 2, k + 1]


class MuscleLoads(ea.NoForces):
    """Our muscle model (octobench.sim.muscles) as PyElastica external loads.

    ``activations`` (3, N-1): rows LM1, LM2, TM on the Voronoi points, commanded at t = 0 and
    held. Like :meth:`octobench.sim.ArmBatch.set_activations` from rest, the loads ramp linearly
    from zero over ``ramp_time`` s (0: a step); PyElastica calls the forcing at each step's
    midpoint, where our stepper evaluates its ramp too.
    """

    def __init__(self, config: ArmConfig, activations: np.ndarray, ramp_time: float = 0.0) -> None:
        super().__init__()
        self.ramp_time = float(ramp_time)
        p = rod_parameters(config)
        n = config.n_elements
        alpha = np.ascontiguousarray(activations, dtype=np.float64)
        if alpha.shape != (3, n - 1):
            raise ValueError(f"activations has shape {alpha.shape}; expected {(3, n - 1)}")
        self.tension = np.zeros(n)
        self.rest_couple = np.zeros(n - 1)
        muscle_loads(alpha, p.lm_force, p.tm_force, p.lm_couple, self.tension, self.rest_couple)

    def apply_forces(self, system, time: float = 0.0) -> None:
        # Forces and torques are added together here (both need the same geometry).
        ramp = self.ramp_time
        fraction = 1.0 if ramp <= 0.0 or time >= ramp else float(time) / ramp
        _apply_muscle_loads(system.position_collection, system.director_collection,
                            system.voronoi_dilatation, self.tension, self.rest_couple, fraction,
                            system.external_forces, system.external_torques)

    def apply_torques(self, system, time: float = 0.0) -> None:
        pass


class TipForce(ea.NoForces):
    """A constant force (N) on the last node; ``force`` is (2,) in the arm's plane or (3,)."""

    def __init__(self, force: np.ndarray) -> None:
        super().__init__()
        f = np.zeros(3)
        given = np.asarray(force, dtype=np.float64).ravel()
        f[: given.size] = given
        self.force = f

    def apply_forces(self, system, time: float = 0.0) -> None:
        system.external_forces[:, -1] += self.force


class _ArmSimulator(ea.BaseSystemCollection, ea.Constraints, ea.Forcing, ea.Damping,
                    ea.CallBacks):
    pass


class ElasticaArm:
    """What a caller needs to step the PyElastica arm: ``simulator``, ``rod``, ``stepper``,
    ``dt``; :meth:`step` advances it and keeps the time."""

    def __init__(self, simulator, rod, stepper, dt: float) -> None:
        self.simulator = simulator
        self.rod = rod
        self.stepper = stepper
        self.dt = float(dt)
        self.time = np.float64(0.0)

    def step(self, n_steps: int = 1) -> None:
        sim, stepper, dt = self.simulator, self.stepper, np.float64(self.dt)
        t = self.time
        for _ in range(int(n_steps)):
            t = stepper.step(sim, t, dt)
        self.time = t

    @property
    def centreline(self) -> np.ndarray:
        """(2, N+1) node positions (m), rows x and y."""
        return self.rod.position_collection[:2].copy()


def build_elastica_arm(config: ArmConfig | None = None, activations: np.ndarray | None = None,
                       tip_force: np.ndarray | None = None,
                       dt: float = DEFAULT_ELASTICA_DT,
                       ramp_time: float | None = None) -> ElasticaArm:
    """The arm of ``config`` as a finalized PyElastica simulator with our loads applied: straight
    and at rest at t = 0, muscles ramping in over ``ramp_time`` s (default
    ``config.activation_ramp_time``, as ArmBatch does), a constant ``tip_force`` (N, (2,))."""
    config = config if config is not None else ArmConfig()
    if ramp_time is None:
        ramp_time = config.activation_ramp_time
    if config.damping_radius_exponent != 0.0:
        raise ValueError("build_elastica_arm supports uniform damping only "
                         "(damping_radius_exponent = 0)")
    if config.drag:
        raise ValueError("build_elastica_arm does not model fluid drag (config.drag = True)")
    n = config.n_elements
    rod = ea.CosseratRod.straight_rod(
        n, np.zeros(3), np.array([1.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0]),
        config.length, config.element_radii.copy(), config.density,
        youngs_modulus=config.youngs_modulus, shear_modulus=config.shear_modulus,
    )
    # straight_rod hard-codes alpha_c = 27/28; set it from the config so the two always agree.
    area = math.pi * config.element_radii**2
    shear = config.shear_correction * config.shear_modulus * area
    rod.shear_matrix[0, 0, :] = shear
    rod.shear_matrix[1, 1, :] = shear
    sim = _ArmSimulator()
    sim.append(rod)
    sim.constrain(rod).using(ea.OneEndFixedBC, constrained_position_idx=(0,),
                             constrained_director_idx=(0,))
    if config.damping_rate > 0:
        sim.dampen(rod).using(ea.AnalyticalLinearDamper,
                              uniform_damping_constant=config.damping_rate, time_step=dt)
    if activations is not None:
        sim.add_forcing_to(rod).using(MuscleLoads, config, np.asarray(activations), ramp_time)
    if tip_force is not None:
        sim.add_forcing_to(rod).using(TipForce, np.asarray(tip_force))
    sim.finalize()
    return ElasticaArm(sim, rod, ea.PositionVerlet(), dt)


def settle_elastica(config: ArmConfig | None = None, activations: np.ndarray | None = None,
                    tip_force: np.ndarray | None = None, duration: float = 3.0,
                    dt: float = DEFAULT_ELASTICA_DT) -> np.ndarray:
    """(2, N+1) centreline (m) of the PyElastica arm after ``duration`` s under constant loads,
    starting straight and at rest (muscles ramping in over ``config.activation_ramp_time``)."""
    arm = build_elastica_arm(config, activations, tip_force, dt)
    arm.step(max(1, math.ceil(duration / dt - 1e-9)))
    out = arm.centreline
    if not np.all(np.isfinite(out)):
        raise FloatingPointError(f"PyElastica arm diverged (dt = {dt} s)")
    return out


def elastica_steps_per_second(config: ArmConfig | None = None, dt: float = 1.0e-5,
                              n_steps: int = 20_000, activations: np.ndarray | None = None,
                              warmup_steps: int = 200) -> float:
    """Wall-clock PyElastica steps per second for this arm (clamped, damped, optional muscles),
    after ``warmup_steps`` so numba compilation is excluded."""
    arm = build_elastica_arm(config, activations, None, dt)
    arm.step(warmup_steps)
    start = _time.perf_counter()
    arm.step(n_steps)
    return n_steps / (_time.perf_counter() - start)
