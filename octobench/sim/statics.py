"""The static map (docs/model.md 1.4): activations -> equilibrium strains -> centreline and tip, in numba.

With no external load the internal loads vanish element by element (paper eq. matchingcondition).
Written with the constitutive law the stepper integrates, the equilibrium is algebraic:

- stretch: E A (e - 1) / e + f = 0  =>  e = 1 / (1 + f / (E A))   (no shear: nu_2 = 0);
- bending: B kappa / e_v^3 - m / sqrt(e_v) = 0  =>  kappa = m e_v^(5/2) / B,
  with e_v = (e_k l0_k + e_{k+1} l0_{k+1}) / (l0_k + l0_{k+1});
- kinematics (paper eq. state_kinematics): theta_0 = base angle, theta_{k+1} = theta_k + kappa_k l0_v,
  x_{j+1} = x_j + e_j l0_j (cos theta_j, sin theta_j).

So this is the *exact* equilibrium of the discrete dynamic model, not the authors' three-iteration
fixed point; ``tests/sim/test_statics.py`` shows the damped simulation settles onto it.
The torch twin (in ``octobench.control``) reads the same :class:`RodParameters`.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit

from octobench.sim.config import ArmConfig
from octobench.sim.muscles import muscle_loads
from octobench.sim.rod import RodParameters, rod_parameters
from octobench.sim.validation import as_batch, check_activations


class StaticShape(NamedTuple):
    """Equilibrium of a batch of arms (float64, SI)."""

    centreline: np.ndarray
    """(B, 2, N+1) node positions (m)."""
    theta: np.ndarray
    """(B, N) element angles (rad)."""
    dilatation: np.ndarray
    """(B, N) element dilatations e."""
    curvature: np.ndarray
    """(B, N-1) Voronoi curvatures kappa (1/m)."""

    @property
    def tip(self) -> np.ndarray:
        """(B, 2) tip positions (m)."""
        return self.centreline[:, :, -1]


@njit(cache=True, error_model="numpy")
def static_arm(p, alpha, base_x, base_y, base_angle, tension, couple, dilatation, curvature,
               theta, centreline):
    """Equilibrium of one arm with activations ``alpha`` (3, N-1); fills the output arrays."""
    muscle_loads(alpha, p.lm_force, p.tm_force, p.lm_couple, tension, couple)
    n = tension.shape[0]
    for j in range(n):
        dilatation[j] = 1.0 / (1.0 + tension[j] / p.axial_stiffness[j])
    theta[0] = base_angle
    for k in range(n - 1):
        l0v = p.rest_voronoi_length[k]
        ev = (dilatation[k] * p.rest_length[k] + dilatation[k + 1] * p.rest_length[k + 1]) / (
            2.0 * l0v)
        kappa = couple[k] * ev * ev * math.sqrt(ev) / p.bend_stiffness[k]
        curvature[k] = kappa
        theta[k + 1] = theta[k] + kappa * l0v
    centreline[0, 0] = base_x
    centreline[1, 0] = base_y
    for j in range(n):
        step = dilatation[j] * p.rest_length[j]
        centreline[0, j + 1] = centreline[0, j] + step * math.cos(theta[j])
        centreline[1, j + 1] = centreline[1, j] + step * math.sin(theta[j])


@njit(cache=True, error_model="numpy")
def static_batch(p, alpha, base_position, base_angle, dilatation, curvature, theta, centreline):
    """:func:`static_arm` for every arm b of a batch (leading batch axis)."""
    n = theta.shape[1]
    tension = np.empty(n)
    couple = np.empty(n - 1)
    for b in range(alpha.shape[0]):
        static_arm(p, alpha[b], base_position[b, 0], base_position[b, 1], base_angle[b],
                   tension, couple, dilatation[b], curvature[b], theta[b], centreline[b])


def static_map(
    arm: ArmConfig | RodParameters,
    activations: np.ndarray,
    base_position: np.ndarray | None = None,
    base_angle: np.ndarray | float | None = None,
) -> StaticShape:
    """Equilibrium shapes for activations of shape (B, 3, N-1) or (3, N-1) (rows LM1, LM2, TM).

    ``base_position`` (B, 2) in m and ``base_angle`` (B,) in rad default to the origin and +x.
    Returns a batch (B = 1 for a single profile).
    """
    p = arm if isinstance(arm, RodParameters) else rod_parameters(arm)
    n = p.rest_length.shape[0]
    alpha = check_activations(as_batch(activations, "activations", 2), n - 1)
    b = alpha.shape[0]
    base_p = np.zeros((b, 2)) if base_position is None else np.broadcast_to(
        np.asarray(base_position, dtype=np.float64), (b, 2)).copy()
    base_a = np.zeros(b) if base_angle is None else np.broadcast_to(
        np.asarray(base_angle, dtype=np.float64), (b,)).copy()
    out = StaticShape(
        centreline=np.empty((b, 2, n + 1)),
        theta=np.empty((b, n)),
        dilatation=np.empty((b, n)),
        curvature=np.empty((b, n - 1)),
    )
    static_batch(p, alpha, base_p, base_a, out.dilatation, out.curvature, out.theta, out.centreline)
    return out
