"""`ForagingBatch`: the one implementation of the foraging dynamics, for B episodes at once.

It composes the task (:class:`~octobench.tasks.ForagingTask`: food, arena, reward, observation)
with the arm-level controller (:class:`~octobench.control.primitives.Reacher`: NN-ES + static map,
or the simulator). The PettingZoo env is a view of a batch of one; trainers use B > 1.

Actions are (B, I) integers, 0 = reach all, 1 = crawl. Nothing is changed when an action is
invalid: the reach is computed before any task state is touched. An arm whose simulation
diverges fails its own reach (:meth:`~octobench.control.primitives.Reacher.dynamic`); the step
goes on and ``StepOutput.diverged`` records it.

**Stuck reaches** (obstacle envs; docs/model.md 6). A *stuck reach* is a target of a reach whose
motor step touched an obstacle and did not capture it. Its identity is (episode row, arm, head
position, food item): the same item tried again by the same arm from the same head is a retry
(the memo of ``Reacher.dynamic`` makes it the same reach) and is counted once per episode.
**Decision: the head position is the head itself** (``ForagingTask.head`` rounded to
:data:`HEAD_DECIMALS` decimals of L0), not the row's ``crawl_counts``: a head that crawls away
and back is where it was while the counts grew (greedy at seed 1 of the obstacle id does this,
stuck on one item from one head at every other step, 46 times). Each is *final-shape blocked* when
``ReachContact.final_blocked`` flags its target, else *path-only*. ``StepOutput.stuck`` and
``stuck_final_shape`` (B, I) count the new ones of a step; the episode stats ``stuck_reaches`` and
``stuck_final_shape`` (only in obstacle envs) their totals.
"""

from __future__ import annotations

import functools
import importlib.resources
from typing import NamedTuple

import numpy as np
from gymnasium import spaces
from numba import njit

from octobench.control import NNESController, Workspace, default_controller
from octobench.control.artifacts import CURRENT_NNES
from octobench.control.primitives import ReachContact, Reacher
from octobench.control.workspace import default_workspace_path
from octobench.envs.spaces import box, observation_bounds, stack_box
from octobench.sim import ArmConfig
from octobench.tasks import (
    CRAWL,
    REACH,
    ForagingConfig,
    ForagingTask,
    ReachCandidates,
    ReachResult,
    StepOutput,
    conditions,
    episode_stats,
)

#: The episode stats the batch keeps (:data:`octobench.tasks.STATS`, keeper ``"batch"``): the
#: stuck reaches of the module docstring, obstacle envs only.
STUCK_STATS = tuple(s.name for s in episode_stats(keeper="batch"))
#: The head position of a stuck reach's identity, rounded to this many decimals of L0 (the
#: grid's sums of unit directions times the crawl step may differ in the last bits).
HEAD_DECIMALS = 9


@functools.lru_cache(maxsize=4)
def shipped_controller(arm: ArmConfig, weights: str = CURRENT_NNES) -> NNESController:
    """The shipped NN-ES weights named ``weights`` for ``arm`` (cached: envs share one network)."""
    return default_controller(arm, weights)


@functools.lru_cache(maxsize=4)
def shipped_workspace(arm: ArmConfig) -> Workspace:
    """The shipped workspace W, checked against ``arm``'s static-map fields."""
    with importlib.resources.as_file(default_workspace_path()) as path:
        return Workspace.load(path, arm)


class BatchOutcome(NamedTuple):
    """What the reaching arms of a step did, for the task and the shapes."""

    captured: np.ndarray
    """(A, M) bool, for every reaching arm of the candidates."""
    energy: np.ndarray
    """(A,) E_r."""
    env: np.ndarray
    """(A',) episode of each arm whose final shape is ``centreline``."""
    arm: np.ndarray
    """(A',) its arm."""
    centreline: np.ndarray
    """(A', 2, N+1) those arms' final shapes (L0, arm frame)."""
    contact: ReachContact | None
    diverged: np.ndarray | None = None
    """(A,) bool, dynamic physics: the arm's simulation diverged (its reach failed)."""


#: ``ForagingBatch._shape_kinds``: what an arm's row of ``shapes`` holds.
SHAPE_OTHER, SHAPE_EXTENDED, SHAPE_IDLE = 0, 1, 2


@njit(cache=True)
def fill_shapes(shapes, kinds, actions, extended, idle, differs, env, arm, centreline):
    """Write every arm's shape (B, I, 2, N+1): ``extended`` where it crawled (``actions``
    (B, I)), else ``idle``, then the ``centreline`` rows of the arms (``env``, ``arm``).
    ``kinds`` (B, I) records which of the two constant shapes a row holds, so a row that holds
    it already is not written again, and one that holds the other gets only the coordinates
    where the two differ (``differs`` (2,): x, y; at B = 4096 the array is 26 MB)."""
    for b in range(actions.shape[0]):
        for i in range(actions.shape[1]):
            kind = SHAPE_EXTENDED if actions[b, i] == CRAWL else SHAPE_IDLE
            old = kinds[b, i]
            if old == kind:
                continue
            shape = extended if kind == SHAPE_EXTENDED else idle
            for c in range(2):
                if old == SHAPE_OTHER or differs[c]:
                    shapes[b, i, c] = shape[c]
            kinds[b, i] = kind
    for a in range(env.shape[0]):
        shapes[env[a], arm[a]] = centreline[a]
        kinds[env[a], arm[a]] = SHAPE_OTHER


class ForagingBatch:
    """B foraging episodes with the shipped controller (or ``controller``/``workspace`` given)."""

    #: How the arms are driven (``EnvSpec.control``).
    control = "hierarchical"

    def __init__(self, config: ForagingConfig, num_envs: int = 1,
                 controller: NNESController | None = None, workspace: Workspace | None = None
                 ) -> None:
        if not isinstance(config, ForagingConfig):
            raise TypeError(f"config must be a ForagingConfig, got {type(config).__name__}")
        self.config = config
        self.workspace = workspace or shipped_workspace(config.arm)
        self.attention = self.workspace.attention()
        self.reacher = Reacher(controller or shipped_controller(config.arm, config.nnes_weights),
                               config.arm)
        self.task = ForagingTask(config, num_envs, self.workspace, self.attention)
        self.num_envs = num_envs
        self.n_arms = config.n_arms
        #: One agent's observation and action spaces, and the global state's (templates: the
        #: PettingZoo env gives every agent its own copy).
        self.observation_space = box(*observation_bounds(config, self.attention))
        self.action_space: spaces.Space = spaces.Discrete(2)
        self.state_space = stack_box(self.observation_space, config.n_arms)
        #: (B, I, 2, N+1) each arm's shape after the last step, in its frame (L0), for rendering
        #: (written by the batch only: it skips rows that already hold the shape they need).
        self.shapes = np.zeros((num_envs, config.n_arms, 2, config.arm.n_elements + 1))
        #: What each arm felt of the obstacles in the last step, (B, I) each, the per-target
        #: fields (B, I, T) by food item (see :class:`~octobench.control.primitives.ReachContact`;
        #: zeros and NaN without contact).
        self.contact = ReachContact.empty((num_envs, config.n_arms), config.n_food)
        self._no_contact: ReachContact | None = None
        #: (B, I) int64 the distinct stuck reaches each arm met first in the last step, and of
        #: those the final-shape blocked ones (module docstring; zeros without obstacles).
        self.stuck = np.zeros((num_envs, config.n_arms), np.int64)
        self.stuck_final_shape = np.zeros((num_envs, config.n_arms), np.int64)
        #: Per row, the (arm, head (x, z), food item) of its episode's stuck reaches.
        self._stuck_keys: list[set[tuple]] = [set() for _ in range(num_envs)]
        #: The batch-kept episode stats of this env (its :func:`~octobench.tasks.conditions`),
        #: each the sum of a StepOutput field's (B, ...) values over a row's arms.
        self._summed = episode_stats(conditions(config.n_obstacles, config.physics,
                                                self.control), keeper="batch")
        for summed in self._summed:
            self.task.add_episode_stat(summed.name)
        #: (B, I) bool: the arm's reach diverged in the simulator in the last step.
        self.diverged = np.zeros((num_envs, config.n_arms), dtype=bool)
        #: (B, I) int8 which constant shape each row of ``shapes`` holds (``fill_shapes``).
        self._shape_kinds = np.zeros((num_envs, config.n_arms), np.int8)
        self._shapes_view = self.shapes.view()
        self._shapes_view.flags.writeable = False
        self._rest = np.zeros((2, config.arm.n_elements + 1))
        self._rest[0] = np.linspace(0.0, 1.0, config.arm.n_elements + 1)
        self._crawled = self._rest.copy()
        self._crawled[0] *= 1.0 + config.crawl_step  # extended by full TM
        #: What ``reacher.static`` gives an arm with nothing to reach (no capture, its energy and
        #: shape): computed once, since an arm's outcome depends on its own targets only.
        self._idle = self.reacher.static(np.zeros((1, 0, 2)), np.zeros((1, 0), bool),
                                         config.capture_radius)
        #: (2,) bool: the x and the y coordinates of the two constant shapes differ.
        self._shapes_differ = (self._crawled != self._idle.centreline[0]).any(axis=1)
        self._rest_shape()

    def _rest_shape(self, indices: object = None) -> None:
        rows = slice(None) if indices is None else indices
        self.shapes[rows] = self._rest
        self._shape_kinds[rows] = SHAPE_OTHER

    # ---- the episode -------------------------------------------------------------------------
    def reset(self, indices: object = None, seeds: list[int | None] | None = None) -> None:
        self.task.reset(indices, seeds)
        self._rest_shape(indices)
        rows = np.arange(self.num_envs) if indices is None else np.arange(self.num_envs)[indices]
        for row in np.atleast_1d(rows).tolist():
            self._stuck_keys[row].clear()

    def check_actions(self, actions: np.ndarray) -> np.ndarray:
        """(B, I) integer array of 0/1, or ValueError naming the row and arm at fault."""
        a = np.asarray(actions)
        shape = (self.num_envs, self.n_arms)
        if a.dtype == np.int64 and a.shape == shape and not (a.view(np.uint64) > 1).any():
            return a  # the common case, checked in two array operations
        if a.shape != shape:
            raise ValueError(f"actions have shape {a.shape}; expected {shape} (episodes, arms)")
        if a.dtype == bool or not (np.issubdtype(a.dtype, np.integer)):
            raise ValueError(f"actions have dtype {a.dtype}; expected integers 0 (reach all) or "
                             f"1 (crawl)")
        bad = np.argwhere((a != REACH) & (a != CRAWL))
        if bad.size:
            row, arm = bad[0]
            raise ValueError(f"action {a[row, arm]!r} of arm_{arm} (episode {row}) is not in "
                             f"Discrete(2): expected 0 (reach all) or 1 (crawl)")
        return a.astype(np.int64)

    def step(self, actions: np.ndarray) -> StepOutput:
        """One behavioural step of every episode (docs/protocol.md 5.3); rows already done are stepped too,
        so reset them first (the trainer adapters do)."""
        return self.step_checked(self.check_actions(actions))

    def step_checked(self, actions: np.ndarray) -> StepOutput:
        """:meth:`step` for actions that passed :meth:`check_actions` ((B, I) int64 of 0/1; the
        PettingZoo view checks its own)."""
        candidates = self.task.reach_candidates(actions == REACH)
        outcome = self._reach(candidates)
        contact = outcome.contact
        result = ReachResult(outcome.captured, outcome.energy,
                             None if contact is None else contact.encounters,
                             None if contact is None else contact.overcome, outcome.diverged)
        if self.config.n_obstacles:  # before the task moves the heads
            self._count_stuck(candidates, outcome)
        out = self.task.step(actions, candidates, result)
        self._store_shapes(outcome.env, outcome.arm, outcome.centreline, actions)
        self._store_contact(candidates, contact)
        if outcome.diverged is not None:
            self.diverged = np.zeros((self.num_envs, self.n_arms), dtype=bool)
            self.diverged[candidates.env, candidates.arm] = outcome.diverged
        return self._output(out)

    def _output(self, out: StepOutput) -> StepOutput:
        """The task's step output with what the arms did: contact and shapes (StepOutput)."""
        if self._shapes_view.base is not self.shapes:  # a copy of the batch: view its own
            self._shapes_view = self.shapes.view()
            self._shapes_view.flags.writeable = False
        out = out._replace(contact=self.contact, shapes=self._shapes_view,
                           diverged=self.diverged, stuck=self.stuck,
                           stuck_final_shape=self.stuck_final_shape)
        if not self._summed:
            return out
        stats = self.task.extra_stats
        for summed in self._summed:
            stats[summed.name] += getattr(out, summed.summed_from).reshape(self.num_envs, -1).sum(axis=1)
        return out._replace(episode=self.task.episode_stats())

    def _count_stuck(self, candidates: ReachCandidates, outcome: BatchOutcome) -> None:
        """The step's new distinct stuck reaches (module docstring) into ``stuck`` and
        ``stuck_final_shape`` (their episode stats add them up in :meth:`_output`); call before
        the heads move."""
        self.stuck = np.zeros((self.num_envs, self.n_arms), np.int64)
        self.stuck_final_shape = np.zeros((self.num_envs, self.n_arms), np.int64)
        contact = outcome.contact
        if contact is None:  # no arm's plane cut an obstacle
            return
        a, m = np.nonzero(contact.touched & ~outcome.captured & candidates.valid)
        if not a.size:
            return
        heads = np.round(self.task.head, HEAD_DECIMALS) + 0.0  # + 0.0: -0.0 becomes 0.0
        for k, j in zip(a.tolist(), m.tolist(), strict=True):
            row, arm = int(candidates.env[k]), int(candidates.arm[k])
            key = (arm, tuple(heads[row].tolist()), int(candidates.food[k, j]))
            if key not in self._stuck_keys[row]:
                self._stuck_keys[row].add(key)
                self.stuck[row, arm] += 1
                self.stuck_final_shape[row, arm] += bool(contact.final_blocked[k, j])

    def _reach(self, candidates: ReachCandidates) -> BatchOutcome:
        cfg = self.config
        if cfg.physics == "dynamic":
            outcome = self.reacher.dynamic(candidates.targets, candidates.valid,
                                           cfg.capture_radius, cfg.dynamic_budget_s,
                                           cfg.settle_speed, candidates.obstacles, cfg.reflex,
                                           cfg.reflex_increase, cfg.reflex_muscle_time)
            return BatchOutcome(outcome.captured, outcome.energy, candidates.env, candidates.arm,
                                outcome.centreline, outcome.contact, outcome.diverged)
        return self._static_reach(candidates)

    def _static_reach(self, candidates: ReachCandidates) -> BatchOutcome:
        """``reacher.static`` on the arms with something to reach; the others get the outcome of
        an empty reach (``_idle``). Bit for bit the call on every arm: a row's outcome does not
        depend on the rows beside it (:class:`octobench.control.inference.NNESQuery`)."""
        valid = candidates.valid
        if not valid.size:  # nothing to reach for any arm (M = 0): no call at all
            n = len(valid)
            return BatchOutcome(valid, np.full(n, self._idle.energy[0]), candidates.env[:0],
                                candidates.arm[:0], self._idle.centreline[:0], None)
        busy = valid.any(axis=1)
        energy = np.full(len(busy), self._idle.energy[0])
        captured = np.zeros(valid.shape, dtype=bool)
        env, arm = candidates.env[busy], candidates.arm[busy]
        obstacles = candidates.obstacles[busy] if self.config.n_obstacles else None
        outcome = self.reacher.static(candidates.targets[busy], valid[busy],
                                      self.config.capture_radius, obstacles)
        captured[busy] = outcome.captured
        energy[busy] = outcome.energy
        return BatchOutcome(captured, energy, env, arm, outcome.centreline, None)

    def _store_contact(self, candidates: ReachCandidates, contact: ReachContact | None) -> None:
        """``contact`` of the reaching arms as (B, I), its per-target fields by food item
        (B, I, T)."""
        shape = (self.num_envs, self.n_arms)
        if contact is None:  # no contact: one read-only record of no contact, shared
            if self._no_contact is None:
                self._no_contact = ReachContact.empty(shape, self.config.n_food)
                for array in self._no_contact:
                    array.flags.writeable = False
            self.contact = self._no_contact
            return
        env, arm = candidates.env, candidates.arm
        self.contact = ReachContact.empty(shape, self.config.n_food)
        per_arm = len(ReachContact.PER_ARM)
        a, m = np.nonzero(candidates.valid)
        for k, (mine, reached) in enumerate(zip(self.contact, contact, strict=True)):
            if k < per_arm:
                mine[env, arm] = reached
            else:
                mine[env[a], arm[a], candidates.food[a, m]] = reached[a, m]

    def _store_shapes(self, env: np.ndarray, arm: np.ndarray, centreline: np.ndarray,
                      actions: np.ndarray) -> None:
        """Every arm's shape after a step: crawled arms extended by full TM, the reaching arms
        (``env``, ``arm``) their ``centreline`` (A, 2, N+1), the others an empty reach's."""
        fill_shapes(self.shapes, self._shape_kinds, actions, self._crawled,
                    self._idle.centreline[0], self._shapes_differ, env, arm, centreline)

    # ---- views -------------------------------------------------------------------------------
    def episode_stats(self) -> dict[str, np.ndarray]:
        """Each row's episode statistics so far (copies; after a step, ``StepOutput.episode``)."""
        return self.task.episode_stats()

    def observations(self) -> np.ndarray:
        return self.task.observations()

    def state(self) -> np.ndarray:
        return self.task.state()
