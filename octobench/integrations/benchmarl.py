"""BenchMARL's algorithms (MAPPO, IPPO, QMIX) on the hierarchical octobench ids.

Needs the extra ``pip install 'octobench[benchmarl]'`` (BenchMARL 1.5.2, torchrl < 0.12); both load
only when used, and a missing one raises ImportError naming the extra. The task classes live in
:mod:`octobench.integrations.benchmarl_task` (:func:`make_task`, :func:`task_enum` here).

Train one run (one torch thread, CPU), stopped by its env-step budget::

    python -m octobench.integrations.benchmarl --algorithm mappo --env octobench/forage-2arm-v1 \\
        [--train-seed 0] [--max-env-steps 1020000] [--reward own|team] [--learning-rate LR] \\
        [--max-minutes M] [--out DIR] [--ship]

``DIR`` (default ``results/benchmarl/<algorithm>-<env>-seed<s>``) gets ``checkpoint.pt`` (the
trained actor in plain torch, :func:`export_policy`), ``curves.csv`` (long format: ``step`` =
iteration, ``env_steps``, ``metric``, ``value``; every scalar BenchMARL logs to CSV under its file
name, plus ``mean_reward``, ``food_collected_pct`` and ``net_energy`` as octobench's curves name
them), ``train.json`` (``stopped_by``: ``max_env_steps`` or ``max_minutes``, ``env_steps``,
``wall_s``, ``resumed``, the configs) and BenchMARL's own folder ``benchmarl/``; while it runs,
``resume.pt``: the same command on the same ``DIR`` continues a stopped run where it was, bit for
bit (:mod:`octobench.integrations.benchmarl_resume`). ``--ship`` copies the three
into the baseline ``benchmarl-<algorithm>``'s checkpoints (``seed_<s>.pt``, ``.json``,
``.curves.csv``; ``BaselineSpec.checkpoint_path``), found through bench's baseline registry
(the checkpoint, the curves and the copy: :mod:`octobench.integrations.benchmarl_export`).
The same run is the registry's ``train`` of those baselines (:func:`train_baseline`), so
``octobench train`` and ``octobench sweep`` (on the Ray executor too) train them.

Configs: BenchMARL's YAML defaults (``ExperimentConfig.get_from_yaml()``, the algorithm's
``*Config.get_from_yaml()``, ``MlpConfig.get_from_yaml()`` = ``layers/mlp``: 256x256 Tanh, for the
actor and the critic): lr 5e-5, gamma 0.99, shared policy parameters; on-policy 6,000 env steps per
iteration from 10 envs, 45 passes of minibatches of 400; QMIX 6,000 per iteration, 1,000 steps of
batch 128, epsilon 0.8 -> 0.01 over a third of the frame budget. Decisions (where octobench needs
otherwise, or the issue left room):

- **No BenchMARL evaluation, rendering, checkpoints, marl-eval JSON or wandb**: we evaluate with
  ``octobench.evaluate`` (the benchmark's seeds); the loggers are ``["csv"]``.
- **The env-step budget is whole iterations**, rounded down (at least one); 1,020,000 = 170 x
  6,000, the PPO baselines' budget. **A run stops by its env steps, never by a clock**: an
  optional guard ``max_minutes`` (none by default) stops it after the iteration whose successor,
  at the last iteration's pace, would end past it (BenchMARL has no hook for that, so a callback
  raises ``BudgetReached``, a BaseException that BenchMARL's "Experiment failed" handler lets
  through), and such a run is a failed training (``train_baseline`` raises; ``--ship`` refuses
  it), never a shipped one.
- **QMIX's exploration anneals within the budget**: epsilon falls linearly from 0.8 to 0.01 over
  the first third of the run's env-step budget (BenchMARL's ``exploration_anneal_frames: null``,
  a third of the iterations times 6,000: 340,000 env steps of 1,020,000) and stays at 0.01; the
  shipped policy acts greedily on Q.
- **Rewards: the env's own per-arm rewards by default** (they sum to the team reward), or with
  ``reward="team"`` the team's on every arm (the BenchMARL task's ``reward``,
  :data:`octobench.tasks.REWARDS`). MAPPO's shared critic reads ``state()`` and
  regresses all arms' returns; QMIX trains on their mean (BenchMARL's global reward), IPPO each
  arm on its own. ``learning_rate`` sets ExperimentConfig's ``lr`` (BenchMARL's 5e-5 by default).
- **Env seeds** ``1_000_003 * (seed + 1) + row``: distinct per episode row of the vectorised
  env, disjoint from the evaluation seeds (benchmarl_task).

Speed (``octobench speed benchmarl``, docs/performance.md "BenchMARL"): MAPPO with these defaults
on forage-4arm-v1, one thread, on the idle 2-core machine: 337-360 frames (env steps) per second,
about 17 s per 6,000-step iteration, 1.18x VMAS's balance at 10 envs per worker (collecting is
11% of an iteration) and 0.99-1.05x at 600, where collecting is about 1% on both sides and the
rest is training, BenchMARL's own. In a sweep (the pinned numeric mode, two runs sharing the 2
cores) a 4-arm iteration takes about 45 s, so a 1,020,000-step run about 2 hours
(docs/experiments.md, "The equal tuning protocol").
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import shutil
import sys
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import octobench.envs
from octobench.bench.core.baselines import EQUAL_BUDGET_IDS
from octobench.files import atomic_write_text
from octobench.integrations.benchmarl_export import curves_csv, export_policy, ship
from octobench.provenance import git_info
from octobench.tasks import REWARDS

EXTRA = "pip install 'octobench[benchmarl]'"
ALGORITHMS = ("mappo", "ippo", "qmix")
#: The default budget: the PPO baselines' env steps (500 x 64 x 32, rounded to BenchMARL's
#: 6,000-step iterations).
MAX_ENV_STEPS = 1_020_000
#: ExperimentConfig fields we fix (module docstring).
FIXED = {"loggers": ["csv"], "evaluation": False, "render": False, "create_json": False,
         "checkpoint_interval": 0, "checkpoint_at_end": False, "sampling_device": "cpu",
         "train_device": "cpu", "buffer_device": "cpu"}


def require() -> None:
    """ImportError naming the extra unless BenchMARL and torchrl import."""
    try:
        import benchmarl  # noqa: F401
        import torchrl  # noqa: F401
    except ImportError as exc:
        raise ImportError(f"octobench.integrations.benchmarl needs BenchMARL and torchrl: {EXTRA} "
                          f"(import failed: {exc})") from exc


def make_task(env_id: str, **overrides: Any):
    """BenchMARL's task (a ``TaskClass``) of any registered hierarchical id."""
    require()
    from octobench.integrations import benchmarl_task

    return benchmarl_task.make_task(env_id, **overrides)


def task_enum():
    """BenchMARL's ``Task`` enum of the hierarchical ids registered now."""
    require()
    from octobench.integrations import benchmarl_task

    return benchmarl_task.task_enum()


@dataclass(frozen=True, slots=True, kw_only=True)
class TrainConfig:
    """One BenchMARL training run."""

    algorithm: str
    """``mappo``, ``ippo`` or ``qmix``."""
    env_id: str
    """A registered hierarchical id."""
    seed: int = 0
    max_env_steps: int = MAX_ENV_STEPS
    """Env-step budget, rounded down to whole iterations (at least one)."""
    max_minutes: float | None = None
    """A wall-clock guard from the start of setup (None: none); a run it stops is a failed one."""
    reward: str = "own"
    """What each arm trains on: its own share or the team's reward (``REWARDS``)."""
    learning_rate: float | None = None
    """ExperimentConfig's ``lr`` (None: BenchMARL's default, 5e-5)."""
    env: Mapping[str, Any] = field(default_factory=dict)
    """``octobench.make`` overrides (ForagingConfig fields, ``max_cycles``); the checkpoint
    records them (its ``stats``)."""
    experiment: Mapping[str, Any] = field(default_factory=dict)
    """Further ExperimentConfig fields (e.g. ``on_policy_collected_frames_per_batch``), over
    BenchMARL's defaults and our fixed ones."""
    algorithm_config: Mapping[str, Any] = field(default_factory=dict)
    """Fields of the algorithm's ``*Config`` (e.g. MappoConfig's ``entropy_coef``) set over its
    YAML defaults; ValueError for unknown ones. (Named so: ``algorithm`` is the name.)"""

    def __post_init__(self) -> None:
        if self.algorithm not in ALGORITHMS:
            raise ValueError(f"TrainConfig.algorithm = {self.algorithm!r} is invalid: expected one "
                             f"of {list(ALGORITHMS)}")
        if octobench.envs.spec(self.env_id).control != "hierarchical":
            raise ValueError(f"TrainConfig.env_id = {self.env_id!r} is invalid: BenchMARL acts on "
                             f"hierarchical ids (Discrete(2) actions)")
        for name in ("seed", "max_env_steps"):
            value = getattr(self, name)
            if not (isinstance(value, int) and value >= (0 if name == "seed" else 1)):
                raise ValueError(f"TrainConfig.{name} = {value!r} is invalid: expected an integer "
                                 f">= {0 if name == 'seed' else 1}")
        if self.reward not in REWARDS:
            raise ValueError(f"TrainConfig.reward = {self.reward!r} is invalid: expected one of "
                             f"{list(REWARDS)}")
        if self.learning_rate is not None and not (isinstance(self.learning_rate, (int, float))
                                                   and self.learning_rate > 0):
            raise ValueError(f"TrainConfig.learning_rate = {self.learning_rate!r} is invalid: "
                             f"expected None or a number > 0")
        if self.max_minutes is not None and not self.max_minutes > 0:
            raise ValueError(f"TrainConfig.max_minutes = {self.max_minutes!r} is invalid: expected "
                             f"None or > 0")


def _algorithm_config(algorithm: str, fields: Mapping[str, Any] | None = None):
    """The algorithm's YAML-default config with ``fields`` set (ValueError naming unknown ones)."""
    from benchmarl.algorithms import IppoConfig, MappoConfig, QmixConfig

    config = {"mappo": MappoConfig, "ippo": IppoConfig, "qmix": QmixConfig}[algorithm].get_from_yaml()
    unknown = sorted(set(fields or {}) - {f.name for f in dataclasses.fields(config)})
    if unknown:
        raise ValueError(f"TrainConfig.algorithm_config has unknown {type(config).__name__} "
                         f"fields {unknown}")
    for name, value in (fields or {}).items():
        setattr(config, name, value)
    return config


def _experiment_config(fields: Mapping[str, Any]):
    """BenchMARL's default ExperimentConfig with ``fields`` set (ValueError naming unknown ones)."""
    from benchmarl.experiment import ExperimentConfig

    experiment = ExperimentConfig.get_from_yaml()
    unknown = sorted(set(fields) - {f.name for f in dataclasses.fields(experiment)})
    if unknown:
        raise ValueError(f"TrainConfig.experiment has unknown ExperimentConfig fields {unknown}")
    for name, value in fields.items():
        setattr(experiment, name, value)
    return experiment


def iteration_env_steps(algorithm: str, experiment: Mapping[str, Any] | None = None) -> int:
    """Env steps one iteration collects: BenchMARL's default (6,000), or with ``experiment``'s
    ExperimentConfig fields."""
    require()
    return _experiment_config(experiment or {}).collected_frames_per_batch(
        _algorithm_config(algorithm).on_policy())


def _configs(config: TrainConfig, folder: Path):
    from benchmarl.models import MlpConfig

    algorithm = _algorithm_config(config.algorithm, config.algorithm_config)
    lr = {} if config.learning_rate is None else {"lr": float(config.learning_rate)}
    experiment = _experiment_config({**FIXED, **config.experiment, **lr, "save_folder": str(folder)})
    per_iteration = experiment.collected_frames_per_batch(algorithm.on_policy())
    experiment.max_n_frames = None
    experiment.max_n_iters = max(1, config.max_env_steps // per_iteration)
    return algorithm, experiment, MlpConfig.get_from_yaml(), MlpConfig.get_from_yaml()


@dataclass(frozen=True)
class Trained:
    stats: dict
    """``train.json``'s content."""
    experiment: Any
    """BenchMARL's (closed) Experiment; ``experiment.policy`` is the trained policy."""
    snapshots: tuple[tuple[int, int, Path], ...] = ()
    """(asked env steps, env steps trained, file) of the actors exported on the way."""


def train(config: TrainConfig, out_dir: Path, write_stats: bool = True,
          snapshot_at: Sequence[int] = (), resume_every_s: float | None = None) -> Trained:
    """Train into ``out_dir`` (module docstring); ``write_stats`` False: no ``train.json`` (the
    caller writes its own, as ``octobench train`` does); ``snapshot_at``: env steps after which
    the actor is also exported, to ``snapshot_<steps>.pt`` (``Trained.snapshots``), after the
    first iteration that reaches each (:func:`octobench.bench.baselines.snapshot_iterations`).

    A run saves its state to ``out_dir/resume.pt`` every ``resume_every_s`` seconds (None:
    :data:`~octobench.integrations.benchmarl_resume.EVERY_S`); a run on a directory that holds
    one of the same config, snapshots, commit and numeric mode continues from it, bit for bit
    (:mod:`~octobench.integrations.benchmarl_resume`); the file goes when the run ends."""
    require()
    import torch
    from benchmarl.experiment import Experiment

    from octobench.bench.core.baselines import snapshot_iterations
    from octobench.integrations import benchmarl_resume
    from octobench.integrations.benchmarl_task import BudgetCallback, BudgetReached, SnapshotCallback

    git = git_info()  # the commit the run trains at, and whether the tree is dirty, before it writes
    out_dir = Path(out_dir)
    folder = out_dir / "benchmarl"
    resume = benchmarl_resume.ResumeFile(
        out_dir / benchmarl_resume.FILE, _fingerprint(config, snapshot_at, git),
        benchmarl_resume.EVERY_S if resume_every_s is None else resume_every_s)
    saved = resume.load()
    if saved is None:
        shutil.rmtree(folder, ignore_errors=True)  # one run per directory
        folder.mkdir(parents=True)
    own = saved["own"] if saved else {"rows": [], "segments": [], "elapsed": 0.0, "snapshots": []}
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    start = time.perf_counter() - own["elapsed"]
    try:
        algorithm, experiment_config, model, critic = _configs(config, folder)
        budget = BudgetCallback(start, config.max_minutes, rows=own["rows"])
        per_iteration = experiment_config.collected_frames_per_batch(algorithm.on_policy())
        snapshots = [(at, steps, out_dir / name) for at, steps, name in own["snapshots"]]

        def save_snapshot(experiment: Any, at: int) -> None:
            path = out_dir / f"snapshot_{at}.pt"
            steps = int(experiment.total_frames)
            export_policy(experiment, path, algorithm=config.algorithm, env_id=config.env_id,
                          seed=config.seed, stats={"env_steps": steps,
                                                   "wall_s": time.perf_counter() - start})
            snapshots.append((at, steps, path))

        wanted = snapshot_iterations(snapshot_at, per_iteration, experiment_config.max_n_iters)
        snapshot = SnapshotCallback(own.get("wanted", wanted), per_iteration, save_snapshot)
        experiment = Experiment(task=make_task(config.env_id, reward=config.reward, **config.env),
                                algorithm_config=algorithm,
                                model_config=model, critic_model_config=critic, seed=config.seed,
                                config=experiment_config, callbacks=[budget, snapshot])
        setup_s = own.get("setup_s", time.perf_counter() - start)
        segments = [*own["segments"], experiment.folder_name.name]

        def own_state() -> dict:
            return {"rows": list(budget.rows), "segments": segments, "setup_s": setup_s,
                    "elapsed": time.perf_counter() - start, "wanted": dict(snapshot.wanted),
                    "snapshots": [(at, steps, path.name) for at, steps, path in snapshots]}

        resume.attach(experiment, own_state, saved)
        stopped_by = "max_env_steps"
        try:
            experiment.run()
        except BudgetReached:
            stopped_by = "max_minutes"
            experiment.close()
        wall = time.perf_counter() - start
        stats = {"algorithm": config.algorithm, "env_id": config.env_id, "seed": config.seed,
                 "stopped_by": stopped_by, "env_steps": int(experiment.total_frames),
                 "iterations": len(budget.rows), "wall_s": wall, "setup_s": setup_s,
                 "env_steps_per_s": experiment.total_frames / max(wall - setup_s, 1e-9),
                 "resumed": len(segments) - 1,
                 "max_env_steps": config.max_env_steps, "max_minutes": config.max_minutes,
                 "reward": config.reward, "env_overrides": dict(config.env),
                 "torch_threads": 1, "command": command(config)}
        export_policy(experiment, out_dir / "checkpoint.pt", algorithm=config.algorithm,
                      env_id=config.env_id, seed=config.seed, stats=stats)
    finally:
        torch.set_num_threads(threads)
    atomic_write_text(out_dir / "curves.csv", curves_csv([folder / s for s in segments], budget.rows))
    resume.remove()
    stats["config"] = {"experiment": _plain(experiment_config.__dict__),
                       "algorithm": _plain(algorithm.__dict__), "model": _plain(model.__dict__),
                       "critic_model": _plain(critic.__dict__)}
    stats["versions"] = _versions()
    stats["git"] = git
    if write_stats:
        atomic_write_text(out_dir / "train.json", json.dumps(stats, indent=2) + "\n")
    return Trained(stats, experiment, tuple(snapshots))


def _fingerprint(config: TrainConfig, snapshot_at: Sequence[int], git: Mapping[str, Any]) -> dict:
    """What a saved state must share with a run that resumes it: the config, the snapshots
    asked, the commit (and whether the tree was dirty) and the numeric mode."""
    from octobench import numeric_mode

    return {"config": repr(config), "snapshot_at": sorted(int(s) for s in snapshot_at),
            "git": {k: git.get(k) for k in ("commit", "dirty")},
            "numeric_mode": numeric_mode.MODE if numeric_mode.is_pinned() else "native"}


#: What the equal tuning protocol chose (docs/protocol.md 7.2) for each algorithm on the ids of
#: the campaign of equal budgets (``EQUAL_BUDGET_IDS``): TrainConfig fields that
#: :func:`train_baseline` (``octobench train``/``sweep``) sets over BenchMARL's defaults, before
#: the ``--set`` overrides. Other ids train with BenchMARL's defaults. The grid and its cells:
#: ``results/sweep-v1-tuning-benchmarl`` (``octobench table --tuning``): the team reward for all
#: three, BenchMARL's learning rate for MAPPO and IPPO, 1e-3 for QMIX.
TUNED: dict[tuple[str, str], dict[str, Any]] = {
    (algorithm, env_id): {"reward": "team", "learning_rate": lr}
    for algorithm, lr in (("mappo", 5e-5), ("ippo", 5e-5), ("qmix", 1e-3))
    for env_id in EQUAL_BUDGET_IDS
}

#: The ``overrides`` (``octobench train/sweep --set``) :func:`train_baseline` takes: TrainConfig's.
SETTINGS = ("reward", "learning_rate", "algorithm_config", "experiment", "env", "max_minutes")


def train_baseline(algorithm: str, *, env_id: str, seed: int, iterations: int | None,
                   out_dir: Path, progress: bool = False,
                   overrides: Mapping[str, Any] | None = None, snapshot_at: Sequence[int] = ()):
    """The registry's ``train`` of ``benchmarl-<algorithm>`` (``octobench train``, and each
    training of ``octobench sweep``, on any executor): :func:`train` with ``iterations``
    iterations as the env-step budget (None: :data:`MAX_ENV_STEPS`), the :data:`TUNED` settings
    of the id and ``overrides`` among :data:`SETTINGS` over them (``max_minutes`` 0: no clock).
    A run that a clock stopped raises RuntimeError: a failed training, never a shipped one.
    BenchMARL draws its own progress bar."""
    from octobench.bench.core.baselines import TrainResult

    unknown = sorted(set(overrides or {}) - set(SETTINGS))
    if unknown:
        raise ValueError(f"training settings {unknown} are invalid for benchmarl-{algorithm}: "
                         f"expected {list(SETTINGS)}")
    settings = {**TUNED.get((algorithm, env_id), {}), **(overrides or {})}
    if "max_minutes" in settings:
        settings["max_minutes"] = settings["max_minutes"] or None
    per_iteration = iteration_env_steps(algorithm, settings.get("experiment"))
    max_env_steps = MAX_ENV_STEPS if iterations is None else iterations * per_iteration
    config = TrainConfig(algorithm=algorithm, env_id=env_id, seed=seed,
                         max_env_steps=max_env_steps, **settings)
    # train.json is train_run's, written once training is done (a sweep's mark of a finished run)
    trained = train(config, Path(out_dir), write_stats=False, snapshot_at=snapshot_at)
    stats = dict(trained.stats)
    if stats["stopped_by"] != "max_env_steps":
        raise RuntimeError(f"benchmarl-{algorithm} on {env_id} seed {seed} was stopped by its "
                           f"{stats['max_minutes']}-minute clock at {stats['env_steps']} of "
                           f"{max_env_steps} env steps: a failed training (runs stop by env steps)")
    full_config = stats.pop("config")
    stats["benchmarl_command"] = stats.pop("command")  # train.json's command: `octobench train`'s
    return TrainResult(checkpoint=Path(out_dir) / "checkpoint.pt",
                       iterations=max(1, max_env_steps // per_iteration),
                       env_steps=stats["env_steps"], wall_s=stats["wall_s"], stats=stats,
                       config=full_config, snapshots=trained.snapshots)


def command(config: TrainConfig) -> str:
    """The command line of a run, its flags at their defaults left out (``experiment`` fields,
    which it cannot carry, appended)."""
    extra = "".join(f" ({what} overrides {dict(given)})" for what, given in
                    (("octobench.make", config.env), ("ExperimentConfig", config.experiment),
                     (f"{config.algorithm} config", config.algorithm_config)) if given)
    flags = "".join(f" --{flag} {value:g}" if isinstance(value, float) else f" --{flag} {value}"
                    for flag, value, default in (("reward", config.reward, "own"),
                                                 ("learning-rate", config.learning_rate, None),
                                                 ("max-minutes", config.max_minutes, None))
                    if value != default)
    return (f"python -m octobench.integrations.benchmarl --algorithm {config.algorithm} --env "
            f"{config.env_id} --train-seed {config.seed} --max-env-steps {config.max_env_steps}"
            f"{flags}{extra}")


def _plain(values: Mapping[str, Any]) -> dict:
    """A config's fields as JSON (classes by their qualified name)."""
    def one(v: Any) -> Any:
        if isinstance(v, type):
            return f"{v.__module__}.{v.__qualname__}"
        return v if isinstance(v, (int, float, str, bool, type(None))) else \
            [one(x) for x in v] if isinstance(v, (list, tuple)) else str(v)
    return {k: one(v) for k, v in values.items() if not k.startswith("_")}


def _versions() -> dict[str, str]:
    import importlib.metadata

    return {name: importlib.metadata.version(name) for name in ("benchmarl", "torchrl", "tensordict",
                                                              "torch", "octobench")}


def _env_id(task: str) -> str:
    octobench.envs.spec(task)  # KeyError naming the nearest registered id
    return task


def build_parser() -> argparse.ArgumentParser:
    """The module's command line (:func:`command` writes it)."""
    parser = argparse.ArgumentParser(prog="python -m octobench.integrations.benchmarl",
                                     description="Train a BenchMARL algorithm on an octobench id.")
    parser.add_argument("--algorithm", required=True, choices=ALGORITHMS)
    # octobench's flag grammar (docs/cli.md); --task and --seed, the spellings of the runs
    # shipped before it, stay accepted
    parser.add_argument("--env", "--task", dest="env", required=True,
                        help="a registered id, e.g. octobench/forage-2arm-v1")
    parser.add_argument("--train-seed", "--seed", dest="train_seed", type=int, default=0,
                        help="the training seed (default: 0)")
    parser.add_argument("--max-env-steps", type=int, default=MAX_ENV_STEPS)
    parser.add_argument("--reward", choices=REWARDS, default="own",
                        help="each arm's own share (default) or the team's reward")
    parser.add_argument("--learning-rate", type=float, default=None,
                        help="ExperimentConfig.lr (default: BenchMARL's 5e-5)")
    parser.add_argument("--max-minutes", type=float, default=0,
                        help="a wall-clock guard (default 0: none); a run it stops is not shipped")
    parser.add_argument("--out", type=Path, help="default results/benchmarl/<algorithm>-<env>-seed<s>")
    parser.add_argument("--ship", action="store_true",
                        help="copy the result into the benchmarl-<algorithm> baseline's checkpoints")
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    env_id = _env_id(args.env)
    config = TrainConfig(algorithm=args.algorithm, env_id=env_id, seed=args.train_seed,
                         max_env_steps=args.max_env_steps, max_minutes=args.max_minutes or None,
                         reward=args.reward, learning_rate=args.learning_rate)
    name = f"{args.algorithm}-{env_id.split('/')[-1]}-seed{args.train_seed}"
    out = args.out or Path("results/benchmarl") / name
    stats = train(config, out).stats
    print(f"{args.algorithm} on {env_id} seed {args.train_seed}: {stats['env_steps']} env steps in "
          f"{stats['iterations']} iterations, {stats['wall_s']:.0f} s, stopped by "
          f"{stats['stopped_by']}; wrote {out}")
    if args.ship and stats["stopped_by"] != "max_env_steps":
        print(f"not shipped: the clock stopped it before its {config.max_env_steps} env steps")
        return 1
    if args.ship:
        print(f"shipped {ship(out, args.algorithm, env_id, args.train_seed)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
