"""``octobench sweep``: training and evaluation as one grid.

Every (policy, env id, training settings, seed) is trained with
:func:`~octobench.bench.commands.train.train_run`, the call ``octobench train`` makes, so a sweep's
checkpoint is the one ``octobench train`` gives for the same seed and settings. Each checkpoint is
then evaluated on the benchmark's episode seeds like a shipped one. Both phases run on an executor
(:mod:`octobench.bench.core.executors`: local, or Ray tasks), one training or one evaluation unit a
task. ``octobench sweep`` runs in the pinned numeric mode, its Ray workers too, so each training
rebuilds bit for bit on any x86-64 CPU (docs/protocol.md 7.1); the manifest records the driver's
mode.

Layout of ``results/<run id>/``: ``manifest.json`` (the sweep's config, each training's stats and
the command that rebuilds it, failures), ``episodes/`` (the records, as ``octobench bench``
writes them), ``checkpoints/<policy>/<env>/<settings>/seed_<s>/`` (``checkpoint.pt``,
``curves.csv``, ``train.json``) and ``plots/``.

Decisions: a training is done when its ``train.json`` exists (written last, atomically), so
``--resume`` retrains only what did not finish; settings are labelled in the records' ``policy``
as ``ppo-central[learning_rate=0.001]`` (none: the plain name), so their rows stay apart in the
tables; ``--ship`` copies checkpoints into the shipped ones only for a sweep without ``--set``
(the shipped checkpoints are the baseline's defaults).
"""

from __future__ import annotations

import dataclasses
import datetime
import hashlib
import itertools
import json
import re
import time
from dataclasses import dataclass
from pathlib import Path

from tqdm import tqdm

import octobench.envs
from octobench import numeric_mode, provenance
from octobench.assignments import parse_value, split_assignment, split_values
from octobench.bench.commands import run, summary, train
from octobench.bench.core.baselines import baseline, env_name
from octobench.bench.core.executors import Executor, LocalExecutor
from octobench.bench.core.results import RESULTS, EpisodeStore, read_manifest
from octobench.bench.core.runner import (
    EPISODE_SEED_BASE,
    VALIDATION_SEED_BASE,
    Unit,
    as_json,
    check_resumable,
    run_units,
)
from octobench.envs import EnvInfo
from octobench.provenance import write_manifest

CHECKPOINTS_DIR = "checkpoints"
#: The longest settings folder name of a training (:attr:`Training.folder`).
MAX_FOLDER_NAME = 96


def parse_seeds(items: list[str]) -> tuple[int, ...]:
    """``["0-4"]`` -> (0, 1, 2, 3, 4); ``["0", "3"]`` -> (0, 3); ranges include both ends."""
    seeds: list[int] = []
    for item in items:
        match = re.fullmatch(r"(\d+)(?:-(\d+))?", str(item).strip())
        if not match or (match[2] is not None and int(match[2]) < int(match[1])):
            raise ValueError(f"--train-seeds {item!r} is invalid: expected a seed (3) or a range (0-4)")
        seeds += range(int(match[1]), int(match[2] or match[1]) + 1)
    return tuple(dict.fromkeys(seeds))


def parse_grid(items: list[str]) -> dict[str, list]:
    """``--set FIELD=V1,V2`` items -> {field: [values]}; each value is read as every ``--set``
    value is (:func:`octobench.assignments.parse_value`: JSON, else a Python literal, else a
    string)."""
    grid: dict[str, list] = {}
    for item in items:
        name, text = split_assignment(item, "FIELD=VALUE[,VALUE...]")
        if name in grid:
            raise ValueError(f"--set {name} is given twice; list its values once: {name}=V1,V2")
        grid[name] = [parse_value(v) for v in split_values(text)]
    return grid


def parse_settings(items: list[str]) -> dict[str, object]:
    """``--set FIELD=VALUE`` items of ``octobench train`` -> {field: value} (one value each)."""
    grid = parse_grid(items)
    several = {name: values for name, values in grid.items() if len(values) > 1}
    if several:
        raise ValueError(f"--set {several} gives several values; `octobench train` takes one per "
                         f"setting (`octobench sweep` trains every combination)")
    return {name: values[0] for name, values in grid.items()}


def settings_label(settings: dict) -> str:
    """``{"learning_rate": 0.001}`` -> ``learning_rate=0.001`` (empty for none)."""
    return ",".join(f"{k}={json.dumps(v, separators=(',', ':'))}" for k, v in settings.items())


@dataclass(frozen=True)
class Training:
    policy: str
    env_id: str
    seed: int
    settings: tuple[tuple[str, object], ...] = ()

    @property
    def label(self) -> str:
        return settings_label(dict(self.settings))

    @property
    def name(self) -> str:
        """The records' ``policy`` of its checkpoint (:attr:`Unit.name`)."""
        return self.unit(Path()).name

    def unit(self, checkpoint: Path, snapshot: int | None = None) -> Unit:
        return Unit(self.env_id, self.policy, self.seed, checkpoint, self.label, snapshot)

    @property
    def folder(self) -> Path:
        """Its directory inside the run directory: named by its settings, cut to
        :data:`MAX_FOLDER_NAME` characters with a hash of the whole label if they are longer
        (a file name holds at most 255 bytes)."""
        settings = re.sub(r"[^A-Za-z0-9.=,_-]+", "_", self.label) or "default"
        if len(settings) > MAX_FOLDER_NAME:
            digest = hashlib.sha256(self.label.encode()).hexdigest()[:12]
            settings = f"{settings[:MAX_FOLDER_NAME - 13]}-{digest}"
        return Path(CHECKPOINTS_DIR, self.policy, env_name(self.env_id), settings, f"seed_{self.seed}")

    def directory(self, run_dir: Path) -> Path:
        return run_dir / self.folder


@dataclass(frozen=True)
class SweepConfig:
    policies: tuple[str, ...]
    envs: tuple[str, ...]
    seeds: tuple[int, ...] = (0, 1, 2)
    grid: dict = dataclasses.field(default_factory=dict)
    """Training settings to sweep, {field: [values]}; every combination is trained."""
    iterations: int | None = None
    """The training budget (None: each baseline's default)."""
    episodes: int = 100
    batch_size: int = 100
    validation: bool = False
    """Evaluate on the validation episodes (``VALIDATION_SEED_BASE + k``), not the benchmark's:
    a tuning sweep (docs/protocol.md 7.2)."""
    snapshots: tuple[int, ...] = ()
    """Env steps at which each training also saves its policy; each snapshot is evaluated as
    a unit of its own, ``<policy>@<env steps>`` (docs/protocol.md 7.3)."""

    def __post_init__(self) -> None:
        for name in ("policies", "envs", "seeds"):
            if not getattr(self, name):
                raise ValueError(f"sweep {name} is empty: give at least one")
        for env_id in self.envs:
            octobench.envs.spec(env_id)  # KeyError naming the registered ids
        for name in self.policies:
            if baseline(name).train is None:  # KeyError naming the registered baselines
                raise ValueError(f"sweep policy {name!r} does not train; `octobench sweep` trains "
                                 f"baselines with a train function (see `octobench train`)")
        for name, value in (("episodes", self.episodes), ("batch_size", self.batch_size),
                            ("iterations", 1 if self.iterations is None else self.iterations)):
            if not (isinstance(value, int) and not isinstance(value, bool) and value >= 1):
                raise ValueError(f"sweep {name} = {value!r} is invalid: expected an integer >= 1")
        if any(not values for values in self.grid.values()):
            raise ValueError(f"sweep grid {self.grid} has a setting without values")

    def trainings(self) -> list[Training]:
        """Every trainable (policy, env id, settings, seed), in that order."""
        combos = [tuple(zip(self.grid, values, strict=True))
                  for values in itertools.product(*self.grid.values())]
        return [Training(policy, env_id, seed, settings)
                for policy in self.policies for env_id in self.envs
                if baseline(policy).can_train_on(EnvInfo.of(env_id))
                for settings in combos for seed in self.seeds]

    @property
    def episode_seeds(self) -> list[int]:
        base = VALIDATION_SEED_BASE if self.validation else EPISODE_SEED_BASE
        return [base + k for k in range(self.episodes)]


def train_one(training: Training, iterations: int | None, out: Path,
              snapshots: tuple[int, ...] = ()) -> dict:
    """One training of a sweep (an executor task): :func:`.train.train_run`."""
    return train.train_run(training.policy, training.env_id, training.seed, iterations,
                           out, dict(training.settings), snapshot_at=snapshots)


def sweep(config: SweepConfig, run_id: str | None = None, resume: bool = False,
          root: Path = RESULTS, ship: bool = False, progress: bool = True,
          executor: Executor | None = None, limit: int | None = None) -> str:
    """Train and evaluate the grid into ``root/run_id``; returns the report (tables, trainings,
    failures). Raises :class:`.run.RunFailedError` when a training or unit failed.

    ``limit``: train at most that many of the trainings not yet done, a chunk of a campaign too
    long for one sitting; the evaluation (and ``ship``) waits for the call that finishes the last
    training (``--resume`` continues). The manifest keeps the first call's ``git`` and
    ``created``, and lists every call's in ``calls``; each ``train.json`` records its own commit."""
    if limit is not None and not (isinstance(limit, int) and limit >= 1):
        raise ValueError(f"sweep limit = {limit!r} is invalid: expected None or an integer >= 1")
    if ship and config.validation:
        raise ValueError("--ship copies checkpoints evaluated on the benchmark's episodes: run a "
                         "--validation sweep without --ship")
    if ship and config.grid:
        raise ValueError("--ship copies a sweep's checkpoints into the shipped ones, which hold the "
                         "baselines' default settings: run it without --set")
    run_id = run_id or datetime.datetime.now().strftime("sweep-%Y%m%d-%H%M%S")
    # absolute: the trainings write into it from Ray workers (on a cluster of several machines,
    # put results/ on storage every node mounts; docs/cluster.md)
    run_dir = (root / run_id).resolve()
    stored = as_json({**dataclasses.asdict(config), "episode_seeds": config.episode_seeds})
    check_resumable(run_dir, stored, resume)
    executor = executor or LocalExecutor()
    call = {"created": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
            "git": provenance.git_info()}
    calls = [call]
    if (run_dir / "manifest.json").is_file():  # resumed: the earlier calls come first
        previous = read_manifest(run_dir)
        calls = [*previous.get("calls", [{k: previous[k] for k in ("created", "git")}]), call]
    first = calls[0]
    started = write_manifest(run_dir, {"config": stored, "seeds": config.episode_seeds,
                                       "kind": "sweep", "git": first["git"],
                                       "created": first["created"], "calls": calls})
    start = time.perf_counter()
    trainings = config.trainings()
    todo = [t for t in trainings if not (t.directory(run_dir) / "train.json").is_file()]
    todo = todo if limit is None else todo[:limit]
    failed = []
    bar = tqdm(total=len(trainings), initial=len(trainings) - len(todo), desc="train",
               unit="run", disable=None if progress else True)
    with bar:
        for training, outcome in executor.map(
                train_one, todo,
                lambda t: (t, config.iterations, t.directory(run_dir), config.snapshots)):
            if not outcome.ok:
                failed.append({"unit": f"train {training.name} on {training.env_id} seed "
                                       f"{training.seed}",
                               "error": outcome.error})
            bar.update()
    trained = {t: json.loads((t.directory(run_dir) / "train.json").read_text())
               for t in trainings if (t.directory(run_dir) / "train.json").is_file()}
    pending = [t for t in trainings if t not in trained]
    if pending and not failed:
        write_manifest(run_dir, {**started, "pending": [f"{t.name} {t.env_id} seed {t.seed}"
                                                       for t in pending]})
        return (f"sweep {run_id}: {len(trained)} of {len(trainings)} trainings done ({len(todo)} "
                f"this call); continue with --resume (evaluation waits for the last)")
    units = [t.unit(t.directory(run_dir) / info["checkpoint"]) for t, info in trained.items()]
    units += [t.unit(t.directory(run_dir) / snap["checkpoint"], snap["at"])
              for t, info in trained.items() for snap in info.get("snapshots", [])]
    store = EpisodeStore(run_dir)
    failed += run_units(store, units, config.episode_seeds, config.batch_size, executor, progress)
    shipped = [str(train.ship(t.policy, t.env_id, t.seed, t.directory(run_dir)))
               for t in trained] if ship and not failed else []
    manifest = write_manifest(run_dir, {
        "config": stored, "seeds": config.episode_seeds, "kind": "sweep", "git": started["git"],
        "created": started["created"], "calls": calls, "wall_time_s": time.perf_counter() - start,
        "numeric_mode": numeric_mode.MODE if numeric_mode.is_pinned() else "native",
        **executor.describe(), "failed": failed, "shipped": shipped,
        "trainings": [{"policy": t.policy, "name": t.name, "env_id": t.env_id, "seed": t.seed,
                       "settings": dict(t.settings), "directory": str(t.folder),
                       **{k: info[k] for k in ("command", "wall_s", "env_steps", "iterations",
                                               "snapshots")
                          if k in info}}
                      for t, info in trained.items()]})
    text = run.report(run_id, run_dir, store.frame(), manifest, [],
                      summary.training_curves(manifest["trainings"], run_dir))
    lines = [text, "", "trainings (env steps, wall s, the command that rebuilds each):"]
    lines += [f"  {t.name} {t.env_id} seed {t.seed}: {info.get('env_steps')} steps, "
              f"{info.get('wall_s', float('nan')):.1f} s: {info['command']}"
              for t, info in trained.items()]
    lines += [f"shipped: {path}" for path in shipped]
    if failed:
        raise run.RunFailedError("\n".join(lines))
    return "\n".join(lines)
