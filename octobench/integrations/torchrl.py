"""`OctobenchTorchRLEnv`: the batched core of a hierarchical id as a torchrl ``EnvBase``
(docs/libraries.md, "torchrl").

``octobench.make_torchrl(id, num_envs=B, device=...)`` builds it over
``octobench.make_batch(id, B)``: B episodes step in one call of the numba core, with no PettingZoo
env and no Python loop over episodes or arms. Needs torchrl (``pip install 'octobench[interop]'``);
a missing one raises ImportError naming the extra.

The tensordicts (``batch_size = [B]``, I arms, d the per-arm observation size), in the layout of
torchrl's ``PettingZooWrapper`` with ``return_state=True`` and VMAS's, one agent group
:data:`GROUP` of every arm:

| key | spec | |
|---|---|---|
| ``("arm", "observation")`` | Bounded float32 (B, I, d) | each arm's observation (1-arm ids: Unbounded) |
| ``("arm", "action")`` | Categorical(2) int64 (B, I) | 0 = reach all, 1 = crawl |
| ``("arm", "reward")`` | Unbounded float32 (B, I, 1) | each arm's reward (``reward="team"``: the team's) |
| ``("arm", "done" / "terminated" / "truncated")`` | bool (B, I, 1) | every arm of an episode alike |
| ``("arm", "info", "episode_<stat>")`` | int64 or float64 (B, I) | the running episode totals |
| ``"state"`` | Bounded float32 (B, I d) | ``state()``: the arms' observations, arm 0 first |
| ``"done"`` / ``"terminated"`` / ``"truncated"`` | bool (B, 1) | the episode's |

**Decision: integer actions** (``categorical_actions=True``, the default of torchrl's
``PettingZooWrapper`` and of VMAS, what BenchMARL's octobench tasks use); ``False`` gives their
one-hot alternative, ``OneHot(2)`` int64 (B, I, 2). An action of another shape, dtype or value
raises ValueError naming the key, what it got and what is allowed; nothing steps then.

**Reward.** ``reward="own"`` (the default) gives each arm its own share, as the PettingZoo env
does; ``reward="team"`` gives every arm the team's reward (the sum of the shares, paper eq.
``multi_arm_reward``), as ``RslRlVecEnv(..., reward="team")`` does for ``ppo-decentral``. An
arm trained on its own share pays for its crawls while the food they bring is shared, which
trains per-arm learners to idle (docs/experiments.md, "BenchMARL on octobench: which setting
makes the difference").

**Info.** ``("arm", "info")`` holds the ``episode_*`` running totals of the PettingZoo env's
infos (every declared stat that applies to the id, :data:`octobench.tasks.STATS`;
docs/environments.md "Info keys"): 0 at reset, the whole episode's on the step that ends it
(``("next", "arm", "info")`` of that step). Team totals repeat on every arm; ``episode_arm_return``
is each arm's own. Counts are int64, the rest float64: the env's own numbers, not rounded to
float32. The per-step infos (``collected``, ``contact``, ...) are not carried.

**Resets.** ``reset()`` starts every episode; with torchrl's ``"_reset"`` mask (root (B, 1) or
``("arm", "_reset")`` (B, I, 1)) only the masked episodes start anew, and the others keep their
state, untouched (``rollout(..., break_when_any_done=False)`` and the collectors do this). A
finished episode must be reset before it is stepped again (RuntimeError naming the rows).

**Seeds, the training convention** (docs/protocol.md, the PPO plumbing; ``baselines/ppo.py``
and the BenchMARL tasks seed their env rows alike). ``set_seed(s)`` (or ``seed=s``) makes
row k's next episode draw its food from env seed ``TRAIN_SEED_BASE * (s + 1) + k``, and every
later episode of the row continue that row's generator. The benchmark evaluates on episode
seeds ``EPISODE_SEED_BASE + k`` = 0, 1, ... (:mod:`octobench.bench.core.runner`), all below
:data:`TRAIN_SEED_BASE`, so no training episode is an evaluation episode; score a policy with
``octobench.evaluate``. ``s`` is an integer >= 0; ``set_seed(None)`` (and no seed) leaves the
rows' generators as they are, fresh entropy-seeded ones at first. torchrl's ``set_seed``
returns the next env's seed.

The 1-arm ids' arena is open: their observation and state bounds are infinite, the specs Unbounded.

**Device.** The core computes on CPU (NumPy); the tensordicts are moved to ``device`` (any torch
device with float64, for the info leaves; the specs live there) and actions are brought back to
CPU.
"""

from __future__ import annotations

import pickle
from typing import Any

import numpy as np

from octobench.envs import REGISTRY, make_batch, spec
from octobench.tasks import REWARDS, conditions, episode_stats

EXTRA = "pip install 'octobench[interop]'"

try:
    import torch
    from tensordict import TensorDict, TensorDictBase
    from torchrl.data import Bounded, Categorical, Composite, OneHot, Unbounded
    from torchrl.envs import EnvBase
except ImportError as exc:
    raise ImportError(f"octobench.integrations.torchrl needs torchrl: {EXTRA} "
                      f"(import failed: {exc})") from exc

#: The one agent group: every arm (``arm_0 ... arm_{I-1}``), as the BenchMARL tasks name it.
GROUP = "arm"
#: Training env seeds are ``TRAIN_SEED_BASE * (seed + 1) + row`` (``baselines/ppo.py``'s constant;
#: octobench never imports the baselines, a test checks that the two agree).
TRAIN_SEED_BASE = 1_000_003
#: ``make_torchrl`` overrides that belong to ``octobench.make`` only.
NOT_HERE = ("render_mode", "episode_dict")
_DONE_KEYS = ("done", "terminated", "truncated")
_CPU = torch.device("cpu")


def hierarchical_ids() -> list[str]:
    """The registered ids with reach all / crawl actions, the ones this env takes."""
    return [env_id for env_id, s in REGISTRY.items() if s.control == "hierarchical"]


def make_torchrl(env_id: str, num_envs: int = 1, *, device: Any = "cpu", seed: int | None = None,
                 categorical_actions: bool = True, reward: str = "own",
                 **overrides: Any) -> OctobenchTorchRLEnv:
    """A torchrl env of ``num_envs`` episodes of the hierarchical id ``env_id`` (module
    docstring); ``reward``: ``"own"`` or ``"team"`` (:data:`octobench.tasks.REWARDS`);
    ``overrides``: ForagingConfig fields and ``max_cycles``, as ``make_batch`` takes."""
    return OctobenchTorchRLEnv(env_id, num_envs, device=device, seed=seed,
                               categorical_actions=categorical_actions, reward=reward, **overrides)


class OctobenchTorchRLEnv(EnvBase):
    """``num_envs`` episodes of a hierarchical octobench id as one batched torchrl env (see the
    module docstring for the keys, the resets, the seeds and the device)."""

    def __init__(self, env_id: str, num_envs: int = 1, *, device: Any = "cpu",
                 seed: int | None = None, categorical_actions: bool = True, reward: str = "own",
                 **overrides: Any) -> None:
        env_spec = spec(env_id)  # KeyError naming the registered ids
        if env_spec.control != "hierarchical":
            raise ValueError(f"env_id = {env_id!r} is {env_spec.control}: the torchrl env takes the "
                             f"hierarchical ids (reach all / crawl), {hierarchical_ids()}")
        if isinstance(num_envs, (bool, np.bool_)) or not isinstance(num_envs, (int, np.integer)) \
                or num_envs < 1:
            raise ValueError(f"num_envs = {num_envs!r} is invalid: expected an integer >= 1")
        if not isinstance(categorical_actions, (bool, np.bool_)):
            raise TypeError(f"categorical_actions must be a bool, got {categorical_actions!r}")
        if reward not in REWARDS:
            raise ValueError(f"reward = {reward!r} is invalid: expected one of {list(REWARDS)}")
        named = sorted(k for k in overrides if k in NOT_HERE)
        if named:
            raise TypeError(f"make_torchrl({env_id!r}) got {named}: those belong to "
                            f"octobench.make(...); allowed overrides are ForagingConfig fields and "
                            f"max_cycles")
        device = torch.device(device)
        super().__init__(device=device, batch_size=torch.Size([int(num_envs)]))
        self.env_id = env_id
        self.batch = make_batch(env_id, int(num_envs), **overrides)
        self.num_envs, self.n_arms = int(num_envs), self.batch.n_arms
        self.categorical_actions = bool(categorical_actions)
        self.reward = reward
        config = self.batch.config
        #: (info key, episode stat, torch dtype) of the running totals, in the PettingZoo infos' order.
        met = conditions(config.n_obstacles, config.physics, self.batch.control)
        stats = sorted(episode_stats(met), key=lambda s: ("dynamic" in s.applies, bool(s.applies)))
        self._totals = tuple((s.info_key, s.name, torch.int64 if s.kind is int else torch.float64)
                             for s in stats) + (("episode_arm_return", "arm_return", torch.float64),)
        #: Per row, the seed of its next episode (None: continue the row's generator).
        self._next_seeds: list[int | None] = [None] * self.num_envs
        #: (B,) bool: the row's episode ended (or never started) and must be reset before a step.
        self._ended = np.ones(self.num_envs, dtype=bool)
        self._make_specs()
        if seed is not None:
            self.set_seed(seed)

    # ---- specs -------------------------------------------------------------------------------
    def _make_specs(self) -> None:
        b, n = self.num_envs, self.n_arms
        obs_space, state_space = self.batch.observation_space, self.batch.state_space
        d = obs_space.shape[0]
        per_arm = torch.Size([b, n])
        info = Composite({key: Unbounded(shape=per_arm, dtype=dtype, device=self.device)
                          for key, _, dtype in self._totals}, shape=per_arm, device=self.device)
        self.observation_spec = Composite({
            GROUP: Composite({"observation": _box(obs_space, (b, n, d), self.device), "info": info},
                             shape=per_arm, device=self.device),
            "state": _box(state_space, (b, n * d), self.device),
        }, shape=self.batch_size, device=self.device)
        action = (Categorical(n=2, shape=per_arm, dtype=torch.int64, device=self.device)
                  if self.categorical_actions else
                  OneHot(n=2, shape=(b, n, 2), dtype=torch.int64, device=self.device))
        self.action_spec = Composite({GROUP: Composite({"action": action}, shape=per_arm,
                                                       device=self.device)},
                                     shape=self.batch_size, device=self.device)
        self.reward_spec = Composite({GROUP: Composite(
            {"reward": Unbounded(shape=(b, n, 1), dtype=torch.float32, device=self.device)},
            shape=per_arm, device=self.device)}, shape=self.batch_size, device=self.device)

        def flags(shape: tuple[int, ...]) -> dict:
            return {k: Categorical(n=2, shape=shape, dtype=torch.bool, device=self.device)
                    for k in _DONE_KEYS}

        self.done_spec = Composite({**flags((b, 1)), GROUP: Composite(flags((b, n, 1)),
                                                                       shape=per_arm,
                                                                       device=self.device)},
                                   shape=self.batch_size, device=self.device)

    # ---- seeds -------------------------------------------------------------------------------
    def _set_seed(self, seed: int | None) -> None:
        """Row k's next episode draws from env seed ``TRAIN_SEED_BASE * (seed + 1) + k`` (module
        docstring); None leaves the generators as they are."""
        if seed is None:
            return
        if isinstance(seed, (bool, np.bool_)) or not isinstance(seed, (int, np.integer)) or seed < 0:
            raise ValueError(f"seed = {seed!r} is invalid: expected None or an integer >= 0 (row k "
                             f"then draws from env seed {TRAIN_SEED_BASE} * (seed + 1) + k)")
        base = TRAIN_SEED_BASE * (int(seed) + 1)
        self._next_seeds = [base + k for k in range(self.num_envs)]

    # ---- reset and step ----------------------------------------------------------------------
    def _reset(self, tensordict: TensorDictBase | None = None, **kwargs: Any) -> TensorDictBase:
        if kwargs:
            raise TypeError(f"reset() got unexpected arguments {sorted(kwargs)}; seed the env with "
                            f"set_seed(seed) and choose rows with the '_reset' mask")
        rows = self._rows_to_reset(tensordict)
        if rows.size:
            seeds = [self._next_seeds[r] for r in rows.tolist()]
            self.batch.reset(indices=rows, seeds=seeds)
            for r in rows.tolist():
                self._next_seeds[r] = None
            self._ended[rows] = False
        out = self._observation(self.batch.episode_stats())
        not_done = torch.zeros((self.num_envs, 1), dtype=torch.bool)
        arm_not_done = torch.zeros((self.num_envs, self.n_arms, 1), dtype=torch.bool)
        for key in _DONE_KEYS:
            out[key] = not_done
            out[GROUP][key] = arm_not_done
        return self._to_device(out)

    def _rows_to_reset(self, tensordict: TensorDictBase | None) -> np.ndarray:
        """The rows that the ``"_reset"`` masks (root (B, 1), group (B, I, 1)) select; all rows
        without a mask."""
        masks = [] if tensordict is None else [
            tensordict.get(key, None) for key in ("_reset", (GROUP, "_reset"))]
        masks = [m for m in masks if m is not None]
        if not masks:
            return np.arange(self.num_envs)
        selected = np.zeros(self.num_envs, dtype=bool)
        for mask in masks:
            selected |= mask.detach().cpu().reshape(self.num_envs, -1).any(dim=1).numpy()
        return np.flatnonzero(selected)

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        actions = self._actions(tensordict.get((GROUP, "action"), None))
        if self._ended.any():
            rows = np.flatnonzero(self._ended).tolist()
            raise RuntimeError(f"episode rows {_few(rows)} have ended (or were never reset): reset "
                               f"them first (reset() or a '_reset' mask; torchrl's rollout and "
                               f"collectors do it)")
        out = self.batch.step_checked(actions)
        done = out.terminated | out.truncated
        self._ended = done.copy()
        td = self._observation(out.episode)
        rewards = (np.repeat(out.team_reward[:, None], self.n_arms, axis=1)
                   if self.reward == "team" else out.rewards)
        td[GROUP]["reward"] = torch.tensor(rewards, dtype=torch.float32).unsqueeze(-1)
        n = self.n_arms
        for key, value in (("done", done), ("terminated", out.terminated),
                           ("truncated", out.truncated)):
            flag = torch.tensor(value, dtype=torch.bool).unsqueeze(-1)       # (B, 1)
            td[key] = flag
            td[GROUP][key] = flag.unsqueeze(1).expand(-1, n, -1).clone()       # (B, I, 1)
        return self._to_device(td)

    def _observation(self, episode: dict[str, np.ndarray]) -> TensorDict:
        """Observations, state and the episode totals of every row, on CPU."""
        b, n = self.num_envs, self.n_arms
        obs = torch.tensor(self.batch.observations())                       # (B, I, d) float32
        info = {}
        for key, stat, dtype in self._totals:
            value = torch.tensor(np.asarray(episode[stat]), dtype=torch.float64)
            value = value.to(dtype)
            info[key] = value if value.ndim == 2 else value.unsqueeze(1).expand(b, n).clone()
        group = TensorDict({"observation": obs, "info": TensorDict(info, batch_size=[b, n])},
                           batch_size=[b, n])
        # state() is the arms' observations concatenated, arm 0 first (ForagingTask.state)
        return TensorDict({GROUP: group, "state": obs.reshape(b, -1).clone()}, batch_size=[b],
                          device=_CPU)

    def _to_device(self, td: TensorDict) -> TensorDict:
        return td if self.device == _CPU else td.to(self.device)

    def _actions(self, action: torch.Tensor | None) -> np.ndarray:
        """(B, I) int64 of 0/1 from ``("arm", "action")``, or the error naming what is wrong."""
        b, n = self.num_envs, self.n_arms
        key = f"({GROUP!r}, 'action')"
        if action is None:
            raise KeyError(f"the tensordict has no {key} entry: expected the (num_envs, arms) = "
                           f"({b}, {n}) actions, 0 (reach all) or 1 (crawl)")
        a = torch.as_tensor(action).detach().cpu()
        if self.categorical_actions:
            expected, what = (b, n), "integers 0 (reach all) or 1 (crawl)"
        else:
            expected, what = (b, n, 2), "one-hot rows over (reach all, crawl)"
        if tuple(a.shape) != expected:
            raise ValueError(f"action {key} has shape {tuple(a.shape)}; expected {expected} "
                             f"(num_envs, arms{'' if self.categorical_actions else ', 2'}) {what}")
        if (a.dtype == torch.bool and self.categorical_actions) or a.is_floating_point() \
                or a.is_complex():
            raise ValueError(f"action {key} has dtype {a.dtype}; expected {what} "
                             f"(torch.int64, as the action spec)")
        values = a.numpy().astype(np.int64)
        if not self.categorical_actions:
            bad = np.argwhere(((values != 0) & (values != 1)).any(axis=-1) | (values.sum(-1) != 1))
            if bad.size:
                row, arm = bad[0]
                raise ValueError(f"action {key} of arm_{arm} (episode row {row}) is "
                                 f"{values[row, arm].tolist()}: expected one-hot, [1, 0] (reach "
                                 f"all) or [0, 1] (crawl)")
            return values.argmax(axis=-1)
        bad = np.argwhere((values != 0) & (values != 1))
        if bad.size:
            row, arm = bad[0]
            raise ValueError(f"action {key} of arm_{arm} (episode row {row}) is "
                             f"{int(values[row, arm])}: expected 0 (reach all) or 1 (crawl)")
        return values

    # ---- episodes in progress ----------------------------------------------------------------
    def save_episodes(self) -> bytes:
        """Every row's episode in progress (its simulation, generators, totals and next seed) as
        bytes: with :meth:`load_episodes`, what resuming an interrupted training needs
        (docs/protocol.md 7.3)."""
        return pickle.dumps((self.batch, self._next_seeds, self._ended))

    def load_episodes(self, blob: bytes) -> None:
        """Continue the episodes :meth:`save_episodes` saved, on an env of the same id, rows and
        overrides (ValueError otherwise, the env unchanged)."""
        batch, next_seeds, ended = pickle.loads(blob)
        if (batch.config, batch.num_envs) != (self.batch.config, self.batch.num_envs):
            other = "" if batch.config == self.batch.config else " of another config"
            raise ValueError(f"the saved episodes ({batch.num_envs} rows{other}) do not fit this "
                             f"env ({self.num_envs} rows of {self.env_id})")
        self.batch, self._next_seeds, self._ended = batch, next_seeds, ended

    def __repr__(self) -> str:
        return (f"{type(self).__name__}(env_id={self.env_id!r}, num_envs={self.num_envs}, "
                f"n_arms={self.n_arms}, device={self.device})")


def _box(space: Any, shape: tuple[int, ...], device: torch.device) -> Bounded | Unbounded:
    """The torchrl spec of a float32 Gymnasium Box, broadcast to ``shape`` (Unbounded if it has
    an infinite bound)."""
    low, high = np.broadcast_to(space.low, shape), np.broadcast_to(space.high, shape)
    if not (np.isfinite(low).all() and np.isfinite(high).all()):
        return Unbounded(shape=shape, dtype=torch.float32, device=device)
    return Bounded(low=torch.tensor(low), high=torch.tensor(high), shape=shape,
                   dtype=torch.float32, device=device)


def _few(rows: list[int]) -> str:
    return str(rows) if len(rows) <= 8 else f"{rows[:8]} and {len(rows) - 8} more"
