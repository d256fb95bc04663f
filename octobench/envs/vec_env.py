"""`RslRlVecEnv`: a batch of foraging episodes as an rsl-rl-lib ``VecEnv`` (API-NOTES "rsl-rl-lib").

Two row layouts (rsl-rl has no multi-agent notion):
- ``"joint"``: one row per episode. The ``policy`` group is the joint observation (every arm's
  observation, arm 0 first) and the action is the joint action, one column per arm; the reward
  is the team reward. For a centralised policy.
- ``"per_arm"``: one row per (episode, arm), row = episode * I + arm. The ``policy`` group is the
  arm's own observation, the action one column, the reward the arm's own reward (docs/protocol.md 5.4
  split); all rows of an episode share dones and time-outs. For a shared-parameter
  decentralised policy.
In both, the ``critic`` group is the global :meth:`state` of the row's episode, so a centralised
critic sees exactly what the actors see together (docs/protocol.md 5.5).

Discrete actions arrive as floats holding 0 or 1 (what a categorical distribution samples); any
other value raises. End-to-end actions are clipped to the action space (a Gaussian policy is
unbounded; clipping is this adapter's job); NaN or inf raises. Finished rows are reset inside
``step`` from their own generators (row k of an env seeded s starts from seed s + k);
``extras["time_outs"]`` (bool, one per row) marks truncations so PPO bootstraps them.

``extras["log"]`` is what rsl-rl-lib's logger averages and writes (keys with "/" as given): on a
step where episodes end, one float32 tensor per key with one value per finished episode (not
per row): ``Episode/food_collected_pct``, ``Episode/net_energy`` (gamma x food - muscle
energy, without Phi), and every declared episode stat that applies to the env
(:data:`octobench.tasks.STATS`, the :class:`~octobench.envs.parallel.OctopusParallelEnv`'s
``episode_*`` infos): ``Episode/team_return``, ``Episode/food_collected``,
``Episode/muscle_energy``, ``Episode/crawl_steps``, ``Episode/steps``, in obstacle envs
``Episode/obstacle_encounters``, ``Episode/encounters_overcome``, ``Episode/stuck_reaches`` and
``Episode/stuck_final_shape`` (distinct stuck reaches, :mod:`octobench.envs.core`), in dynamic
ones ``Episode/diverged_reaches``; ``{}`` on
other steps (rsl-rl skips it). There is no per-arm return: rsl-rl's own ``Training/mean_reward``
is already each row's return (the arm's own in ``per_arm`` rows, the team's in ``joint`` rows), as
``info["episode"]["r"]`` is for SB3. No nested ``extras["episode"]`` either: rsl-rl would read
it *instead of* ``extras["log"]``.

``episode_length_buf`` reports each row's step count; truncation follows the task's own counter,
so rsl-rl's ``init_at_random_ep_len`` has no effect. Row k of an adapter seeded s uses env seed
s + k, so adapters seeded s and s + 1 share B - 1 episodes: space run seeds apart (the PPO
baselines use multiples of a large prime).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import torch
from gymnasium import spaces
from rsl_rl.env import VecEnv
from tensordict import TensorDict

from octobench.envs.registry import make_batch
from octobench.tasks import REWARDS, conditions, episode_stats, net_energy

ROW_LAYOUTS = ("joint", "per_arm")


class RslRlVecEnv(VecEnv):
    """``num_envs`` episodes of ``env_id`` as rsl-rl rows (see the module docstring)."""

    def __init__(self, env_id: str, num_envs: int, rows: str = "joint", seed: int = 0,
                 device: str = "cpu", reward: str = "own", **overrides: object) -> None:
        if rows not in ROW_LAYOUTS:
            raise ValueError(f"rows = {rows!r} is invalid: expected one of {ROW_LAYOUTS}")
        if reward not in REWARDS:
            raise ValueError(f"reward = {reward!r} is invalid: expected one of {REWARDS}")
        self.batch = make_batch(env_id, num_envs, **overrides)
        self.env_id, self.rows, self.seed = env_id, rows, seed
        self.n_episodes, self.n_arms = num_envs, self.batch.n_arms
        self.per_arm = rows == "per_arm"
        self.team_rows = self.per_arm and reward == "team"
        self.num_envs = num_envs * self.n_arms if self.per_arm else num_envs
        self.discrete = isinstance(self.batch.action_space, spaces.Discrete)
        self.action_width = 1 if self.discrete else self.batch.action_space.shape[0]
        self.num_actions = self.action_width * (1 if self.per_arm else self.n_arms)
        self.max_episode_length = self.batch.config.max_steps
        self.device = device
        self.episode_length_buf = torch.zeros(self.num_envs, dtype=torch.long, device=device)
        self.cfg = {"env_id": env_id, "rows": rows, "seed": seed, "reward": reward,
                    "config": dataclasses.asdict(self.batch.config)}
        #: The episode stats of ``extras["log"]``: those that apply to the env (octobench.tasks.STATS).
        self._logged = episode_stats(conditions(self.batch.config.n_obstacles,
                                                self.batch.config.physics, self.batch.control))
        self.batch.reset(seeds=[seed + k for k in range(num_envs)])

    # ---- observations ------------------------------------------------------------------------
    def _rows(self, per_episode: np.ndarray) -> np.ndarray:
        """(B, ...) episode values -> one per row."""
        return np.repeat(per_episode, self.n_arms, axis=0) if self.per_arm else per_episode

    def get_observations(self) -> TensorDict:
        obs = self.batch.observations()                    # (B, I, d)
        state = self.batch.state()                         # (B, I d)
        policy = obs.reshape(-1, obs.shape[-1]) if self.per_arm else obs.reshape(len(obs), -1)
        return TensorDict({"policy": torch.from_numpy(policy).to(self.device),
                           "critic": torch.from_numpy(self._rows(state)).to(self.device)},
                          batch_size=[self.num_envs], device=self.device)

    # ---- step --------------------------------------------------------------------------------
    def _actions(self, actions: torch.Tensor) -> np.ndarray:
        a = actions.detach().cpu().numpy().astype(np.float64)
        if a.shape != (self.num_envs, self.num_actions):
            raise ValueError(f"actions have shape {a.shape}; expected ({self.num_envs}, "
                             f"{self.num_actions})")
        a = a.reshape(self.n_episodes, self.n_arms, self.action_width)
        if self.discrete:
            if not np.all((a == 0) | (a == 1)):
                bad = a[(a != 0) & (a != 1)][0]
                raise ValueError(f"discrete actions must be 0 (reach all) or 1 (crawl), got {bad!r}")
            return a[..., 0].astype(np.int64)
        if not np.all(np.isfinite(a)):
            raise ValueError("end-to-end actions must be finite (the policy produced NaN or inf)")
        space = self.batch.action_space
        return np.clip(a, space.low, space.high)

    def step(self, actions: torch.Tensor) -> tuple[TensorDict, torch.Tensor, torch.Tensor, dict]:
        out = self.batch.step(self._actions(actions))
        done = out.terminated | out.truncated
        if self.team_rows:
            rewards = self._rows(out.team_reward)
        else:
            rewards = out.rewards.reshape(-1) if self.per_arm else out.team_reward
        log = self._finished_metrics(out.episode, done)
        finished = np.flatnonzero(done)
        if finished.size:
            self.batch.reset(indices=finished)
        self.episode_length_buf += 1
        dones = torch.from_numpy(self._rows(done)).to(self.device)
        self.episode_length_buf[dones] = 0
        extras = {"time_outs": torch.from_numpy(self._rows(out.truncated)).to(self.device),
                  "log": log}
        return (self.get_observations(), torch.from_numpy(rewards.astype(np.float32)).to(self.device),
                dones.long(), extras)

    def _finished_metrics(self, episode: dict[str, np.ndarray], done: np.ndarray
                          ) -> dict[str, torch.Tensor]:
        if not done.any():
            return {}
        ep = {k: v[done] for k, v in episode.items()}
        cfg = self.batch.config
        values = {
            "Episode/food_collected_pct": 100.0 * ep["food_collected"] / cfg.n_food,
            "Episode/net_energy": net_energy(ep["food_collected"], ep["muscle_energy"], cfg.gamma),
        }
        values.update((s.log_key, ep[s.name]) for s in self._logged)
        return {k: torch.as_tensor(v, dtype=torch.float32) for k, v in values.items()}
