"""benchmarl-mappo, benchmarl-ippo, benchmarl-qmix: BenchMARL's actors, trained by
``python -m octobench.integrations.benchmarl`` (or ``octobench train``/``sweep``, through
:func:`train`) and loaded here with plain torch (no BenchMARL).

The checkpoint (``octobench.integrations.benchmarl.export_policy``, format 1, kind
``octobench-benchmarl``) holds one ``nn.Sequential`` state dict per distinct actor network (one
when the arms share parameters, BenchMARL's default, else one per arm), the layer sizes, the
activation's ``torch.nn`` class name and the output: MAPPO's and IPPO's logits or QMIX's Q-values.
Each arm acts from its own observation.

Decision: MAPPO and IPPO act by sampling from their logits (a generator seeded by the builder's
seed), QMIX greedily (the argmax of its Q-values, its policy without the training's epsilon);
``deterministic=True`` gives the argmax for all (BenchMARL's own evaluation action; ties go to
the lower action). Why, as for the PPO baselines (baselines/ppo.py): an empty reach leaves the
state unchanged, so a deterministic policy that reaches with nothing in reach repeats itself to
the end of the episode. Measured on the first, 10-minute MAPPO run (forage-2arm-v0, seed 0,
since retrained; the benchmark's 100 episodes): food collected median 5% [0, 10] with the
argmax, 65% [54, 75] sampled (ppo-decentral: 65%), net energy 2.6 against 21.9.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch

import octobench.envs
from octobench.bench.baselines import env_name
from octobench.envs import EnvInfo
from octobench.files import load_versioned
from octobench.fixed_order import FixedOrderMLP, sample_categorical

ALGORITHMS = ("mappo", "ippo", "qmix")
#: The algorithms whose actor is a distribution the baseline samples from (the others: argmax).
SAMPLED = ("mappo", "ippo")
KIND, FORMAT_VERSION = "octobench-benchmarl", 1
#: The activations a checkpoint may name (``torch.nn`` classes without arguments).
ACTIVATIONS = ("Tanh", "ReLU", "ELU", "LeakyReLU", "GELU", "SiLU", "Sigmoid", "Mish", "Softplus")
REQUIRED = ("algorithm", "env_id", "output", "layer_sizes", "activation", "share_params", "n_agents",
            "actor_state_dicts")


def _read(path: Path) -> dict:
    payload = torch.load(path, map_location="cpu", weights_only=True)
    if not isinstance(payload, dict) or payload.get("kind") != KIND:
        raise ValueError(f"not a BenchMARL policy checkpoint (no kind {KIND!r})")
    return payload


def load_checkpoint(path: Path) -> dict:
    """The checkpoint dict, or ValueError naming the file and what is wrong with it."""
    payload = dict(load_versioned(path, _read, what="BenchMARL policy checkpoint",
                                  version=FORMAT_VERSION))
    missing = [k for k in REQUIRED if k not in payload]
    if missing:
        raise ValueError(f"{path} lacks the entries {missing}")
    if payload["activation"] not in ACTIVATIONS:
        raise ValueError(f"{path}: activation {payload['activation']!r} is not one of {ACTIVATIONS}")
    expected = 1 if payload["share_params"] else payload["n_agents"]
    if len(payload["actor_state_dicts"]) != expected:
        raise ValueError(f"{path}: {len(payload['actor_state_dicts'])} actor networks, expected "
                         f"{expected} (share_params={payload['share_params']})")
    return payload


def mlp(sizes: list[int], activation: str) -> torch.nn.Sequential:
    """Linear layers of ``sizes`` with ``activation`` between them (none after the last)."""
    layers: list[torch.nn.Module] = []
    for j, (n_in, n_out) in enumerate(zip(sizes[:-1], sizes[1:], strict=True)):
        layers.append(torch.nn.Linear(n_in, n_out))
        if j < len(sizes) - 2:
            layers.append(getattr(torch.nn, activation)())
    return torch.nn.Sequential(*layers)


class BenchmarlPolicy:
    """A BenchMARL actor: ``act((B, I, obs)) -> (B, I)`` int64, sampled from its logits
    (MAPPO, IPPO; a generator seeded ``seed``) or the argmax (QMIX, or ``deterministic=True``)."""

    def __init__(self, checkpoint: Path, env_id: str | None = None, seed: int = 0,
                 deterministic: bool | None = None) -> None:
        payload = load_checkpoint(Path(checkpoint))
        if env_id is not None and payload["env_id"] != env_id:
            raise ValueError(f"{checkpoint} was trained on {payload['env_id']!r}, not {env_id!r}")
        self.algorithm, self.env_id = payload["algorithm"], payload["env_id"]
        self.share_params, self.n_agents = bool(payload["share_params"]), int(payload["n_agents"])
        self.stats = payload.get("stats", {})
        self.nets = []
        for state in payload["actor_state_dicts"]:
            net = mlp(list(payload["layer_sizes"]), payload["activation"])
            try:
                net.load_state_dict(state)
            except RuntimeError as exc:
                raise ValueError(f"{checkpoint}: the actor weights do not fit the layer sizes "
                                 f"{payload['layer_sizes']}: {exc}") from exc
            self.nets.append(FixedOrderMLP.from_torch(net))
        self.deterministic = self.algorithm not in SAMPLED if deterministic is None else deterministic
        self.generator = torch.Generator().manual_seed(seed)

    def outputs(self, observations: np.ndarray) -> np.ndarray:
        """(B, I, obs) -> (B, I, 2) float32: the logits (MAPPO, IPPO) or Q-values (QMIX), through
        the fixed-order evaluator (the same bits on any CPU and for any batch)."""
        obs = np.asarray(observations, dtype=np.float32)
        if obs.ndim != 3 or obs.shape[1] != self.n_agents:
            raise ValueError(f"observations of shape {tuple(obs.shape)}: expected (B, "
                             f"{self.n_agents}, obs)")
        b, i = obs.shape[:2]
        if self.share_params:
            return self.nets[0](obs.reshape(b * i, -1)).reshape(b, i, -1)
        return np.stack([net(obs[:, k]) for k, net in enumerate(self.nets)], axis=1)

    def act(self, observations: np.ndarray) -> np.ndarray:
        outputs = self.outputs(observations)
        if self.deterministic:
            return outputs.argmax(axis=-1).astype(np.int64)
        u = torch.rand(outputs.shape[:-1], generator=self.generator).numpy()  # one per (episode, arm)
        return sample_categorical(outputs, u)


def build(info: EnvInfo, checkpoint: Path | None, seed: int) -> BenchmarlPolicy:
    """The registry's builder: the checkpoint of ``info``'s checkpoint env, sampling with a
    generator seeded ``seed`` (MAPPO, IPPO)."""
    if checkpoint is None:
        raise ValueError(f"a trained policy needs a checkpoint for {info.env_id}")
    return BenchmarlPolicy(checkpoint, octobench.envs.spec(info.env_id).checkpoint_env, seed=seed)


def supports(name: str, checkpoints: Path, info: EnvInfo) -> bool:
    """Hierarchical ids whose checkpoint env has shipped checkpoints of ``name``."""
    if info.control != "hierarchical":
        return False
    directory = Path(checkpoints) / name / env_name(octobench.envs.spec(info.env_id).checkpoint_env)
    return directory.is_dir() and any(directory.glob("seed_*.pt"))


def train(algorithm: str, **kwargs):
    """The registry's ``train``: ``octobench.integrations.benchmarl.train_baseline`` (imported
    when called: it needs the extra ``octobench[benchmarl]``)."""
    from octobench.integrations.benchmarl import train_baseline

    return train_baseline(algorithm, **kwargs)
