"""The one registry of baselines the CLI finds policies through, with capability flags."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import octobench.envs
from baselines.common import EnvInfo
from baselines.greedy import GreedyPolicy
from baselines.q_policy import MAX_ARMS as Q_MAX_ARMS
from baselines.q_policy import QPolicy
from baselines.random_policy import RandomConfig, RandomPolicy


@dataclass(frozen=True)
class BaselineSpec:
    name: str
    description: str
    trains: bool
    """Learns from a training run (evaluated from checkpoints, one per training seed)."""
    supports: Callable[[EnvInfo], bool]
    """Which envs it can act in."""
    build: Callable[[EnvInfo, Path | None, int], object]
    """(env info, checkpoint or None, seed) -> a policy with ``act(observations)``."""


def _hierarchical(info: EnvInfo) -> bool:
    return info.control == "hierarchical"


def _ppo(info: EnvInfo, checkpoint: Path | None, seed: int):
    from baselines.ppo import PPOPolicy

    if checkpoint is None:
        raise ValueError(f"a trained policy needs a checkpoint for {info.env_id}")
    return PPOPolicy(checkpoint, octobench.envs.spec(info.env_id).checkpoint_env, seed=seed)


BASELINES: dict[str, BaselineSpec] = {spec.name: spec for spec in (
    BaselineSpec("random", "each arm reaches or crawls with probability 1/2", False,
                 lambda info: True, lambda info, ckpt, seed: RandomPolicy(info, RandomConfig(seed=seed))),
    BaselineSpec("greedy", "reach when food is within reach, else crawl (one crawler with > 2 arms)",
                 False, _hierarchical, lambda info, ckpt, seed: GreedyPolicy(info)),
    BaselineSpec("q-policy", "analytic solution of the simplified dynamic program (<= 2 arms)", False,
                 lambda info: _hierarchical(info) and info.config.n_arms <= Q_MAX_ARMS,
                 lambda info, ckpt, seed: QPolicy(info)),
    BaselineSpec("ppo-central", "rsl-rl PPO, joint observation -> joint action", True,
                 _hierarchical, _ppo),
    BaselineSpec("ppo-decentral", "rsl-rl PPO, one shared per-arm policy, critic on state()", True,
                 _hierarchical, _ppo),
    BaselineSpec("e2e", "rsl-rl PPO, observation -> muscle-activation coefficients + crawl", True,
                 lambda info: info.control == "end-to-end", _ppo),
)}


def baseline(name: str) -> BaselineSpec:
    if name not in BASELINES:
        raise KeyError(f"baseline {name!r} is not one of {sorted(BASELINES)}")
    return BASELINES[name]


def compatible(env_id: str) -> list[str]:
    """Baselines that can act in ``env_id``."""
    info = EnvInfo.of(env_id)
    return [name for name, spec in BASELINES.items() if spec.supports(info)]
