"""Run directories `results/<run_id>/`: the run manifest and a resumable episode store (written
with :mod:`octobench.files`' atomic writer).

Layout of a run directory:
    manifest.json            `write_manifest`: provenance (git, versions), config, seeds, wall time
    episodes/<unit>.jsonl    `EpisodeStore`: one JSON-lines file per (env_id, policy, train_seed)
"""

from __future__ import annotations

import dataclasses
import datetime
import importlib.metadata
import importlib.resources
import json
import os
import platform
import re
import subprocess
import sys
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from octobench.bench.metrics import KEY_COLUMNS, LONG_COLUMNS, long_format, validate_record
from octobench.files import atomic_write_text

PACKAGES: tuple[str, ...] = ("octobench", "numpy", "numba", "torch", "pettingzoo", "rsl-rl-lib", "pandas")
MANIFEST_NAME = "manifest.json"
EPISODES_DIR = "episodes"
REPO_ROOT = Path(__file__).resolve().parents[2]
#: A run id is a folder name inside the results directory (``--results DIR``), never a path.
RUN_ID = re.compile(r"[A-Za-z0-9][A-Za-z0-9._-]*")
UnitKey = tuple[str, str, int]
EpisodeKey = tuple[str, str, int, int]


class CorruptResultsError(RuntimeError):
    """A results file is truncated or malformed; the message names the file."""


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


def check_run_id(run_id: str, argument: str = "--run-id") -> str:
    """``run_id`` if it is a name (:data:`RUN_ID`, no ``..``); ValueError naming ``argument``,
    the value and what is allowed otherwise."""
    if not isinstance(run_id, str) or not RUN_ID.fullmatch(run_id) or ".." in run_id:
        raise ValueError(f"{argument} {run_id!r} is not a run name: use letters, digits, '.', '_' "
                         f"and '-', starting with a letter or digit (no path separator, no '..'); "
                         f"the results directory is chosen by --results DIR")
    return run_id


def checkout_root() -> Path | None:
    """The source checkout octobench runs from (editable install), or None (a wheel install)."""
    found = (REPO_ROOT / "pyproject.toml").is_file() and (REPO_ROOT / "leaderboards").is_dir()
    return REPO_ROOT if found else None


def committed_results() -> Path:
    """The committed runs' manifests (``results/<run_id>/manifest.json``) through the package:
    ``octobench/data/results`` links to the top-level ``results/``, and a wheel holds copies of
    the manifests (pyproject.toml package-data)."""
    return Path(str(importlib.resources.files("octobench") / "data" / "results")).resolve()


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


def read_manifest(run_dir: str | os.PathLike[str]) -> dict[str, Any]:
    """The manifest of a run directory (CorruptResultsError naming the file if it is not valid JSON)."""
    path = Path(run_dir) / MANIFEST_NAME
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except json.JSONDecodeError as err:
        raise CorruptResultsError(f"{path}: not valid JSON ({err}); the run manifest is damaged") from err


def _unit_file(unit: UnitKey) -> str:
    env_id, policy, train_seed = unit
    slug = re.sub(r"[^A-Za-z0-9._-]+", "_", f"{env_id.replace('/', '__')}__{policy}")
    return f"{slug}__seed{train_seed}.jsonl"


class EpisodeStore:
    """Durable, resumable store of episode records in `run_dir/episodes/`.

    Each unit (env_id, policy, train_seed) is one JSON-lines file, rewritten atomically on every
    `append`: its records, then a footer line `{"_end": <count>}`. A missing footer or a bad line is
    reported as `CorruptResultsError` naming the file. One writer per run directory.
    """

    def __init__(self, run_dir: str | os.PathLike[str]) -> None:
        self.run_dir = Path(run_dir)
        self.directory = self.run_dir / EPISODES_DIR
        self._files: dict[str, list[dict[str, Any]]] = {}
        if self.directory.is_dir():
            for path in sorted(self.directory.glob("*.jsonl")):
                self._files[path.name] = self._read(path)
        self._keys = {self._key(r) for records in self._files.values() for r in records}

    @staticmethod
    def _key(record: Mapping[str, Any]) -> EpisodeKey:
        return tuple(record[k] for k in KEY_COLUMNS)  # type: ignore[return-value]

    @staticmethod
    def _read(path: Path) -> list[dict[str, Any]]:
        lines = path.read_text(encoding="utf-8").splitlines()
        records = []
        for number, line in enumerate(lines, start=1):
            try:
                item = json.loads(line)
                if number == len(lines):
                    if set(item) != {"_end"}:
                        raise CorruptResultsError(f"{path}: no end marker (file truncated?); delete it to "
                                                  "recompute that unit")
                    if item["_end"] != len(records):
                        raise CorruptResultsError(f"{path}: end marker counts {item['_end']} records, file "
                                                  f"has {len(records)}")
                    return records
                records.append(validate_record(item))
            except (json.JSONDecodeError, KeyError, TypeError, AttributeError) as err:
                raise CorruptResultsError(f"{path}: line {number} is not a valid episode record ({err}); "
                                          "delete the file to recompute that unit") from err
        raise CorruptResultsError(f"{path}: empty results file; delete it to recompute that unit")

    def done_keys(self) -> set[EpisodeKey]:
        """(env_id, policy, train_seed, episode_seed) of every stored episode."""
        return set(self._keys)

    def append(self, records: Iterable[Mapping[str, Any]]) -> None:
        """Store `records` (checked with `validate_record`); a key already stored raises ValueError."""
        new = [validate_record(r) for r in records]
        by_file: dict[str, list[dict[str, Any]]] = {}
        keys = set()
        for record in new:
            key = self._key(record)
            if key in self._keys or key in keys:
                raise ValueError(f"episode {key} is already stored in {self.directory}")
            keys.add(key)
            by_file.setdefault(_unit_file(key[:3]), []).append(record)
        for name, group in by_file.items():
            merged = sorted([*self._files.get(name, []), *group], key=self._key)
            lines = [json.dumps(r, allow_nan=True) for r in merged] + [json.dumps({"_end": len(merged)})]
            atomic_write_text(self.directory / name, "\n".join(lines) + "\n")
            self._files[name] = merged
        self._keys |= keys

    def records(self) -> list[dict[str, Any]]:
        """All stored records, sorted by key."""
        return sorted((r for records in self._files.values() for r in records), key=self._key)

    def frame(self) -> pd.DataFrame:
        """All stored episodes as the long-format table (`metrics.long_format`)."""
        return long_format(self.records())


def export_marl_eval(df: pd.DataFrame, path: str | os.PathLike[str]) -> dict[str, Any]:
    """Write long-format results as marl-eval raw JSON (API-NOTES) atomically and return the dict.

    Shape `{"octobench": {task: {policy: {"seed_<train_seed>": {"absolute_metrics": {metric: [values]}}}}}}`,
    keys lower-case, task = env id without "octobench/", values ordered by episode seed. Untrained
    policies appear as "seed_-1"; NaN values are written as JSON `NaN` (Python's json reads them).
    """
    missing = [c for c in LONG_COLUMNS if c not in df.columns]
    if missing:
        raise KeyError(f"long-format table lacks columns {missing}")
    out: dict[str, Any] = {"octobench": {}}
    ordered = df.sort_values(["env_id", "policy", "train_seed", "metric", "episode_seed"], kind="stable")
    for (env_id, policy, train_seed, metric), group in ordered.groupby(
            ["env_id", "policy", "train_seed", "metric"], sort=False):
        task = str(env_id).removeprefix("octobench/").lower()
        seed = out["octobench"].setdefault(task, {}).setdefault(str(policy).lower(), {}).setdefault(
            f"seed_{int(train_seed)}", {"absolute_metrics": {}})
        seed["absolute_metrics"][str(metric).lower()] = [float(v) for v in group["value"]]
    atomic_write_text(path, json.dumps(out, indent=2) + "\n")
    return out
