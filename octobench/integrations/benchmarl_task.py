"""BenchMARL's task classes for the hierarchical octobench ids, and the wall-clock budget callback
(imports BenchMARL and torchrl).

Import it through :mod:`octobench.integrations.benchmarl`, which checks that the extra is installed
and names it when it is not (``pip install 'octobench[benchmarl]'``).

- :class:`OctobenchTaskClass` is BenchMARL's ``TaskClass`` for any registered hierarchical id:
  its ``name`` is the id's enum name (``FORAGE_2ARM_V0``), its ``config`` the id and the
  ``octobench.make`` overrides. Every env is torchrl's ``PettingZooWrapper`` over
  ``octobench.make(id, episode_dict=False)`` with categorical actions and ``state()``, one group
  ``"arm"`` of all arms, so MAPPO's and QMIX's centralised parts read the global state.
- :func:`task_enum` builds BenchMARL's ``Task`` enum of the hierarchical ids registered when it is
  called (an id registered later is in the next call's enum; :func:`make_task` takes any id).
- Seeds: copy ``k`` of an env function (BenchMARL runs ``n_envs_per_worker`` copies in a torchrl
  ``SerialEnv``) is seeded ``TRAIN_SEED_BASE * (seed + 1) + k``, so the copies draw different
  episodes and no training episode is an evaluation episode (seeds 0-99), as the PPO baselines
  do; a later reset continues each env's own generator.
"""

from __future__ import annotations

import itertools
import time
from collections.abc import Callable
from enum import Enum
from typing import Any

import torch
from benchmarl.environments.common import Task, TaskClass
from benchmarl.experiment import Callback
from tensordict import TensorDictBase
from torchrl.data import Composite
from torchrl.envs import EnvBase, PettingZooWrapper

import octobench
import octobench.envs

#: The one agent group: every arm (``arm_0 ... arm_{I-1}``).
GROUP = "arm"
#: Training env seeds are ``TRAIN_SEED_BASE * (seed + 1) + copy`` (as baselines/ppo.py draws them).
TRAIN_SEED_BASE = 1_000_003


def enum_name(env_id: str) -> str:
    """``octobench/forage-2arm-v0`` -> ``FORAGE_2ARM_V0`` (the Task member and TaskClass name)."""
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

    ``config``: ``{"env_id": id, "overrides": {ForagingConfig field or max_cycles: value}}``.
    """

    def __init__(self, name: str, config: dict[str, Any] | None) -> None:
        config = dict(config or {})
        if "env_id" not in config:
            raise ValueError(f"OctobenchTaskClass {name!r}: config {config!r} lacks 'env_id'")
        check_hierarchical(config["env_id"])
        config["overrides"] = dict(config.get("overrides") or {})
        if "episode_dict" in config["overrides"]:
            raise ValueError("episode_dict is fixed to False for torchrl (docs/environments.md, 'Info keys')")
        super().__init__(name, config)
        self._foraging: Any = None

    @property
    def env_id(self) -> str:
        return self.config["env_id"]

    def make_base(self) -> octobench.envs.OctopusParallelEnv:
        """The PettingZoo env every torchrl env wraps."""
        return octobench.make(self.env_id, episode_dict=False, **self.config["overrides"])

    @property
    def foraging(self) -> Any:
        """The env's ``ForagingConfig`` (overrides applied)."""
        if self._foraging is None:
            self._foraging = self.make_base().config
        return self._foraging

    def get_env_fun(self, num_envs: int, continuous_actions: bool, seed: int | None,
                    device: Any) -> Callable[[], EnvBase]:
        if continuous_actions:
            raise ValueError(f"{self.env_id} has Discrete(2) actions; continuous ones are not offered")
        copies = itertools.count()

        def make_env() -> EnvBase:
            base = self.make_base()
            copy_seed = None if seed is None else TRAIN_SEED_BASE * (seed + 1) + next(copies)
            return PettingZooWrapper(base, return_state=True, categorical_actions=True,
                                     group_map={GROUP: list(base.possible_agents)},
                                     seed=copy_seed, device=device)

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
        return env.group_map

    def observation_spec(self, env: EnvBase) -> Composite:
        return _only(env.observation_spec, "observation")

    def info_spec(self, env: EnvBase) -> Composite | None:
        return _only(env.observation_spec, "info")

    def state_spec(self, env: EnvBase) -> Composite | None:
        return Composite({"state": env.observation_spec["state"].clone()})

    def action_spec(self, env: EnvBase) -> Composite:
        return env.full_action_spec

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


def make_task(env_id: str, **overrides: Any) -> OctobenchTaskClass:
    """The task of any registered hierarchical id, with ``octobench.make`` overrides."""
    check_hierarchical(env_id)
    return OctobenchTaskClass(enum_name(env_id), {"env_id": env_id, "overrides": overrides})


class BudgetReached(BaseException):
    """Ends BenchMARL's training loop at the wall-clock budget (a BaseException: BenchMARL's
    ``run`` turns an Exception into "Experiment failed"; the caller closes the experiment)."""


class BudgetCallback(Callback):
    """Records each iteration (``step``, ``env_steps``, ``wall_s`` since ``start``, a
    ``time.perf_counter()`` reading, and ``iteration_s``) and raises :class:`BudgetReached` after
    the iteration whose successor, at its pace, would end more than ``max_minutes`` after
    ``start`` (None: no budget), unless the env-step budget ends the run there anyway."""

    def __init__(self, start: float, max_minutes: float | None) -> None:
        super().__init__()
        self.start, self.max_minutes = start, max_minutes
        self.rows: list[dict] = []
        self._last = start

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
