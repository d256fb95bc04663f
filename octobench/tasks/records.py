"""The records a foraging step passes between the task and the layer above (docs/protocol.md 5):
the actions' codes, the reach candidates, the reach result and the step output."""

from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np

from octobench.tasks.stats import EPISODE_STATS

__all__ = ["CRAWL", "EPISODE_STATS", "REACH", "ReachCandidates", "ReachResult", "StepOutput"]

REACH, CRAWL = 0, 1


class ReachCandidates(NamedTuple):
    """The food each of A reaching arms goes for, padded to M items (targets in the arm frame)."""

    env: np.ndarray
    """(A,) episode index."""
    arm: np.ndarray
    """(A,) arm index."""
    targets: np.ndarray
    """(A, M, 2) (forward, height) of each item in the arm's frame (L0)."""
    food: np.ndarray
    """(A, M) food index, -1 for padding."""
    valid: np.ndarray
    """(A, M) bool, False for padding."""
    obstacles: np.ndarray
    """(A, K, 5) the obstacle sections in the arm's plane (rows of :func:`plane_sections`)."""


class ReachResult(NamedTuple):
    """What the reaching arms achieved."""

    captured: np.ndarray
    """(A, M) bool: the tip came within the capture radius of that item."""
    energy: np.ndarray
    """(A,) muscle energy spent, E_r (paper eq. Ereach)."""
    encounters: np.ndarray | None = None
    """(A,) int, optional: motor steps of the reach in which the arm touched an obstacle."""
    overcome: np.ndarray | None = None
    """(A,) int, optional: of those, the ones whose target was captured anyway."""
    diverged: np.ndarray | None = None
    """(A,) bool, optional (dynamic physics): the arm's simulation diverged, ending its reach."""


#: What a per-arm learner can train on: each arm's own share of the reward (``StepOutput.rewards``)
#: or the team's (``StepOutput.team_reward``, on every arm).
REWARDS = ("own", "team")


class StepOutput(NamedTuple):
    rewards: np.ndarray
    """(B, I) per-arm rewards (their sum over arms is the team reward)."""
    team_reward: np.ndarray
    """(B,) paper eq. multi_arm_reward."""
    terminated: np.ndarray
    """(B,) all food collected."""
    truncated: np.ndarray
    """(B,) ``max_steps`` reached without collecting all food."""
    collected: np.ndarray
    """(B, I) items collected by each arm this step."""
    energy: np.ndarray
    """(B, I) muscle energy each arm spent this step (E_r or E_c)."""
    phi: np.ndarray
    """(B,) bool: the penalty Phi was applied."""
    cancelled: np.ndarray
    """(B,) bool: a crawl was cancelled, by the arena boundary or by an obstacle."""
    blocked: np.ndarray
    """(B,) bool: a crawl was cancelled because the head would end in an obstacle's footprint."""
    episode: dict[str, np.ndarray] | None = None
    """Each row's episode statistics after this step, copied: :data:`EPISODE_STATS` (B,) and
    ``"arm_return"`` (B, I). For a row that ended at this step, its whole episode's: they stay
    readable after the row is reset."""
    contact: Any = None
    """Filled by the env's batch: :class:`~octobench.control.primitives.ReachContact` (B, I),
    what each arm felt this step (zeros, and NaN ``contact_s``, without contact); its per-target
    fields (``touched``, ``final_blocked``) are (B, I, T), by food item."""
    shapes: np.ndarray | None = None
    """Filled by the env's batch: (B, I, 2, N+1) read-only view of the arms' centrelines after
    the step (L0, arm frame); valid until the next step."""
    diverged: np.ndarray | None = None
    """Filled by the env's batch: (B, I) bool, the arm's reach diverged in the simulator this
    step (dynamic physics; all False otherwise)."""
    stuck: np.ndarray | None = None
    """Filled by the env's batch: (B, I) int64, the distinct stuck reaches the arm met for the
    first time in the episode this step (docs/model.md 6; zeros without obstacles)."""
    stuck_final_shape: np.ndarray | None = None
    """Filled by the env's batch: (B, I) int64, of those, the final-shape blocked ones."""


