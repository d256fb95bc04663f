"""`ForagingTask`: the batched foraging MDP of docs/protocol.md 5 (paper eqs. state_dynamics_multiple and
multi_arm_reward), many episodes in arrays at once with partial resets by index.

The task knows the geometry, the food and the reward; it does not know how an arm reaches. A step
is two calls, so the reach itself (NN-ES + static map, or the simulator) is plugged in by the
layer above:

    candidates = task.reach_candidates(actions == REACH)   # food each reaching arm goes for
    result = executor(candidates)                          # ReachResult: captured, energy
    out = task.step(actions, result)                       # bookkeeping, head motion, reward

Decisions where docs/protocol.md 5 is silent (also in the README):
- "Ahead of the base" means a forward coordinate > 0: food at the head's own grid point lies in no
  arm's plane until the head moves off it.
- Crawls move the head by the sum of the crawling arms' d_i; when that would leave the arena or
  end in an obstacle's footprint (docs/model.md 6) the whole move is cancelled (the head stays) and the
  crawl cost is still paid. Phi is applied once per step (it is 0 or Phi).
- Obstacles (docs/model.md 6, :mod:`octobench.tasks.obstacles`) hide the items behind them from the
  observation only: ``reachable`` and ``reach_candidates`` still use W alone, so *reach all*
  attempts every item in W, hidden or not (the low-level controller knows where the food is;
  occlusion limits only what the policy sees). The nearest-item entry of the observation ignores
  occlusion too. Each reaching arm's candidates carry the sections of its plane, for the
  simulator; its encounters with obstacles are counted per episode when the executor reports them.
- Per-arm reward = the arm's own term (-E_c, or -E_r + gamma x its items) - Phi / I; the team
  reward is their sum, so summing the agents' rewards gives paper eq. multi_arm_reward exactly.
- A crawl step, for the metrics, is a step in which at least one arm crawled.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np

from octobench.tasks.config import ForagingConfig
from octobench.tasks.geometry import arm_frames, inside_polygon
from octobench.tasks.observation import ObservationLayout
from octobench.tasks.obstacles import Obstacles, in_footprint, occluded, plane_sections, sample_obstacles
from octobench.tasks.scenarios import Region, sample_food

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
    what each arm felt this step (zeros, and NaN ``contact_s``, without contact)."""
    shapes: np.ndarray | None = None
    """Filled by the env's batch: (B, I, 2, N+1) read-only view of the arms' centrelines after
    the step (L0, arm frame); valid until the next step."""


class ForagingTask:
    """B foraging episodes of one :class:`ForagingConfig`.

    ``workspace`` (W) decides reachability and ``attention`` (V) observability; both are
    :class:`~octobench.tasks.scenarios.Region` objects in the arm frame (L0). ``obstacles`` holds
    each episode's obstacles (:class:`~octobench.tasks.obstacles.Obstacles`, arrays (B, K, ...)).
    """

    def __init__(self, config: ForagingConfig, num_envs: int, workspace: Region,
                 attention: Region) -> None:
        if not (isinstance(num_envs, int) and not isinstance(num_envs, bool) and num_envs >= 1):
            raise ValueError(f"num_envs = {num_envs!r} is invalid: expected an integer >= 1")
        self.config = config
        self.num_envs = num_envs
        self.workspace = workspace
        self.attention = attention
        self.layout = ObservationLayout(config.observed_food, config.n_arms)
        self._directions = config.directions
        self._step = config.crawl_step
        self._arena = None if config.arena is None else np.asarray(config.arena, dtype=np.float64)
        b, i, t = num_envs, config.n_arms, config.n_food
        self.food = np.zeros((b, t, 3))
        self.alive = np.zeros((b, t), dtype=bool)
        self.crawl_counts = np.zeros((b, i), dtype=np.int64)
        self.steps = np.zeros(b, dtype=np.int64)
        self.prev_actions = np.zeros((b, i), dtype=np.int64)
        k = config.n_obstacles
        self.obstacles = Obstacles(np.zeros((b, k), dtype=np.int64), np.zeros((b, k, 3)),
                                   np.zeros((b, k, 3)))  # (B, K) of each row's episode
        self.episode = {name: np.zeros(b) for name in EPISODE_STATS}
        self.arm_returns = np.zeros((b, i))
        """(B, I) undiscounted sum of each arm's own rewards this episode (docs/protocol.md 5.4 split); the
        sum over arms is ``episode["return"]``."""
        self._rngs: list[np.random.Generator | None] = [None] * b
        self.reset()

    # ---- state -----------------------------------------------------------------------------
    @property
    def head(self) -> np.ndarray:
        """(B, 2) head position (x, z) in L0: start + Delta_r sum_i (crawls of arm i) d_i."""
        return np.asarray(self.config.start) + self._step * (self.crawl_counts @ self._directions)

    def reset(self, indices: object = None, seeds: list[int | None] | None = None) -> None:
        """Start new episodes in the selected rows. Row ``k`` with seed s draws its food from
        ``numpy.random.default_rng(s)``, then its obstacles from the same generator; a None seed
        continues the row's generator (a fresh, entropy-seeded one if it has none)."""
        idx = _indices(indices, self.num_envs)
        if seeds is None:
            seeds = [None] * idx.size
        if len(seeds) != idx.size:
            raise ValueError(f"seeds has {len(seeds)} entries for {idx.size} rows")
        for seed in seeds:  # all checked before any row changes
            if seed is not None and (isinstance(seed, (bool, np.bool_))
                                     or not isinstance(seed, (int, np.integer)) or seed < 0):
                raise ValueError(f"seed {seed!r} is invalid: expected None or an integer >= 0")
        for row, seed in zip(idx, seeds, strict=True):
            if seed is not None or self._rngs[row] is None:
                self._rngs[row] = np.random.default_rng(seed)
            self.food[row] = sample_food(self.config, self.workspace, self._rngs[row])
            if self.config.n_obstacles:
                drawn = sample_obstacles(self.config, self.food[row], self.workspace,
                                         self._rngs[row])
                for array, value in zip(self.obstacles, drawn, strict=True):
                    array[row] = value
        self.alive[idx] = True
        self.crawl_counts[idx] = 0
        self.steps[idx] = 0
        self.prev_actions[idx] = 0
        for stat in self.episode.values():
            stat[idx] = 0.0
        self.arm_returns[idx] = 0.0

    def arm_coordinates(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(forward, height, in_plane), each (B, I, T): food in each arm's frame (L0) and whether
        it is uncollected, in the arm's plane and ahead of its base."""
        forward, lateral = arm_frames(self.food, self.head, self._directions)
        height = np.broadcast_to(self.food[:, None, :, 1], forward.shape)
        in_plane = (self.alive[:, None, :] & (np.abs(lateral) <= self.config.plane_tolerance)
                    & (forward > self.config.plane_tolerance))
        return forward, height, in_plane

    @staticmethod
    def _in_region(region: Region, forward: np.ndarray, height: np.ndarray,
                   in_plane: np.ndarray) -> np.ndarray:
        """(B, I, T) bool: in the plane and inside ``region``; the region is only asked about the
        in-plane items (most items lie in no arm's plane)."""
        inside = np.zeros(in_plane.shape, dtype=bool)
        inside[in_plane] = region.contains(np.stack([forward[in_plane], height[in_plane]], axis=-1))
        return inside

    def reachable(self) -> np.ndarray:
        """(B, I, T) bool: uncollected food in arm i's plane inside its workspace W."""
        return self._in_region(self.workspace, *self.arm_coordinates())

    def sections(self) -> np.ndarray:
        """(B, I, K, 5) the obstacle sections cut by each arm's plane at the current head
        (:func:`~octobench.tasks.obstacles.plane_sections`)."""
        return plane_sections(self.obstacles, self.head, self._directions)

    def _blocked(self, heads: np.ndarray) -> np.ndarray:
        """(B, ...) bool: heads (B, ..., 2) that lie in an obstacle's footprint."""
        if not self.config.n_obstacles:
            return np.zeros(heads.shape[:-1], dtype=bool)
        return in_footprint(self.obstacles, heads)

    def wall_flags(self) -> np.ndarray:
        """(B, I) bool: arm i's crawl alone would leave the arena or enter an obstacle's footprint."""
        ahead = self.head[:, None, :] + self._step * self._directions[None, :, :]
        return ~inside_polygon(ahead, self._arena) | self._blocked(ahead)

    # ---- the two halves of a step ----------------------------------------------------------
    def reach_candidates(self, reaching: np.ndarray, within_workspace: bool = True
                         ) -> ReachCandidates:
        """The food each reaching arm ((B, I) bool) goes for: the items in W (``reach all``), or
        with ``within_workspace=False`` every uncollected item in its plane (end-to-end). Every
        reaching arm has a row, in (episode, arm) order, even with no item to go for."""
        forward, height, in_plane = self.arm_coordinates()
        mask = in_plane & np.asarray(reaching, dtype=bool)[:, :, None]
        if within_workspace:
            mask = self._in_region(self.workspace, forward, height, mask)
        env, arm = np.nonzero(np.asarray(reaching, dtype=bool))
        rows = mask[env, arm]                          # (A, T)
        m = int(rows.sum(axis=1).max()) if len(env) else 0  # M may be 0
        order = np.argsort(~rows, axis=1, kind="stable")[:, :m]  # candidate items first, by index
        valid = np.take_along_axis(rows, order, axis=1)
        food = np.where(valid, order, -1)
        targets = np.stack([np.take_along_axis(forward[env, arm], order, axis=1),
                            np.take_along_axis(height[env, arm], order, axis=1)], axis=-1)
        sections = (self.sections()[env, arm] if self.config.n_obstacles
                    else np.zeros((len(env), 0, 5)))
        return ReachCandidates(env, arm, np.where(valid[..., None], targets, 0.0), food, valid,
                               sections)

    def step(self, actions: np.ndarray, candidates: ReachCandidates, result: ReachResult
             ) -> StepOutput:
        """Apply one behavioural step: reaches first (their outcome is ``result``), then the
        crawls (docs/protocol.md 5.3), then the reward (docs/protocol.md 5.4) and the episode end."""
        cfg = self.config
        actions = np.asarray(actions)
        crawl = actions == CRAWL
        b, i = crawl.shape
        collected = np.zeros((b, i), dtype=np.int64)
        energy = np.zeros((b, i))
        captured = result.captured & candidates.valid
        a, m = np.nonzero(captured)
        if a.size:
            env = candidates.env[a]
            self.alive[env, candidates.food[a, m]] = False
            np.add.at(collected, (env, candidates.arm[a]), 1)
        energy[candidates.env, candidates.arm] = result.energy
        energy[crawl] = cfg.crawl_energy

        any_crawl = crawl.any(axis=1)
        counts = self.crawl_counts + crawl
        displacement = crawl.astype(np.float64) @ self._directions
        cancelled_out = any_crawl & np.all(np.abs(displacement) < 1e-12, axis=1)
        new_head = np.asarray(cfg.start) + self._step * (counts @ self._directions)
        tried = any_crawl & ~cancelled_out
        blocked = tried & self._blocked(new_head)
        cancelled = (tried & ~inside_polygon(new_head, self._arena)) | blocked
        moves = any_crawl & ~cancelled_out & ~cancelled
        self.crawl_counts[moves] = counts[moves]

        phi = (~any_crawl & (collected.sum(axis=1) == 0)) | cancelled | cancelled_out
        own = np.where(crawl, -cfg.crawl_energy, cfg.gamma * collected - energy)
        rewards = own - (phi * cfg.phi / i)[:, None]
        team = rewards.sum(axis=1)

        self.steps += 1
        self.prev_actions[:] = crawl
        terminated = ~self.alive.any(axis=1)
        truncated = ~terminated & (self.steps >= cfg.max_steps)
        ep = self.episode
        ep["return"] += team
        self.arm_returns += rewards
        ep["food_collected"] += collected.sum(axis=1)
        ep["muscle_energy"] += energy.sum(axis=1)
        ep["crawl_steps"] += any_crawl
        ep["steps"] += 1
        for name, value in (("obstacle_encounters", result.encounters),
                            ("encounters_overcome", result.overcome)):
            if value is not None:
                np.add.at(ep[name], candidates.env, value)
        return StepOutput(rewards, team, terminated, truncated, collected, energy, phi, cancelled,
                          blocked, episode=self.episode_stats())

    def episode_stats(self) -> dict[str, np.ndarray]:
        """Copies of each row's episode statistics so far (:attr:`StepOutput.episode`)."""
        return {**{name: value.copy() for name, value in self.episode.items()},
                "arm_return": self.arm_returns.copy()}

    # ---- observation -----------------------------------------------------------------------
    def observations(self) -> np.ndarray:
        """(B, I, obs) float32 per-arm observations (docs/protocol.md 5.5, layout in
        :class:`ObservationLayout`)."""
        cfg, lay = self.config, self.layout
        b, i, f = self.num_envs, cfg.n_arms, cfg.observed_food
        forward, height, in_plane = self.arm_coordinates()
        visible = self._in_region(self.attention, forward, height, in_plane)
        if cfg.n_obstacles:  # items behind an obstacle are hidden (docs/model.md 6)
            visible &= ~occluded(self.sections(), forward, height)
        distance = np.where(visible, np.hypot(forward, height), np.inf)
        order = np.argsort(distance, axis=2, kind="stable")[:, :, :f]
        near = np.take_along_axis(distance, order, axis=2)
        seen = np.isfinite(near)
        elevation = np.arctan2(np.take_along_axis(height, order, axis=2),
                               np.take_along_axis(forward, order, axis=2)) / np.pi
        obs = np.zeros((b, i, lay.size))
        food = np.zeros((b, i, near.shape[2], 2))
        food[..., 0] = np.where(seen, near, 0.0)
        food[..., 1] = np.where(seen, elevation, 0.0)
        obs[:, :, : 2 * near.shape[2]] = food.reshape(b, i, -1)  # fewer items than F: zeros
        obs[:, :, lay.wall] = self.wall_flags()
        obs[:, :, lay.previous_actions] = self.prev_actions[:, None, :]
        obs[:, :, lay.nearest] = self._nearest_in_arm_frames()
        return obs.astype(np.float32)

    def _nearest_in_arm_frames(self) -> np.ndarray:
        rel = self.food[:, :, (0, 2)] - self.head[:, None, :]              # (B, T, 2)
        dist = np.hypot(rel[..., 0], rel[..., 1])
        # Items at the head's own grid point lie in no plane; leaving them out keeps (0, 0)
        # meaning "nothing left to steer to".
        candidate = self.alive & (dist > self.config.plane_tolerance)
        nearest = np.argmin(np.where(candidate, dist, np.inf), axis=1)
        r = rel[np.arange(self.num_envs), nearest] * candidate.any(axis=1)[:, None]
        d = self._directions
        fwd = r @ d.T
        lat = r[:, None, 1] * d[None, :, 0] - r[:, None, 0] * d[None, :, 1]
        return np.stack([fwd, lat], axis=-1)

    def state(self) -> np.ndarray:
        """(B, I * obs) float32 global state: every arm's observation, arm 0 first. A centralised
        critic thus sees exactly what the decentralised actors see together (docs/protocol.md 5.5)."""
        return self.observations().reshape(self.num_envs, -1)


def net_energy(food_collected, muscle_energy, gamma):
    """The energy balance of an episode (docs/protocol.md 8): gamma x food collected - muscle
    energy spent; Phi is a penalty, not energy. Numbers or arrays."""
    return gamma * food_collected - muscle_energy


#: Per-episode accumulators kept in ``ForagingTask.episode``.
EPISODE_STATS = ("return", "food_collected", "muscle_energy", "crawl_steps", "steps",
                 "obstacle_encounters", "encounters_overcome")


def _indices(indices: object, n: int) -> np.ndarray:
    if indices is None:
        return np.arange(n)
    idx = np.atleast_1d(np.asarray(indices))
    if idx.dtype == bool:
        if idx.shape != (n,):
            raise ValueError(f"a boolean index must have shape ({n},), got {idx.shape}")
        return np.flatnonzero(idx)
    if idx.size and (not np.issubdtype(idx.dtype, np.integer) or idx.min() < 0 or idx.max() >= n):
        raise ValueError(f"indices {idx.tolist()} are invalid: expected integers in [0, {n})")
    return idx.astype(np.int64)
