"""Provenance of what octobench writes: the git commit and dirty flag of the checkout, the
installed package versions, and the run manifest (``results/<run_id>/manifest.json``) that records
them beside a run's config, seeds and wall time (written with :mod:`octobench.files`' atomic
writer; :func:`octobench.bench.core.results.read_manifest` reads it back). Standard library, numpy
and :mod:`octobench.files` only, so every layer may use it.
"""

from __future__ import annotations

import dataclasses
import datetime
import importlib.metadata
import json
import os
import platform
import subprocess
import sys
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

import numpy as np

from octobench.files import atomic_write_text

PACKAGES: tuple[str, ...] = ("octobench", "numpy", "numba", "torch", "pettingzoo", "rsl-rl-lib", "pandas")
MANIFEST_NAME = "manifest.json"
REPO_ROOT = Path(__file__).resolve().parents[1]


def _jsonable(obj: Any) -> Any:
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return dataclasses.asdict(obj)
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, (Path, datetime.datetime)):
        return str(obj)
    if isinstance(obj, (set, frozenset, tuple)):
        return list(obj)
    raise TypeError(f"{type(obj).__name__} is not JSON serialisable")


def checkout_root() -> Path | None:
    """The source checkout octobench runs from (editable install), or None (a wheel install)."""
    found = (REPO_ROOT / "pyproject.toml").is_file() and (REPO_ROOT / "leaderboards").is_dir()
    return REPO_ROOT if found else None


def git_info(repo_dir: str | os.PathLike[str] = REPO_ROOT) -> dict[str, Any]:
    """{"commit": HEAD hash or None, "dirty": bool or None}; None when git or a repository is absent.

    "dirty" ignores `results/` and `leaderboards/`, which runs write themselves (a run directory
    is tracked when a leaderboard cites it)."""
    env = {**os.environ, "GIT_OPTIONAL_LOCKS": "0"}  # `git status` must not take the index lock

    def git(*args: str) -> str | None:
        try:
            done = subprocess.run(["git", *args], cwd=repo_dir, capture_output=True, text=True, timeout=30,
                                  env=env, check=False)
        except (OSError, subprocess.SubprocessError):
            return None
        return done.stdout if done.returncode == 0 else None

    commit = git("rev-parse", "HEAD")
    if commit is None:
        return {"commit": None, "dirty": None}
    status = git("status", "--porcelain", "--", ".", ":(exclude)results", ":(exclude)leaderboards")
    return {"commit": commit.strip(), "dirty": None if status is None else bool(status.strip())}


def package_versions(names: Iterable[str] = PACKAGES) -> dict[str, str | None]:
    """Installed distribution versions (None when not installed)."""
    versions: dict[str, str | None] = {}
    for name in names:
        try:
            versions[name] = importlib.metadata.version(name)
        except importlib.metadata.PackageNotFoundError:
            versions[name] = None
    return versions


def write_manifest(run_dir: str | os.PathLike[str], manifest: Mapping[str, Any],
                   repo_dir: str | os.PathLike[str] = REPO_ROOT) -> dict[str, Any]:
    """Write `run_dir/manifest.json` atomically and return what was written.

    `manifest` must hold "config" (the full run config) and "seeds"; "wall_time_s" defaults to None
    (write again at the end of the run) and "run_id" to the folder name. Added: "created" (UTC ISO
    8601, unless given), "git" (`git_info(repo_dir)`, unless given: a run records the commit it
    started from), "python", "platform", "packages".
    """
    run_dir = Path(run_dir)
    for key in ("config", "seeds"):
        if key not in manifest:
            raise KeyError(f"manifest for {run_dir} lacks {key!r}")
    out: dict[str, Any] = {
        "run_id": run_dir.name,
        "created": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
        "wall_time_s": None,
        "git": git_info(repo_dir) if "git" not in manifest else manifest["git"],
        **manifest,
        "python": sys.version.split()[0],
        "platform": platform.platform(),
        "packages": package_versions(),
    }
    text = json.dumps(out, indent=2, sort_keys=True, default=_jsonable)
    atomic_write_text(run_dir / MANIFEST_NAME, text + "\n")
    return json.loads(text)
