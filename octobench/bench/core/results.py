"""Run directories `results/<run_id>/`: the run manifest and a resumable episode store (written
with :mod:`octobench.files`' atomic writer).

Layout of a run directory:
    manifest.json            `octobench.provenance.write_manifest`: provenance (git, versions),
                             config, seeds, wall time; read back by `read_manifest`
    episodes/<unit>.jsonl    `EpisodeStore`: one JSON-lines file per (env_id, policy, train_seed)
"""

from __future__ import annotations

import importlib.resources
import json
import os
import re
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

import pandas as pd

from octobench.bench.core.metrics import KEY_COLUMNS, LONG_COLUMNS, long_format, validate_record
from octobench.files import atomic_write_text
from octobench.provenance import MANIFEST_NAME

EPISODES_DIR = "episodes"
#: A run id is a folder name inside the results directory (``--results DIR``), never a path.
RUN_ID = re.compile(r"[A-Za-z0-9][A-Za-z0-9._-]*")
UnitKey = tuple[str, str, int]
EpisodeKey = tuple[str, str, int, int]


class CorruptResultsError(RuntimeError):
    """A results file is truncated or malformed; the message names the file."""


def check_run_id(run_id: str, argument: str = "--run-id") -> str:
    """``run_id`` if it is a name (:data:`RUN_ID`, no ``..``); ValueError naming ``argument``,
    the value and what is allowed otherwise."""
    if not isinstance(run_id, str) or not RUN_ID.fullmatch(run_id) or ".." in run_id:
        raise ValueError(f"{argument} {run_id!r} is not a run name: use letters, digits, '.', '_' "
                         f"and '-', starting with a letter or digit (no path separator, no '..'); "
                         f"the results directory is chosen by --results DIR")
    return run_id


#: Where new runs go unless ``--results DIR`` says otherwise: ``results/`` in the working directory.
RESULTS = Path("results")


def find_run(run: str, root: Path = RESULTS) -> Path:
    """A run named ``run`` in ``root``, or, for a ``run`` with a path separator, that directory."""
    is_path = "/" in run or os.sep in run
    path = Path(run) if is_path else root / check_run_id(run, "RUN")
    if (path / "manifest.json").is_file():
        return path
    where = f"{path} holds no manifest.json" if is_path else \
        f"no {path / 'manifest.json'} (the results directory is {root}; --results DIR chooses another)"
    raise FileNotFoundError(f"no run {run!r}: {where}; run `octobench bench --run-id NAME` first")


def committed_results() -> Path:
    """The committed runs' manifests (``results/<run_id>/manifest.json``) through the package:
    ``octobench/data/results`` links to the top-level ``results/``, and a wheel holds copies of
    the manifests (pyproject.toml package-data)."""
    return Path(str(importlib.resources.files("octobench") / "data" / "results")).resolve()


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
    """Write long-format results as marl-eval raw JSON atomically and return the dict.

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
