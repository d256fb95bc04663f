"""Compiled kernels of the planar Cosserat rod (paper eq. CR_dynamics), one arm at a time.

Each physical term is a small scalar function (``elastic_stress``, ``bending_couple``,
``muscle_couple``, ``dilatation_rate_torque``, ``drag_force``); the loop kernels below apply them
where they live on the grid (elements, Voronoi points, nodes). The terms are fused per grid
location on purpose: one pass over 100 elements costs about as much as its arithmetic, and the fused
loops vectorise (``error_model="numpy"`` drops the zero-division branch that blocks SIMD). Measured
on one arm while writing them: one loop per term ran at 19 M element-steps/s, the fused vectorised
loops at about 110 M (``octobench speed sim`` reports the latter). :mod:`octobench.sim.stepper` sequences the
loop kernels, so the order of a step is visible in one place.

Conventions (written once; the arrays are one arm's, the bundles of :mod:`octobench.sim.bundles`
without the batch axis):

- ``x, v``: (2, N+1) node positions (m) and velocities (m/s), rows x and y of the arm's plane.
- ``theta, omega``: (N,) element director angles (rad) and angular velocities (rad/s); the director
  is a = (cos theta, sin theta), the normal b = (-sin theta, cos theta).
- ``director``: (2, N) cache of (cos theta, sin theta), rotated incrementally (no trig per step).
- ``stress``: (2, N) element internal force in the lab frame, n = Q^T (S sigma / e) + f a
  (PyElastica's constitutive law plus the muscle tension f). Element j exerts +n_j on node j and
  -n_j on node j+1 and receives the couple (x_{j+1} - x_j) x n_j, so angular momentum is conserved.
- ``couple``: (N-1,) internal couple at the Voronoi points; element k receives +M_k, element k+1
  receives -M_k. Torques are about the plane normal e_z (counter-clockwise positive).
"""

from __future__ import annotations

import math

from numba import njit

from octobench.sim.constants import (
    MAX_BEND_ANGLE,
    MAX_DILATATION,
    MAX_ROTATION_PER_STEP,
    MAX_SHEAR,
    MIN_DILATATION,
)

#: Health codes returned by :func:`health_check` (0 = healthy).
HEALTH_QUANTITIES = (
    "ok", "non-finite position", "dilatation", "shear strain", "bend angle",
    "rotation per step (rad)",
)

_jit = njit(cache=True, error_model="numpy", inline="always")
_inline = njit(cache=True, error_model="numpy", inline="always")


# ---- physical terms (scalar) --------------------------------------------------------------------
@_inline
def elastic_stress(nu1, nu2, inv_e, axial_stiffness, shear_stiffness):
    """Stretch/shear internal force in the director frame, S (sigma - sigma_0) / e (N)."""
    return axial_stiffness * (nu1 - 1.0) * inv_e, shear_stiffness * nu2 * inv_e


@_inline
def bending_couple(dtheta, inv_l0v, inv_ev, bend_stiffness):
    """Elastic couple B kappa / e_v^3 with kappa = dtheta / l0_v (N m)."""
    return bend_stiffness * dtheta * inv_l0v * inv_ev * inv_ev * inv_ev


@_inline
def muscle_couple(rest_couple, inv_ev):
    """Longitudinal-muscle couple: the rest couple phi sigma A (alpha_LM1 - alpha_LM2), with the
    offset phi shrinking as 1 / sqrt(e_v) (incompressible tissue). Sign: LM1 curls towards +b."""
    return -rest_couple * math.sqrt(inv_ev)


@_inline
def dilatation_rate_torque(inertia, omega, dilatation_rate, inv_e):
    """Unsteady-dilatation torque J omega (de/dt) / e^2 of PyElastica's angular balance (N m)."""
    return inertia * omega * dilatation_rate * inv_e * inv_e


@_inline
def drag_force(vx, vy, tx, ty, rl, drag_normal, drag_tangential):
    """Quadratic sea-water drag on an element of radius r and length l (``rl`` = r l), in N:
    -0.5 rho_w C_n (2 r l) |v_n| v_n - 0.5 rho_w C_t (2 pi r l) |v_t| v_t; ``drag_*`` carry
    0.5 rho_w C (2 or 2 pi)."""
    vt = vx * tx + vy * ty
    vnx = vx - vt * tx
    vny = vy - vt * ty
    vn = math.sqrt(vnx * vnx + vny * vny)
    return (-rl * (drag_normal * vn * vnx + drag_tangential * abs(vt) * vt * tx),
            -rl * (drag_normal * vn * vny + drag_tangential * abs(vt) * vt * ty))


# ---- loop kernels ------------------------------------------------------------------------------
@_jit
def sync_directors(theta, director):
    """Reset the director cache to (cos theta, sin theta) exactly."""
    for j in range(theta.shape[0]):
        director[0, j] = math.cos(theta[j])
        director[1, j] = math.sin(theta[j])


@_jit
def drift(x, v, theta, omega, director, h):
    """Position-Verlet half step: x += h v, theta += h omega, and the director rotated by h omega
    with an 11th-order Taylor series (error < 2e-15 up to the MAX_ROTATION_PER_STEP health bound)."""
    for i in range(x.shape[1]):
        x[0, i] += h * v[0, i]
        x[1, i] += h * v[1, i]
    for j in range(theta.shape[0]):
        a = h * omega[j]
        theta[j] += a
        a2 = a * a
        cd = 1.0 - a2 * (1.0 / 2.0 - a2 * (1.0 / 24.0 - a2 * (1.0 / 720.0 - a2 * (
            1.0 / 40320.0 - a2 * (1.0 / 3628800.0)))))
        sd = a * (1.0 - a2 * (1.0 / 6.0 - a2 * (1.0 / 120.0 - a2 * (1.0 / 5040.0 - a2 * (
            1.0 / 362880.0 - a2 * (1.0 / 39916800.0))))))
        c = director[0, j]
        s = director[1, j]
        director[0, j] = c * cd - s * sd
        director[1, j] = s * cd + c * sd


@_jit
def element_loads(x, v, omega, director, inv_rest_length, axial_stiffness, shear_stiffness,
                  inertia, muscle_tension, stress, length, dilatation, element_torque):
    """Per element: strains, internal force (elastic + muscle tension f along a, paper eq.
    muscle_forces), the shear/stretch couple dx x n and the unsteady-dilatation torque."""
    for j in range(omega.shape[0]):
        ex = x[0, j + 1] - x[0, j]
        ey = x[1, j + 1] - x[1, j]
        lj = math.sqrt(ex * ex + ey * ey)
        il0 = inv_rest_length[j]
        inv_e = 1.0 / (lj * il0)
        c = director[0, j]
        s = director[1, j]
        nu1 = (ex * c + ey * s) * il0
        nu2 = (ey * c - ex * s) * il0
        n_a, n_b = elastic_stress(nu1, nu2, inv_e, axial_stiffness[j], shear_stiffness[j])
        n_a += muscle_tension[j]
        nx = n_a * c - n_b * s
        ny = n_a * s + n_b * c
        stress[0, j] = nx
        stress[1, j] = ny
        length[j] = lj
        dilatation[j] = lj * il0
        rate = (ex * (v[0, j + 1] - v[0, j]) + ey * (v[1, j + 1] - v[1, j])) * il0 * il0 * inv_e
        element_torque[j] = ex * ny - ey * nx + dilatation_rate_torque(
            inertia[j], omega[j], rate, inv_e)


@_jit
def voronoi_couples(theta, length, inv_rest_voronoi_length, bend_stiffness, rest_muscle_couple,
                    couple):
    """Internal couple at each Voronoi point: elastic bending plus the muscle couple, with the
    Voronoi dilatation e_v = (l_k + l_{k+1}) / (2 l0_v)."""
    for k in range(theta.shape[0] - 1):
        il0v = inv_rest_voronoi_length[k]
        inv_ev = 2.0 / ((length[k] + length[k + 1]) * il0v)
        couple[k] = bending_couple(theta[k + 1] - theta[k], il0v, inv_ev, bend_stiffness[k]) \
            + muscle_couple(rest_muscle_couple[k], inv_ev)


@_jit
def add_fluid_drag(x, v, length, radius, drag_normal, drag_tangential, external_force):
    """Add the drag of each element to its two nodes, half each."""
    for j in range(length.shape[0]):
        inv_l = 1.0 / length[j]
        fx, fy = drag_force(
            0.5 * (v[0, j] + v[0, j + 1]), 0.5 * (v[1, j] + v[1, j + 1]),
            (x[0, j + 1] - x[0, j]) * inv_l, (x[1, j + 1] - x[1, j]) * inv_l,
            radius[j] * length[j], drag_normal, drag_tangential)
        external_force[0, j] += 0.5 * fx
        external_force[1, j] += 0.5 * fy
        external_force[0, j + 1] += 0.5 * fx
        external_force[1, j + 1] += 0.5 * fy


@_jit
def kick(stress, couple, element_torque, external_force, dilatation, dt_inv_mass,
         dt_inv_inertia, node_decay, element_decay, v, omega):
    """Velocity update: v += dt (n_i - n_{i-1} + F_ext) / m and omega += dt e tau / J (PyElastica's
    e factor), between two half-step analytic damping factors exp(-zeta dt / 2) (``*_decay``):
    the symmetric split keeps the scheme second order in dt with damping on."""
    n = omega.shape[0]
    for c in range(2):
        v[c, 0] = (v[c, 0] * node_decay[0] + dt_inv_mass[0]
                   * (stress[c, 0] + external_force[c, 0])) * node_decay[0]
        for i in range(1, n):
            v[c, i] = (v[c, i] * node_decay[i] + dt_inv_mass[i] * (
                stress[c, i] - stress[c, i - 1] + external_force[c, i])) * node_decay[i]
        v[c, n] = (v[c, n] * node_decay[n] + dt_inv_mass[n]
                   * (external_force[c, n] - stress[c, n - 1])) * node_decay[n]
    omega[0] = (omega[0] * element_decay[0] + dt_inv_inertia[0] * dilatation[0]
                * (element_torque[0] + couple[0])) * element_decay[0]
    for j in range(1, n - 1):
        omega[j] = (omega[j] * element_decay[j] + dt_inv_inertia[j] * dilatation[j]
                    * (element_torque[j] + couple[j] - couple[j - 1])) * element_decay[j]
    omega[n - 1] = (omega[n - 1] * element_decay[n - 1] + dt_inv_inertia[n - 1]
                    * dilatation[n - 1] * (element_torque[n - 1] - couple[n - 2])) \
        * element_decay[n - 1]


@_jit
def apply_clamp(clamped_end, v, omega):
    """Boundary condition: 0 clamps the base (node 0, element 0), 1 the tip (node N, element N-1).
    The clamped node and element keep their position and angle because their rates are zero."""
    if clamped_end == 0:
        v[0, 0] = 0.0
        v[1, 0] = 0.0
        omega[0] = 0.0
    else:
        v[0, v.shape[1] - 1] = 0.0
        v[1, v.shape[1] - 1] = 0.0
        omega[omega.shape[0] - 1] = 0.0


@_jit
def health_check(x, director, omega, theta, dilatation, inv_rest_length, h):
    """Return (code, value): the first quantity beyond its divergence bound, or (0, 0.0)."""
    for i in range(x.shape[1]):
        if not (math.isfinite(x[0, i]) and math.isfinite(x[1, i])):
            return 1, x[0, i] if not math.isfinite(x[0, i]) else x[1, i]
    for j in range(theta.shape[0]):
        e = dilatation[j]
        if not (MIN_DILATATION <= e <= MAX_DILATATION):
            return 2, e
        nu2 = ((x[1, j + 1] - x[1, j]) * director[0, j]
               - (x[0, j + 1] - x[0, j]) * director[1, j]) * inv_rest_length[j]
        if abs(nu2) > MAX_SHEAR:
            return 3, nu2
        if abs(h * omega[j]) > MAX_ROTATION_PER_STEP:
            return 5, h * omega[j]
    for k in range(theta.shape[0] - 1):
        bend = theta[k + 1] - theta[k]
        if abs(bend) > MAX_BEND_ANGLE:
            return 4, bend
    return 0, 0.0
