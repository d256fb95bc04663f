"""``octobench train``: one trainable baseline trained into a folder, and optionally shipped as
its checkpoint (docs/protocol.md 7). Each training of ``octobench sweep`` makes the same call
(:func:`train_run`), so both give the same weights.
"""

from __future__ import annotations

import json
from pathlib import Path

from octobench import provenance
from octobench.bench.core.baselines import baseline, env_name, registered, train_command
from octobench.bench.core.results import RESULTS
from octobench.envs import EnvInfo
from octobench.files import atomic_write_bytes, atomic_write_text


def train_run(policy: str, env_id: str, seed: int, iterations: int | None, out: Path,
              overrides: dict | None = None, progress: bool = False,
              snapshot_at: tuple[int, ...] = ()) -> dict:
    """Train one trainable baseline (its spec's ``train``) into ``out``: the checkpoint, its
    ``curves.csv`` and, written last, ``train.json`` (statistics, the command that rebuilds it,
    the config, ``checkpoint``: the file's path inside ``out``; with ``snapshot_at``,
    ``snapshots``: the policies saved on the way, ``{"at", "env_steps", "checkpoint"}`` each).
    Returns what ``train.json`` holds. ``octobench train`` and each training of ``octobench
    sweep`` run this same call, so they give the same weights."""
    spec = baseline(policy)
    if spec.train is None:
        trainable = sorted(name for name, s in registered().items() if s.train is not None)
        raise ValueError(f"{policy} does not train; baselines that train: {trainable}")
    if not spec.can_train_on(EnvInfo.of(env_id)):
        raise ValueError(f"{policy} does not train on {env_id}; see `octobench envs` and the "
                         f"baselines registry")
    extra = {**({"overrides": dict(overrides)} if overrides else {}),
             **({"snapshot_at": tuple(snapshot_at)} if snapshot_at else {})}
    result = spec.train(env_id=env_id, seed=seed, iterations=iterations, out_dir=out,
                        progress=progress, **extra)
    if result.curves is not None:
        atomic_write_text(out / "curves.csv", result.curves.to_csv(index=False))
    info = {**result.stats, "command": train_command(policy, env_id, seed, result.iterations,
                                                     overrides),
            "config": result.config, "env_steps": result.env_steps, "wall_s": result.wall_s,
            "checkpoint": str(Path(result.checkpoint).relative_to(out))}
    info.setdefault("git", provenance.git_info())  # the commit it trained at
    if snapshot_at:
        info["snapshots"] = [{"at": at, "env_steps": steps, "checkpoint": str(Path(path).relative_to(out))}
                             for at, steps, path in result.snapshots]
    atomic_write_text(out / "train.json", json.dumps(info, indent=2) + "\n")
    return info


def ship(policy: str, env_id: str, seed: int, out: Path) -> Path:
    """Copy a training run of :func:`train_run` in ``out`` into the baseline's shipped
    checkpoints: ``seed_<s>.pt``, ``.json`` and ``.curves.csv``."""
    info = json.loads((out / "train.json").read_text())
    target = baseline(policy).checkpoint_path(env_id, seed)
    atomic_write_bytes(target, (out / info.pop("checkpoint")).read_bytes())
    atomic_write_text(target.with_suffix(".json"), json.dumps(info, indent=2) + "\n")
    if (out / "curves.csv").is_file():
        atomic_write_text(target.with_name(f"seed_{seed}.curves.csv"),
                          (out / "curves.csv").read_text())
    return target


def train(policy: str, env_id: str, seed: int, iterations: int | None, out: Path | None, ship_it: bool,
          progress: bool = True, overrides: dict | None = None) -> str:
    """``octobench train``: :func:`train_run` into ``out`` (default ``results/train/...``); with
    ``ship_it`` also :func:`ship`."""
    out = out or RESULTS / "train" / policy / env_name(env_id) / f"seed_{seed}"
    info = train_run(policy, env_id, seed, iterations, out, overrides, progress)
    lines = [f"trained {policy} on {env_id} seed {seed}: {info['env_steps']} env steps in "
             f"{info['wall_s']:.0f} s -> {out / info['checkpoint']}"]
    if ship_it:
        lines.append(f"shipped as {ship(policy, env_id, seed, out)}")
    return "\n".join(lines)
