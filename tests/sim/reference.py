"""A slow, plain-numpy reference of the planar Cosserat arm, written from the equations.

It exists to check :mod:`octobench.sim` (``ArmBatch`` and ``static_map``) against an independent
transcription of the model, so it deliberately reuses nothing of the package except reading the
fields of :class:`~octobench.sim.ArmConfig`: the rod arrays (masses, inertias, stiffnesses, muscle
strengths, damping rates) and the muscle loads are recomputed here from docs/model.md 1.1-1.2. One arm,
vectorised numpy over its elements, clarity over speed.

Grid (PyElastica's planar discretisation): nodes i = 0..N carry x, v (2, N+1); elements
j = 0..N-1 carry theta, omega (N,); Voronoi points k = 0..N-2 sit at the interior nodes, between
elements k and k+1, and carry curvature, bending couple and activations (3, N-1) (LM1, LM2, TM).

One time step (position Verlet with a symmetric analytic damping split), h = dt / 2:

1. drift: x += h v, theta += h omega; directors a = (cos theta, sin theta), b = (-sin, cos);
2. loads at the midpoint, with dx_j = x_{j+1} - x_j, l_j = |dx_j|, e_j = l_j / l0_j:

   - strains nu1 = dx.a / l0, nu2 = dx.b / l0;
   - element force n_j = (EA (nu1 - 1) / e + f_j) a + (alpha_c G A nu2 / e) b, f the muscle
     tension (positive compresses); node i receives n_i - n_{i-1} (n_{-1} = n_N = 0);
   - Voronoi couple M_k = B_k kappa_k / e_v^3 - m_k / sqrt(e_v), kappa = (theta_{k+1} - theta_k)
     / l0_v, e_v = (l_k + l_{k+1}) / (l0_k + l0_{k+1}), m the LM couple; element j receives
     M_j - M_{j-1} (M_{-1} = M_{N-1} = 0);
   - element torque tau_j = dx_j x n_j + J omega edot / e^2 + M_j - M_{j-1},
     edot = dx.(v_{j+1} - v_j) / (l l0);
   - external nodal forces: the tip force on node N; optional quadratic drag of each element,
     evaluated at the element's mean velocity, split half to each of its nodes;
3. kick: v <- (v d + dt F / m) d, omega <- (omega d + dt e tau / J) d with the half-step decays
   d = exp(-zeta dt / 2) (node rates for v, element rates for omega); then the clamp: the clamped
   node's v and the clamped element's omega are set to zero;
4. drift again.

``ArmConfig.activation_ramp_time`` is not modelled here: the activations passed to one step are
the ones acting during it (muscle loads are linear in the activations, so a caller reproduces a
ramp by passing the blended activations of each step's midpoint). ``config_or_params`` is an
``ArmConfig`` or a precomputed :class:`ReferenceRod` (to skip rebuilding it every step).

The static map (docs/model.md 1.4): e_j = 1 / (1 + f_j / (EA_j)), kappa_k = m_k e_v^(5/2) / B_k, then
theta and x integrated from the base.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from octobench.sim import ArmConfig


@dataclass(frozen=True)
class ReferenceRod:
    """Constant arrays of one arm, recomputed from an ``ArmConfig`` (docs/model.md 1.1-1.2), SI units."""

    l0: np.ndarray  # (N,) element rest lengths
    l0v: np.ndarray  # (N-1,) Voronoi rest lengths (l0_k + l0_{k+1}) / 2
    node_mass: np.ndarray  # (N+1,) half of each neighbouring element's mass
    inertia: np.ndarray  # (N,) J = rho I l0
    ea: np.ndarray  # (N,) axial stiffness E A
    ga: np.ndarray  # (N,) shear stiffness alpha_c G A
    bend: np.ndarray  # (N-1,) E I at the Voronoi points, rest-length weighted element mean
    lm_force: np.ndarray  # (N,) max LM force per element, lm_max (r_el / r_base)^2
    tm_force: np.ndarray  # (N,) max TM force per element, tm_max (r_el / r_base)^2
    lm_couple: np.ndarray  # (N-1,) phi sigma A at the Voronoi nodes, phi = offset_ratio r_node
    node_rate: np.ndarray  # (N+1,) damping rate of the node velocities
    element_rate: np.ndarray  # (N,) damping rate of the element angular velocities
    element_radius: np.ndarray  # (N,)
    drag: bool
    rho_water: float
    c_normal: float
    c_tangential: float


def reference_rod(config: ArmConfig) -> ReferenceRod:
    """The arrays of docs/model.md 1.1-1.2 for ``config``."""
    n = config.n_elements
    r_node = np.linspace(config.base_radius, config.tip_radius, n + 1)
    r_el = (r_node[:-1] + r_node[1:]) / 2
    l0 = np.full(n, config.length / n)
    area = np.pi * r_el**2
    second_moment = np.pi * r_el**4 / 4
    mass = config.density * area * l0
    node_mass = np.concatenate([mass, [0.0]]) / 2 + np.concatenate([[0.0], mass]) / 2
    shear_modulus = config.youngs_modulus / (2 * (1 + config.poisson_ratio))
    ei = config.youngs_modulus * second_moment
    r_v = r_node[1:-1]  # the Voronoi points are the interior nodes
    lm_max_v = config.lm_max_force * (r_v / config.base_radius) ** 2
    rate = config.damping_rate
    expo = config.damping_radius_exponent
    return ReferenceRod(
        l0=l0,
        l0v=(l0[:-1] + l0[1:]) / 2,
        node_mass=node_mass,
        inertia=config.density * second_moment * l0,
        ea=config.youngs_modulus * area,
        ga=config.shear_correction * shear_modulus * area,
        bend=(ei[:-1] * l0[:-1] + ei[1:] * l0[1:]) / (l0[:-1] + l0[1:]),
        lm_force=config.lm_max_force * (r_el / config.base_radius) ** 2,
        tm_force=config.tm_max_force * (r_el / config.base_radius) ** 2,
        lm_couple=config.muscle_offset_ratio * r_v * lm_max_v,
        node_rate=rate * (r_node / config.base_radius) ** expo,
        element_rate=rate * (r_el / config.base_radius) ** expo,
        element_radius=r_el,
        drag=config.drag,
        rho_water=config.water_density,
        c_normal=config.drag_normal,
        c_tangential=config.drag_tangential,
    )


def _rod(config_or_params: ArmConfig | ReferenceRod) -> ReferenceRod:
    if isinstance(config_or_params, ReferenceRod):
        return config_or_params
    return reference_rod(config_or_params)


def muscle_tension_and_couple(rod: ReferenceRod, activations: np.ndarray):
    """Element muscle tension f (N,) (positive compresses) and Voronoi rest couple m (N-1,).

    An element's activation is the mean of its two neighbouring Voronoi points; the end elements
    take half of their one neighbour (pad with zero activation beyond the ends).
    """
    alpha = np.asarray(activations, dtype=np.float64)
    lm1, lm2 = alpha[0], alpha[1]
    padded = np.pad(alpha, ((0, 0), (1, 1)))
    alpha_el = (padded[:, :-1] + padded[:, 1:]) / 2  # (3, N)
    tension = (alpha_el[0] + alpha_el[1]) * rod.lm_force - alpha_el[2] * rod.tm_force
    couple = rod.lm_couple * (lm1 - lm2)
    return tension, couple


def cross2(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """z component of the cross product of planar vectors stored as rows (2, ...)."""
    return a[0] * b[1] - a[1] * b[0]


def internal_loads(rod: ReferenceRod, x, v, theta, omega, tension, rest_couple):
    """Nodal internal forces (2, N+1), element torques (N,) and dilatations (N,) at (x, theta)."""
    a = np.stack([np.cos(theta), np.sin(theta)])
    b = np.stack([-np.sin(theta), np.cos(theta)])
    dx = np.diff(x, axis=1)
    length = np.linalg.norm(dx, axis=0)
    e = length / rod.l0
    nu1 = np.sum(dx * a, axis=0) / rod.l0
    nu2 = np.sum(dx * b, axis=0) / rod.l0
    n_a = rod.ea * (nu1 - 1) / e + tension
    n_b = rod.ga * nu2 / e
    n = n_a * a + n_b * b  # (2, N) element internal force, lab frame

    zero = np.zeros((2, 1))
    force = np.hstack([n, zero]) - np.hstack([zero, n])  # node i: n_i - n_{i-1}

    kappa = np.diff(theta) / rod.l0v
    e_v = (length[:-1] + length[1:]) / (rod.l0[:-1] + rod.l0[1:])
    couple = rod.bend * kappa / e_v**3 - rest_couple / np.sqrt(e_v)
    couple_on_elements = np.concatenate([couple, [0.0]]) - np.concatenate([[0.0], couple])

    e_dot = np.sum(dx * np.diff(v, axis=1), axis=0) / (length * rod.l0)
    torque = cross2(dx, n) + rod.inertia * omega * e_dot / e**2 + couple_on_elements
    return force, torque, e


def drag_forces(rod: ReferenceRod, x, v) -> np.ndarray:
    """Quadratic drag (2, N+1): per element -1/2 rho_w C_n (2 r l) |v_n| v_n
    - 1/2 rho_w C_t (2 pi r l) |v_t| v_t, at the mean element velocity, half to each node."""
    dx = np.diff(x, axis=1)
    length = np.linalg.norm(dx, axis=0)
    t = dx / length
    u = (v[:, :-1] + v[:, 1:]) / 2
    u_t = np.sum(u * t, axis=0)
    u_n = u - u_t * t
    normal_area = 2 * rod.element_radius * length
    lateral_area = 2 * np.pi * rod.element_radius * length
    f = (-0.5 * rod.rho_water * rod.c_normal * normal_area * np.linalg.norm(u_n, axis=0) * u_n
         - 0.5 * rod.rho_water * rod.c_tangential * lateral_area * np.abs(u_t) * u_t * t)
    zero = np.zeros((2, 1))
    return (np.hstack([f, zero]) + np.hstack([zero, f])) / 2


def reference_step(config_or_params: ArmConfig | ReferenceRod, state, activations, tip_force,
                   clamped_end: str, dt: float):
    """One position-Verlet step of one arm; returns the new (x, v, theta, omega) (copies).

    ``state`` is (x (2, N+1), v (2, N+1), theta (N,), omega (N,)); ``activations`` (3, N-1);
    ``tip_force`` (2,) N; ``clamped_end`` "base" or "tip"; ``dt`` s.
    """
    if clamped_end not in ("base", "tip"):
        raise ValueError(f"clamped_end = {clamped_end!r}; expected 'base' or 'tip'")
    rod = _rod(config_or_params)
    x, v, theta, omega = (np.array(s, dtype=np.float64) for s in state)
    tension, rest_couple = muscle_tension_and_couple(rod, activations)
    h = dt / 2

    x = x + h * v
    theta = theta + h * omega

    force, torque, e = internal_loads(rod, x, v, theta, omega, tension, rest_couple)
    external = np.zeros_like(x)
    external[:, -1] = tip_force
    if rod.drag:
        external += drag_forces(rod, x, v)

    node_decay = np.exp(-rod.node_rate * h)
    element_decay = np.exp(-rod.element_rate * h)
    v = (v * node_decay + dt * (force + external) / rod.node_mass) * node_decay
    omega = (omega * element_decay + dt * e * torque / rod.inertia) * element_decay
    if clamped_end == "base":
        v[:, 0] = 0.0
        omega[0] = 0.0
    else:
        v[:, -1] = 0.0
        omega[-1] = 0.0

    x = x + h * v
    theta = theta + h * omega
    return x, v, theta, omega


def reference_steps(config_or_params, state, activations, tip_force, clamped_end, dt, n_steps):
    """``n_steps`` repeated :func:`reference_step` calls."""
    rod = _rod(config_or_params)
    for _ in range(n_steps):
        state = reference_step(rod, state, activations, tip_force, clamped_end, dt)
    return state


def reference_static_strains(config: ArmConfig | ReferenceRod, activations,
                             base_angle: float = 0.0):
    """Equilibrium dilatations e (N,), curvatures kappa (N-1,) and element angles theta (N,)."""
    rod = _rod(config)
    tension, rest_couple = muscle_tension_and_couple(rod, activations)
    e = 1 / (1 + tension / rod.ea)
    e_v = (e[:-1] * rod.l0[:-1] + e[1:] * rod.l0[1:]) / (rod.l0[:-1] + rod.l0[1:])
    kappa = rest_couple * e_v**2.5 / rod.bend
    theta = base_angle + np.concatenate([[0.0], np.cumsum(kappa * rod.l0v)])
    return e, kappa, theta


def reference_static(config: ArmConfig | ReferenceRod, activations, base_position=(0.0, 0.0),
                     base_angle: float = 0.0) -> np.ndarray:
    """Equilibrium centreline (2, N+1) of docs/model.md 1.4 for activations (3, N-1)."""
    rod = _rod(config)
    e, _, theta = reference_static_strains(rod, activations, base_angle)
    steps = e * rod.l0 * np.stack([np.cos(theta), np.sin(theta)])
    origin = np.asarray(base_position, dtype=np.float64)[:, None]
    return origin + np.hstack([np.zeros((2, 1)), np.cumsum(steps, axis=1)])
