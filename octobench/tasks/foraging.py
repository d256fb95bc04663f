"""`ForagingTask`: the batched foraging MDP of docs/protocol.md 5 (paper eqs. state_dynamics_multiple and
multi_arm_reward), many episodes in arrays at once with partial resets by index.

The task knows the geometry, the food and the reward; it does not know how an arm reaches. A step
is two calls, so the reach itself (NN-ES + static map, or the simulator) is plugged in by the
layer above:

    candidates = task.reach_candidates(actions == REACH)   # food each reaching arm goes for
    result = executor(candidates)                          # ReachResult: captured, energy
    out = task.step(actions, result)                       # bookkeeping, head motion, reward

Decisions where docs/protocol.md 5 is silent (also in docs/environments.md):
- "Ahead of the base" means a forward coordinate > 0: food at the head's own grid point lies in no
  arm's plane until the head moves off it.
- Crawls move the head by the sum of the crawling arms' d_i; when that would leave the arena or,
  where ``footprints_block_crawls``, end in an obstacle's footprint (docs/model.md 6) the whole
  move is cancelled (the head stays) and the crawl cost is still paid. Phi is applied once per
  step (it is 0 or Phi).
- Obstacles (docs/model.md 6, :mod:`octobench.tasks.obstacles`) hide the items behind them from the
  observation only: ``reachable`` and ``reach_candidates`` still use W alone, so *reach all*
  attempts every item in W, hidden or not (the low-level controller knows where the food is;
  occlusion limits only what the policy sees). The nearest-item entry of the observation ignores
  occlusion too. Each reaching arm's candidates carry the sections of its plane, for the
  simulator; its encounters with obstacles are counted per episode when the executor reports them.
- Per-arm reward = the arm's own term (-E_c, or -E_r + gamma x its items) - Phi / I; the team
  reward is their sum, so summing the agents' rewards gives paper eq. multi_arm_reward exactly.
- A crawl step, for the metrics, is a step in which at least one arm crawled.
"""

from __future__ import annotations

import operator

import numpy as np

from octobench.fixed_order import arctan2
from octobench.tasks import kernels, reference
from octobench.tasks.bundles import TaskConstants, TaskState, grid_arrays, task_constants
from octobench.tasks.config import ForagingConfig
from octobench.tasks.observation import ObservationLayout
from octobench.tasks.obstacles import Obstacles, sample_obstacles
from octobench.tasks.records import (
    CRAWL,
    EPISODE_STATS,
    REACH,
    ReachCandidates,
    ReachResult,
    StepOutput,
)
from octobench.tasks.scenarios import FixedRegion, Region, sample_food

__all__ = ["CRAWL", "EPISODE_STATS", "REACH", "ForagingTask", "ReachCandidates", "ReachResult",
           "StepOutput", "net_energy"]


def _state_field(name: str) -> property:
    """The task's state array ``name`` (a field of its :class:`TaskState`); replacing it
    rebuilds the bundle."""
    def replace(task: ForagingTask, array: np.ndarray) -> None:
        task._set_state(task.task_state._replace(**{name: array}))
    return property(operator.attrgetter(f"_state.{name}"), replace,
                    doc=f"The ``{name}`` array of :class:`~octobench.tasks.bundles.TaskState`.")


class ForagingTask:
    """B foraging episodes of one :class:`ForagingConfig`.

    ``workspace`` (W) decides reachability and ``attention`` (V) observability; both are
    :class:`~octobench.tasks.scenarios.Region` objects in the arm frame (L0). ``obstacles`` holds
    each episode's obstacles (:class:`~octobench.tasks.obstacles.Obstacles`, arrays (B, K, ...)).

    A step runs in the compiled kernels of :mod:`octobench.tasks.kernels`, one call per half of
    the step for the whole batch. They read W and V as cell grids; when a region has none (the
    rectangles of the hand-computed tests), or with ``compiled=False`` (the twin the equivalence
    tests compare against), the task runs the NumPy reference (:mod:`octobench.tasks.reference`)
    instead. Both take the same bundles (:mod:`octobench.tasks.bundles`): :attr:`task_state`,
    the state arrays themselves, and :attr:`constants`, the config's numbers. The state arrays
    are public and may be written or replaced between steps (the kernels read them at every
    call); the bundles are built once, and again only when an array or ``config`` is replaced.
    """

    food = _state_field("food")
    alive = _state_field("alive")
    crawl_counts = _state_field("crawl_counts")
    steps = _state_field("steps")
    prev_actions = _state_field("prev_actions")
    _stats = _state_field("stats")  # the rows of ``episode``
    arm_returns = _state_field("arm_returns")

    def __init__(self, config: ForagingConfig, num_envs: int, workspace: Region,
                 attention: Region, *, compiled: bool = True) -> None:
        if not (isinstance(num_envs, int) and not isinstance(num_envs, bool) and num_envs >= 1):
            raise ValueError(f"num_envs = {num_envs!r} is invalid: expected an integer >= 1")
        self.config = config
        self.num_envs = num_envs
        self.workspace = workspace
        self.attention = attention
        self.layout = ObservationLayout(config.observed_food, config.n_arms)
        grids = grid_arrays(workspace), grid_arrays(attention)
        #: (W, V) as cell grids when the step runs compiled, else None (the NumPy reference).
        self.grids = grids if compiled and None not in grids else None
        self._grid_fields = None if self.grids is None else tuple(map(tuple, self.grids))
        self._sampling = FixedRegion(workspace)
        self._constants_of: ForagingConfig | None = None
        b, i, t, k = num_envs, config.n_arms, config.n_food, config.n_obstacles
        self._set_state(TaskState(
            np.zeros((b, t, 3)), np.zeros((b, t), dtype=bool), np.zeros((b, i), dtype=np.int64),
            np.zeros(b, dtype=np.int64), np.zeros((b, i), dtype=np.int64),
            np.zeros((len(EPISODE_STATS), b)), np.zeros((b, i)),
            np.zeros((b, k), dtype=np.int64), np.zeros((b, k, 3)), np.zeros((b, k, 3))))
        #: Per-episode counts the layer above keeps beside :data:`EPISODE_STATS` (name -> (B,)
        #: float64; :meth:`add_episode_stat`).
        self.extra_stats: dict[str, np.ndarray] = {}
        self._rngs: list[np.random.Generator | None] = [None] * b
        self.reset()

    # ---- state -----------------------------------------------------------------------------
    @property
    def episode(self) -> dict[str, np.ndarray]:
        """Per-episode accumulators (:data:`EPISODE_STATS`), (B,) each: views of the rows of one
        array, which the step kernel updates at once (built on access, so that copies and
        pickles of the task keep them views)."""
        return dict(zip(EPISODE_STATS, self._stats, strict=True))

    @property
    def head(self) -> np.ndarray:
        """(B, 2) head position (x, z) in L0: start + Delta_r sum_i (crawls of arm i) d_i."""
        return reference.head(self.task_state, self.constants)

    @property
    def task_state(self) -> TaskState:
        """The state arrays as the step takes them (the task's own arrays, not copies)."""
        return self._state

    @property
    def obstacles(self) -> Obstacles:
        """(B, K, ...) each row's episode's obstacles: views of the state arrays."""
        return self._state.obstacles

    @obstacles.setter
    def obstacles(self, obstacles: Obstacles) -> None:
        shape, centre, half = obstacles
        self._set_state(self._state._replace(obstacle_shape=shape, obstacle_centre=centre,
                                             obstacle_half=half))

    def _set_state(self, state: TaskState) -> None:
        """Keep ``state`` and the plain tuple of its fields the kernels take."""
        self._state = state
        self._state_fields = tuple(state)

    @property
    def constants(self) -> TaskConstants:
        """The config's numbers as the step takes them, rebuilt when ``config`` is replaced."""
        if self._constants_of is not self.config:
            self._derive_constants()
        return self._constant_values

    def _derive_constants(self) -> None:
        """Derive :attr:`constants` and the plain tuple of its fields from ``config``."""
        self._constant_values = task_constants(self.config)
        self._constant_fields = tuple(self._constant_values)
        self._constants_of = self.config

    def _kernel_bundles(self) -> tuple[tuple, tuple]:
        """(state, constants) as the kernels take them: the plain tuples of the fields of
        :attr:`task_state` and :attr:`constants`."""
        if self._constants_of is not self.config:
            self._derive_constants()
        return self._state_fields, self._constant_fields

    def reset(self, indices: object = None, seeds: list[int | None] | None = None) -> None:
        """Start new episodes in the selected rows. Row ``k`` with seed s draws its food from
        ``numpy.random.default_rng(s)``, then its obstacles from the same generator; a None seed
        continues the row's generator (a fresh, entropy-seeded one if it has none)."""
        idx = _indices(indices, self.num_envs)
        if seeds is None:
            seeds = [None] * idx.size
        if len(seeds) != idx.size:
            raise ValueError(f"seeds has {len(seeds)} entries for {idx.size} rows")
        for seed in seeds:  # all checked before any row changes
            if seed is not None and (isinstance(seed, (bool, np.bool_))
                                     or not isinstance(seed, (int, np.integer)) or seed < 0):
                raise ValueError(f"seed {seed!r} is invalid: expected None or an integer >= 0")
        for row, seed in zip(idx, seeds, strict=True):
            if seed is not None or self._rngs[row] is None:
                self._rngs[row] = np.random.default_rng(seed)
            self.food[row] = sample_food(self.config, self._sampling, self._rngs[row])
            if self.config.n_obstacles:
                drawn = sample_obstacles(self.config, self.food[row], self._sampling,
                                         self._rngs[row])
                for array, value in zip(self.obstacles, drawn, strict=True):
                    array[row] = value
        self.alive[idx] = True
        self.crawl_counts[idx] = 0
        self.steps[idx] = 0
        self.prev_actions[idx] = 0
        self._stats[:, idx] = 0.0
        for values in self.extra_stats.values():
            values[idx] = 0.0
        self.arm_returns[idx] = 0.0

    # ---- NumPy views (not part of a step: the renderer and the tests) -------------------------
    def arm_coordinates(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(forward, height, in_plane), each (B, I, T): food in each arm's frame (L0) and whether
        it is uncollected, in the arm's plane and ahead of its base."""
        return reference.arm_coordinates(self.task_state, self.constants)

    def reachable(self) -> np.ndarray:
        """(B, I, T) bool: uncollected food in arm i's plane inside its workspace W."""
        return reference.reachable(self.task_state, self.constants, self.workspace)

    def sections(self) -> np.ndarray:
        """(B, I, K, 5) the obstacle sections cut by each arm's plane at the current head
        (:func:`~octobench.tasks.obstacles.plane_sections`)."""
        return reference.sections(self.task_state, self.constants)

    def wall_flags(self) -> np.ndarray:
        """(B, I) bool: arm i's crawl alone would leave the arena or enter an obstacle's footprint."""
        return reference.wall_flags(self.task_state, self.constants)

    # ---- the two halves of a step ----------------------------------------------------------
    def reach_candidates(self, reaching: np.ndarray, within_workspace: bool = True
                         ) -> ReachCandidates:
        """The food each reaching arm ((B, I) bool) goes for: the items in W (``reach all``), or
        with ``within_workspace=False`` every uncollected item in its plane (end-to-end). Every
        reaching arm has a row, in (episode, arm) order, even with no item to go for."""
        if self.grids is None:
            return reference.reach_candidates(self.task_state, self.constants, self.workspace,
                                              reaching, within_workspace)
        state, constants = self._kernel_bundles()
        return ReachCandidates(*kernels.reach_candidates(
            state, constants, self._grid_fields[0], np.ascontiguousarray(reaching, dtype=bool),
            bool(within_workspace)))

    def step(self, actions: np.ndarray, candidates: ReachCandidates, result: ReachResult
             ) -> StepOutput:
        """Apply one behavioural step: reaches first (their outcome is ``result``), then the
        crawls (docs/protocol.md 5.3), then the reward (docs/protocol.md 5.4) and the episode end."""
        if self.grids is None:
            out = reference.step(self.task_state, self.constants, actions, candidates, result)
            self._add_reach_counts(candidates.env, result)
            return out._replace(episode=self.episode_stats())
        b, i = self.num_envs, self.config.n_arms
        out = StepOutput(np.empty((b, i)), np.empty(b), np.empty(b, bool), np.empty(b, bool),
                         np.zeros((b, i), np.int64), np.zeros((b, i)), np.empty(b, bool),
                         np.empty(b, bool), np.empty(b, bool))
        reach = (np.logical_and(result.captured, candidates.valid),  # a ReachResult's fields
                 np.asarray(result.energy, dtype=np.float64), _counts(result.encounters),
                 _counts(result.overcome), _NO_COUNTS)
        state, constants = self._kernel_bundles()
        kernels.step(state, constants, np.ascontiguousarray(actions, dtype=np.int64),
                     tuple(candidates), reach, out[:9])
        self._add_reach_counts(candidates.env, result)
        return out._replace(episode=self.episode_stats())

    def _add_reach_counts(self, env: np.ndarray, result: ReachResult) -> None:
        """Add the reach counts the kernel does not see (``diverged``) to the episode stats of
        the reaching arms' rows ``env`` (A,)."""
        if result.diverged is not None and len(result.diverged):
            np.add.at(self.episode["diverged_reaches"], env,
                      np.asarray(result.diverged, dtype=np.float64))

    def add_episode_stat(self, name: str) -> None:
        """Keep one more per-episode count ``name`` for the layer above (the env batch's
        distinct stuck reaches, docs/model.md 6): (B,) zeros in :attr:`extra_stats`, zeroed
        with its row at reset, in :meth:`episode_stats` after :data:`EPISODE_STATS`."""
        if name in EPISODE_STATS or name in self.extra_stats or name == "arm_return":
            raise ValueError(f"episode stat {name!r} exists already")
        self.extra_stats[name] = np.zeros(self.num_envs)

    def episode_stats(self) -> dict[str, np.ndarray]:
        """Copies of each row's episode statistics so far (:attr:`StepOutput.episode`)."""
        stats = self._stats.copy()
        return {**dict(zip(EPISODE_STATS, stats, strict=True)),
                **{name: values.copy() for name, values in self.extra_stats.items()},
                "arm_return": self.arm_returns.copy()}

    # ---- observation -----------------------------------------------------------------------
    def observations(self) -> np.ndarray:
        """(B, I, obs) float32 per-arm observations (docs/protocol.md 5.5, layout in
        :class:`ObservationLayout`)."""
        if self.grids is None:
            return reference.observations(self.task_state, self.constants, self.attention)
        cfg = self.config
        b, i, f = self.num_envs, cfg.n_arms, cfg.observed_food
        obs = np.zeros((b, i, self.layout.size), np.float32)
        elevation, forwards = np.zeros((b, i, f)), np.zeros((b, i, f))
        state, constants = self._kernel_bundles()
        kernels.observe(state, constants, self._grid_fields[1], obs, elevation, forwards)
        elevation = arctan2(elevation, forwards) / np.pi  # the reference's fixed-order arctangent
        obs[:, :, 1:self.layout.wall:2] = elevation
        return obs

    def state(self) -> np.ndarray:
        """(B, I * obs) float32 global state: every arm's observation, arm 0 first. A centralised
        critic thus sees exactly what the decentralised actors see together (docs/protocol.md 5.5)."""
        return self.observations().reshape(self.num_envs, -1)


def net_energy(food_collected, muscle_energy, gamma):
    """The energy balance of an episode (docs/protocol.md 8): gamma x food collected - muscle
    energy spent; Phi is a penalty, not energy. Numbers or arrays."""
    return gamma * food_collected - muscle_energy


_NO_COUNTS = np.zeros(0)


def _counts(value: np.ndarray | None) -> np.ndarray:
    """Per-arm counts as float64 (what they are added to), empty when not reported."""
    return _NO_COUNTS if value is None else np.asarray(value, dtype=np.float64)


def _indices(indices: object, n: int) -> np.ndarray:
    if indices is None:
        return np.arange(n)
    idx = np.atleast_1d(np.asarray(indices))
    if idx.dtype == bool:
        if idx.shape != (n,):
            raise ValueError(f"a boolean index must have shape ({n},), got {idx.shape}")
        return np.flatnonzero(idx)
    if idx.size and (not np.issubdtype(idx.dtype, np.integer) or idx.min() < 0 or idx.max() >= n):
        raise ValueError(f"indices {idx.tolist()} are invalid: expected integers in [0, {n})")
    return idx.astype(np.int64)
