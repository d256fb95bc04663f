"""greedy (docs/protocol.md 7): reach whenever food is within reach, otherwise crawl.

Rule, per step, from the observations alone:
1. An arm that observes an item inside its workspace W reaches all.
2. With 1 or 2 arms (the paper's greedy), every other arm crawls.
3. With more arms, opposite crawls would cancel and the head could stall, so at most one arm
   crawls: among the arms without reachable food whose crawl the arena allows, the one whose
   direction points most towards the nearest uncollected item (largest forward coordinate of the
   observation's ``nearest`` entry; the lowest index on ties). The others reach all, which costs
   nothing when they have nothing to reach. The head thus moves towards the nearest item every
   step that no arm can collect, so the policy always makes progress.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from octobench.envs import EnvInfo

#: With more arms than this, only one arm crawls per step (rule 3).
PAPER_RULE_MAX_ARMS = 2


@dataclass(frozen=True)
class GreedyConfig:
    pass


class GreedyPolicy:
    def __init__(self, info: EnvInfo, config: GreedyConfig | None = None) -> None:
        self.info = info
        self.config = config or GreedyConfig()

    def act(self, observations: np.ndarray) -> np.ndarray:
        """(B, I, obs) -> (B, I) int64, 1 = crawl."""
        obs = np.asarray(observations)
        reach = self.info.reachable(obs)
        if self.info.config.n_arms <= PAPER_RULE_MAX_ARMS:
            return (~reach).astype(np.int64)
        lay = self.info.layout
        forward = obs[..., lay.nearest.start].astype(np.float64)
        blocked = obs[..., lay.wall] > 0.5
        score = np.where(reach | blocked, -np.inf, forward)
        best = np.argmax(score, axis=1)
        rows = np.arange(obs.shape[0])
        actions = np.zeros(obs.shape[:2], dtype=np.int64)
        can = np.isfinite(score[rows, best])
        actions[rows[can], best[can]] = 1
        return actions
