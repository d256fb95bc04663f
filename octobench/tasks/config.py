"""`ForagingConfig`: every constant of the foraging MDP (docs/protocol.md 5), frozen and validated.

Task geometry is in arm lengths L0 (docs/model.md "Units and conventions"). World axes: x and z
horizontal, y vertical.
The defaults are the 1-arm scenario; :mod:`octobench.tasks.scenarios` holds the registered ones.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field, fields

import numpy as np

from octobench.sim import TM, ArmConfig, static_map

PHYSICS_MODES = ("static", "dynamic")
FOOD_LAYOUTS = ("band", "arena")
OBSTACLE_SHAPES = ("sphere", "box")
OBSTACLE_LAYOUTS = ("uniform", "in_the_way")
OBSTACLE_ANGLES = ("fixed-order", "numpy")


@functools.lru_cache(maxsize=16)
def crawl_step_of(arm: ArmConfig) -> float:
    """Delta_r in L0: how far full TM (alpha_TM = 1) extends the straight arm (docs/model.md 4.2, 1.4)."""
    alpha = np.zeros((3, arm.n_voronoi))
    alpha[TM] = 1.0
    return float(static_map(arm, alpha).centreline[0, 0, -1] / arm.length - 1.0)


@dataclass(frozen=True, slots=True, kw_only=True)
class ForagingConfig:
    """The foraging task of docs/protocol.md 5: arms, food, arena, reward and physics mode.

    Derived values (``n_arms``, ``crawl_step``, ``directions``) are properties.
    """

    arm_directions_deg: tuple[float, ...] = (0.0,)
    """Direction of each active arm in the horizontal plane, degrees from +x towards +z
    (docs/protocol.md 5.1); one agent per entry. The registered ids use the grid axes 0, 90, 180, 270."""
    n_food: int = 20
    """Food items per episode."""
    food_layout: str = "band"
    """``"band"``: food on arm 0's line ahead of the start, up to ``band_length`` (1-arm scenario);
    ``"arena"``: food on distinct grid points of the arena (docs/protocol.md 5.2)."""
    band_length: float = 8.0
    """Farthest food of the ``"band"`` layout from the start (L0)."""
    arena: tuple[tuple[float, float], ...] | None = None
    """Arena polygon vertices (x, z) in L0, or None for an unbounded arena. The head may not leave
    it (boundary included)."""
    start: tuple[float, float] = (0.0, 0.0)
    """Start position (x, z) of the head (L0); a grid point."""
    observed_food: int = 5
    """F: food items observed per arm (the closest in its attention space V, docs/protocol.md 5.5)."""
    max_steps: int = 180
    """Truncation horizon (behavioural steps)."""
    gamma: float = 5.0
    """Energy of one food item."""
    phi: float = 1.0
    """Penalty Phi of docs/protocol.md 5.4."""
    crawl_energy: float = 1.0
    """E_c: the cost of one crawl, (1/L0) integral alpha_TM^2 ds with alpha_TM = 1 (docs/model.md 4.2)."""
    capture_radius: float = 0.05
    """A food item is collected when the tip comes this close (L0, docs/model.md 4.1)."""
    physics: str = "static"
    """``"static"`` (NN-ES + static map) or ``"dynamic"`` (motions run in the simulator,
    docs/protocol.md 5.6)."""
    dynamic_budget_s: float = 8.0
    """Dynamic physics: the longest one motor primitive runs (simulated s)."""
    settle_speed: float = 0.01
    """Dynamic physics: a motion has settled when no node moves faster than this (L0/s)."""
    plane_tolerance: float = 1e-6
    """An item is in an arm's plane when its lateral offset is at most this (L0)."""
    n_obstacles: int = 0
    """Obstacles per episode (docs/model.md 6); more than 0 needs an arena. In static physics they
    are geometry only, a training fidelity: they hide food and block crawls as in dynamic
    physics, and a target whose static shape overlaps one is not captured; contact and the
    reflex need ``physics = "dynamic"``."""
    obstacle_shapes: tuple[str, ...] = ("sphere", "box")
    """Names from ``OBSTACLE_SHAPES``; each obstacle's shape is drawn uniformly from them."""
    obstacle_size: tuple[float, float] = (0.15, 0.3)
    """(min, max) of a sphere's radius and of each half-extent of a box (drawn independently;
    boxes are axis-aligned in the world), L0."""
    obstacle_clearance: float = 0.1
    """Least gap (L0) between an obstacle and every food item (3D), between its footprint and the
    start (where footprints block crawls), and between its bottom and the top of the resting arm
    (obstacles float above it)."""
    obstacle_layout: str = "uniform"
    """Where obstacles go (docs/model.md 6): ``"uniform"`` over the arena (the v0 ids), or
    ``"in_the_way"``, each one across the distal sweep of a reach for a food item, the authors'
    placement in closed loop (the v1 ids)."""
    obstacle_angles: str = "fixed-order"
    """The arctangent that places ``"in_the_way"`` obstacles (docs/protocol.md, "Same numbers
    everywhere"): ``"fixed-order"`` (:func:`octobench.fixed_order.arctan2`, the same bits on every
    CPU), or ``"numpy"``, NumPy's, whose last bit depends on the CPU's SIMD level (the v1 ids)."""
    footprints_block_crawls: bool = True
    """A crawl whose head would end in an obstacle's footprint is cancelled (the v0 ids); False
    lets the body crawl under the floating solids (the v1 ids, docs/model.md 6)."""
    obstacles_hide_food: bool = True
    """Items behind an obstacle are left out of the observation (docs/model.md 6); False only
    to measure what hiding costs (``octobench reflex losses``)."""
    reflex: bool = False
    """The sensory reflex of docs/model.md 6 (needs ``physics = "dynamic"``)."""
    reflex_increase: float = 0.5
    """Reflex: how much the contact-side longitudinal muscle's activation increases, in [0, 1]."""
    reflex_muscle_time: float = 0.5
    """Reflex: the muscles follow the reflex's switches at one full swing per this many seconds
    (the waves themselves are instantaneous). On 27 arm-obstacle encounters of one arm (4
    targets, circles of 0.1 L0 on a grid; a throwaway scan), 0.1 s diverged in 17 of them, 0.2 s
    in 3, 0.3 and 0.5 s in none; 0.5 s with an increase of 0.5 got the tip past 11 of the 24
    obstacles it was stuck on without the reflex (increase 0.2: 7, 1.0: 13)."""
    nnes_weights: str = "nnes-v1"
    """The shipped NN-ES weights the reaches query (docs/model.md 3.4; checked when the env
    loads them): ``"nnes-v1"``, mirrored, for the current ids; ``"nnes-v0"`` for the v0 ids."""
    arm: ArmConfig = field(default_factory=ArmConfig)
    """The arm of every agent (docs/model.md 1)."""

    def __post_init__(self) -> None:
        def fail(name: str, allowed: str) -> None:
            raise ValueError(f"ForagingConfig.{name} = {getattr(self, name)!r} is invalid: "
                             f"expected {allowed}")

        dirs = self.arm_directions_deg
        if not (isinstance(dirs, tuple) and len(dirs) >= 1
                and all(isinstance(d, (int, float)) and math.isfinite(d) for d in dirs)):
            fail("arm_directions_deg", "a non-empty tuple of finite angles in degrees")
        if len({round(d % 360.0, 9) for d in dirs}) != len(dirs):
            fail("arm_directions_deg", "distinct directions (two arms in one plane)")
        def integer(v: object) -> bool:
            return isinstance(v, int) and not isinstance(v, bool)

        for name in ("n_food", "observed_food", "max_steps"):
            if not (integer(getattr(self, name)) and getattr(self, name) >= 1):
                fail(name, "an integer >= 1")
        if not (integer(self.n_obstacles) and self.n_obstacles >= 0):
            fail("n_obstacles", "an integer >= 0")
        if self.food_layout not in FOOD_LAYOUTS:
            fail("food_layout", f"one of {FOOD_LAYOUTS}")
        if self.obstacle_layout not in OBSTACLE_LAYOUTS:
            fail("obstacle_layout", f"one of {OBSTACLE_LAYOUTS}")
        if self.obstacle_angles not in OBSTACLE_ANGLES:
            fail("obstacle_angles", f"one of {OBSTACLE_ANGLES}")
        if not (isinstance(self.nnes_weights, str) and self.nnes_weights):
            fail("nnes_weights", "the name of shipped NN-ES weights, such as 'nnes-v1'")
        for name in ("footprints_block_crawls", "obstacles_hide_food"):
            if not isinstance(getattr(self, name), bool):
                fail(name, "True or False")
        if self.physics not in PHYSICS_MODES:
            fail("physics", f"one of {PHYSICS_MODES}")
        def number(v: object) -> bool:
            return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)

        for name in ("band_length", "capture_radius", "dynamic_budget_s", "settle_speed",
                     "plane_tolerance", "obstacle_clearance", "reflex_muscle_time"):
            if not (number(getattr(self, name)) and getattr(self, name) > 0):
                fail(name, "a finite number > 0")
        for name in ("gamma", "phi", "crawl_energy"):
            if not (number(getattr(self, name)) and getattr(self, name) >= 0):
                fail(name, "a finite number >= 0")
        def finite_pair(v: object) -> bool:
            return (isinstance(v, tuple) and len(v) == 2
                    and all(isinstance(c, (int, float)) and math.isfinite(c) for c in v))

        if not finite_pair(self.start):
            fail("start", "a pair (x, z) of finite numbers")
        if self.arena is not None:
            ok = (isinstance(self.arena, tuple) and len(self.arena) >= 3
                  and all(finite_pair(v) for v in self.arena))
            if not ok:
                fail("arena", "None or a tuple of >= 3 (x, z) vertices")
        if self.food_layout == "arena" and self.arena is None:
            fail("arena", "a polygon when food_layout is 'arena'")
        shapes = self.obstacle_shapes
        if not (isinstance(shapes, tuple) and shapes and all(s in OBSTACLE_SHAPES for s in shapes)):
            fail("obstacle_shapes", f"a non-empty tuple of names from {OBSTACLE_SHAPES}")
        size = self.obstacle_size
        if not (finite_pair(size) and 0 < size[0] <= size[1]):
            fail("obstacle_size", "a pair (min, max) of finite numbers with 0 < min <= max")
        if not isinstance(self.reflex, bool):
            fail("reflex", "True or False")
        if not (number(self.reflex_increase) and 0 <= self.reflex_increase <= 1):
            fail("reflex_increase", "a number in [0, 1]")
        if self.n_obstacles and self.arena is None:
            fail("n_obstacles", "0 when arena is None (obstacles are placed in the arena)")
        if self.reflex and self.physics != "dynamic":
            fail("reflex", "False unless physics is 'dynamic' (the reflex needs the simulator)")
        if not isinstance(self.arm, ArmConfig):
            fail("arm", "an ArmConfig")
        if self.food_layout == "band" and self.band_length < self.crawl_step:
            fail("band_length", f"at least one crawl step, Delta_r = {self.crawl_step:.4f} L0")

    # ---- derived ----
    @property
    def n_arms(self) -> int:
        return len(self.arm_directions_deg)

    @property
    def directions(self) -> np.ndarray:
        """(I, 2) unit vectors d_i / Delta_r in the (x, z) plane."""
        rad = np.deg2rad(np.asarray(self.arm_directions_deg, dtype=np.float64))
        d = np.stack([np.cos(rad), np.sin(rad)], axis=1)
        d[np.abs(d) < 1e-12] = 0.0  # exact grid axes for 90, 180, 270 degrees
        return d

    @property
    def crawl_step(self) -> float:
        """Delta_r (L0), the crawl length and the food grid spacing (docs/model.md 4.2)."""
        return crawl_step_of(self.arm)

    @property
    def observation_size(self) -> int:
        """Per-arm observation length: 2 F + wall flag + I previous actions + 2 (docs/protocol.md 5.5)."""
        return 2 * self.observed_food + 1 + self.n_arms + 2

    @classmethod
    def field_names(cls) -> tuple[str, ...]:
        return tuple(f.name for f in fields(cls))
