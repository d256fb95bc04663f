"""BenchMARL's task classes for the hierarchical octobench ids, and the wall-clock budget callback
(imports BenchMARL and torchrl).

Import it through :mod:`octobench.integrations.benchmarl`, which checks that the extra is installed
and names it when it is not (``pip install 'octobench[benchmarl]'``).

- :class:`OctobenchTaskClass` is BenchMARL's ``TaskClass`` for any registered hierarchical id:
  its ``name`` is the id's enum name (``FORAGE_2ARM_V1``), its ``config`` the id and the
  ``octobench.make`` overrides. **Its env is vectorised, as VMAS's are**: ``get_env_fun(num_envs,
  ...)`` returns one :class:`~octobench.integrations.torchrl.OctobenchTorchRLEnv` of ``num_envs``
  episodes (``octobench.make_torchrl``, the batched core stepping every episode in one call;
  docs/libraries.md, "torchrl"), with ``batch_size = [num_envs]``, so BenchMARL's experiment
  steps it as it is and wraps no ``SerialEnv`` of copies around it (it does that only for an
  env whose ``batch_size`` is empty). One group ``"arm"`` of all arms, categorical actions, each
  arm's own reward (they sum to the team's; the config's ``"reward": "team"`` gives every arm the
  team's, :data:`octobench.tasks.REWARDS`) and ``state``, so MAPPO's and QMIX's centralised
  parts read the global state; the specs BenchMARL reads are the env's unbatched ones.
- :func:`task_enum` builds BenchMARL's ``Task`` enum of the hierarchical ids registered when it is
  called (an id registered later is in the next call's enum; :func:`make_task` takes any id).
- Seeds, as before the env was vectorised (when copy ``k`` of the PettingZoo env was seeded so):
  row ``k`` of an env built with seed ``s`` draws its first episode from env seed
  ``TRAIN_SEED_BASE * (s + 1) + k`` (:data:`octobench.integrations.torchrl.TRAIN_SEED_BASE` =
  1,000,003), so the rows draw different episodes and no training episode is an evaluation
  episode (seeds 0-99), as the PPO baselines do; a later episode of a row continues that row's
  generator. Each call of the env function builds an env with the same seeds.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from enum import Enum
from typing import Any

import torch
from benchmarl.environments.common import Task, TaskClass
from benchmarl.experiment import Callback
from tensordict import TensorDictBase
from torchrl.data import Composite
from torchrl.envs import EnvBase

import octobench
import octobench.envs
from octobench.integrations.torchrl import GROUP, NOT_HERE, OctobenchTorchRLEnv, make_torchrl
from octobench.tasks import REWARDS


def enum_name(env_id: str) -> str:
    """``octobench/forage-2arm-v1`` -> ``FORAGE_2ARM_V1`` (the Task member and TaskClass name)."""
    return octobench.envs.spec(env_id).id.split("/", 1)[-1].replace("-", "_").upper()


def hierarchical_ids() -> list[str]:
    """The registered ids BenchMARL's discrete algorithms can act in (reach all / crawl)."""
    return [env_id for env_id, s in octobench.envs.REGISTRY.items() if s.control == "hierarchical"]


def check_hierarchical(env_id: str) -> None:
    """KeyError naming the registered ids for an unknown id, ValueError for an end-to-end one."""
    if octobench.envs.spec(env_id).control != "hierarchical":
        raise ValueError(f"{env_id} is not a hierarchical id (Discrete(2) actions); BenchMARL's "
                         f"octobench tasks are {hierarchical_ids()}")


def _only(spec: Composite, keep: str) -> Composite:
    """The group entries of ``spec`` named ``keep`` (``observation`` or ``info``), state dropped."""
    groups = [key for key in spec.keys() if key != "state"]
    return Composite({g: Composite({keep: spec[g, keep].clone()}, shape=spec[g].shape)
                      for g in groups if keep in spec[g].keys()})


class OctobenchTaskClass(TaskClass):
    """BenchMARL's ``TaskClass`` of one hierarchical octobench id (module docstring).

    ``config``: ``{"env_id": id, "overrides": {ForagingConfig field or max_cycles: value},
    "reward": "own" or "team"}`` (``reward`` optional, default ``"own"``).
    """

    def __init__(self, name: str, config: dict[str, Any] | None) -> None:
        config = dict(config or {})
        if "env_id" not in config:
            raise ValueError(f"OctobenchTaskClass {name!r}: config {config!r} lacks 'env_id'")
        check_hierarchical(config["env_id"])
        config["overrides"] = dict(config.get("overrides") or {})
        config["reward"] = config.get("reward", "own")
        if config["reward"] not in REWARDS:
            raise ValueError(f"OctobenchTaskClass {name!r}: reward = {config['reward']!r} is "
                             f"invalid: expected one of {list(REWARDS)}")
        named = sorted(k for k in config["overrides"] if k in NOT_HERE)
        if named:
            raise ValueError(f"OctobenchTaskClass {name!r}: overrides {named} belong to "
                             f"octobench.make(...), not to the batched torchrl env; allowed are "
                             f"ForagingConfig fields and max_cycles")
        super().__init__(name, config)
        self._foraging: Any = None

    @property
    def env_id(self) -> str:
        return self.config["env_id"]

    @property
    def foraging(self) -> Any:
        """The env's ``ForagingConfig`` (overrides applied)."""
        if self._foraging is None:
            self._foraging = octobench.make_batch(self.env_id, 1, **self.config["overrides"]).config
        return self._foraging

    def get_env_fun(self, num_envs: int, continuous_actions: bool, seed: int | None,
                    device: Any) -> Callable[[], OctobenchTorchRLEnv]:
        """A function building one env of ``num_envs`` episodes (module docstring: its rows'
        seeds)."""
        if continuous_actions:
            raise ValueError(f"{self.env_id} has Discrete(2) actions; continuous ones are not offered")
        env_id, overrides, reward = self.env_id, dict(self.config["overrides"]), self.config["reward"]

        def make_env() -> OctobenchTorchRLEnv:
            return make_torchrl(env_id, num_envs, device=device, seed=seed, reward=reward,
                                **overrides)

        return make_env

    def supports_continuous_actions(self) -> bool:
        return False

    def supports_discrete_actions(self) -> bool:
        return True

    def max_steps(self, env: EnvBase) -> int:
        return int(self.foraging.max_steps)

    def has_render(self, env: EnvBase) -> bool:
        return False

    def group_map(self, env: EnvBase) -> dict[str, list[str]]:
        return {GROUP: [f"arm_{i}" for i in range(self.foraging.n_arms)]}

    def observation_spec(self, env: EnvBase) -> Composite:
        return _only(env.full_observation_spec_unbatched, "observation")

    def info_spec(self, env: EnvBase) -> Composite | None:
        return _only(env.full_observation_spec_unbatched, "info")

    def state_spec(self, env: EnvBase) -> Composite | None:
        return Composite({"state": env.full_observation_spec_unbatched["state"].clone()})

    def action_spec(self, env: EnvBase) -> Composite:
        return env.full_action_spec_unbatched

    def action_mask_spec(self, env: EnvBase) -> Composite | None:
        return None  # every action is always allowed

    @staticmethod
    def env_name() -> str:
        return "octobench"

    def log_info(self, batch: TensorDictBase) -> dict[str, float]:
        """The team's episode statistics of the episodes that ended in ``batch`` (logged by
        BenchMARL each iteration under ``collection/octobench/``; nothing when none ended)."""
        done = batch.get(("next", "done")).squeeze(-1)
        if not done.any():
            return {}
        info = batch.get(("next", GROUP, "info"))
        config = self.foraging
        food = info.get("episode_food_collected")[done][:, 0].to(torch.float64)
        energy = info.get("episode_muscle_energy")[done][:, 0].to(torch.float64)
        team_return = info.get("episode_return")[done][:, 0].to(torch.float64)
        return {"collection/octobench/episodes": float(done.sum()),
                "collection/octobench/food_collected_pct": float((100 * food / config.n_food).mean()),
                "collection/octobench/net_energy": float((config.gamma * food - energy).mean()),
                "collection/octobench/team_return": float(team_return.mean())}


class _OctobenchTaskBase(Task):
    """BenchMARL's ``Task`` enum of octobench ids (members: :func:`task_enum`)."""

    @staticmethod
    def associated_class() -> type[TaskClass]:
        return OctobenchTaskClass

    def get_from_yaml(self, path: str | None = None) -> TaskClass:
        """The member's task with the id's defaults (octobench keeps no YAML in BenchMARL's tree)."""
        return self.get_task(config={"env_id": self.env_id, "overrides": {}})

    @property
    def env_id(self) -> str:
        return {enum_name(i): i for i in hierarchical_ids()}[self.name]


def task_enum() -> type[Enum]:
    """BenchMARL's ``Task`` enum (``OctobenchTask.FORAGE_2ARM_V0``, ...) of the hierarchical ids
    registered now; ``member.get_task()`` is that id's :class:`OctobenchTaskClass`."""
    return _OctobenchTaskBase("OctobenchTask", [(enum_name(i), None) for i in hierarchical_ids()],
                              module=__name__)


def make_task(env_id: str, reward: str = "own", **overrides: Any) -> OctobenchTaskClass:
    """The task of any registered hierarchical id, with the arms' ``reward`` (own share or the
    team's) and ``octobench.make`` overrides."""
    check_hierarchical(env_id)
    return OctobenchTaskClass(enum_name(env_id), {"env_id": env_id, "overrides": overrides,
                                                  "reward": reward})


class BudgetReached(BaseException):
    """Ends BenchMARL's training loop at the wall-clock budget (a BaseException: BenchMARL's
    ``run`` turns an Exception into "Experiment failed"; the caller closes the experiment)."""


class BudgetCallback(Callback):
    """Records each iteration (``step``, ``env_steps``, ``wall_s`` since ``start``, a
    ``time.perf_counter()`` reading, and ``iteration_s``) and raises :class:`BudgetReached` after
    the iteration whose successor, at its pace, would end more than ``max_minutes`` after
    ``start`` (None: no budget), unless the env-step budget ends the run there anyway."""

    def __init__(self, start: float, max_minutes: float | None, rows: Sequence[dict] = ()) -> None:
        """``rows``: those of the iterations before a resumed run's restart (then the next
        ``iteration_s`` counts from now)."""
        super().__init__()
        self.start, self.max_minutes = start, max_minutes
        self.rows: list[dict] = list(rows)
        self._last = time.perf_counter() if rows else start

    def __getstate__(self) -> dict:
        """BenchMARL pickles its callbacks with the config: the budget, not the experiment."""
        return {"start": self.start, "max_minutes": self.max_minutes, "rows": self.rows,
                "_last": self._last, "experiment": None}

    def on_train_end(self, training_td: TensorDictBase, group: str) -> None:
        now = time.perf_counter()
        experiment = self.experiment
        self.rows.append({"step": experiment.n_iters_performed, "env_steps": experiment.total_frames,
                          "wall_s": now - self.start, "iteration_s": now - self._last})
        pace, self._last = now - self._last, now
        budget_left = experiment.total_frames < experiment.config.get_max_n_frames(experiment.on_policy)
        if self.max_minutes is not None and budget_left and now - self.start + pace > 60 * self.max_minutes:
            raise BudgetReached


class SnapshotCallback(Callback):
    """Calls ``save(experiment, asked env steps)`` after the training of each iteration that
    :func:`octobench.bench.baselines.snapshot_iterations` names (``wanted``: {iterations done:
    asked env steps}; ``per_iteration`` env steps each): the policy the next collection acts
    with."""

    def __init__(self, wanted: dict[int, int], per_iteration: int,
                 save: Callable[[Any, int], None]) -> None:
        super().__init__()
        self.wanted, self.per_iteration, self.save = dict(wanted), per_iteration, save

    def __getstate__(self) -> dict:
        """BenchMARL pickles its callbacks with the config: what is asked, not the saver."""
        return {"wanted": self.wanted, "per_iteration": self.per_iteration, "experiment": None}

    def on_train_end(self, training_td: TensorDictBase, group: str) -> None:
        done = self.experiment.total_frames // self.per_iteration
        if done in self.wanted:
            self.save(self.experiment, self.wanted.pop(done))
