"""The benchmark runner behind ``octobench bench`` and ``octobench eval`` (docs/protocol.md 8).

Every (env id, policy, training seed) is evaluated on the same fixed episode seeds
(``EPISODE_SEED_BASE + k``; the trained baselines train on other seeds), in batches
of the batched core. Stochastic policies (random, PPO) sample from one seeded generator per
batch, so their episodes repeat exactly for the same batch size (``BenchConfig.batch_size``,
100; ``octobench check`` uses its own fixed size) but not across batch sizes. Each unit's
records are stored atomically as soon as it finishes, so an interrupted run resumes where it
stopped (``--resume``).

Decisions: an episode's ``wall_time_s`` is its batch's wall time divided by the batch's episodes
(episodes run together); finished episodes wait, reaching with nothing to reach, until their batch
ends. Untrained policies have ``train_seed`` -1; the random policy's own generator is seeded 0.

Policies are registered baselines (:mod:`octobench.bench.core.baselines`) or outside policies given by
their import path ``module:factory`` (:mod:`octobench.bench.core.outside`); :func:`evaluate_policy`
also takes a policy object (``octobench.evaluate``).
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

import octobench.envs
from octobench.bench.core.baselines import Policy, registered
from octobench.bench.core.executors import Executor, LocalExecutor
from octobench.bench.core.metrics import record_metrics
from octobench.bench.core.outside import OutsidePolicy, resolve
from octobench.bench.core.results import EpisodeStore, read_manifest
from octobench.envs import EnvInfo
from octobench.provenance import write_manifest
from octobench.tasks import conditions

EPISODE_SEED_BASE = 0
#: Tuning sweeps (``octobench sweep --validation``) evaluate on episode seeds
#: ``VALIDATION_SEED_BASE + k``: disjoint from the benchmark's (0, 1, ...) and below every training
#: episode's seed (1,000,003 and up), so that settings are chosen on episodes no board reports.
VALIDATION_SEED_BASE = 100_000


def default_envs() -> tuple[str, ...]:
    """What ``octobench bench`` runs with no arguments: the benchmarked ids
    (``EnvSpec.benchmarked``, the static ones: dynamic ids are opt-in, a 4-arm dynamic episode
    takes seconds, not milliseconds)."""
    return octobench.envs.benchmarked_ids()


@dataclass(frozen=True)
class BenchConfig:
    envs: tuple[str, ...] = field(default_factory=default_envs)
    policies: tuple[str, ...] | None = None
    """Registered baselines and outside policies (``module:factory``) to run where compatible
    (incompatible pairs are skipped); None: every registered baseline."""
    episodes: int = 100
    train_seeds: tuple[int, ...] | None = None
    """Checkpoint seeds of trained policies (None: every shipped one)."""
    batch_size: int = 100
    checkpoints: dict[str, str] = field(default_factory=dict)
    """Optional "policy|env_id|seed" -> checkpoint file overrides (for an untrained or outside
    policy: the checkpoint its factory is given, evaluated as that training seed)."""

    def __post_init__(self) -> None:
        for env_id in self.envs:
            octobench.envs.spec(env_id)  # KeyError naming the registered ids
        if self.policies is None:
            object.__setattr__(self, "policies", tuple(registered()))
        for name in self.policies:
            resolve(name)  # KeyError / ValueError naming the policy
        for name in ("episodes", "batch_size"):
            value = getattr(self, name)
            if not (isinstance(value, int) and not isinstance(value, bool) and value >= 1):
                raise ValueError(f"{name} = {value!r} is invalid: expected an integer >= 1")

    @property
    def episode_seeds(self) -> list[int]:
        return [EPISODE_SEED_BASE + k for k in range(self.episodes)]


@dataclass(frozen=True)
class Unit:
    env_id: str
    policy: str
    """The registered baseline or outside policy that acts."""
    train_seed: int
    checkpoint: Path | None
    variant: str = ""
    """A sweep's training settings (``octobench sweep --set``), e.g. ``learning_rate=0.001``;
    empty for the benchmark's own units."""
    snapshot: int | None = None
    """A sweep's snapshot (``octobench sweep --snapshots``): the env steps asked of it; None: the
    training's final checkpoint."""

    @property
    def name(self) -> str:
        """The records' ``policy``: the policy, with its variant in brackets if it has one and
        ``@<env steps>`` for a snapshot (``ppo-central@250000``)."""
        name = f"{self.policy}[{self.variant}]" if self.variant else self.policy
        return name if self.snapshot is None else f"{name}@{self.snapshot}"


def units(config: BenchConfig) -> tuple[list[Unit], list[str]]:
    """The (env, policy, seed) units to evaluate, and notes on what was skipped and why."""
    out, skipped = [], []
    for env_id in config.envs:
        info = EnvInfo.of(env_id)
        for name in config.policies:
            spec = resolve(name)
            if not spec.supports(info):
                continue
            if not spec.trains:
                given = {int(key.rpartition("|")[2]): Path(path)
                         for key, path in config.checkpoints.items()
                         if key.rpartition("|")[0] == f"{name}|{env_id}"}
                out += [Unit(env_id, name, seed, path) for seed, path in sorted(given.items())] \
                    or [Unit(env_id, name, -1, None)]
                continue
            trained_on = spec.checkpoint_env(env_id)
            seeds = config.train_seeds if config.train_seeds is not None else \
                spec.shipped_seeds(trained_on)
            for seed in seeds:
                key = f"{name}|{env_id}|{seed}"
                path = Path(config.checkpoints[key]) if key in config.checkpoints else \
                    spec.checkpoint_path(trained_on, seed)
                if path.is_file():
                    out.append(Unit(env_id, name, seed, path))
                else:
                    skipped.append(f"{name} on {env_id} seed {seed}: no checkpoint at {path}")
            if not seeds:
                skipped.append(f"{name} on {env_id}: no shipped checkpoints")
    return out, skipped


#: Per-episode values :func:`evaluate_detailed` adds to the records.
DETAILS = ("arm_returns", "tip_distance")


def evaluate(unit: Unit, episode_seeds: list[int], batch_size: int = 100,
             policy: Policy | None = None) -> list[dict]:
    """Episode records of one unit on ``episode_seeds`` (``policy``: act with this object instead
    of the one ``unit.policy`` builds)."""
    return evaluate_detailed(unit, episode_seeds, batch_size, policy=policy)[0]


def evaluate_detailed(unit: Unit, episode_seeds: list[int], batch_size: int = 100,
                      overrides: dict | None = None, policy: Policy | None = None
                      ) -> tuple[list[dict], dict[str, np.ndarray]]:
    """:func:`evaluate`, plus per-episode values the records do not hold (``DETAILS``):
    ``arm_returns`` (episodes, arms), each arm's own undiscounted return
    (``ForagingTask.arm_returns``; a row sums to the record's ``return``), and ``tip_distance``
    (episodes,), the sum over the episode's steps and arms of the distance (L0) of the arm's tip
    from its base when the step ends (the one figure that moves with the arm's physics, muscle
    forces, simulator, contact and reflex, when no capture changes; ``octobench check``).

    ``overrides`` are ``make_batch`` overrides (ForagingConfig fields), applied to the env and to
    what the policy is told of it, except ``arm``: an ArmConfig given there is simulated under
    the shipped NN-ES and workspace, which were built for the default arm, and ``controller``:
    an NNESController the arms reach with instead of the shipped one (``octobench check``
    mutates constants this way)."""
    overrides = dict(overrides or {})
    simulated = {k: overrides.pop(k) for k in ("arm", "controller") if k in overrides}
    info = EnvInfo.of(unit.env_id, **overrides)
    if policy is None:
        policy = resolve(unit.policy).build(info, unit.checkpoint, 0)
    overrides.update(simulated)
    records: list[dict] = []
    details: dict[str, list[np.ndarray]] = {name: [] for name in DETAILS}
    for start in range(0, len(episode_seeds), batch_size):
        chunk = episode_seeds[start:start + batch_size]
        chunk_records, chunk_details = _run_batch(unit, info, policy, chunk, overrides)
        records += chunk_records
        for name, values in chunk_details.items():
            details[name].append(values)
    empty = {"arm_returns": np.zeros((0, info.config.n_arms)), "tip_distance": np.zeros(0)}
    return records, {name: np.concatenate(v) if v else empty[name] for name, v in details.items()}


def eval_unit(policy: str, env_id: str, checkpoint: str | Path | None = None, seed: int = 0) -> Unit:
    """The unit ``octobench eval --policy NAME --env ID`` evaluates: an untrained policy with train seed -1; a
    trained baseline from ``checkpoint``, else from its shipped checkpoint of training seed
    ``seed``; an outside policy given a ``checkpoint`` counts as training seed ``seed``."""
    spec = resolve(policy)
    if not spec.supports(EnvInfo.of(env_id)):
        raise ValueError(f"{policy} does not support {env_id}; see `octobench envs` and the "
                         f"baselines registry")
    ckpt = Path(checkpoint) if checkpoint else None
    if ckpt is None and spec.trains:
        ckpt = spec.checkpoint_path(spec.checkpoint_env(env_id), seed)
        if not ckpt.is_file():
            raise FileNotFoundError(f"no shipped checkpoint {ckpt}; pass --checkpoint")
    return Unit(env_id, policy, seed if ckpt else -1, ckpt)


def evaluate_policy(policy: str | Any, env_id: str, episodes: int = 100, *,
                    checkpoint: str | Path | None = None, seed: int = 0, name: str | None = None,
                    batch_size: int = 100) -> list[dict]:
    """Episode records of one policy on ``env_id``, episode seeds 0..episodes-1 in batches of
    ``batch_size``, as the benchmark evaluates them. ``policy``: a registered baseline's name, an
    outside policy's import path ``module:factory`` (:func:`eval_unit`: ``checkpoint`` and
    ``seed``), or a policy object of either form (recorded as ``name``, default its class name,
    train seed -1; a ``supports(info)`` method of it is asked first)."""
    config = BenchConfig(envs=(env_id,), policies=(policy,) if isinstance(policy, str) else (),
                         episodes=episodes, batch_size=batch_size)
    if isinstance(policy, str):
        return evaluate(eval_unit(policy, env_id, checkpoint, seed), config.episode_seeds, batch_size)
    info = EnvInfo.of(env_id)
    name = name or type(policy).__name__
    supports = getattr(policy, "supports", None)
    if callable(supports) and not supports(info):
        raise ValueError(f"{name} does not support {env_id} (its supports(info) is false)")
    return evaluate(Unit(env_id, name, -1, None), config.episode_seeds, batch_size,
                    policy=OutsidePolicy(policy, info, name))


def _make_batch(env_id: str, num_envs: int, overrides: dict):
    """``octobench.envs.make_batch`` with ``overrides``; an ``arm`` among them keeps the shipped
    controller and workspace of the default arm (loading them for another arm would refuse), a
    ``controller`` replaces the shipped NN-ES (a callable: is given the env's shipped NN-ES and
    returns the one to use)."""
    overrides = dict(overrides)
    controller = overrides.pop("controller", None)
    if "arm" not in overrides and controller is None:
        return octobench.envs.make_batch(env_id, num_envs, **overrides)
    from octobench.envs import EndToEndBatch, ForagingBatch
    from octobench.envs.core import shipped_controller, shipped_workspace
    from octobench.sim import ArmConfig

    spec = octobench.envs.spec(env_id)
    batch_class = EndToEndBatch if spec.control == "end-to-end" else ForagingBatch
    config = spec.config(**overrides)
    shipped = shipped_controller(ArmConfig(), config.nnes_weights)
    # a callable changes the env's own weights (octobench check's shifts)
    controller = controller(shipped) if callable(controller) else controller or shipped
    return batch_class(config, num_envs, controller=controller,
                       workspace=shipped_workspace(ArmConfig()))


def _run_batch(unit: Unit, info: EnvInfo, policy: Policy, seeds: list[int],
               overrides: dict | None = None) -> tuple[list[dict], dict[str, np.ndarray]]:
    batch = _make_batch(unit.env_id, len(seeds), overrides or {})
    cfg = batch.config
    batch.reset(seeds=seeds)
    done = np.zeros(len(seeds), dtype=bool)
    stats: dict[str, np.ndarray] = {}
    arm_returns = np.zeros((len(seeds), cfg.n_arms))
    tip_distance = np.zeros(len(seeds))
    start = time.perf_counter()
    while not done.all():
        actions = np.asarray(policy.act(batch.observations()))
        if done.any():  # finished episodes idle (their metrics are already taken)
            actions = actions.copy()
            actions[done] = 0
        try:
            out = batch.step(actions)
        except ValueError as exc:  # the batch names the row, arm and value at fault
            raise ValueError(f"policy {unit.name!r} on {unit.env_id}: {exc}") from exc
        newly = (out.terminated | out.truncated) & ~done
        tips = out.shapes[:, :, :, -1] - out.shapes[:, :, :, 0]      # (B, I, 2), L0
        tip_distance[~done] += np.hypot(tips[..., 0], tips[..., 1]).sum(axis=1)[~done]
        for name, values in out.episode.items():
            if name != "arm_return":
                stats.setdefault(name, np.zeros(len(seeds)))[newly] = values[newly]
        arm_returns[newly] = out.episode["arm_return"][newly]
        done |= newly
    wall = (time.perf_counter() - start) / len(seeds)
    met = conditions(cfg.n_obstacles, cfg.physics, batch.control)
    records = [{"env_id": unit.env_id, "policy": unit.name, "train_seed": unit.train_seed,
                "episode_seed": int(seed),
                **record_metrics({name: values[k] for name, values in stats.items()},
                                 cfg.n_food, cfg.gamma, wall, met)}
               for k, seed in enumerate(seeds)]
    return records, {"arm_returns": arm_returns, "tip_distance": tip_distance}


def run_units(store: EpisodeStore, todo: list[Unit], seeds: list[int], batch_size: int,
              executor: Executor | None = None, progress: bool = True) -> list[dict]:
    """Evaluate the episodes of ``todo`` on ``seeds`` that ``store`` lacks, each unit one call of
    ``executor`` (None: local), storing each unit's records as soon as it finishes. Returns the
    failed units, ``{"unit": key, "error": ...}``; the others are stored whatever failed."""
    done = store.done_keys()
    work = {}
    for unit in todo:
        missing = [s for s in seeds if (unit.env_id, unit.name, unit.train_seed, s) not in done]
        if missing:
            work[unit] = missing
    failed = []
    executor = executor or LocalExecutor()
    finished = executor.map(evaluate, sorted(work, key=unit_cost, reverse=True),
                            lambda unit: (unit, work[unit], batch_size))
    bar = tqdm(total=len(todo), initial=len(todo) - len(work), desc="bench", unit="unit",
               disable=None if progress else True)
    with bar:
        for unit, outcome in finished:
            if outcome.ok:
                store.append(outcome.value)
            else:
                failed.append({"unit": unit_key(unit), "error": outcome.error})
            bar.update()
    return failed


def unit_key(unit: Unit) -> str:
    """``env_id|policy|train_seed``, as tables, ``--only`` and failure reports name a unit."""
    return f"{unit.env_id}|{unit.name}|{unit.train_seed}"


def unit_cost(unit: Unit) -> float:
    """A unit's relative cost, for the order the executors start units in (the longest first,
    so that the last worker to finish is not the one that drew the longest unit last): arms x
    (50 in dynamic physics)."""
    config = octobench.envs.spec(unit.env_id).config()
    return config.n_arms * (50.0 if config.physics == "dynamic" else 1.0)


def run_bench(config: BenchConfig, run_dir: Path, resume: bool = False, progress: bool = True,
              executor: Executor | None = None) -> tuple[EpisodeStore, dict, list[str]]:
    """Evaluate every unit into ``run_dir`` (records + manifest) on ``executor`` (None: local).
    ``resume`` continues a run directory with the same config, whichever executor started it;
    without it the directory must not hold a run yet. The manifest's ``failed`` lists the units
    that raised (their error included); ``--resume`` retries them."""
    run_dir = Path(run_dir)
    manifest_config = {**dataclasses.asdict(config), "episode_seeds": config.episode_seeds}
    check_resumable(run_dir, manifest_config, resume)
    executor = executor or LocalExecutor()
    store = EpisodeStore(run_dir)
    todo, skipped = units(config)
    seeds = config.episode_seeds
    started = write_manifest(run_dir, {"config": manifest_config, "seeds": seeds,
                                       "skipped": skipped})
    start = time.perf_counter()
    failed = run_units(store, todo, seeds, config.batch_size, executor, progress)
    # The commit and time the run started from: the tree may change while it runs.
    manifest = write_manifest(run_dir, {"config": manifest_config, "seeds": seeds,
                                        "skipped": skipped, "git": started["git"],
                                        "created": started["created"],
                                        "wall_time_s": time.perf_counter() - start,
                                        **executor.describe(), "failed": failed,
                                        "units": [dataclasses.asdict(u) | {"checkpoint": str(u.checkpoint)}
                                                  for u in todo]})
    return store, manifest, skipped


def check_resumable(run_dir: Path, config: dict, resume: bool) -> None:
    """A new run needs a directory without a run; ``resume`` needs one holding a run of the same
    ``config`` (compared as JSON reads it back: tuples become lists)."""
    if not (run_dir / "manifest.json").exists():
        return
    if not resume:
        raise FileExistsError(f"{run_dir} already holds a run; pass --resume to continue it "
                              f"or choose another --run-id")
    previous = read_manifest(run_dir)["config"]
    if as_json(previous) != as_json(config):
        raise ValueError(f"{run_dir} holds a run with another config; resume needs the same "
                         f"arguments (stored: {previous})")


def as_json(config: dict) -> dict:
    """``config`` as it reads back from a manifest (tuples become lists, paths strings)."""
    import json

    return json.loads(json.dumps(config, default=str))
