"""Obstacles of docs/model.md 6 in the task layer: static geometry only (placement, the section each arm's
plane cuts, occlusion, crawl footprints); contact forces and the reflex live in the simulator.

Geometry is in L0, world (x, y, z) with y up. An obstacle is a sphere or a world-axis-aligned box;
its footprint is its vertical projection (a disk or a rectangle in (x, z)). Obstacles float: their
bottom keeps ``obstacle_clearance`` above the resting arm (docs/model.md 6 leaves their support open), so a
straight arm on the substrate never touches one. Obstacles may overlap each other.

Section rows (``plane_sections``) are ``[kind, p0, p1, p2, p3]`` in an arm's frame (forward,
height) relative to its base: ``NO_SECTION`` (zeros), ``CIRCLE`` (forward_c, height_c, radius, 0)
or ``RECTANGLE`` (forward_min, forward_max, height_min, height_max). The whole vertical plane
through the head is cut, behind the base too (W reaches behind it).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from octobench import fixed_order
from octobench.sim import CIRCLE, NO_SECTION, RECTANGLE
from octobench.tasks.config import OBSTACLE_SHAPES, ForagingConfig
from octobench.tasks.geometry import arm_frames, inside_polygon
from octobench.tasks.scenarios import MAX_DRAWS, Region

SPHERE, BOX = OBSTACLE_SHAPES.index("sphere"), OBSTACLE_SHAPES.index("box")
FLAT = 1e-12  # a direction component below this is parallel to the slab
#: Layout ``"in_the_way"`` (and the reflex replay): an obstacle lies up to this far (L0) beyond
#: the distance of the item it guards, the authors' U(0, 0.15).
BEYOND = 0.15


class Obstacles(NamedTuple):
    """K obstacles of one episode, or (B, K) of a batch (a leading B axis on every array)."""

    shape: np.ndarray
    """(K,) int: 0 sphere, 1 box (indices into ``OBSTACLE_SHAPES``)."""
    centre: np.ndarray
    """(K, 3) world (x, y, z), L0."""
    half_size: np.ndarray
    """(K, 3) half extents along x, y, z (a sphere has its radius in all three), L0."""


def _gap(obstacles: Obstacles, points: np.ndarray, axes: tuple[int, ...]) -> np.ndarray:
    """(..., K, P) distance from points (..., P, len(axes)) to each solid projected on the world
    ``axes`` ((0, 1, 2): the solid; (0, 2): its footprint); 0 inside."""
    c = np.take(obstacles.centre, axes, axis=-1)[..., :, None, :]
    h = np.take(obstacles.half_size, axes, axis=-1)[..., :, None, :]
    rel = np.asarray(points, dtype=np.float64)[..., None, :, :] - c
    sphere = np.maximum(np.linalg.norm(rel, axis=-1) - h[..., 0], 0.0)
    box = np.linalg.norm(np.maximum(np.abs(rel) - h, 0.0), axis=-1)
    return np.where(obstacles.shape[..., :, None] == SPHERE, sphere, box)


def _slab(origin: np.ndarray, step: np.ndarray, lo: np.ndarray, hi: np.ndarray
          ) -> tuple[np.ndarray, np.ndarray]:
    """Interval [t0, t1] of the parameter t for which origin + t step lies in [lo, hi] along one
    axis; (-inf, inf) or empty (t0 > t1) when ``step`` is 0."""
    flat = np.abs(step) < FLAT
    with np.errstate(divide="ignore", invalid="ignore"):
        a, b = (lo - origin) / step, (hi - origin) / step
    inside = (lo <= origin) & (origin <= hi)
    t0 = np.where(flat, np.where(inside, -np.inf, np.inf), np.minimum(a, b))
    t1 = np.where(flat, np.where(inside, np.inf, -np.inf), np.maximum(a, b))
    return t0, t1


def sample_obstacles(config: ForagingConfig, food: np.ndarray, workspace: Region,
                     rng: np.random.Generator) -> Obstacles:
    """The ``n_obstacles`` obstacles of one episode (docs/model.md 6) given its food (T, 3),
    deterministic from ``rng`` (drawn after the food), in the config's ``obstacle_layout``."""
    k = config.n_obstacles
    if k == 0:
        return Obstacles(np.zeros(0, dtype=np.int64), np.zeros((0, 3)), np.zeros((0, 3)))
    if config.obstacle_layout == "in_the_way":
        return _in_the_way(config, food, workspace, rng)
    return _uniform(config, food, workspace, rng)


def _kept_clear(config: ForagingConfig, obstacles: Obstacles, food: np.ndarray) -> np.ndarray:
    """(K,) bool: each obstacle keeps ``obstacle_clearance`` from every item (3D) and, where
    footprints block crawls, its footprint from the start."""
    clearance = config.obstacle_clearance
    start = np.asarray(config.start, dtype=np.float64)[None, :]
    ok = _gap(obstacles, food, (0, 1, 2)).min(axis=1) >= clearance
    if config.footprints_block_crawls:
        ok &= _gap(obstacles, start, (0, 2))[:, 0] >= clearance
    return ok


def _in_the_way(config: ForagingConfig, food: np.ndarray, workspace: Region,
                rng: np.random.Generator) -> Obstacles:
    """Layout ``"in_the_way"``: the authors' per-reach placement (docs/model.md 6) made persistent.
    Each obstacle guards an item drawn uniformly: it imagines the reach for that item from a grid
    point on one arm's line (the arm and the head's distance in crawl steps drawn uniformly; the
    item must lie in W and the head in the arena) and puts the solid, of radius or half-extent r
    uniform in ``obstacle_size``, at the item's distance from that base plus
    U(0, :data:`BEYOND`) L0, at an elevation uniform between 0 and the item's, in that arm's
    plane: across the distal sweep. It is redrawn, item included, (at most ``MAX_DRAWS`` times)
    until it floats ``obstacle_clearance`` above the resting arm and keeps that clearance from
    every item: items lower than that are never guarded."""
    k = config.n_obstacles
    s_min, s_max = config.obstacle_size
    polygon = np.asarray(config.arena, dtype=np.float64)
    bottom = config.arm.base_radius / config.arm.length + config.obstacle_clearance
    codes = np.array([OBSTACLE_SHAPES.index(s) for s in config.obstacle_shapes])
    arctan = np.arctan2 if config.obstacle_angles == "numpy" else fixed_order.arctan2
    directions, step = config.directions, config.crawl_step
    steps = step * np.arange(1, int(np.floor(workspace.extent[1] / step)) + 1)  # forwards (L0)
    shape, centre, half = np.zeros(k, dtype=np.int64), np.zeros((k, 3)), np.zeros((k, 3))
    bad = np.ones(k, dtype=bool)
    for _ in range(MAX_DRAWS):
        n = int(bad.sum())
        item = food[rng.integers(len(food), size=n)]
        d = directions[rng.integers(len(directions), size=n)]                   # (n, 2)
        forward = steps[rng.integers(len(steps), size=n)]
        base = item[:, (0, 2)] - forward[:, None] * d
        distance = np.hypot(forward, item[:, 1]) + rng.uniform(0.0, BEYOND, n)
        angle = rng.uniform(size=n) * arctan(item[:, 1], forward)
        r = rng.uniform(s_min, s_max, n)
        shape[bad] = codes[rng.integers(len(codes), size=n)]
        half[bad] = r[:, None]
        along = distance * np.cos(angle)
        centre[bad] = np.stack([base[:, 0] + along * d[:, 0], distance * np.sin(angle),
                                base[:, 1] + along * d[:, 1]], axis=1)
        approach = np.zeros(k, dtype=bool)  # the imagined reach: item in W, head in the arena
        approach[bad] = (workspace.contains(np.stack([forward, item[:, 1]], axis=1))
                         & inside_polygon(base, polygon))
        bad = (~approach & bad) | (centre[:, 1] - half[:, 1] < bottom) | ~_kept_clear(
            config, Obstacles(shape, centre, half), food)
        if not bad.any():
            return Obstacles(shape, centre, half)
    raise ValueError(f"ForagingConfig.n_obstacles = {k} is invalid: no 'in_the_way' placement "
                     f"floats obstacle_clearance = {config.obstacle_clearance} L0 above the arm "
                     f"and keeps it from the food with obstacle_size = {config.obstacle_size!r}")


def _uniform(config: ForagingConfig, food: np.ndarray, workspace: Region,
             rng: np.random.Generator) -> Obstacles:
    """Layout ``"uniform"``: each obstacle is redrawn (at most ``MAX_DRAWS`` times) until its
    centre lies in the arena and it keeps ``obstacle_clearance`` from every item (3D) and its
    footprint from the start; its centre height is uniform in [arm top + clearance + half height,
    top of W]."""
    k = config.n_obstacles
    shape, centre, half = np.zeros(k, dtype=np.int64), np.zeros((k, 3)), np.zeros((k, 3))
    clearance, (s_min, s_max) = config.obstacle_clearance, config.obstacle_size
    polygon = np.asarray(config.arena, dtype=np.float64)
    lo, hi = polygon.min(axis=0), polygon.max(axis=0)
    bottom = config.arm.base_radius / config.arm.length + clearance
    top = workspace.extent[3]
    if bottom + s_min > top:
        raise ValueError(f"ForagingConfig.obstacle_size = {config.obstacle_size!r} is invalid: no "
                         f"obstacle fits between the resting arm + obstacle_clearance "
                         f"({bottom:.3f} L0) and the top of W ({top:.3f} L0)")
    codes = np.array([OBSTACLE_SHAPES.index(s) for s in config.obstacle_shapes])
    bad = np.ones(k, dtype=bool)
    for _ in range(MAX_DRAWS):
        n = int(bad.sum())
        shape[bad] = codes[rng.integers(len(codes), size=n)]
        h = rng.uniform(s_min, s_max, (n, 3))
        half[bad] = np.where(shape[bad, None] == SPHERE, h[:, :1], h)
        low = bottom + half[bad, 1]
        centre[bad] = np.stack([rng.uniform(lo[0], hi[0], n), low + rng.uniform(size=n) * (top - low),
                                rng.uniform(lo[1], hi[1], n)], axis=1)
        obstacles = Obstacles(shape, centre, half)
        bad = (~inside_polygon(centre[:, (0, 2)], polygon) | (bottom + half[:, 1] > top)
               | ~_kept_clear(config, obstacles, food))
        if not bad.any():
            return obstacles
    raise ValueError(f"ForagingConfig.n_obstacles = {k} is invalid: no placement keeps "
                     f"obstacle_clearance = {clearance} L0 from the food and the start with "
                     f"obstacle_size = {config.obstacle_size!r}")


def plane_sections(obstacles: Obstacles, head: np.ndarray, directions: np.ndarray) -> np.ndarray:
    """(B, I, K, 5) the section of each obstacle (B, K) cut by each arm's vertical plane, for heads
    (B, 2) and directions (I, 2) (rows in the module docstring)."""
    forward, lateral = arm_frames(obstacles.centre, head, directions)  # (B, I, K)
    radius, height = obstacles.half_size[:, None, :, 0], obstacles.centre[:, None, :, 1]
    circle = (obstacles.shape[:, None, :] == SPHERE) & (np.abs(lateral) < radius)
    # Box: the arm's line head + t d_i against the footprint's x and z slabs.
    c, h = obstacles.centre[:, None, :, :], obstacles.half_size[:, None, :, :]
    o, d = head[:, None, None, :], directions[None, :, None, :]
    tx0, tx1 = _slab(o[..., 0], d[..., 0], c[..., 0] - h[..., 0], c[..., 0] + h[..., 0])
    tz0, tz1 = _slab(o[..., 1], d[..., 1], c[..., 2] - h[..., 2], c[..., 2] + h[..., 2])
    t0, t1 = np.maximum(tx0, tz0), np.minimum(tx1, tz1)
    rect = (obstacles.shape[:, None, :] == BOX) & (t0 < t1)
    out = np.zeros((*forward.shape, 5))
    out[..., 0] = np.where(circle, CIRCLE, np.where(rect, RECTANGLE, NO_SECTION))
    r = np.sqrt(np.maximum(radius**2 - lateral**2, 0.0))
    hy = obstacles.half_size[:, None, :, 1]
    out[..., 1] = np.where(circle, forward, np.where(rect, t0, 0.0))
    out[..., 2] = np.where(circle, height, np.where(rect, t1, 0.0))
    out[..., 3] = np.where(circle, r, np.where(rect, height - hy, 0.0))
    out[..., 4] = np.where(rect, height + hy, 0.0)
    return out


def occluded(sections: np.ndarray, forward: np.ndarray, height: np.ndarray) -> np.ndarray:
    """(B, I, T) bool: the segment from the arm's base (0, 0) to the item (forward, height)
    (B, I, T) crosses or touches one of the sections (B, I, K, 5)."""
    s = sections[:, :, :, None, :]                                # (B, I, K, 1, 5)
    p = np.stack([forward, height], axis=-1)[:, :, None, :, :]    # (B, I, 1, T, 2)
    kind = s[..., 0]
    # Circle: distance from its centre to the segment.
    centre = s[..., 1:3]
    t = np.clip((centre * p).sum(axis=-1) / np.maximum((p**2).sum(axis=-1), 1e-300), 0.0, 1.0)
    hit_circle = np.linalg.norm(centre - t[..., None] * p, axis=-1) <= s[..., 3]
    # Rectangle: slab test of the segment t p, t in [0, 1].
    zero = np.zeros(())
    f0, f1 = _slab(zero, p[..., 0], s[..., 1], s[..., 2])
    h0, h1 = _slab(zero, p[..., 1], s[..., 3], s[..., 4])
    hit_rect = np.maximum(np.maximum(f0, h0), 0.0) <= np.minimum(np.minimum(f1, h1), 1.0)
    hit = np.where(kind == CIRCLE, hit_circle, (kind == RECTANGLE) & hit_rect)
    return hit.any(axis=2)


def in_footprint(obstacles: Obstacles, points: np.ndarray) -> np.ndarray:
    """(B, ...) bool: points (B, ..., 2) (x, z) lie in some obstacle's footprint (B, K), boundary
    included (a disk of radius R for a sphere, a rectangle for a box)."""
    p = np.asarray(points, dtype=np.float64)
    gap = _gap(obstacles, p.reshape(p.shape[0], -1, 2), (0, 2))   # (B, K, P)
    return (gap <= 0.0).any(axis=1).reshape(p.shape[:-1])
