"""The NumPy reference of the foraging step (docs/protocol.md 5.1, 5.3-5.5): what the compiled
kernels of :mod:`octobench.tasks.kernels` must reproduce bit for bit.

Each function takes the bundles the kernels take (:mod:`octobench.tasks.bundles`): it reads
(and :func:`step` writes) the arrays of a :class:`~octobench.tasks.bundles.TaskState` and reads a
:class:`~octobench.tasks.bundles.TaskConstants`; where a kernel takes a region's cell grid, the
reference takes the :class:`~octobench.tasks.scenarios.Region` itself. The task runs these
only where the kernels cannot: when a region is not a cell grid (the rectangles the
hand-computed tests use), when it was built with ``compiled=False`` (the twin the equivalence
tests compare against), and for the NumPy helpers that are not part of a step
(:func:`arm_coordinates`, :func:`reachable`, :func:`sections`, :func:`wall_flags`, used by the
renderer and the tests).
"""

from __future__ import annotations

import numpy as np

from octobench.fixed_order import arctan2
from octobench.tasks.bundles import TaskConstants, TaskState
from octobench.tasks.geometry import arm_frames, inside_polygon
from octobench.tasks.observation import ObservationLayout
from octobench.tasks.obstacles import in_footprint, occluded, plane_sections
from octobench.tasks.records import (
    CRAWL,
    EPISODE_STATS,
    ReachCandidates,
    ReachResult,
    StepOutput,
)
from octobench.tasks.scenarios import Region


def head(state: TaskState, constants: TaskConstants) -> np.ndarray:
    """(B, 2) head position (x, z) in L0: start + Delta_r sum_i (crawls of arm i) d_i."""
    return constants.start + constants.crawl_step * (state.crawl_counts @ constants.directions)


def arm_coordinates(state: TaskState, constants: TaskConstants
                    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(forward, height, in_plane), each (B, I, T): food in each arm's frame (L0) and whether
    it is uncollected, in the arm's plane and ahead of its base (docs/protocol.md 5.1)."""
    forward, lateral = arm_frames(state.food, head(state, constants), constants.directions)
    height = np.broadcast_to(state.food[:, None, :, 1], forward.shape)
    tolerance = constants.plane_tolerance
    in_plane = (state.alive[:, None, :] & (np.abs(lateral) <= tolerance)
                & (forward > tolerance))
    return forward, height, in_plane


def in_region(region: Region, forward: np.ndarray, height: np.ndarray,
              in_plane: np.ndarray) -> np.ndarray:
    """(B, I, T) bool: in the plane and inside ``region``; the region is only asked about the
    in-plane items (most items lie in no arm's plane)."""
    inside = np.zeros(in_plane.shape, dtype=bool)
    inside[in_plane] = region.contains(np.stack([forward[in_plane], height[in_plane]], axis=-1))
    return inside


def reachable(state: TaskState, constants: TaskConstants, workspace: Region) -> np.ndarray:
    """(B, I, T) bool: uncollected food in arm i's plane inside its workspace W."""
    return in_region(workspace, *arm_coordinates(state, constants))


def n_obstacles(state: TaskState) -> int:
    """K, the obstacles per episode."""
    return state.obstacle_shape.shape[1]


def sections(state: TaskState, constants: TaskConstants) -> np.ndarray:
    """(B, I, K, 5) the obstacle sections cut by each arm's plane at the current head."""
    return plane_sections(state.obstacles, head(state, constants), constants.directions)


def blocked(state: TaskState, constants: TaskConstants, heads: np.ndarray) -> np.ndarray:
    """(B, ...) bool: heads (B, ..., 2) that lie in an obstacle's footprint, where footprints
    block crawls (docs/model.md 6)."""
    if not (n_obstacles(state) and constants.footprints_block):
        return np.zeros(heads.shape[:-1], dtype=bool)
    return in_footprint(state.obstacles, heads)


def arena(constants: TaskConstants) -> np.ndarray | None:
    """The arena polygon (V, 2), or None when unbounded."""
    return constants.arena if len(constants.arena) else None


def wall_flags(state: TaskState, constants: TaskConstants) -> np.ndarray:
    """(B, I) bool: arm i's crawl alone would leave the arena or enter an obstacle's footprint."""
    ahead = head(state, constants)[:, None, :] + (constants.crawl_step
                                                  * constants.directions[None, :, :])
    return ~inside_polygon(ahead, arena(constants)) | blocked(state, constants, ahead)


def reach_candidates(state: TaskState, constants: TaskConstants, workspace: Region,
                     reaching: np.ndarray, within_workspace: bool = True) -> ReachCandidates:
    """:meth:`ForagingTask.reach_candidates` in NumPy (docs/protocol.md 5.3 step 1)."""
    forward, height, in_plane = arm_coordinates(state, constants)
    mask = in_plane & np.asarray(reaching, dtype=bool)[:, :, None]
    if within_workspace:
        mask = in_region(workspace, forward, height, mask)
    env, arm = np.nonzero(np.asarray(reaching, dtype=bool))
    rows = mask[env, arm]                          # (A, T)
    m = int(rows.sum(axis=1).max()) if len(env) else 0  # M may be 0
    order = np.argsort(~rows, axis=1, kind="stable")[:, :m]  # candidate items first, by index
    valid = np.take_along_axis(rows, order, axis=1)
    food = np.where(valid, order, -1)
    targets = np.stack([np.take_along_axis(forward[env, arm], order, axis=1),
                        np.take_along_axis(height[env, arm], order, axis=1)], axis=-1)
    cut = (sections(state, constants)[env, arm] if n_obstacles(state)
           else np.zeros((len(env), 0, 5)))
    return ReachCandidates(env, arm, np.where(valid[..., None], targets, 0.0), food, valid, cut)


def step(state: TaskState, constants: TaskConstants, actions: np.ndarray,
         candidates: ReachCandidates, result: ReachResult) -> StepOutput:
    """:meth:`ForagingTask.step` in NumPy (docs/protocol.md 5.3, 5.4; without the episode
    statistics' copies)."""
    directions = constants.directions
    actions = np.asarray(actions)
    crawl = actions == CRAWL
    b, i = crawl.shape
    collected = np.zeros((b, i), dtype=np.int64)
    energy = np.zeros((b, i))
    captured = result.captured & candidates.valid
    a, m = np.nonzero(captured)
    if a.size:
        env = candidates.env[a]
        state.alive[env, candidates.food[a, m]] = False
        np.add.at(collected, (env, candidates.arm[a]), 1)
    energy[candidates.env, candidates.arm] = result.energy
    energy[crawl] = constants.crawl_energy

    any_crawl = crawl.any(axis=1)
    counts = state.crawl_counts + crawl
    displacement = crawl.astype(np.float64) @ directions
    cancelled_out = any_crawl & np.all(np.abs(displacement) < 1e-12, axis=1)
    new_head = constants.start + constants.crawl_step * (counts @ directions)
    tried = any_crawl & ~cancelled_out
    hit = tried & blocked(state, constants, new_head)
    cancelled = (tried & ~inside_polygon(new_head, arena(constants))) | hit
    moves = any_crawl & ~cancelled_out & ~cancelled
    state.crawl_counts[moves] = counts[moves]

    phi = (~any_crawl & (collected.sum(axis=1) == 0)) | cancelled | cancelled_out
    own = np.where(crawl, -constants.crawl_energy, constants.gamma * collected - energy)
    rewards = own - (phi * constants.phi / i)[:, None]
    team = rewards.sum(axis=1)

    steps, arm_returns = state.steps, state.arm_returns
    steps += 1
    state.prev_actions[:] = crawl
    terminated = ~state.alive.any(axis=1)
    truncated = ~terminated & (steps >= constants.max_steps)
    ep = dict(zip(EPISODE_STATS, state.stats, strict=True))
    ep["return"] += team
    arm_returns += rewards
    ep["food_collected"] += collected.sum(axis=1)
    ep["muscle_energy"] += energy.sum(axis=1)
    ep["crawl_steps"] += any_crawl
    ep["steps"] += 1
    for name, value in (("obstacle_encounters", result.encounters),
                        ("encounters_overcome", result.overcome)):
        if value is not None:
            np.add.at(ep[name], candidates.env, value)
    return StepOutput(rewards, team, terminated, truncated, collected, energy, phi, cancelled, hit)


def observations(state: TaskState, constants: TaskConstants, attention: Region) -> np.ndarray:
    """:meth:`ForagingTask.observations` in NumPy (docs/protocol.md 5.5)."""
    b, i, f = state.alive.shape[0], constants.directions.shape[0], constants.observed_food
    lay = ObservationLayout(f, i)
    forward, height, in_plane = arm_coordinates(state, constants)
    visible = in_region(attention, forward, height, in_plane)
    if n_obstacles(state) and constants.hide_food:  # items behind one are hidden (docs/model.md 6)
        visible &= ~occluded(sections(state, constants), forward, height)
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
    obs[:, :, lay.wall] = wall_flags(state, constants)
    obs[:, :, lay.previous_actions] = state.prev_actions[:, None, :]
    obs[:, :, lay.nearest] = nearest_in_arm_frames(state, constants)
    return obs.astype(np.float32)


def nearest_in_arm_frames(state: TaskState, constants: TaskConstants) -> np.ndarray:
    """(B, I, 2) (forward, lateral) of the nearest uncollected item in each arm's frame."""
    rel = state.food[:, :, (0, 2)] - head(state, constants)[:, None, :]  # (B, T, 2)
    dist = np.hypot(rel[..., 0], rel[..., 1])
    # Items at the head's own grid point lie in no plane; leaving them out keeps (0, 0)
    # meaning "nothing left to steer to".
    candidate = state.alive & (dist > constants.plane_tolerance)
    nearest = np.argmin(np.where(candidate, dist, np.inf), axis=1)
    r = rel[np.arange(len(rel)), nearest] * candidate.any(axis=1)[:, None]
    d = constants.directions
    fwd = r @ d.T
    lat = r[:, None, 1] * d[None, :, 0] - r[:, None, 0] * d[None, :, 1]
    return np.stack([fwd, lat], axis=-1)
