"""`ForagingBatch`: the one implementation of the foraging dynamics, for B episodes at once.

It composes the task (:class:`~octobench.tasks.ForagingTask`: food, arena, reward, observation)
with the arm-level controller (:class:`~octobench.control.primitives.Reacher`: NN-ES + static map,
or the simulator). The PettingZoo env is a view of a batch of one; trainers use B > 1.

Actions are (B, I) integers, 0 = reach all, 1 = crawl. Nothing is changed when an action is
invalid or the simulator diverges: the reach is computed before any task state is touched.
"""

from __future__ import annotations

import functools
import importlib.resources

import numpy as np
from gymnasium import spaces

from octobench.control import NNESController, Workspace, default_controller
from octobench.control.primitives import ReachContact, Reacher, ReachOutcome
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
)


@functools.lru_cache(maxsize=4)
def shipped_controller(arm: ArmConfig) -> NNESController:
    """The shipped NN-ES for ``arm`` (cached: envs share one network)."""
    return default_controller(arm)


@functools.lru_cache(maxsize=4)
def shipped_workspace(arm: ArmConfig) -> Workspace:
    """The shipped workspace W, checked against ``arm``'s static-map fields."""
    with importlib.resources.as_file(default_workspace_path()) as path:
        return Workspace.load(path, arm)


class ForagingBatch:
    """B foraging episodes with the shipped controller (or ``controller``/``workspace`` given)."""

    def __init__(self, config: ForagingConfig, num_envs: int = 1,
                 controller: NNESController | None = None, workspace: Workspace | None = None
                 ) -> None:
        if not isinstance(config, ForagingConfig):
            raise TypeError(f"config must be a ForagingConfig, got {type(config).__name__}")
        self.config = config
        self.workspace = workspace or shipped_workspace(config.arm)
        self.attention = self.workspace.attention()
        self.reacher = Reacher(controller or shipped_controller(config.arm), config.arm)
        self.task = ForagingTask(config, num_envs, self.workspace, self.attention)
        self.num_envs = num_envs
        self.n_arms = config.n_arms
        #: One agent's observation and action spaces, and the global state's (templates: the
        #: PettingZoo env gives every agent its own copy).
        self.observation_space = box(*observation_bounds(config, self.attention))
        self.action_space: spaces.Space = spaces.Discrete(2)
        self.state_space = stack_box(self.observation_space, config.n_arms)
        #: (B, I, 2, N+1) each arm's shape after the last step, in its frame (L0), for rendering.
        self.shapes = np.zeros((num_envs, config.n_arms, 2, config.arm.n_elements + 1))
        #: What each arm felt of the obstacles in the last step, (B, I) each (see
        #: :class:`~octobench.control.primitives.ReachContact`; zeros and NaN without contact).
        self.contact = ReachContact.empty((num_envs, config.n_arms))
        self._rest_shape()

    def _rest_shape(self, indices: object = None) -> None:
        s = np.linspace(0.0, 1.0, self.config.arm.n_elements + 1)
        rows = slice(None) if indices is None else indices
        self.shapes[rows] = 0.0
        self.shapes[rows, :, 0, :] = s

    # ---- the episode -------------------------------------------------------------------------
    def reset(self, indices: object = None, seeds: list[int | None] | None = None) -> None:
        self.task.reset(indices, seeds)
        self._rest_shape(indices)

    def check_actions(self, actions: np.ndarray) -> np.ndarray:
        """(B, I) integer array of 0/1, or ValueError naming the row and arm at fault."""
        a = np.asarray(actions)
        shape = (self.num_envs, self.n_arms)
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
        actions = self.check_actions(actions)
        candidates = self.task.reach_candidates(actions == REACH)
        outcome = self._reach(candidates)
        contact = outcome.contact
        result = ReachResult(outcome.captured, outcome.energy,
                             None if contact is None else contact.encounters,
                             None if contact is None else contact.overcome)
        out = self.task.step(actions, candidates, result)
        self._store_shapes(candidates.env, candidates.arm, outcome, actions)
        self._store_contact(candidates.env, candidates.arm, contact)
        return self._output(out)

    def _output(self, out: StepOutput) -> StepOutput:
        """The task's step output with what the arms did: contact and shapes (StepOutput)."""
        shapes = self.shapes.view()
        shapes.flags.writeable = False
        return out._replace(contact=self.contact, shapes=shapes)

    def _reach(self, candidates: ReachCandidates) -> ReachOutcome:
        cfg = self.config
        if cfg.physics == "dynamic":
            return self.reacher.dynamic(candidates.targets, candidates.valid, cfg.capture_radius,
                                        cfg.dynamic_budget_s, cfg.settle_speed,
                                        candidates.obstacles, cfg.reflex, cfg.reflex_increase,
                                        cfg.reflex_muscle_time)
        return self.reacher.static(candidates.targets, candidates.valid, cfg.capture_radius)

    def _store_contact(self, env: np.ndarray, arm: np.ndarray, contact: ReachContact | None) -> None:
        self.contact = ReachContact.empty((self.num_envs, self.n_arms))
        if contact is not None:
            for mine, reached in zip(self.contact, contact, strict=True):
                mine[env, arm] = reached

    def _store_shapes(self, env: np.ndarray, arm: np.ndarray, outcome: ReachOutcome,
                      actions: np.ndarray) -> None:
        self._rest_shape()
        self.shapes[env, arm] = outcome.centreline
        crawled = actions == CRAWL
        self.shapes[crawled, 0, :] *= 1.0 + self.config.crawl_step  # extended by full TM

    # ---- views -------------------------------------------------------------------------------
    def episode_stats(self) -> dict[str, np.ndarray]:
        """Each row's episode statistics so far (copies; after a step, ``StepOutput.episode``)."""
        return self.task.episode_stats()

    def observations(self) -> np.ndarray:
        return self.task.observations()

    def state(self) -> np.ndarray:
        return self.task.state()
