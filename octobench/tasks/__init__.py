"""octobench.tasks: the foraging MDP (SPEC 5), batched over episodes, with its scenarios.

It knows food, arena, observation and reward; how an arm reaches is plugged in from above
(:mod:`octobench.envs` wires in the NN-ES primitives of :mod:`octobench.control`).
"""

from octobench.tasks.config import ForagingConfig
from octobench.tasks.foraging import (
    CRAWL,
    EPISODE_STATS,
    REACH,
    ForagingTask,
    ReachCandidates,
    ReachResult,
    StepOutput,
)
from octobench.tasks.observation import ObservationLayout
from octobench.tasks.scenarios import forage_1arm, forage_2arm, forage_4arm, sample_food

__all__ = [
    "CRAWL", "EPISODE_STATS", "REACH", "ForagingConfig", "ForagingTask", "ObservationLayout",
    "ReachCandidates", "ReachResult", "StepOutput", "forage_1arm", "forage_2arm", "forage_4arm",
    "sample_food",
]
