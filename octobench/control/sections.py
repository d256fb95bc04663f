"""Arm shapes against obstacle sections (docs/model.md 6): the cheap static check of whether a
shape overlaps the sections an arm's plane cuts, node radii included.

The contact itself is the simulator's (:mod:`octobench.sim.contact`); this is the NumPy,
vectorised geometry the reach classification needs (a *final-shape blocked* target,
:class:`~octobench.control.primitives.ReachContact`) and the open-loop reflex replay
(:mod:`octobench.validation.reflex_replay`).
"""

from __future__ import annotations

import numpy as np

from octobench.sim import CIRCLE, RECTANGLE

__all__ = ["section_distance", "shape_overlaps", "shape_overlaps_any"]


def section_distance(sections: np.ndarray, points: np.ndarray) -> np.ndarray:
    """(..., P) signed distance (negative inside) from points (..., P, 2) to one section
    (..., 5) each (circle or rectangle rows; +inf for no section), in the units of both."""
    s = sections[..., None, :]
    px, py = points[..., 0], points[..., 1]
    circle = np.hypot(px - s[..., 1], py - s[..., 2]) - s[..., 3]
    qx = np.abs(px - 0.5 * (s[..., 1] + s[..., 2])) - 0.5 * (s[..., 2] - s[..., 1])
    qy = np.abs(py - 0.5 * (s[..., 3] + s[..., 4])) - 0.5 * (s[..., 4] - s[..., 3])
    rect = np.hypot(np.maximum(qx, 0.0), np.maximum(qy, 0.0)) + np.minimum(np.maximum(qx, qy), 0.0)
    return np.where(s[..., 0] == CIRCLE, circle, np.where(s[..., 0] == RECTANGLE, rect, np.inf))


def shape_overlaps(shapes: np.ndarray, node_radius: np.ndarray, sections: np.ndarray) -> np.ndarray:
    """(...,) bool: some node of a shape (..., 2, N+1) comes within its radius (N+1,) of the
    section (..., 5) (all in L0): the cheap final-shape check."""
    d = section_distance(sections, np.swapaxes(shapes, -1, -2))
    return (d < node_radius).any(axis=-1)


def shape_overlaps_any(shapes: np.ndarray, node_radius: np.ndarray, sections: np.ndarray
                       ) -> np.ndarray:
    """(S,) bool: shape s (S, 2, N+1) overlaps some of its K sections (S, K, 5) (L0; rows of no
    section never overlap)."""
    if sections.shape[1] == 0:
        return np.zeros(len(shapes), dtype=bool)
    return shape_overlaps(shapes[:, None], node_radius, sections).any(axis=1)
