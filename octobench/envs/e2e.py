"""`EndToEndBatch`: the foraging task without the hierarchy (docs/protocol.md 7, paper Fig. grid_block c).

The policy maps what the hierarchical policy sees plus the arm's current activation directly to
muscle activations: its action per arm is (3K standardised basis coefficients, crawl score), the
same coefficient space the NN-ES network writes (K = 11). A crawl score > 0 crawls (the arm
relaxes, cost E_c); otherwise the decoded activation becomes the arm's static activation, costing
(1/L0) integral sum_m max(alpha - alpha_prev, 0)^2 ds, and every uncollected item of the arm's
plane within the capture radius of the static tip is collected. The activation persists between
steps (the policy sees it); a reset or a crawl relaxes it to 0. Static physics only.

Observation per arm: the hierarchical observation (:class:`~octobench.tasks.ObservationLayout`)
followed by the 3K standardised coefficients of the current activation.
"""

from __future__ import annotations

import numpy as np

from octobench.control import NNESController, Workspace
from octobench.control.cost import activation_increase
from octobench.control.inference import CoefficientDecoder
from octobench.envs.core import ForagingBatch
from octobench.envs.spaces import E2E_COEFFICIENT_BOUND, box, coefficient_bounds, stack_box
from octobench.sim import static_map
from octobench.tasks import CRAWL, REACH, ForagingConfig, ReachResult, StepOutput


class EndToEndBatch(ForagingBatch):
    """B end-to-end episodes; actions (B, I, 3K + 1) float32."""

    control = "end-to-end"

    def __init__(self, config: ForagingConfig, num_envs: int = 1,
                 controller: NNESController | None = None, workspace: Workspace | None = None
                 ) -> None:
        if config.physics != "static":
            raise ValueError(f"ForagingConfig.physics = {config.physics!r} is invalid for the "
                             f"end-to-end env: expected 'static'")
        super().__init__(config, num_envs, controller, workspace)
        self.basis = self.reacher.controller.basis
        self._decoder = CoefficientDecoder(self.basis)
        n_coeff = 3 * self.basis.n_components
        self.activation = np.zeros((num_envs, config.n_arms, 3, config.arm.n_voronoi))
        lo, hi = coefficient_bounds(self.basis)
        base = self.observation_space
        self.observation_space = box(np.r_[base.low, lo], np.r_[base.high, hi])
        self.state_space = stack_box(self.observation_space, config.n_arms)
        bound = np.full(n_coeff + 1, E2E_COEFFICIENT_BOUND)
        bound[-1] = 1.0
        self.action_space = box(-bound, bound)

    def reset(self, indices: object = None, seeds: list[int | None] | None = None) -> None:
        super().reset(indices, seeds)
        self.activation[slice(None) if indices is None else indices] = 0.0

    def check_actions(self, actions: np.ndarray) -> np.ndarray:
        a = np.asarray(actions)
        shape = (self.num_envs, self.n_arms, self.action_space.shape[0])
        if a.shape != shape:
            raise ValueError(f"actions have shape {a.shape}; expected {shape} "
                             f"(episodes, arms, coefficients + crawl score)")
        if not np.issubdtype(a.dtype, np.floating):
            raise ValueError(f"actions have dtype {a.dtype}; expected floating point")
        bad = np.argwhere(~np.isfinite(a).all(axis=2)
                          | (a < self.action_space.low).any(axis=2)
                          | (a > self.action_space.high).any(axis=2))
        if bad.size:
            row, arm = bad[0]
            raise ValueError(f"action of arm_{arm} (episode {row}) is not in Box{self.action_space.shape}: "
                             f"expected finite coefficients in [-{E2E_COEFFICIENT_BOUND:g}, "
                             f"{E2E_COEFFICIENT_BOUND:g}] and a crawl score in [-1, 1]")
        return a.astype(np.float64)

    def step(self, actions: np.ndarray) -> StepOutput:
        a = self.check_actions(actions)
        behaviour = np.where(a[..., -1] > 0, CRAWL, REACH)
        candidates = self.task.reach_candidates(behaviour == REACH, within_workspace=False)
        env, arm = candidates.env, candidates.arm
        new = self._decoder(a[env, arm, :-1])
        old = self.activation[env, arm]
        energy = activation_increase(new, old, self.reacher.weights)
        shape = static_map(self.reacher.params, new).centreline / self.config.arm.length \
            if len(env) else np.zeros((0, 2, self.config.arm.n_elements + 1))
        tip = shape[:, :, -1]
        captured = candidates.valid & (np.linalg.norm(candidates.targets - tip[:, None, :], axis=-1)
                                       <= self.config.capture_radius)
        out = self.task.step(behaviour, candidates, ReachResult(captured, energy))
        self.activation[behaviour == CRAWL] = 0.0
        self.activation[env, arm] = new
        self._store_shapes(env, arm, shape, behaviour)
        return self._output(out)

    def observations(self) -> np.ndarray:
        coefficients = self.basis.encode(self.activation)
        return np.concatenate([super().observations(), coefficients.astype(np.float32)], axis=-1)

    def state(self) -> np.ndarray:
        return self.observations().reshape(self.num_envs, -1)
