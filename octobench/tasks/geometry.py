"""Task geometry (docs/protocol.md 5.1): the arena polygon and the arm frames, vectorised over episodes.

Horizontal positions are (x, z) in L0. Arm i's frame has "forward" along d_i, "lateral" along d_i
rotated by +90 degrees (towards +z for the +x arm) and "height" along y.
"""

from __future__ import annotations

import numpy as np

#: Points within this distance (L0) of the arena boundary count as inside it.
ARENA_TOLERANCE = 1e-9


def inside_polygon(points: np.ndarray, polygon: np.ndarray | None) -> np.ndarray:
    """Bool (...) for points (..., 2): inside the closed polygon (V, 2) or on its boundary.
    ``polygon`` None is the unbounded arena (always True)."""
    p = np.asarray(points, dtype=np.float64)
    if polygon is None:
        return np.ones(p.shape[:-1], dtype=bool)
    a = np.asarray(polygon, dtype=np.float64)
    b = np.roll(polygon, -1, axis=0)
    x, z = p[..., 0, None], p[..., 1, None]
    # Even-odd crossing test on a ray towards +x.
    straddles = (a[:, 1] > z) != (b[:, 1] > z)
    with np.errstate(divide="ignore", invalid="ignore"):
        x_cross = a[:, 0] + (z - a[:, 1]) * (b[:, 0] - a[:, 0]) / (b[:, 1] - a[:, 1])
    inside = (np.sum(straddles & (x < x_cross), axis=-1) % 2) == 1
    # Distance to each edge, so that the boundary itself counts as inside.
    edge = b - a
    t = np.clip(((x - a[:, 0]) * edge[:, 0] + (z - a[:, 1]) * edge[:, 1])
                / np.maximum((edge**2).sum(axis=1), 1e-300), 0.0, 1.0)
    dist2 = (x - a[:, 0] - t * edge[:, 0]) ** 2 + (z - a[:, 1] - t * edge[:, 1]) ** 2
    return inside | (dist2.min(axis=-1) <= ARENA_TOLERANCE**2)


def arm_frames(food: np.ndarray, head: np.ndarray, directions: np.ndarray
               ) -> tuple[np.ndarray, np.ndarray]:
    """Food (B, T, 3) world (x, y, z), head (B, 2), directions (I, 2) ->
    forward (B, I, T) and lateral (B, I, T) coordinates in each arm's frame (L0)."""
    rel = food[:, None, :, (0, 2)] - head[:, None, None, :]  # (B, 1, T, 2)
    d = directions[None, :, None, :]
    forward = (rel * d).sum(axis=-1)
    lateral = rel[..., 1] * d[..., 0] - rel[..., 0] * d[..., 1]
    return forward, lateral


def polygon_bounds(polygon: np.ndarray | None) -> float:
    """Largest horizontal distance between two points of the arena (inf when unbounded)."""
    if polygon is None:
        return float("inf")
    diff = polygon[:, None, :] - polygon[None, :, :]
    return float(np.sqrt((diff**2).sum(axis=-1)).max())
