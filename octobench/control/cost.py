"""The energy-shaping cost J of docs/model.md 3.1 (paper eq. ESoptimization), one definition for ES,
L-BFGS-B, NN-ES training and evaluation:

    J(alpha; alpha0, q) = (1/L0) sum_k sum_m (alpha_m,k - alpha0_m,k)^2 l0_v,k
                          + MU_TIP * (|q - x_tip(alpha)| / L0)^2.

Decision: the tip term is squared (smooth, so a fixed-step gradient method converges) with
MU_TIP = 1000, so that at the optimum the tip misses by roughly (marginal activation cost) / 2000
L0, about 1e-4 L0 for a typical reach. The first term is the discrete integral over the 99 interior
points (the paper's activation energy, in units where full activation of one muscle along the
whole arm costs about 1).
"""

from __future__ import annotations

import numpy as np
import torch

from octobench.sim import RodParameters

MU_TIP = 1000.0


def activation_energy_weights(params: RodParameters) -> np.ndarray:
    """(N-1,) quadrature weights l0_v / L0 of the activation integral."""
    return params.rest_voronoi_length / params.rest_length.sum()


def activation_energy(alpha: np.ndarray, alpha0: np.ndarray, weights: np.ndarray) -> np.ndarray:
    """The first term of J, sum_m sum_k w_k (alpha - alpha0)^2, for (..., 3, P) -> (...,)."""
    return ((alpha - alpha0) ** 2 * weights).sum(axis=(-2, -1))


def activation_increase(alpha: np.ndarray, alpha_prev: np.ndarray, weights: np.ndarray) -> np.ndarray:
    """The motor-step cost of docs/model.md 4.1 (paper eq. Ereach), (1/L0) integral sum_m
    max(alpha - alpha_prev, 0)^2 ds: only increases cost, relaxing is free. (..., 3, P) -> (...,)."""
    return (np.maximum(alpha - alpha_prev, 0.0) ** 2 * weights).sum(axis=(-2, -1))


def cost_torch(alpha: torch.Tensor, alpha0: torch.Tensor, tip: torch.Tensor, target: torch.Tensor,
               weights: torch.Tensor, length: float) -> torch.Tensor:
    """J for a batch: ``alpha``, ``alpha0`` (B, 3, N-1), ``tip``, ``target`` (B, 2) in m -> (B,)."""
    activation = ((alpha - alpha0) ** 2 * weights).sum(dim=(1, 2))
    miss = ((target - tip) ** 2).sum(dim=1) / length**2
    return activation + MU_TIP * miss
