"""The NumPy reference of the foraging step (docs/protocol.md 5.1, 5.3-5.5): what the compiled
kernels of :mod:`octobench.tasks.kernels` must reproduce bit for bit.

Each function reads (and :func:`step` writes) the state arrays of a
:class:`~octobench.tasks.ForagingTask`. The task runs these only where the kernels cannot: when a
region is not a cell grid (the rectangles the hand-computed tests use), when it was built with
``compiled=False`` (the twin the equivalence tests compare against), and for the NumPy helpers
that are not part of a step (:func:`arm_coordinates`, :func:`reachable`, :func:`sections`,
:func:`wall_flags`, used by the renderer and the tests).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from octobench.fixed_order import arctan2
from octobench.tasks.geometry import arm_frames, inside_polygon
from octobench.tasks.obstacles import in_footprint, occluded, plane_sections
from octobench.tasks.records import CRAWL, ReachCandidates, ReachResult, StepOutput
from octobench.tasks.scenarios import Region

if TYPE_CHECKING:
    from octobench.tasks.foraging import ForagingTask


def arm_coordinates(task: ForagingTask) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(forward, height, in_plane), each (B, I, T): food in each arm's frame (L0) and whether
    it is uncollected, in the arm's plane and ahead of its base."""
    forward, lateral = arm_frames(task.food, task.head, task.config.directions)
    height = np.broadcast_to(task.food[:, None, :, 1], forward.shape)
    in_plane = (task.alive[:, None, :] & (np.abs(lateral) <= task.config.plane_tolerance)
                & (forward > task.config.plane_tolerance))
    return forward, height, in_plane


def in_region(region: Region, forward: np.ndarray, height: np.ndarray,
              in_plane: np.ndarray) -> np.ndarray:
    """(B, I, T) bool: in the plane and inside ``region``; the region is only asked about the
    in-plane items (most items lie in no arm's plane)."""
    inside = np.zeros(in_plane.shape, dtype=bool)
    inside[in_plane] = region.contains(np.stack([forward[in_plane], height[in_plane]], axis=-1))
    return inside


def reachable(task: ForagingTask) -> np.ndarray:
    """(B, I, T) bool: uncollected food in arm i's plane inside its workspace W."""
    return in_region(task.workspace, *arm_coordinates(task))


def sections(task: ForagingTask) -> np.ndarray:
    """(B, I, K, 5) the obstacle sections cut by each arm's plane at the current head."""
    return plane_sections(task.obstacles, task.head, task.config.directions)


def blocked(task: ForagingTask, heads: np.ndarray) -> np.ndarray:
    """(B, ...) bool: heads (B, ..., 2) that lie in an obstacle's footprint, where footprints
    block crawls (``ForagingConfig.footprints_block_crawls``)."""
    if not (task.config.n_obstacles and task.config.footprints_block_crawls):
        return np.zeros(heads.shape[:-1], dtype=bool)
    return in_footprint(task.obstacles, heads)


def arena(task: ForagingTask) -> np.ndarray | None:
    """The arena polygon (V, 2), or None when unbounded."""
    polygon = task.config.arena
    return None if polygon is None else np.asarray(polygon, dtype=np.float64)


def wall_flags(task: ForagingTask) -> np.ndarray:
    """(B, I) bool: arm i's crawl alone would leave the arena or enter an obstacle's footprint."""
    cfg = task.config
    ahead = task.head[:, None, :] + cfg.crawl_step * cfg.directions[None, :, :]
    return ~inside_polygon(ahead, arena(task)) | blocked(task, ahead)


def reach_candidates(task: ForagingTask, reaching: np.ndarray, within_workspace: bool = True
                     ) -> ReachCandidates:
    """:meth:`ForagingTask.reach_candidates` in NumPy."""
    forward, height, in_plane = arm_coordinates(task)
    mask = in_plane & np.asarray(reaching, dtype=bool)[:, :, None]
    if within_workspace:
        mask = in_region(task.workspace, forward, height, mask)
    env, arm = np.nonzero(np.asarray(reaching, dtype=bool))
    rows = mask[env, arm]                          # (A, T)
    m = int(rows.sum(axis=1).max()) if len(env) else 0  # M may be 0
    order = np.argsort(~rows, axis=1, kind="stable")[:, :m]  # candidate items first, by index
    valid = np.take_along_axis(rows, order, axis=1)
    food = np.where(valid, order, -1)
    targets = np.stack([np.take_along_axis(forward[env, arm], order, axis=1),
                        np.take_along_axis(height[env, arm], order, axis=1)], axis=-1)
    cut = sections(task)[env, arm] if task.config.n_obstacles else np.zeros((len(env), 0, 5))
    return ReachCandidates(env, arm, np.where(valid[..., None], targets, 0.0), food, valid, cut)


def step(task: ForagingTask, actions: np.ndarray, candidates: ReachCandidates,
         result: ReachResult) -> StepOutput:
    """:meth:`ForagingTask.step` in NumPy (without the episode statistics' copies)."""
    cfg = task.config
    directions = cfg.directions
    actions = np.asarray(actions)
    crawl = actions == CRAWL
    b, i = crawl.shape
    collected = np.zeros((b, i), dtype=np.int64)
    energy = np.zeros((b, i))
    captured = result.captured & candidates.valid
    a, m = np.nonzero(captured)
    if a.size:
        env = candidates.env[a]
        task.alive[env, candidates.food[a, m]] = False
        np.add.at(collected, (env, candidates.arm[a]), 1)
    energy[candidates.env, candidates.arm] = result.energy
    energy[crawl] = cfg.crawl_energy

    any_crawl = crawl.any(axis=1)
    counts = task.crawl_counts + crawl
    displacement = crawl.astype(np.float64) @ directions
    cancelled_out = any_crawl & np.all(np.abs(displacement) < 1e-12, axis=1)
    new_head = np.asarray(cfg.start) + cfg.crawl_step * (counts @ directions)
    tried = any_crawl & ~cancelled_out
    hit = tried & blocked(task, new_head)
    cancelled = (tried & ~inside_polygon(new_head, arena(task))) | hit
    moves = any_crawl & ~cancelled_out & ~cancelled
    task.crawl_counts[moves] = counts[moves]

    phi = (~any_crawl & (collected.sum(axis=1) == 0)) | cancelled | cancelled_out
    own = np.where(crawl, -cfg.crawl_energy, cfg.gamma * collected - energy)
    rewards = own - (phi * cfg.phi / i)[:, None]
    team = rewards.sum(axis=1)

    task.steps += 1
    task.prev_actions[:] = crawl
    terminated = ~task.alive.any(axis=1)
    truncated = ~terminated & (task.steps >= cfg.max_steps)
    ep = task.episode
    ep["return"] += team
    task.arm_returns += rewards
    ep["food_collected"] += collected.sum(axis=1)
    ep["muscle_energy"] += energy.sum(axis=1)
    ep["crawl_steps"] += any_crawl
    ep["steps"] += 1
    for name, value in (("obstacle_encounters", result.encounters),
                        ("encounters_overcome", result.overcome)):
        if value is not None:
            np.add.at(ep[name], candidates.env, value)
    return StepOutput(rewards, team, terminated, truncated, collected, energy, phi, cancelled, hit)


def observations(task: ForagingTask) -> np.ndarray:
    """:meth:`ForagingTask.observations` in NumPy."""
    cfg, lay = task.config, task.layout
    b, i, f = task.num_envs, cfg.n_arms, cfg.observed_food
    forward, height, in_plane = arm_coordinates(task)
    visible = in_region(task.attention, forward, height, in_plane)
    if cfg.n_obstacles and cfg.obstacles_hide_food:  # items behind one are hidden (docs/model.md 6)
        visible &= ~occluded(sections(task), forward, height)
    distance = np.where(visible, np.hypot(forward, height), np.inf)
    order = np.argsort(distance, axis=2, kind="stable")[:, :, :f]
    near = np.take_along_axis(distance, order, axis=2)
    seen = np.isfinite(near)
    elevation = arctan2(np.take_along_axis(height, order, axis=2),
                        np.take_along_axis(forward, order, axis=2)) / np.pi
    obs = np.zeros((b, i, lay.size))
    food = np.zeros((b, i, near.shape[2], 2))
    food[..., 0] = np.where(seen, near, 0.0)
    food[..., 1] = np.where(seen, elevation, 0.0)
    obs[:, :, : 2 * near.shape[2]] = food.reshape(b, i, -1)  # fewer items than F: zeros
    obs[:, :, lay.wall] = wall_flags(task)
    obs[:, :, lay.previous_actions] = task.prev_actions[:, None, :]
    obs[:, :, lay.nearest] = nearest_in_arm_frames(task)
    return obs.astype(np.float32)


def nearest_in_arm_frames(task: ForagingTask) -> np.ndarray:
    """(B, I, 2) (forward, lateral) of the nearest uncollected item in each arm's frame."""
    rel = task.food[:, :, (0, 2)] - task.head[:, None, :]              # (B, T, 2)
    dist = np.hypot(rel[..., 0], rel[..., 1])
    # Items at the head's own grid point lie in no plane; leaving them out keeps (0, 0)
    # meaning "nothing left to steer to".
    candidate = task.alive & (dist > task.config.plane_tolerance)
    nearest = np.argmin(np.where(candidate, dist, np.inf), axis=1)
    r = rel[np.arange(task.num_envs), nearest] * candidate.any(axis=1)[:, None]
    d = task.config.directions
    fwd = r @ d.T
    lat = r[:, None, 1] * d[None, :, 0] - r[:, None, 0] * d[None, :, 1]
    return np.stack([fwd, lat], axis=-1)
