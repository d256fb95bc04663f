"""What a policy may know about an env id: :class:`EnvInfo`, the public facts it reads its
observations with (part of the baseline protocol, README "Put your algorithm on the board")."""

from __future__ import annotations

from dataclasses import dataclass

import gymnasium
import numpy as np

from octobench.control import Workspace, default_workspace
from octobench.envs.registry import make, spec
from octobench.tasks import ForagingConfig, ObservationLayout


@dataclass(frozen=True)
class EnvInfo:
    """The public facts of an env id a policy reads its observations with.

    >>> info = EnvInfo.of("octobench/forage-2arm-v1")
    >>> info.control, info.agents, info.layout.size
    ('hierarchical', ['arm_0', 'arm_1'], 25)
    """

    env_id: str
    config: ForagingConfig
    layout: ObservationLayout
    """Where each entry of an arm's observation lives (food pairs, flags, nearest item)."""
    workspace: Workspace
    """W of the default arm: the points *reach all* can capture."""
    control: str
    """``"hierarchical"`` (actions 0/1 per arm) or ``"end-to-end"`` (Box actions per arm)."""
    action_space: gymnasium.spaces.Space
    """One arm's action space."""

    @classmethod
    def of(cls, env_id: str, **overrides: object) -> EnvInfo:
        """The facts of a registered id; ``overrides`` are ForagingConfig fields, as in ``make``."""
        env_spec = spec(env_id)
        config = env_spec.config(**overrides)
        space = make(env_id, **overrides).action_space("arm_0")
        return cls(env_id, config, ObservationLayout(config.observed_food, config.n_arms),
                   default_workspace(), env_spec.control, space)

    @property
    def agents(self) -> list[str]:
        """PettingZoo's agent names, in the order of the batched arrays' arm axis."""
        return [f"arm_{i}" for i in range(self.config.n_arms)]

    def reachable(self, observations: np.ndarray) -> np.ndarray:
        """(B, I) bool: the arm observes an item inside its workspace W."""
        xy, present = self.layout.food_positions(observations)
        return (present & self.workspace.contains(xy)).any(axis=-1)
