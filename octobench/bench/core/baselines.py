"""The baseline protocol and registry (README "Put your algorithm on the board").

**A policy** is any object with ``act``. The protocol's form, which every registered baseline
implements, is batched over episodes and arms::

    act(observations: np.ndarray) -> np.ndarray
        observations: (B, I, obs) float32, B episodes, I arms (each arm's own observation)
        hierarchical ids: (B, I) integers, 0 = reach all, 1 = crawl
        end-to-end id:    (B, I, 34) floats in the arm's action space (33 activation
                          coefficients + a crawl score, crawl when > 0)

Outside policies may instead take PettingZoo's per-agent dict, ``act({agent: obs}) ->
{agent: action}`` (:mod:`octobench.bench.core.outside` tells the two apart and adapts it).

**A baseline** is a :class:`BaselineSpec`: a name, a capability predicate over
:class:`~octobench.envs.EnvInfo` (which env ids it can act in), a builder ``(info, checkpoint,
seed) -> policy``, and for a trained baseline the root of its checkpoints (one per training seed,
laid out as :meth:`BaselineSpec.checkpoint_path` says) and optionally ``train`` (what
``octobench train --policy NAME --env ID`` runs).

**The registry** is filled on first consultation from the entry point group
``octobench.baselines`` (:data:`ENTRY_POINT_GROUP`): each entry point names a callable without
arguments that returns that plugin's specs (octobench's own: ``baselines =
"baselines.registry:baseline_specs"`` in pyproject.toml). Plugins load in the order of their entry
point names; a name registered twice raises naming both origins; a plugin that fails to load
raises :class:`PluginError` naming it. bench never imports a baseline by name.
"""

from __future__ import annotations

import importlib.metadata
import re
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np

import octobench.envs

if TYPE_CHECKING:
    import pandas as pd

    from octobench.envs import EnvInfo

ENTRY_POINT_GROUP = "octobench.baselines"
#: A registered name: letters, digits, ".", "_" and "-" (a ":" marks an outside policy's import path).
NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9._-]*")


class Policy(Protocol):
    def act(self, observations: np.ndarray) -> np.ndarray:
        """(B, I, obs) -> (B, I) actions (end-to-end: (B, I, 34))."""


@dataclass(frozen=True, slots=True, kw_only=True)
class TrainResult:
    """What a baseline's ``train`` returns; ``octobench train`` writes ``train.json`` from it and,
    with ``--ship``, copies the checkpoint beside it into the baseline's checkpoints."""

    checkpoint: Path
    """The trained checkpoint file (inside ``out_dir``)."""
    iterations: int
    """The training budget used (recorded in the command that rebuilds the checkpoint)."""
    env_steps: int
    wall_s: float
    stats: dict
    """Training statistics, the first entries of ``train.json``."""
    config: dict
    """The full training config, JSON-able."""
    curves: pd.DataFrame | None = None
    """Learning curves (columns step, metric, value), or None."""
    snapshots: tuple[tuple[int, int, Path], ...] = ()
    """The policies saved on the way (``snapshot_at``): (asked env steps, the env steps trained
    when saved, the file inside ``out_dir``)."""


#: The campaign of equal budgets (docs/protocol.md 7.3): every trained baseline on these ids,
#: with the settings the equal tuning protocol chose (7.2), snapshots at 0.25 M and 0.5 M env
#: steps (``octobench sweep --snapshots 250000 500000``).
EQUAL_BUDGET_IDS = ("octobench/forage-2arm-v1", "octobench/forage-4arm-v1", "octobench/forage-8arm-v1")


def snapshot_iterations(snapshot_at: Sequence[int], per_iteration: int,
                        iterations: int) -> dict[int, int]:
    """{iterations done: asked env steps}: a policy is saved after the first iteration that
    reaches each asked number of env steps (``per_iteration`` a training iteration's env steps),
    so budgets compare at equal or slightly more samples (docs/protocol.md 7.3).
    ValueError for a number that is not an integer >= 1 or that the ``iterations`` would not
    reach before their end (the final checkpoint is the policy at the whole budget)."""
    out = {}
    for steps in snapshot_at:
        if isinstance(steps, bool) or not isinstance(steps, int) or steps < 1:
            raise ValueError(f"snapshot_at = {steps!r} is invalid: expected env steps >= 1")
        done = -(-steps // per_iteration)
        if done >= iterations:
            raise ValueError(f"snapshot_at = {steps} is invalid: the training's {iterations} "
                             f"iterations of {per_iteration} env steps end at "
                             f"{iterations * per_iteration}; snapshots come before the end")
        out[done] = steps
    return out


class Trainer(Protocol):
    def __call__(self, *, env_id: str, seed: int, iterations: int | None, out_dir: Path,
                 progress: bool, overrides: Mapping[str, Any] | None = None,
                 snapshot_at: Sequence[int] = ()) -> TrainResult:
        """Train on ``env_id`` from ``seed`` for ``iterations`` (None: the baseline's default
        budget) into ``out_dir``. ``overrides``: training settings by name (``octobench train
        --set``, ``octobench sweep --set``); ``snapshot_at``: env steps after which the policy is
        also saved (:func:`snapshot_iterations`; ``octobench sweep --snapshots``). Each is passed
        only when not empty, so a trainer without settings or snapshots may omit the argument,
        and one with settings raises ValueError naming an unknown one."""


@dataclass(frozen=True, slots=True, kw_only=True)
class BaselineSpec:
    name: str
    description: str
    supports: Callable[[EnvInfo], bool]
    """Capability predicate: whether it can act in the env described by an EnvInfo."""
    build: Callable[[EnvInfo, Path | None, int], Policy]
    """(env info, checkpoint or None, seed of the policy's own generator) -> a policy."""
    checkpoints: Path | None = None
    """A trained baseline's checkpoint root (None: untrained, evaluated once with train seed -1)."""
    train: Trainer | None = None
    """What ``octobench train`` runs (needs ``checkpoints``, where ``--ship`` puts the result)."""
    trains_on: Callable[[EnvInfo], bool] | None = None
    """The ids ``train`` accepts, where that differs from ``supports`` (None: ``supports``):
    the BenchMARL baselines train on any hierarchical id but act only where checkpoints are
    shipped."""
    trained_on: Mapping[str, str] | None = None
    """Evaluation id -> the id whose checkpoints are evaluated there, for a baseline trained
    somewhere other than the id's ``EnvSpec.policies_from`` (the obstacle-trained PPO track);
    None, or an id it does not name: ``policies_from``."""

    def __post_init__(self) -> None:
        if not (isinstance(self.name, str) and self.name):
            raise ValueError(f"BaselineSpec.name = {self.name!r} is invalid: expected a non-empty str")
        for field in ("supports", "build"):
            if not callable(getattr(self, field)):
                raise ValueError(f"BaselineSpec.{field} of {self.name!r} = {getattr(self, field)!r} "
                                 f"is invalid: expected a callable")
        if self.train is not None and not callable(self.train):
            raise ValueError(f"BaselineSpec.train of {self.name!r} = {self.train!r} is invalid: "
                             f"expected None or a callable")
        if self.train is not None and self.checkpoints is None:
            raise ValueError(f"BaselineSpec {self.name!r} has train but no checkpoints: the root "
                             f"`octobench train --ship` writes to and evaluation reads from")

    def can_train_on(self, info: EnvInfo) -> bool:
        """Whether ``train`` accepts the env ``info`` describes (:attr:`trains_on`)."""
        return self.train is not None and (self.trains_on or self.supports)(info)

    @property
    def trains(self) -> bool:
        """Evaluated from checkpoints, one unit per training seed."""
        return self.checkpoints is not None

    def checkpoint_env(self, env_id: str) -> str:
        """The id whose checkpoints are evaluated on ``env_id`` (:attr:`trained_on`)."""
        return (self.trained_on or {}).get(env_id) or octobench.envs.spec(env_id).checkpoint_env

    def checkpoint_dir(self, env_id: str) -> Path:
        """``<checkpoints>/<name>/<env id without "octobench/">``."""
        if self.checkpoints is None:
            raise ValueError(f"baseline {self.name!r} is not trained; it has no checkpoints")
        return Path(self.checkpoints) / self.name / env_name(env_id)

    def checkpoint_path(self, env_id: str, seed: int) -> Path:
        """``seed_<s>.pt`` in :meth:`checkpoint_dir`, beside ``seed_<s>.json`` (training stats and
        the command that rebuilds it) and ``seed_<s>.curves.csv`` (learning curves)."""
        return self.checkpoint_dir(env_id) / f"seed_{seed}.pt"

    def shipped_seeds(self, env_id: str) -> list[int]:
        """Training seeds with a checkpoint for ``env_id``, sorted."""
        directory = self.checkpoint_dir(env_id)
        if not directory.is_dir():
            return []
        found = (re.fullmatch(r"seed_(\d+)\.pt", p.name) for p in directory.iterdir())
        return sorted(int(m.group(1)) for m in found if m)


def env_name(env_id: str) -> str:
    return env_id.split("/", 1)[-1]


def train_command(policy: str, env_id: str, seed: int, iterations: int,
                  overrides: Mapping[str, Any] | None = None) -> str:
    """The CLI command that rebuilds a shipped checkpoint (``overrides``: its ``--set`` values)."""
    import json

    settings = "".join(f" --set {name}={json.dumps(value, separators=(',', ':'))}"
                       for name, value in (overrides or {}).items())
    return (f"octobench train --policy {policy} --env {env_id} --train-seed {seed} "
            f"--iterations {iterations}{settings} --ship")


class PluginError(RuntimeError):
    """A baseline plugin (an ``octobench.baselines`` entry point) failed to load; the message
    names it."""


def installed_entry_points(group: str = ENTRY_POINT_GROUP) -> list[importlib.metadata.EntryPoint]:
    """The entry points of ``group`` of every installed distribution, each (distribution, name,
    value) once. Not ``importlib.metadata.entry_points(group=...)`` alone: that reads only the
    first metadata it finds per distribution name, so a stale ``octobench.egg-info`` in a
    checkout on ``sys.path`` (the working directory, pytest's rootdir) would hide the installed
    distribution's entry points."""
    seen, found = set(), []
    for dist in importlib.metadata.distributions():
        for entry_point in dist.entry_points.select(group=group):
            key = (dist.metadata["Name"], entry_point.name, entry_point.value)
            if key not in seen:
                seen.add(key)
                found.append(entry_point)
    return found


class BaselineRegistry:
    """Baselines by name, filled from the ``octobench.baselines`` entry points when first
    consulted. ``entry_points`` replaces the installed ones (tests)."""

    def __init__(self, entry_points: Callable[[], Iterable[importlib.metadata.EntryPoint]] | None = None
                 ) -> None:
        self._entry_points = entry_points or installed_entry_points
        self._specs: dict[str, BaselineSpec] = {}
        self._origins: dict[str, str] = {}
        self._discovered = False

    def _discover(self) -> None:
        if self._discovered:
            return
        self._discovered = True  # before loading: a plugin that consults the registry must not recurse
        specs, origins = dict(self._specs), dict(self._origins)
        try:
            for entry_point in sorted(self._entry_points(), key=lambda ep: (ep.name, ep.value)):
                origin = f"plugin {entry_point.name!r} ({entry_point.value}, entry point group " \
                         f"{ENTRY_POINT_GROUP!r})"
                try:
                    provided = list(entry_point.load()())
                except Exception as exc:
                    raise PluginError(f"baseline {origin} failed to load: {type(exc).__name__}: "
                                      f"{exc}") from exc
                for spec in provided:
                    if not isinstance(spec, BaselineSpec):
                        raise PluginError(f"baseline {origin} returned {spec!r}; expected "
                                          f"BaselineSpec objects")
                    self._add(spec, origin)
        except Exception:
            self._specs, self._origins, self._discovered = specs, origins, False
            raise

    def _add(self, spec: BaselineSpec, origin: str) -> None:
        if not NAME.fullmatch(spec.name):
            raise ValueError(f"baseline name {spec.name!r} from {origin} is invalid: expected "
                             f"letters, digits, '.', '_' and '-' (a ':' marks an outside "
                             f"policy's import path module:factory)")
        if spec.name in self._specs:
            raise ValueError(f"baseline {spec.name!r} from {origin} is already registered by "
                             f"{self._origins[spec.name]}")
        self._specs[spec.name] = spec
        self._origins[spec.name] = origin

    def register(self, spec: BaselineSpec) -> None:
        """Add a baseline by hand (after the plugins); a name registered twice raises."""
        if not isinstance(spec, BaselineSpec):
            raise TypeError(f"register() takes a BaselineSpec, got {type(spec).__name__}")
        self._discover()
        self._add(spec, "register()")

    def specs(self) -> dict[str, BaselineSpec]:
        """Name -> spec, in registration order."""
        self._discover()
        return dict(self._specs)

    def baseline(self, name: str) -> BaselineSpec:
        specs = self.specs()
        if name not in specs:
            raise KeyError(f"baseline {name!r} is not one of {sorted(specs)} (an outside policy is "
                           f"given by its import path, module:factory)")
        return specs[name]


#: The registry the benchmark consults.
REGISTRY = BaselineRegistry()


def register(spec: BaselineSpec) -> None:
    REGISTRY.register(spec)


def registered() -> dict[str, BaselineSpec]:
    """Every registered baseline, name -> spec, in registration order."""
    return REGISTRY.specs()


def baseline(name: str) -> BaselineSpec:
    """A registered baseline (KeyError listing the names)."""
    return REGISTRY.baseline(name)


def compatible(env_id: str) -> list[str]:
    """Registered baselines that can act in ``env_id``."""
    from octobench.envs import EnvInfo

    info = EnvInfo.of(env_id)
    return [name for name, spec in registered().items() if spec.supports(info)]


def act_on_dict(policy: Policy, observations: Mapping[str, np.ndarray], agents: list[str]
                ) -> dict[str, Any]:
    """Apply a batched ``policy.act`` ((1, I, obs) -> (1, I)) to PettingZoo's dict of arms."""
    stacked = np.stack([observations[a] for a in agents])[None]
    actions = policy.act(stacked)[0]
    return {a: int(actions[i]) for i, a in enumerate(agents)}
