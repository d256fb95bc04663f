"""PPO baselines on rsl-rl-lib (docs/protocol.md 7): centralised, decentralised per-arm, and end-to-end.

- ``ppo-central``: one policy maps the joint observation (every arm's, arm 0 first) to the joint
  action, one categorical head per arm. The paper's network: actor 32x32x16 ReLU, critic sharing
  the actor's first two layers with its own 16-unit layer (``shared_trunk``). The critic reads
  the global state, which equals the joint observation (docs/protocol.md 5.5), so the trunk can be shared.
  Decision: the shipped runs give the critic its own 32x32x16 network instead
  (``shared_trunk=False`` in :data:`SCENARIO_SETTINGS`; the paper's trunk stays the config
  default): with the trunk shared, runs stalled (2 arms: 50-61% of the food against 67-75%),
  presumably because the critic's large returns dominate the shared layers. On 1 arm ppo-central
  is then ppo-decentral exactly (one row per episode, state() = the observation): the same seed
  trains the same weights.
- ``ppo-decentral``: one shared-parameter policy acts for every arm from its own observation;
  (episode, arm) pairs are the rsl-rl rows; the critic is centralised on ``state()``.
- ``e2e``: Gaussian PPO on ``octobench/forage-1arm-e2e-v0`` (activation coefficients + crawl score).

Training seeds torch; the training episodes are drawn from env seeds ``TRAIN_SEED_BASE * (seed +
1) + row`` (disjoint from the evaluation seeds). Evaluation samples from the policy with its own
seeded generator. Decision: not the mode, because a deterministic policy that reaches with nothing
in reach sees the same observation again and repeats itself until the episode ends (an empty reach
leaves the state unchanged); the trained policies lean on their randomness there (measured on
one 500-iteration 1-arm run: 97% of the food sampled, 35% with the mode). ``deterministic=True``
gives the mode.
Checkpoints are small dicts of our own format
(:data:`FORMAT_VERSION`, env id, full config, actor weights, training statistics).
"""

from __future__ import annotations

import contextlib
import dataclasses
import io
import json
import shutil
import time
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, field
from itertools import chain
from pathlib import Path

import numpy as np
import pandas as pd
import torch
from tensordict import TensorDict
from tqdm import tqdm

import octobench.envs
from baselines.ppo_settings import (  # noqa: F401  (baselines.ppo's names, as before the split)
    CONTROL,
    POLICIES,
    SCENARIO_SETTINGS,
    PPOConfig,
    check_supported,
    settings_for,
    supports,
)
from octobench import numeric_mode
from octobench.bench.baselines import TrainResult as BaselineTrainResult
from octobench.bench.baselines import snapshot_iterations
from octobench.envs import RslRlVecEnv
from octobench.files import atomic_write_bytes, load_versioned
from octobench.fixed_order import FixedOrderMLP, sample_categorical, standard_normal

FORMAT_VERSION = 1
TRAIN_SEED_BASE = 1_000_003


def _train_cfg(config: PPOConfig, critic_group: str) -> dict:
    distribution = ({"class_name": "baselines.distributions:CategoricalDistribution"}
                    if config.discrete else
                    {"class_name": "GaussianDistribution", "init_std": config.init_std})
    return {
        "num_steps_per_env": config.num_steps_per_env,
        "save_interval": 10**9,
        "obs_groups": {"actor": ["policy"], "critic": [critic_group]},
        "logger": "tensorboard",
        "algorithm": {"class_name": "PPO", "learning_rate": config.learning_rate,
                      "entropy_coef": config.entropy_coef, "gamma": config.gamma,
                      "value_loss_coef": config.value_loss_coef,
                      "lam": config.lam, "num_learning_epochs": config.num_learning_epochs,
                      "num_mini_batches": config.num_mini_batches},
        "actor": {"class_name": "MLPModel", "hidden_dims": list(config.actor_hidden),
                  "activation": "relu", "obs_normalization": config.obs_normalization,
                  "distribution_cfg": distribution},
        "critic": {"class_name": "MLPModel", "hidden_dims": list(config.critic_hidden),
                   "activation": "relu", "obs_normalization": config.obs_normalization},
    }


def _share_trunk(alg, n_layers: int = 2) -> None:
    """Alias the critic's first ``n_layers`` linear layers to the actor's and rebuild the
    optimizer over the unique parameters (the paper's shared actor-critic trunk)."""
    actor_linear = [i for i, m in enumerate(alg.actor.mlp) if isinstance(m, torch.nn.Linear)]
    critic_linear = [i for i, m in enumerate(alg.critic.mlp) if isinstance(m, torch.nn.Linear)]
    for a, c in zip(actor_linear[:n_layers], critic_linear[:n_layers], strict=True):
        alg.critic.mlp[c] = alg.actor.mlp[a]
    unique = list({id(p): p for p in chain(alg.actor.parameters(), alg.critic.parameters())}.values())
    alg.optimizer = torch.optim.Adam(unique, lr=alg.learning_rate)


class _ProgressVecEnv(RslRlVecEnv):
    """The adapter with a tqdm bar over environment steps."""

    bar: tqdm | None = None

    def step(self, actions: torch.Tensor):
        out = super().step(actions)
        if self.bar is not None:
            self.bar.update(1)
        return out


@dataclass
class TrainResult:
    checkpoint: Path
    wall_s: float
    env_steps: int
    """Episode steps simulated (rows x steps; per-arm rows count once per episode)."""
    stats: dict = field(default_factory=dict)
    snapshots: tuple[tuple[int, int, Path], ...] = ()
    """(asked env steps, env steps trained, file) of the policies saved on the way."""


def train(config: PPOConfig, out_dir: Path, progress: bool = True,
          snapshot_at: Sequence[int] = ()) -> TrainResult:
    """Train, write ``out_dir/checkpoint.pt`` (atomically) and TensorBoard logs under
    ``out_dir/tensorboard``; with ``snapshot_at`` (env steps) also ``snapshot_<steps>.pt``, the
    policy after the first iteration that reaches each (``snapshot_iterations``; the weights a
    training of that many iterations ends with). Runs on one torch thread, so it is
    deterministic from ``config.seed`` on this machine; in a process started in the pinned numeric mode
    (``octobench train``; docs/protocol.md, "What rebuilds bit for bit") on any x86-64 CPU. The
    stats record the mode and the CPU. A policy that cannot act in ``config.env_id`` raises
    ValueError first."""
    check_supported(config)
    threads = torch.get_num_threads()
    torch.set_num_threads(numeric_mode.TORCH_THREADS)
    try:
        return _train(config, Path(out_dir), progress, tuple(snapshot_at))
    finally:
        torch.set_num_threads(threads)


def _train(config: PPOConfig, out_dir: Path, progress: bool, snapshot_at: tuple[int, ...]
           ) -> TrainResult:
    from rsl_rl.runners import OnPolicyRunner

    out_dir.mkdir(parents=True, exist_ok=True)
    shutil.rmtree(out_dir / "tensorboard", ignore_errors=True)  # one run per directory
    torch.manual_seed(config.seed)  # numpy: the envs draw from their own seeded generators
    env = _ProgressVecEnv(config.env_id, config.num_envs, rows=config.rows,
                          seed=TRAIN_SEED_BASE * (config.seed + 1),
                          reward="team" if config.team_reward else "own")
    shared = config.shared_trunk and config.policy == "ppo-central"
    per_iteration = config.num_steps_per_env * config.num_envs
    wanted = snapshot_iterations(snapshot_at, per_iteration, config.iterations)
    snapshots: list[tuple[int, int, Path]] = []
    start = time.perf_counter()
    total = config.iterations * config.num_steps_per_env
    with (tqdm(total=total, desc=f"{config.policy} {config.env_id} seed {config.seed}",
               disable=not progress, unit="step") as bar,
          contextlib.redirect_stdout(io.StringIO())):  # rsl-rl prints every iteration
        runner = OnPolicyRunner(env, _train_cfg(config, "policy" if shared else "critic"),
                                log_dir=str(out_dir / "tensorboard"), device="cpu")
        if shared:
            _share_trunk(runner.alg)
        runner.logger.git_status_repos = []  # rsl-rl would run git diff on our checkout
        env.bar = bar

        def save_snapshot(runner, it: int, *_) -> None:  # rsl-rl's iteration callback
            done = it + 1
            if done in wanted:
                path = out_dir / f"snapshot_{wanted[done]}.pt"
                save_checkpoint(path, config, runner.alg.actor, env,
                                {"env_steps": done * per_iteration, "iterations": done,
                                 "numeric_mode": numeric_mode.describe()})
                snapshots.append((wanted[done], done * per_iteration, path))

        runner.iteration_callbacks.append(save_snapshot)
        runner.learn(config.iterations)
    for extra in (out_dir / "tensorboard").glob("model_*.pt"):  # rsl-rl's own, with optimizer
        extra.unlink()
    wall = time.perf_counter() - start
    env_steps = total * config.num_envs
    stats = {"wall_s": wall, "env_steps": env_steps, "iterations": config.iterations,
             "numeric_mode": numeric_mode.describe()}
    path = out_dir / "checkpoint.pt"
    save_checkpoint(path, config, runner.alg.actor, env, stats)
    return TrainResult(path, wall, env_steps, stats, tuple(snapshots))


def train_baseline(policy: str, *, env_id: str, seed: int, iterations: int | None, out_dir: Path,
                   progress: bool = True, overrides: Mapping[str, object] | None = None,
                   snapshot_at: Sequence[int] = ()) -> BaselineTrainResult:
    """``octobench train --policy NAME --env ID`` (the registry's ``train``): :meth:`PPOConfig.for_env` with
    ``iterations`` (None: :attr:`PPOConfig.iterations`) and ``overrides`` (PPOConfig fields,
    ``--set``; lists become tuples), trained into ``out_dir``."""
    iterations = iterations or PPOConfig.iterations
    settings = {name: tuple(v) if isinstance(v, list) else v for name, v in (overrides or {}).items()}
    fixed = {"policy", "env_id", "seed", "iterations"}
    allowed = sorted(f.name for f in dataclasses.fields(PPOConfig) if f.name not in fixed)
    unknown = sorted(set(settings) - set(allowed))
    if unknown:
        raise ValueError(f"training settings {unknown} are invalid for {policy}: expected PPOConfig "
                         f"fields {allowed}")
    config = PPOConfig.for_env(policy, env_id, seed=seed, iterations=iterations, **settings)
    result = train(config, out_dir, progress=progress, snapshot_at=snapshot_at)
    return BaselineTrainResult(checkpoint=result.checkpoint, iterations=iterations,
                               snapshots=result.snapshots,
                               env_steps=result.env_steps, wall_s=result.wall_s, stats=result.stats,
                               config=json.loads(json.dumps(config.__dict__, default=list)),
                               curves=read_curves(Path(out_dir) / "tensorboard"))


#: TensorBoard tags kept as learning curves, and their metric names. rsl-rl-lib 6 logs
#: ``Training/mean_reward``; logs written under 5.x (the shipped curves) say ``Train/mean_reward``.
CURVE_TAGS = {"Episode/food_collected_pct": "food_collected_pct",
              "Episode/net_energy": "net_energy", "Training/mean_reward": "mean_reward",
              "Train/mean_reward": "mean_reward"}


def read_curves(tensorboard_dir: Path) -> pd.DataFrame:
    """Learning curves (columns step, metric, value) from a run's TensorBoard log."""
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    events = EventAccumulator(str(tensorboard_dir))
    events.Reload()
    present = set(events.Tags()["scalars"])
    rows = [(e.step, name, e.value) for tag, name in CURVE_TAGS.items() if tag in present
            for e in events.Scalars(tag)]
    return pd.DataFrame(rows, columns=["step", "metric", "value"])


def save_checkpoint(path: Path, config: PPOConfig, actor: torch.nn.Module, env: RslRlVecEnv,
                    stats: dict) -> None:
    obs = env.get_observations()
    payload = {"format_version": FORMAT_VERSION, "kind": "octobench-ppo",
               "env_id": config.env_id, "config": asdict(config),
               "obs_dim": int(obs["policy"].shape[1]), "num_actions": int(env.num_actions),
               "actor_state_dict": actor.state_dict(), "stats": stats}
    buffer = io.BytesIO()
    torch.save(payload, buffer)
    atomic_write_bytes(path, buffer.getvalue())


def _read_checkpoint(path: Path) -> dict:
    payload = torch.load(path, map_location="cpu", weights_only=True)
    if not isinstance(payload, dict) or payload.get("kind") != "octobench-ppo":
        raise ValueError("not an octobench PPO checkpoint (no kind 'octobench-ppo')")
    return payload


def load_checkpoint(path: Path) -> dict:
    """The checkpoint dict, or ``ValueError`` naming the file and what is wrong with it."""
    payload = dict(load_versioned(path, _read_checkpoint, what="octobench PPO checkpoint",
                                  version=FORMAT_VERSION))
    missing = [k for k in ("env_id", "config", "obs_dim", "num_actions", "actor_state_dict")
               if k not in payload]
    if missing:
        raise ValueError(f"{path} lacks the entries {missing}")
    return payload


class PPOPolicy:
    """A trained PPO actor: ``act((B, I, obs)) -> actions``, sampled from a generator seeded
    ``seed`` (or the mode with ``deterministic=True``)."""

    def __init__(self, checkpoint: Path, env_id: str | None = None, seed: int = 0,
                 deterministic: bool = False) -> None:
        from rsl_rl.models import MLPModel

        payload = load_checkpoint(checkpoint)
        if env_id is not None and payload["env_id"] != env_id:
            raise ValueError(f"{checkpoint} was trained on {payload['env_id']!r}, not {env_id!r}")
        fields = {f.name for f in dataclasses.fields(PPOConfig)}
        cfg = {k: tuple(v) if isinstance(v, list) else v for k, v in payload["config"].items()
               if k in fields}
        self.config = PPOConfig(**cfg)
        self.env_id = payload["env_id"]
        self.stats = payload.get("stats", {})
        dummy = TensorDict({"policy": torch.zeros(1, payload["obs_dim"])}, batch_size=[1])
        actor_cfg = _train_cfg(self.config, "policy")["actor"]
        actor_cfg.pop("class_name")
        self.actor = MLPModel(dummy, {"actor": ["policy"]}, "actor", payload["num_actions"],
                              **actor_cfg)
        try:
            self.actor.load_state_dict(payload["actor_state_dict"])
        except RuntimeError as exc:
            raise ValueError(f"{checkpoint}: the actor weights do not fit the network its "
                             f"config describes: {exc}") from exc
        self.actor.eval()
        self._mlp, self._normalize, self._std = fixed_order_actor(self.actor, checkpoint)
        if not self.config.discrete:
            space = octobench.envs.make(self.env_id).action_space("arm_0")
            self._low, self._high = space.low, space.high
        self.deterministic = deterministic
        self.generator = torch.Generator().manual_seed(seed)
        self.noise = np.random.default_rng(seed)

    def act(self, observations: np.ndarray) -> np.ndarray:
        """The actor through the fixed-order evaluator (the same bits on any CPU and for any
        batch; docs/protocol.md, "Same numbers everywhere"); categorical heads sample with
        ``torch.rand`` uniforms, Gaussian actions add :func:`standard_normal` noise."""
        obs = np.asarray(observations, dtype=np.float32)
        b, i = obs.shape[:2]
        rows = obs.reshape(b * i, -1) if self.config.rows == "per_arm" else obs.reshape(b, -1)
        raw = self._mlp(self._normalize(rows))
        if self.config.discrete:  # (rows, categories, heads) logits, one head per arm
            logits = raw.reshape(len(rows), 2, -1).transpose(0, 2, 1)
            if self.deterministic:
                out = logits.argmax(axis=-1)
            else:
                out = sample_categorical(logits, torch.rand(logits.shape[:-1],
                                                            generator=self.generator).numpy())
            return out.reshape(b, i).astype(np.int64)
        out = raw if self.deterministic else raw + self._std * standard_normal(
            self.noise, raw.shape).astype(np.float32)
        return np.clip(out.reshape(b, i, -1), self._low, self._high)  # as the training adapter


def fixed_order_actor(actor, checkpoint: Path):
    """(mlp, normalize, std) of an rsl-rl actor: its layers as a :class:`FixedOrderMLP`, its
    observation normaliser as float32 numpy, and the Gaussian's std (None when categorical)."""
    layers = [m for m in actor.mlp if not isinstance(m, torch.nn.Unflatten)]
    try:
        mlp = FixedOrderMLP.from_torch(layers)
    except ValueError as exc:
        raise ValueError(f"{checkpoint}: the actor cannot be evaluated: {exc}") from exc
    norm = actor.obs_normalizer
    if isinstance(norm, torch.nn.Identity):
        def normalize(x):
            return x
    else:  # rsl-rl's EmpiricalNormalization: (x - mean) / (std + eps), float32
        mean, std = norm._mean.numpy().astype(np.float32), norm._std.numpy().astype(np.float32)
        denominator = std + np.float32(norm.eps)

        def normalize(x):
            return (x - mean) / denominator
    dist = actor.distribution
    std = None
    if hasattr(dist, "std_type"):
        if dist.std_type != "scalar":
            raise ValueError(f"{checkpoint}: std_type {dist.std_type!r} is not supported: "
                             f"expected 'scalar'")
        low, high = dist.std_range
        std = dist.std_param.detach().clamp(low, high).numpy().astype(np.float32)
    return mlp, normalize, std
