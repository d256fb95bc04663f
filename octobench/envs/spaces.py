"""Gymnasium spaces of the foraging envs: per-arm observation (docs/protocol.md 5.5), state and actions."""

from __future__ import annotations

import numpy as np
from gymnasium import spaces

from octobench.control import ActivationBasis, Workspace
from octobench.fixed_order import matmul64
from octobench.tasks import ForagingConfig, ObservationLayout
from octobench.tasks.geometry import polygon_bounds

#: End-to-end action: bound of each standardised basis coefficient (NN-ES output units).
E2E_COEFFICIENT_BOUND = 4.0


def observation_bounds(config: ForagingConfig, attention: Workspace) -> tuple[np.ndarray, np.ndarray]:
    """(low, high) float32 of the per-arm observation: distances up to V's farthest corner,
    elevation / pi in [-1, 1], flags in [0, 1], the nearest item within the arena's diameter
    (unbounded for an unbounded arena)."""
    lay = ObservationLayout(config.observed_food, config.n_arms)
    x0, x1, y0, y1 = attention.extent
    reach = float(np.hypot(max(abs(x0), abs(x1)), max(abs(y0), abs(y1))))
    low, high = np.zeros(lay.size), np.ones(lay.size)
    low[lay.food] = np.tile([0.0, -1.0], config.observed_food)
    high[lay.food] = np.tile([reach, 1.0], config.observed_food)
    diameter = polygon_bounds(None if config.arena is None else np.asarray(config.arena))
    low[lay.nearest], high[lay.nearest] = -diameter, diameter
    return low.astype(np.float32), high.astype(np.float32)


def coefficient_bounds(basis: ActivationBasis) -> tuple[np.ndarray, np.ndarray]:
    """(3K,) exact bounds of the standardised coefficients of activations in [0, 1]^(3 x P)."""
    w = basis.components / basis.point_std                      # (K, P)
    offset = matmul64((basis.point_mean / basis.point_std)[None], basis.components.T)[0]
    lo = (np.minimum(w, 0).sum(axis=1) - offset - basis.coeff_mean) / basis.coeff_std
    hi = (np.maximum(w, 0).sum(axis=1) - offset - basis.coeff_mean) / basis.coeff_std
    return np.tile(lo, 3), np.tile(hi, 3)


def box(low: np.ndarray, high: np.ndarray) -> spaces.Box:
    return spaces.Box(np.asarray(low, np.float32), np.asarray(high, np.float32), dtype=np.float32)


def stack_box(space: spaces.Box, n: int) -> spaces.Box:
    """The concatenation of ``n`` copies of a 1-D box (the global state of ``n`` arms)."""
    return box(np.tile(space.low, n), np.tile(space.high, n))
