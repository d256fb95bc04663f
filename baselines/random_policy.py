"""random (docs/protocol.md 7): each arm picks reach all or crawl with probability 1/2.

On the end-to-end env it draws every activation coefficient uniformly in its bounds and crawls
with the same probability.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from octobench.envs import EnvInfo


@dataclass(frozen=True)
class RandomConfig:
    crawl_probability: float = 0.5
    """Probability that an arm crawls at a step."""
    seed: int = 0
    """Seed of the policy's own generator."""


class RandomPolicy:
    def __init__(self, info: EnvInfo, config: RandomConfig | None = None) -> None:
        self.info = info
        self.config = config or RandomConfig()
        self.rng = np.random.default_rng(self.config.seed)

    def act(self, observations: np.ndarray) -> np.ndarray:
        """(B, I, obs) -> (B, I) int64, 1 = crawl."""
        shape = np.shape(observations)[:2]
        crawl = self.rng.random(shape) < self.config.crawl_probability
        if self.info.control == "hierarchical":
            return crawl.astype(np.int64)
        space = self.info.action_space
        coefficients = self.rng.uniform(space.low[:-1], space.high[:-1], (*shape, space.shape[0] - 1))
        return np.concatenate([coefficients, np.where(crawl, 0.5, -0.5)[..., None]], axis=-1)
