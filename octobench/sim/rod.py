"""`RodParameters`: the per-element and per-node arrays of one arm, assembled from `ArmConfig`.

Discretisation (PyElastica's, planar): nodes i = 0..N carry position and velocity; elements
j = 0..N-1 carry the director angle theta and angular velocity omega; Voronoi points k = 0..N-2 sit
at the interior nodes (between elements k and k+1) and carry curvature, bending couples and the
muscle activations. Every arm of a batch shares these arrays (one discretisation).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from octobench.sim.config import ArmConfig


class RodParameters(NamedTuple):
    """Constant arrays of the discrete rod, float64, SI units."""

    rest_length: np.ndarray
    """(N,) element rest lengths l0 (m)."""
    inv_rest_length: np.ndarray
    """(N,) 1 / l0 (1/m)."""
    rest_voronoi_length: np.ndarray
    """(N-1,) rest lengths of the Voronoi domains, (l0_k + l0_{k+1}) / 2 (m)."""
    inv_rest_voronoi_length: np.ndarray
    """(N-1,) 1 / l0_v (1/m)."""
    inv_mass: np.ndarray
    """(N+1,) inverse node masses (1/kg); node mass is half of each neighbouring element's."""
    inertia: np.ndarray
    """(N,) element mass second moments J = rho I l0 (kg m^2)."""
    inv_inertia: np.ndarray
    """(N,) 1 / J (1/(kg m^2))."""
    axial_stiffness: np.ndarray
    """(N,) E A (N)."""
    shear_stiffness: np.ndarray
    """(N,) alpha_c G A (N)."""
    bend_stiffness: np.ndarray
    """(N-1,) E I at the Voronoi points, the rest-length weighted mean of the two elements' (N m^2)."""
    lm_force: np.ndarray
    """(N,) maximum longitudinal muscle force per element, lm_max_force (r_j / r_base)^2 (N)."""
    tm_force: np.ndarray
    """(N,) maximum transverse muscle force per element, tm_max_force (r_j / r_base)^2 (N)."""
    lm_couple: np.ndarray
    """(N-1,) maximum longitudinal muscle couple at a Voronoi point at rest, phi(r) sigma A(r)
    with the node radius r (N m); it shrinks as 1 / sqrt(e_v) with the Voronoi dilatation."""
    node_damping_rate: np.ndarray
    """(N+1,) internal damping rate at the nodes (1/s)."""
    element_damping_rate: np.ndarray
    """(N,) internal damping rate of the element rotations (1/s)."""
    element_radius: np.ndarray
    """(N,) element radii (m), for drag."""
    node_radius: np.ndarray
    """(N+1,) node radii (m): a node touches an obstacle when it is closer than this."""
    contact_stiffness: np.ndarray
    """(N+1,) penalty stiffness of each node against an obstacle, m omega_c^2 (N/m)."""
    contact_damping: np.ndarray
    """(N+1,) contact damping of each node, 2 zeta m omega_c (N s/m)."""
    drag_normal: float
    """0.5 rho_w C_n 2: multiply by r l |v_n| v_n for the normal drag force (kg/m^3)."""
    drag_tangential: float
    """0.5 rho_w C_t 2 pi: multiply by r l |v_t| v_t for the tangential drag force (kg/m^3)."""


def rod_parameters(config: ArmConfig) -> RodParameters:
    """Assemble the arrays of docs/model.md 1.1-1.2 for ``config`` (mass lumping and Voronoi averaging as
    in PyElastica 1.0.0, so the same arm can be built there for cross-checks)."""
    n = config.n_elements
    l0 = np.full(n, config.element_rest_length)
    r_el = config.element_radii
    r_node = config.node_radii
    area = math.pi * r_el**2
    second_moment = area**2 / (4.0 * math.pi)  # pi r^4 / 4
    element_mass = config.density * area * l0
    node_mass = np.zeros(n + 1)
    node_mass[:-1] += 0.5 * element_mass
    node_mass[1:] += 0.5 * element_mass
    bend = config.youngs_modulus * second_moment
    bend_voronoi = (bend[1:] * l0[1:] + bend[:-1] * l0[:-1]) / (l0[1:] + l0[:-1])
    scale_el = (r_el / config.base_radius) ** 2
    r_v = r_node[1:-1]
    lm_couple = config.muscle_offset_ratio * r_v * config.lm_max_force * (r_v / config.base_radius) ** 2
    rate_node = config.damping_rate * (r_node / config.base_radius) ** config.damping_radius_exponent
    rate_el = config.damping_rate * (r_el / config.base_radius) ** config.damping_radius_exponent
    drag_on = 1.0 if config.drag else 0.0
    l0v = 0.5 * (l0[1:] + l0[:-1])
    inertia = config.density * second_moment * l0
    return RodParameters(
        rest_length=l0,
        inv_rest_length=1.0 / l0,
        rest_voronoi_length=l0v,
        inv_rest_voronoi_length=1.0 / l0v,
        inv_mass=1.0 / node_mass,
        inertia=inertia,
        inv_inertia=1.0 / inertia,
        axial_stiffness=config.youngs_modulus * area,
        shear_stiffness=config.shear_correction * config.shear_modulus * area,
        bend_stiffness=bend_voronoi,
        lm_force=config.lm_max_force * scale_el,
        tm_force=config.tm_max_force * scale_el,
        lm_couple=lm_couple,
        node_damping_rate=rate_node,
        element_damping_rate=rate_el,
        element_radius=r_el,
        node_radius=r_node,
        contact_stiffness=node_mass * config.contact_frequency**2,
        contact_damping=2.0 * config.contact_damping_ratio * node_mass * config.contact_frequency,
        drag_normal=drag_on * config.water_density * config.drag_normal,
        drag_tangential=drag_on * config.water_density * config.drag_tangential * math.pi,
    )
