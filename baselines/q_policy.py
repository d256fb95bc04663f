"""Q-policy (docs/protocol.md 7): the analytic solution of the paper's simplified dynamic program.

Assumptions of the simplification: the workspace is a rectangle wider than one crawl, costs are
constant, and gamma exceeds the reach cost. Then, for one arm: with no reachable food, crawl;
reach when some reachable item would leave the workspace after one more crawl (its forward
coordinate minus Delta_r falls outside W, or behind the base); otherwise crawl, to gather more
items into one reach.

Two arms: the same rule per plane, where "one more crawl" is any crawl of the head: the other
arm's crawl moves every item out of this arm's plane. So arms without reachable food crawl; an arm
with reachable food reaches when another arm crawls this step, and otherwise follows the 1-arm
rule; when both would wait (crawl), only the lower-index arm crawls and the other reaches, since
two crawls would take both planes' items away. Not defined for more than 2 arms (the paper: the
number of steps to reach all food cannot be determined).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from octobench.envs import EnvInfo

MAX_ARMS = 2


@dataclass(frozen=True)
class QPolicyConfig:
    pass


class QPolicy:
    def __init__(self, info: EnvInfo, config: QPolicyConfig | None = None) -> None:
        if info.config.n_arms > MAX_ARMS:
            raise ValueError(f"the Q-policy is defined for at most {MAX_ARMS} arms; "
                             f"{info.env_id} has {info.config.n_arms}")
        self.info = info
        self.config = config or QPolicyConfig()

    def act(self, observations: np.ndarray) -> np.ndarray:
        """(B, I, obs) -> (B, I) int64, 1 = crawl."""
        xy, present = self.info.layout.food_positions(observations)
        reachable = present & self.info.workspace.contains(xy)
        after = xy.copy()
        after[..., 0] -= self.info.config.crawl_step
        leaves = (after[..., 0] <= self.info.config.plane_tolerance) | ~self.info.workspace.contains(after)
        has_food = reachable.any(axis=-1)                          # (B, I)
        must_reach = (reachable & leaves).any(axis=-1)
        others_crawl = (~has_food).sum(axis=1, keepdims=True) - (~has_food) > 0
        crawl = ~has_food | (has_food & ~must_reach & ~others_crawl)
        waiting = has_food & crawl
        first_waiting = np.cumsum(waiting, axis=1) == 1
        crawl &= ~waiting | first_waiting                           # at most one arm waits
        return crawl.astype(np.int64)
