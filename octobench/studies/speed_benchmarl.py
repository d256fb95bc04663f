"""``octobench speed benchmarl``: BenchMARL's MAPPO with its default configs on an octobench id and
on VMAS's ``balance``, one after the other in this process, with the same envs per worker and the
same frames per iteration (the targets: docs/performance.md, "BenchMARL").

Each side's figures come from BenchMARL's own per-iteration timers and counters, the scalars its
CSV logger writes (``timers/iteration_time``, ``timers/collection_time``,
``timers/training_time``, ``counters/current_frames``): frames/s over all the iterations and over
those after the first (which builds the replay buffer's storage), and the share of the
iterations' time spent collecting. ``frames_per_s_ratio`` is octobench's over VMAS's; where it
comes from: ``collection_speedup`` (VMAS's collection time over octobench's) and
``training_time_ratio`` (octobench's training time over VMAS's: the same networks and minibatches,
so near 1 but for the inputs' sizes and the machine's load while each ran).

- The octobench run is the baseline ``benchmarl-mappo``'s ``train`` (the registry's: the studies
  reach BenchMARL's integration only through a baseline, docs/layout.md), so its configs are the
  ones ``python -m octobench.integrations.benchmarl`` trains with: BenchMARL's YAML defaults,
  with no evaluation, the CSV logger only, CPU, one torch thread.
- The VMAS run (``VmasTask.BALANCE``'s YAML: 4 agents, 100-step episodes) starts from the
  ExperimentConfig defaults and takes every field the octobench run recorded that differs
  (all of them JSON values); the algorithm's and the models' configs are both sides' YAML
  defaults, checked equal field by field to what the octobench run recorded. VMAS then acts with
  continuous actions (``prefer_continuous_actions``, the default; octobench's are categorical).
- Both run under one torch and one numba thread on the CPU. torchrl's INFO log lines, which it
  writes to stdout, are held back for the runs, so that ``--json`` prints JSON only.
"""

from __future__ import annotations

import contextlib
import csv
import logging
import tempfile
from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import Any

from octobench.bench.core.baselines import baseline
from octobench.bench.core.executors import one_thread

SPEED_ENV_ID = "octobench/forage-4arm-v1"
VMAS_TASK = "balance"
ITERATIONS = 3
#: The targets (docs/performance.md): octobench at least as fast as VMAS (aim 1.3x), and at most a
#: quarter of an octobench iteration spent collecting.
RATIO_TARGET, RATIO_AIM, COLLECTION_SHARE_TARGET = 1.0, 1.3, 0.25
#: BenchMARL's CSV scalars read (file stems under ``<experiment>/scalars/``).
SCALARS = {"iteration_s": "timers_iteration_time", "collection_s": "timers_collection_time",
           "training_s": "timers_training_time", "frames": "counters_current_frames"}
EXTRA = "pip install 'octobench[benchmarl]'"


def speed_benchmarl(envs_per_worker: int = 10, iterations: int = ITERATIONS,
                    env_id: str = SPEED_ENV_ID, experiment: Mapping[str, Any] | None = None) -> dict:
    """The figures of ``octobench speed benchmarl`` (module docstring): MAPPO for ``iterations``
    iterations on ``env_id`` and on VMAS's balance, ``envs_per_worker`` envs each;
    ``experiment``: further ExperimentConfig fields for both (a test's smaller iterations)."""
    try:
        import benchmarl  # noqa: F401
        import vmas  # noqa: F401
    except ImportError as exc:
        raise ImportError(f"octobench speed benchmarl needs BenchMARL and VMAS: {EXTRA} and the "
                          f"dev dependencies (import failed: {exc})") from exc
    if not (isinstance(envs_per_worker, int) and envs_per_worker >= 1):
        raise ValueError(f"envs_per_worker = {envs_per_worker!r} is invalid: expected an integer >= 1")
    fields = {**(experiment or {}), "on_policy_n_envs_per_worker": envs_per_worker}
    with one_thread(), _quiet_torchrl(), tempfile.TemporaryDirectory() as tmp:
        trained = baseline("benchmarl-mappo").train(
            env_id=env_id, seed=0, iterations=iterations, out_dir=Path(tmp) / "octobench",
            progress=False, overrides={"max_minutes": 0, "experiment": fields})
        octobench_side = timings(Path(tmp) / "octobench" / "benchmarl")
        vmas_side = timings(vmas_mappo(trained.config, Path(tmp) / "vmas"))
    if octobench_side["frames_per_iteration"] != vmas_side["frames_per_iteration"]:
        raise RuntimeError(f"the two runs collected {octobench_side['frames_per_iteration']} and "
                           f"{vmas_side['frames_per_iteration']} frames per iteration: not comparable")
    ratio = octobench_side["frames_per_s"] / vmas_side["frames_per_s"]
    share = octobench_side["collection_share"]
    return {
        "env_id": env_id,
        "vmas_task": f"{VMAS_TASK} (4 agents, continuous actions)",
        "algorithm": "mappo (BenchMARL's default configs)",
        "envs_per_worker": envs_per_worker,
        "iterations": iterations,
        "frames_per_iteration": octobench_side["frames_per_iteration"],
        "octobench": octobench_side,
        "vmas": vmas_side,
        "frames_per_s_ratio": ratio,
        "frames_per_s_ratio_after_first": (
            octobench_side["frames_per_s_after_first"] / vmas_side["frames_per_s_after_first"]
            if iterations > 1 else None),
        "collection_speedup": sum(vmas_side["collection_s"]) / sum(octobench_side["collection_s"]),
        "training_time_ratio": sum(octobench_side["training_s"]) / sum(vmas_side["training_s"]),
        "targets": {"frames_per_s_ratio": f">= {RATIO_TARGET} (aim {RATIO_AIM})",
                    "octobench_collection_share": f"<= {COLLECTION_SHARE_TARGET}"},
        "targets_met": bool(ratio >= RATIO_TARGET and share <= COLLECTION_SHARE_TARGET),
        "threads": "torch 1, numba 1",
    }


def vmas_mappo(recorded: Mapping[str, Any], folder: Path) -> Path:
    """BenchMARL's MAPPO on VMAS's balance with the octobench run's configs (module docstring;
    ``recorded``: that run's ``config``, as ``train.json`` keeps it); returns the save folder."""
    from benchmarl.environments import VmasTask
    from benchmarl.experiment import Experiment

    config = _experiment_config(recorded["experiment"], folder)
    algorithm, model, critic = _check_defaults(recorded)
    folder.mkdir(parents=True)
    Experiment(task=VmasTask.BALANCE.get_from_yaml(), algorithm_config=algorithm,
               model_config=model, critic_model_config=critic, seed=0, config=config).run()
    return folder


def _experiment_config(recorded: Mapping[str, Any], folder: Path) -> Any:
    """BenchMARL's default ExperimentConfig with every recorded field that differs set to the
    record (the save folder: ``folder``); ValueError for one that a record cannot set back."""
    from benchmarl.experiment import ExperimentConfig

    config = ExperimentConfig.get_from_yaml()
    for name, value in {**recorded, "save_folder": str(folder)}.items():
        current = getattr(config, name)
        if _as_recorded(current) == value:
            continue
        if not isinstance(current, (int, float, str, bool, list, tuple, type(None))):
            raise ValueError(f"ExperimentConfig.{name} of the octobench run is {value!r}, which "
                             f"cannot be set back from its record")
        setattr(config, name, value)
    return config


def _check_defaults(recorded: Mapping[str, Any]) -> tuple[Any, Any, Any]:
    """MAPPO's and the MLP's YAML defaults (actor, critic), checked equal to the record."""
    from benchmarl.algorithms import MappoConfig
    from benchmarl.models import MlpConfig

    configs = MappoConfig.get_from_yaml(), MlpConfig.get_from_yaml(), MlpConfig.get_from_yaml()
    for what, ours in zip(("algorithm", "model", "critic_model"), configs, strict=True):
        differ = sorted(k for k, v in recorded[what].items() if _as_recorded(getattr(ours, k)) != v)
        if differ:
            raise ValueError(f"the octobench run's {what} config differs from BenchMARL's default "
                             f"in {differ}: the VMAS run would not be comparable")
    return configs


@contextlib.contextmanager
def _quiet_torchrl() -> Iterator[None]:
    """torchrl's logger at WARNING for the block (its INFO lines go to stdout); restored after."""
    log = logging.getLogger("torchrl")
    level = log.level
    log.setLevel(logging.WARNING)
    try:
        yield
    finally:
        log.setLevel(level)


def _as_recorded(value: Any) -> Any:
    """A config value as the octobench run's record writes it (classes by qualified name)."""
    if isinstance(value, type):
        return f"{value.__module__}.{value.__qualname__}"
    if isinstance(value, (int, float, str, bool, type(None))):
        return value
    return [_as_recorded(v) for v in value] if isinstance(value, (list, tuple)) else str(value)


def timings(folder: Path) -> dict:
    """One run's figures from the scalars BenchMARL's CSV logger wrote under ``folder``."""
    series = {}
    for key, stem in SCALARS.items():
        paths = sorted(Path(folder).glob(f"**/scalars/{stem}.csv"))
        if len(paths) != 1:
            raise FileNotFoundError(f"expected one {stem}.csv under {folder}, found {len(paths)}")
        with paths[0].open() as f:
            series[key] = [float(row[1]) for row in sorted(csv.reader(f), key=lambda r: int(r[0]))]
    frames, iteration = series["frames"], series["iteration_s"]
    later = sum(iteration[1:])
    return {"frames_per_iteration": int(frames[0]),
            "frames_per_s": sum(frames) / sum(iteration),
            "frames_per_s_after_first": sum(frames[1:]) / later if later else None,
            "collection_share": sum(series["collection_s"]) / sum(iteration),
            "iteration_s": iteration, "collection_s": series["collection_s"],
            "training_s": series["training_s"]}
