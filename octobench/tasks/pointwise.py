"""Per-point geometry of the foraging task in numba (docs/protocol.md 5.1, docs/model.md 6): the
scalar forms of :mod:`octobench.tasks.geometry`, :mod:`octobench.tasks.obstacles` and the
workspace's cell test, which the batch kernels of :mod:`octobench.tasks.kernels` call.

Each function repeats its NumPy reference's floating-point operations in the same order, so the
results agree bit for bit: no fused multiply-add (numba emits none without fastmath), sums of a
few terms as NumPy reduces them (:func:`pairwise_sum`), ``x ** 2`` as ``x * x``. The arcus
tangent is the one function left to NumPy: on AVX-512 machines NumPy computes it with SVML,
which differs from the C library's in the last bit.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from octobench.sim import CIRCLE, NO_SECTION, RECTANGLE
from octobench.tasks.geometry import ARENA_TOLERANCE
from octobench.tasks.obstacles import BOX, FLAT, SPHERE

_INDEX_BOUND = 2.0**52  # Workspace.contains clips cell indices to this before the integer cast


@njit(cache=True)
def pairwise_sum(x):
    """NumPy's float sum of a 1-D array (``add.reduce``): +0.0 plus the pairwise sum, with 8
    accumulators per block of up to 128 terms and sequential below 8."""
    return 0.0 + _pairwise(x)


@njit(cache=True)
def _pairwise(x):
    n = x.shape[0]
    if n < 8:
        res = -0.0
        for k in range(n):
            res += x[k]
        return res
    if n <= 128:
        r = x[:8].copy()
        k = 8
        while k < n - (n % 8):
            for j in range(8):
                r[j] += x[k + j]
            k += 8
        res = ((r[0] + r[1]) + (r[2] + r[3])) + ((r[4] + r[5]) + (r[6] + r[7]))
        while k < n:
            res += x[k]
            k += 1
        return res
    half = n // 2
    half -= half % 8
    return _pairwise(x[:half]) + _pairwise(x[half:])


@njit(cache=True)
def in_grid(grid, origin, cell, forward, height):
    """``Workspace.contains`` for one point (forward, height) (L0): the cell grid (nx, ny) bool,
    its ``origin_index`` (2,) and cell side."""
    fx = math.floor(forward / cell)
    fy = math.floor(height / cell)
    if not (math.isfinite(fx) and math.isfinite(fy)):
        return False
    fx = min(max(fx, -_INDEX_BOUND), _INDEX_BOUND)
    fy = min(max(fy, -_INDEX_BOUND), _INDEX_BOUND)
    ix = np.int64(fx) - origin[0]
    iy = np.int64(fy) - origin[1]
    if ix < 0 or ix >= grid.shape[0] or iy < 0 or iy >= grid.shape[1]:
        return False
    return grid[ix, iy]


@njit(cache=True)
def inside_polygon(polygon, x, z):
    """:func:`octobench.tasks.geometry.inside_polygon` for one point (x, z); a polygon with no
    vertices (shape (0, 2)) is the unbounded arena."""
    n = polygon.shape[0]
    if n == 0:
        return True
    crossings = 0
    best = np.inf
    for k in range(n):
        a0, a1 = polygon[k, 0], polygon[k, 1]
        b0, b1 = polygon[(k + 1) % n, 0], polygon[(k + 1) % n, 1]
        if (a1 > z) != (b1 > z) and x < a0 + (z - a1) * (b0 - a0) / (b1 - a1):
            crossings += 1
        e0, e1 = b0 - a0, b1 - a1
        t = ((x - a0) * e0 + (z - a1) * e1) / max(e0 * e0 + e1 * e1, 1e-300)
        t = min(max(t, 0.0), 1.0)
        u = x - a0 - t * e0
        v = z - a1 - t * e1
        best = min(best, u * u + v * v)
    return crossings % 2 == 1 or best <= ARENA_TOLERANCE * ARENA_TOLERANCE


@njit(cache=True)
def in_footprint(shape, centre, half_size, x, z):
    """:func:`octobench.tasks.obstacles.in_footprint` for one point (x, z) and one episode's
    obstacles, shape (K,), centre and half_size (K, 3)."""
    for k in range(shape.shape[0]):
        r0 = x - centre[k, 0]
        r1 = z - centre[k, 2]
        if shape[k] == SPHERE:
            gap = max(math.sqrt(r0 * r0 + r1 * r1) - half_size[k, 0], 0.0)
        else:
            g0 = max(abs(r0) - half_size[k, 0], 0.0)
            g1 = max(abs(r1) - half_size[k, 2], 0.0)
            gap = math.sqrt(g0 * g0 + g1 * g1)
        if gap <= 0.0:
            return True
    return False


@njit(cache=True)
def slab(origin, step, lo, hi):
    """``octobench.tasks.obstacles._slab`` for scalars: the interval (t0, t1)."""
    if abs(step) < FLAT:
        if lo <= origin and origin <= hi:
            return -np.inf, np.inf
        return np.inf, -np.inf
    a = (lo - origin) / step
    b = (hi - origin) / step
    return min(a, b), max(a, b)


@njit(cache=True)
def plane_section(shape, centre, half, head_x, head_z, d0, d1, out):
    """:func:`octobench.tasks.obstacles.plane_sections` for one obstacle and one arm: fills the
    section row ``out`` (5,)."""
    rel0 = centre[0] - head_x
    rel1 = centre[2] - head_z
    forward = 0.0 + rel0 * d0 + rel1 * d1
    lateral = rel1 * d0 - rel0 * d1
    radius, height, hy = half[0], centre[1], half[1]
    if shape == SPHERE and abs(lateral) < radius:
        out[0] = CIRCLE
        out[1] = forward
        out[2] = height
        out[3] = math.sqrt(max(radius * radius - lateral * lateral, 0.0))
        out[4] = 0.0
        return
    tx0, tx1 = slab(head_x, d0, centre[0] - half[0], centre[0] + half[0])
    tz0, tz1 = slab(head_z, d1, centre[2] - half[2], centre[2] + half[2])
    t0, t1 = max(tx0, tz0), min(tx1, tz1)
    if shape == BOX and t0 < t1:
        out[0] = RECTANGLE
        out[1] = t0
        out[2] = t1
        out[3] = height - hy
        out[4] = height + hy
    else:
        out[0] = NO_SECTION
        out[1] = 0.0
        out[2] = 0.0
        out[3] = 0.0
        out[4] = 0.0


@njit(cache=True)
def occluded(sections, forward, height):
    """:func:`octobench.tasks.obstacles.occluded` for one item (forward, height) and one arm's
    sections (K, 5)."""
    pp = max(0.0 + forward * forward + height * height, 1e-300)
    for k in range(sections.shape[0]):
        s = sections[k]
        if s[0] == CIRCLE:
            t = (0.0 + s[1] * forward + s[2] * height) / pp
            t = min(max(t, 0.0), 1.0)
            u = s[1] - t * forward
            v = s[2] - t * height
            if math.sqrt(0.0 + u * u + v * v) <= s[3]:
                return True
        elif s[0] == RECTANGLE:
            f0, f1 = slab(0.0, forward, s[1], s[2])
            h0, h1 = slab(0.0, height, s[3], s[4])
            if max(max(f0, h0), 0.0) <= min(min(f1, h1), 1.0):
                return True
    return False
