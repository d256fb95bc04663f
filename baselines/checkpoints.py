"""Where the shipped trained checkpoints live, and the command that rebuilds each.

``baselines/checkpoints/<policy>/<env name>/seed_<s>.pt`` (env name = the id without
``octobench/``), beside ``seed_<s>.json`` (the training statistics and the exact command) and
``seed_<s>.curves.csv`` (the learning curves read from the TensorBoard log).
"""

from __future__ import annotations

import importlib.resources
import re
from pathlib import Path

CHECKPOINTS = Path(str(importlib.resources.files("baselines") / "checkpoints"))


def env_name(env_id: str) -> str:
    return env_id.split("/", 1)[-1]


def checkpoint_dir(policy: str, env_id: str, root: Path = CHECKPOINTS) -> Path:
    return root / policy / env_name(env_id)


def checkpoint_path(policy: str, env_id: str, seed: int, root: Path = CHECKPOINTS) -> Path:
    return checkpoint_dir(policy, env_id, root) / f"seed_{seed}.pt"


def shipped_seeds(policy: str, env_id: str, root: Path = CHECKPOINTS) -> list[int]:
    """Training seeds with a checkpoint for (policy, env), sorted."""
    directory = checkpoint_dir(policy, env_id, root)
    if not directory.is_dir():
        return []
    found = (re.fullmatch(r"seed_(\d+)\.pt", p.name) for p in directory.iterdir())
    return sorted(int(m.group(1)) for m in found if m)


def train_command(policy: str, env_id: str, seed: int, iterations: int) -> str:
    """The CLI command that rebuilds a shipped checkpoint."""
    return f"octobench train {policy} {env_id} --seed {seed} --iterations {iterations} --ship"
