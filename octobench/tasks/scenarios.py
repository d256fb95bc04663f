"""The registered scenarios (docs/protocol.md 5.2) and the food sampler.

Decision (the spec was silent; docs/protocol.md 5.2): a food item's height is uniform in [0, max
height of W] and is redrawn
until the item is reachable from some grid position, i.e. (k Delta_r, y) lies in W for some
k >= 1; otherwise an episode could hold food no policy can collect. The arena layout puts items on
distinct grid points other than the start; the band layout (1 arm) draws grid columns ahead of
the start with replacement and redraws items reachable at the start.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from typing import Protocol

import numpy as np

from octobench.tasks.config import ForagingConfig
from octobench.tasks.geometry import inside_polygon

#: Most draws of one food item before the sampler gives up (a config with no valid placement).
MAX_DRAWS = 10_000
#: Scenario name -> the function that builds its config from overrides (docs/protocol.md 5.2):
#: what ``EnvSpec.scenario`` names. :func:`scenario` fills it.
SCENARIOS: dict[str, Callable[..., ForagingConfig]] = {}


def scenario(name: str) -> Callable[[Callable[..., ForagingConfig]], Callable[..., ForagingConfig]]:
    """Register the decorated config builder as scenario ``name`` (duplicates raise)."""
    def add(build: Callable[..., ForagingConfig]) -> Callable[..., ForagingConfig]:
        if name in SCENARIOS:
            raise ValueError(f"scenario {name!r} is already registered")
        SCENARIOS[name] = build
        return build
    return add


class Region(Protocol):
    """A region of an arm's plane in L0 (the workspace W or the attention space V)."""

    def contains(self, points: np.ndarray) -> np.ndarray: ...

    @property
    def extent(self) -> tuple[float, float, float, float]: ...


class FixedRegion:
    """A region with its extent read once: the samplers ask for it at every draw, and the
    workspace computes it from its whole grid each time."""

    def __init__(self, region: Region) -> None:
        self.contains = region.contains
        self.extent = region.extent


@scenario("1arm")
def forage_1arm(**overrides: object) -> ForagingConfig:
    """1 arm along +x, 20 food in its plane up to 8 L0 ahead, none reachable at start, F = 5."""
    return ForagingConfig(**{"arm_directions_deg": (0.0,), "n_food": 20, "food_layout": "band",
                             "band_length": 8.0, "observed_food": 5, **overrides})


#: The 2-arm arena (docs/protocol.md 5.2), L0.
HEXAGON = ((0.0, 0.0), (2.0, 0.0), (6.0, 4.0), (6.0, 6.0), (4.0, 6.0), (0.0, 2.0))


@scenario("2arm")
def forage_2arm(**overrides: object) -> ForagingConfig:
    """2 arms (+x, +z), 20 food in the hexagon arena, start at its corner (0, 0), F = 10."""
    return ForagingConfig(**{"arm_directions_deg": (0.0, 90.0), "n_food": 20,
                             "food_layout": "arena", "arena": HEXAGON, "observed_food": 10,
                             **overrides})


@scenario("2arm-sparse")
def forage_2arm_sparse(**overrides: object) -> ForagingConfig:
    """:func:`forage_2arm` in the hexagon scaled by 2 (4 times the area, still 20 items): the
    harder tier chosen by measurement (docs/experiments.md, "A tier with headroom")."""
    return forage_2arm(**{"arena": tuple((2.0 * x, 2.0 * z) for x, z in HEXAGON), **overrides})


@scenario("4arm")
def forage_4arm(**overrides: object) -> ForagingConfig:
    """4 arms (+x, +z, -x, -z), 40 food in the square [-3, 3]^2, start at the centre, F = 5."""
    square = ((-3.0, -3.0), (3.0, -3.0), (3.0, 3.0), (-3.0, 3.0))
    return ForagingConfig(**{"arm_directions_deg": (0.0, 90.0, 180.0, 270.0), "n_food": 40,
                             "food_layout": "arena", "arena": square, "observed_food": 5,
                             **overrides})


@scenario("8arm")
def forage_8arm(**overrides: object) -> ForagingConfig:
    """8 arms at 45 degrees (all eight arms of an octopus), 40 food in the square [-3, 3]^2,
    start at the centre, F = 5. A diagonal arm's crawl moves the head off the food grid; its
    reaches cover the grid's diagonals."""
    return forage_4arm(**{"arm_directions_deg": tuple(45.0 * k for k in range(8)), **overrides})


@scenario("4arm-obstacles")
def forage_4arm_obstacles(**overrides: object) -> ForagingConfig:
    """:func:`forage_4arm` with 8 obstacles (docs/model.md 6), in dynamic physics (the default 8 s motor
    step budget: reaches to the edge of W take up to about 7 s; a 5 s budget halved the food
    greedy collected in 30 steps of a dynamic episode)."""
    return forage_4arm(**{"physics": "dynamic", "n_obstacles": 8, **overrides})


def _reachable_somewhere(heights: np.ndarray, workspace: Region, crawl_step: float) -> np.ndarray:
    x_max = workspace.extent[1]
    k = np.arange(1, int(np.floor(x_max / crawl_step)) + 1)
    pts = np.stack(np.broadcast_arrays(k[None, :] * crawl_step, heights[:, None]), axis=-1)
    return workspace.contains(pts).any(axis=1)


def _heights(rng: np.random.Generator, n: int, workspace: Region, crawl_step: float) -> np.ndarray:
    y_max = workspace.extent[3]
    out = rng.uniform(0.0, y_max, n)
    for _ in range(MAX_DRAWS):
        bad = ~_reachable_somewhere(out, workspace, crawl_step)
        if not bad.any():
            return out
        out[bad] = rng.uniform(0.0, y_max, int(bad.sum()))
    raise ValueError("no food height in [0, max height of W] is reachable from the grid")


@functools.lru_cache(maxsize=16)
def grid_points_in_arena(config: ForagingConfig) -> np.ndarray:
    """(K, 2) grid points (x, z) inside the arena other than the start, in a fixed order
    (read-only: cached per config, every reset draws from it)."""
    step = config.crawl_step
    poly = np.asarray(config.arena, dtype=np.float64)
    lo, hi = poly.min(axis=0), poly.max(axis=0)
    start = np.asarray(config.start)
    i = np.arange(np.ceil((lo[0] - start[0]) / step - 1e-9), np.floor((hi[0] - start[0]) / step + 1e-9) + 1)
    j = np.arange(np.ceil((lo[1] - start[1]) / step - 1e-9), np.floor((hi[1] - start[1]) / step + 1e-9) + 1)
    ii, jj = np.meshgrid(i, j, indexing="ij")
    pts = start + step * np.stack([ii.ravel(), jj.ravel()], axis=1)
    keep = inside_polygon(pts, poly) & ((ii.ravel() != 0) | (jj.ravel() != 0))
    points = pts[keep]
    points.flags.writeable = False
    return points


def sample_food(config: ForagingConfig, workspace: Region, rng: np.random.Generator) -> np.ndarray:
    """(n_food, 3) food positions (x, y, z) in L0 for one episode, deterministic from ``rng``."""
    step, n = config.crawl_step, config.n_food
    if config.food_layout == "arena":
        points = grid_points_in_arena(config)
        if len(points) < n:
            raise ValueError(f"ForagingConfig.n_food = {n} is invalid: the arena has only "
                             f"{len(points)} grid points besides the start")
        xz = points[rng.choice(len(points), size=n, replace=False)]
        y = _heights(rng, n, workspace, step)
        return np.stack([xz[:, 0], y, xz[:, 1]], axis=1)
    # band: columns k = 1..K ahead of the start along arm 0, none reachable at the start
    k_max = int(np.floor(config.band_length / step + 1e-9))
    heights = np.linspace(0.0, workspace.extent[3], 200)
    columns = np.arange(1, k_max + 1) * step
    grid = np.stack(np.broadcast_arrays(columns[:, None], heights[None, :]), axis=-1)
    if workspace.contains(grid).all():
        raise ValueError(f"ForagingConfig.band_length = {config.band_length} leaves no column "
                         f"outside the workspace at the start")
    d = config.directions[0]
    k = rng.integers(1, k_max + 1, n)
    y = _heights(rng, n, workspace, step)
    for _ in range(MAX_DRAWS):
        bad = workspace.contains(np.stack([k * step, y], axis=1))
        if not bad.any():
            break
        k[bad] = rng.integers(1, k_max + 1, int(bad.sum()))
        y[bad] = _heights(rng, int(bad.sum()), workspace, step)
    else:
        raise ValueError(f"ForagingConfig.band_length = {config.band_length} leaves no column "
                         f"outside the workspace at the start")
    xz = np.asarray(config.start) + (k * step)[:, None] * d[None, :]
    return np.stack([xz[:, 0], y, xz[:, 1]], axis=1)
