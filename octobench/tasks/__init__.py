"""octobench.tasks: the foraging MDP (docs/protocol.md 5), batched over episodes, with its scenarios.

It knows food, arena, observation and reward; how an arm reaches is plugged in from above
(:mod:`octobench.envs` wires in the NN-ES primitives of :mod:`octobench.control`).
"""

from octobench.tasks.config import OBSTACLE_SHAPES, ForagingConfig
from octobench.tasks.foraging import (
    CRAWL,
    EPISODE_STATS,
    REACH,
    ForagingTask,
    ReachCandidates,
    ReachResult,
    StepOutput,
    net_energy,
)
from octobench.tasks.observation import ObservationLayout
from octobench.tasks.obstacles import (
    CIRCLE,
    NO_SECTION,
    RECTANGLE,
    Obstacles,
    in_footprint,
    occluded,
    plane_sections,
    sample_obstacles,
)
from octobench.tasks.records import REWARDS
from octobench.tasks.scenarios import (
    SCENARIOS,
    forage_1arm,
    forage_2arm,
    forage_2arm_sparse,
    forage_4arm,
    forage_4arm_obstacles,
    forage_8arm,
    sample_food,
    scenario,
)
from octobench.tasks.stats import STATS, Stat, conditions, episode_stats

__all__ = [
    "CIRCLE", "CRAWL", "EPISODE_STATS", "NO_SECTION", "OBSTACLE_SHAPES", "REACH", "RECTANGLE",
    "REWARDS", "SCENARIOS", "STATS", "ForagingConfig", "ForagingTask", "ObservationLayout", "Obstacles",
    "ReachCandidates", "ReachResult", "Stat", "StepOutput", "conditions", "episode_stats",
    "forage_1arm", "forage_2arm", "forage_2arm_sparse", "forage_4arm", "forage_4arm_obstacles",
    "forage_8arm", "in_footprint", "net_energy", "occluded", "plane_sections", "sample_food",
    "sample_obstacles", "scenario",
]
