"""Plumbing shared by the baselines: what a policy may know about an env (public API only)."""

from __future__ import annotations

from dataclasses import dataclass

import gymnasium
import numpy as np

import octobench.envs
from octobench.control import Workspace, default_workspace
from octobench.tasks import ForagingConfig, ObservationLayout


@dataclass(frozen=True)
class EnvInfo:
    """The public facts of an env id a policy reads its observations with."""

    env_id: str
    config: ForagingConfig
    layout: ObservationLayout
    workspace: Workspace
    control: str
    """``"hierarchical"`` (actions 0/1 per arm) or ``"end-to-end"`` (Box actions per arm)."""
    action_space: gymnasium.spaces.Space
    """One arm's action space."""

    @classmethod
    def of(cls, env_id: str, **overrides: object) -> EnvInfo:
        spec = octobench.envs.spec(env_id)
        config = spec.config(**overrides)
        space = octobench.envs.make(env_id, **overrides).action_space("arm_0")
        return cls(env_id, config, ObservationLayout(config.observed_food, config.n_arms),
                   default_workspace(), spec.control, space)

    def reachable(self, observations: np.ndarray) -> np.ndarray:
        """(B, I) bool: the arm observes an item inside its workspace W."""
        xy, present = self.layout.food_positions(observations)
        return (present & self.workspace.contains(xy)).any(axis=-1)


def act_on_dict(policy, observations: dict[str, np.ndarray], agents: list[str]) -> dict[str, int]:
    """Apply a batched ``policy.act`` ((1, I, obs) -> (1, I)) to PettingZoo's dict of arms."""
    stacked = np.stack([observations[a] for a in agents])[None]
    actions = policy.act(stacked)[0]
    return {a: int(actions[i]) for i, a in enumerate(agents)}
