"""The NamedTuples the foraging step travels in (docs/protocol.md 5.3-5.5): what the compiled
kernels of :mod:`octobench.tasks.kernels` and the NumPy reference of
:mod:`octobench.tasks.reference` both take.

- :class:`TaskState`: the state arrays of B episodes (batch axis first), read and written by a
  step; :attr:`ForagingTask.task_state <octobench.tasks.ForagingTask.task_state>` holds the
  task's own arrays, so a step writes them in place.
- :class:`TaskConstants`: the config's numbers a step reads (arrays and scalars), derived once
  from a :class:`~octobench.tasks.config.ForagingConfig` by :func:`task_constants`.
- :class:`GridArrays`: a region (W or V, docs/model.md 2) as its cell grid, for the kernels;
  the reference takes the :class:`~octobench.tasks.scenarios.Region` itself.

The kernels take each as the plain tuple of its fields (cheaper for numba's dispatch to type than
the NamedTuple, docs/experiments.md), built once by the task, and rebuild the NamedTuple inside.
numba's on-disk cache of the kernels does not notice edits to this module: after
changing a bundle, delete ``octobench/tasks/__pycache__``.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from octobench.tasks.config import ForagingConfig
from octobench.tasks.obstacles import Obstacles
from octobench.tasks.scenarios import Region


class TaskState(NamedTuple):
    """The state of B episodes of I arms with T food items and K obstacles."""

    food: np.ndarray
    """(B, T, 3) food positions (x, y, z), L0."""
    alive: np.ndarray
    """(B, T) bool: the item is not collected yet."""
    crawl_counts: np.ndarray
    """(B, I) int64 crawls of each arm so far; the head is start + Delta_r sum_i c_i d_i."""
    steps: np.ndarray
    """(B,) int64 behavioural steps of the episode."""
    prev_actions: np.ndarray
    """(B, I) int64: 1 where the arm crawled at the last step."""
    stats: np.ndarray
    """(len(EPISODE_STATS), B) float64 episode statistics, in
    :data:`~octobench.tasks.records.EPISODE_STATS` order."""
    arm_returns: np.ndarray
    """(B, I) each arm's own return this episode (docs/protocol.md 5.4)."""
    obstacle_shape: np.ndarray
    """(B, K) int64 each episode's obstacles (docs/model.md 6): the fields of
    :class:`~octobench.tasks.obstacles.Obstacles`, flat (a nested tuple costs numba's dispatch)."""
    obstacle_centre: np.ndarray
    """(B, K, 3) their centres, L0."""
    obstacle_half: np.ndarray
    """(B, K, 3) their half extents, L0."""

    @property
    def obstacles(self) -> Obstacles:
        """The obstacles as :class:`~octobench.tasks.obstacles.Obstacles` (Python only)."""
        return Obstacles(self.obstacle_shape, self.obstacle_centre, self.obstacle_half)


class TaskConstants(NamedTuple):
    """The numbers of one :class:`~octobench.tasks.config.ForagingConfig` a step reads."""

    start: np.ndarray
    """(2,) float64 start (x, z) of the head, L0."""
    crawl_step: float
    """Delta_r, L0 (docs/model.md 4.2)."""
    directions: np.ndarray
    """(I, 2) float64 unit vectors d_i of the arms in the (x, z) plane (docs/protocol.md 5.1)."""
    arena: np.ndarray
    """(V, 2) float64 arena polygon; (0, 2) for an unbounded arena."""
    plane_tolerance: float
    """Largest lateral offset of an item in an arm's plane, L0."""
    crawl_energy: float
    """E_c, the cost of one crawl."""
    gamma: float
    """Energy of one food item."""
    phi: float
    """The penalty Phi (docs/protocol.md 5.4)."""
    max_steps: int
    """Truncation horizon (behavioural steps)."""
    footprints_block: bool
    """A crawl ending in an obstacle's footprint is cancelled (docs/model.md 6)."""
    hide_food: bool
    """Items behind an obstacle are left out of the observation (docs/model.md 6)."""
    observed_food: int
    """F: food items observed per arm (docs/protocol.md 5.5)."""


class GridArrays(NamedTuple):
    """A region given as its cell grid, for the kernels: cells [i cell, (i + 1) cell)."""

    grid: np.ndarray
    """(nx, ny) bool."""
    origin: np.ndarray
    """(2,) int64 integer coordinates of cell (0, 0)."""
    cell: float
    """Cell side (L0)."""


def task_constants(config: ForagingConfig) -> TaskConstants:
    """The :class:`TaskConstants` of ``config``."""
    arena = np.zeros((0, 2)) if config.arena is None else np.asarray(config.arena, np.float64)
    return TaskConstants(np.asarray(config.start, dtype=np.float64), float(config.crawl_step),
                         np.ascontiguousarray(config.directions), arena,
                         float(config.plane_tolerance), float(config.crawl_energy),
                         float(config.gamma), float(config.phi), int(config.max_steps),
                         bool(config.footprints_block_crawls), bool(config.obstacles_hide_food),
                         int(config.observed_food))


def grid_arrays(region: Region) -> GridArrays | None:
    """The cell grid of a region that has one (``grid``, ``origin_index`` and ``cell``, as the
    workspace W and the attention space V do), else None."""
    try:
        grid, origin, cell = region.grid, region.origin_index, region.cell  # type: ignore[attr-defined]
    except AttributeError:
        return None
    return GridArrays(np.ascontiguousarray(grid, dtype=bool),
                      np.ascontiguousarray(origin, dtype=np.int64), float(cell))
