"""``octobench check``: CI regression on metrics (docs/protocol.md 8.2).

Re-evaluates fixed units (the deterministic baselines and every shipped checkpoint, or the outside
policies of ``--policies``) on fixed episodes and compares each metric's mean over a unit's
episodes with a reference file, for equality: a record is the same bits on every CPU, so any
difference is a change of the result. ``--update`` rewrites the references.
"""

from __future__ import annotations

import copy
import dataclasses
import fnmatch
import functools
import json
import math
import re
import warnings
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from octobench.assignments import parse_assignments
from octobench.bench.core.metrics import METRICS, OBSTACLE_METRIC_NAMES
from octobench.bench.core.results import committed_results, read_manifest
from octobench.bench.core.runner import BenchConfig, Unit, default_envs, evaluate_detailed, units
from octobench.bench.report.leaderboard import committed_leaderboards, compact_ranges, leaderboard_file
from octobench.envs import LegacyIdWarning
from octobench.files import atomic_write_text
from octobench.provenance import MANIFEST_NAME, checkout_root, package_versions

CHECK_EPISODES = 20
#: The committed references' file name, in :func:`committed_leaderboards`.
REFERENCE_NAME = "reference.json"
#: (env id, policy, episode seeds) beyond the static ids: the simulator's units, then the legacy
#: ids' (their records reproduce with their own NN-ES, docs/protocol.md "Releases and legacy
#: ids"). Greedy is deterministic and needs no checkpoint; a few episodes each keep ``octobench
#: check`` near a minute on 2 cores (warm numba cache).
EXTRA_UNITS: tuple[tuple[str, str, tuple[int, ...]], ...] = (
    ("octobench/forage-1arm-dynamic-v1", "greedy", (0, 1)),
    ("octobench/forage-2arm-dynamic-v1", "greedy", (0,)),
    ("octobench/forage-4arm-dynamic-v1", "greedy", (0,)),
    ("octobench/forage-4arm-obstacles-v2", "greedy", (0, 2)),
    ("octobench/forage-4arm-obstacles-reflex-v2", "greedy", (0, 2)),
    # legacy: a static id, a dynamic one and each obstacle layout, reflex on, on the episodes of
    # their references before the v1 release (so that the values are the same bits)
    ("octobench/forage-4arm-v0", "greedy", tuple(range(CHECK_EPISODES))),
    ("octobench/forage-2arm-dynamic-v0", "greedy", (0,)),
    # episode 1: an arm meets an obstacle at step 90; the reflex gets it past (all 40 items)
    ("octobench/forage-4arm-obstacles-reflex-v0", "greedy", (1, 2)),
    # episode 2: an arm stuck from the start to the end of the episode (7 items)
    ("octobench/forage-4arm-obstacles-reflex-v1", "greedy", (0, 2)),
)
#: Static units on more than CHECK_EPISODES episodes. The capture radius only moves a capture
#: whose miss lies between the old and the new radius; NN-ES misses stay far below 0.05 L0, only
#: random muscle activations land tips at all distances: 300 random end-to-end episodes hold 51
#: captures, 9 of them with a miss in (0.045, 0.05] L0 (about 4 s of the check).
EPISODES: dict[str, int] = {"octobench/forage-1arm-e2e-v0|random|-1": 300}
#: Record metrics compared (``Metric.checked``); ``return_arm_<i>`` is added per arm, the
#: obstacle metrics in obstacle ids, and ``tip_distance`` (``runner.evaluate_detailed``).
CHECKED = tuple(m.name for m in METRICS if m.checked)
#: ``--set nnes.<parameter>[i,j]=SHIFT``: add SHIFT to one weight of the shipped NN-ES.
NNES_WEIGHT = re.compile(r"nnes\.(?P<parameter>[A-Za-z0-9_.]+)\[(?P<index>\d+(?:,\d+)*)\]")


@dataclass(frozen=True)
class CheckUnit:
    unit: Unit
    episode_seeds: tuple[int, ...]

    @property
    def key(self) -> str:
        return _key(self.unit)


def _key(unit: Unit) -> str:
    return f"{unit.env_id}|{unit.policy}|{unit.train_seed}"


def check_units(only: Iterable[str] | None = None, policies: Iterable[str] | None = None,
                envs: Iterable[str] | None = None) -> list[CheckUnit]:
    """The units of the check, or those whose key ("env|policy|seed") matches one of ``only``
    (a glob, or a substring of the key). With ``policies`` (outside policies ``module:factory``
    or baselines) the units are theirs on ``envs`` (default: the static ids) where supported, on
    episode seeds 0..CHECK_EPISODES-1."""
    policies = None if policies is None else tuple(policies)
    config = BenchConfig(envs=default_envs() if envs is None else tuple(envs), policies=policies,
                         episodes=CHECK_EPISODES)
    todo = [CheckUnit(u, tuple(range(EPISODES.get(_key(u), CHECK_EPISODES))))
            for u in units(config)[0]]
    if policies is None:
        todo += [CheckUnit(Unit(env_id, policy, -1, None), seeds)
                 for env_id, policy, seeds in EXTRA_UNITS if envs is None]
    if only is None:
        return todo
    patterns = list(only)
    return [u for u in todo if any(p in u.key or fnmatch.fnmatchcase(u.key, p) for p in patterns)]


def unit_values(records: list[dict], details: Mapping[str, np.ndarray]) -> dict[str, float]:
    """Metric -> mean over the unit's episodes (NaN skipped) of the ``CHECKED`` metrics, the
    obstacle metrics where the records have them, ``return_arm_<i>`` and ``tip_distance``
    (``runner.evaluate_detailed``)."""
    names = [*CHECKED, *(m for m in OBSTACLE_METRIC_NAMES if m in records[0])]
    out = {m: _nanmean(np.array([r[m] for r in records], dtype=np.float64)) for m in names}
    for arm in range(details["arm_returns"].shape[1]):
        out[f"return_arm_{arm}"] = _nanmean(details["arm_returns"][:, arm])
    out["tip_distance"] = _nanmean(details["tip_distance"])
    return out


def current_values(only: Iterable[str] | None = None, overrides: Mapping[str, Any] | None = None,
                   policies: Iterable[str] | None = None, envs: Iterable[str] | None = None
                   ) -> dict[str, dict[str, Any]]:
    """unit key -> {"episode_seeds": "0-19", "values": metric -> mean over those episodes}."""
    out = {}
    for cu in check_units(only, policies, envs):
        seeds = list(cu.episode_seeds)
        with warnings.catch_warnings():  # the legacy units are checked on purpose
            warnings.simplefilter("ignore", LegacyIdWarning)
            records, details = evaluate_detailed(cu.unit, seeds, batch_size=len(seeds),
                                                 overrides=_config_overrides(overrides))
        out[cu.key] = {"episode_seeds": compact_ranges(seeds),
                       "values": unit_values(records, details)}
    return out


def _config_overrides(overrides: Mapping[str, Any] | None) -> dict[str, Any] | None:
    """``{"gamma": 5.01, "arm.lm_max_force": 0.505, "nnes.net.6.weight[0,3]": 1e-4}`` -> make_batch
    overrides (``arm`` an ArmConfig, ``controller`` the shipped NN-ES with the weights shifted)."""
    if not overrides:
        return None
    from octobench.sim import ArmConfig
    from octobench.tasks import ForagingConfig

    nnes = {k: v for k, v in overrides.items() if k.startswith("nnes.")}
    arm = {k.removeprefix("arm."): v for k, v in overrides.items() if k.startswith("arm.")}
    out = {k: v for k, v in overrides.items() if not k.startswith(("arm.", "nnes."))}
    task_fields = set(ForagingConfig.field_names()) - {"arm"}    # the arm by its fields
    unknown = sorted(set(out) - task_fields)
    arm_fields = {f.name for f in dataclasses.fields(ArmConfig)}
    unknown += sorted(f"arm.{k}" for k in set(arm) - arm_fields)
    if unknown:
        raise ValueError(f"overrides {unknown} are not ForagingConfig fields "
                         f"({sorted(task_fields)}), arm.<field> of ArmConfig "
                         f"({sorted(arm_fields)}) or nnes.<parameter>[i,j] (an NN-ES weight)")
    if arm:
        out["arm"] = ArmConfig().replace(**arm)
    if nnes:
        shifted_controller(nnes)    # names a bad weight before anything runs
        out["controller"] = functools.partial(shifted_controller, nnes)
    return out


def shifted_controller(shifts: Mapping[str, Any], base=None):
    """The NN-ES ``base`` (default the current shipped weights; the runner passes the env's own)
    with ``shifts`` (``"nnes.<parameter>[i,j]"`` -> amount) added to its weights; ValueError
    naming a parameter or index it does not have."""
    import torch

    from octobench.control import NNESController, default_controller

    base = base or default_controller()
    network = copy.deepcopy(base.network)
    parameters = network.state_dict()   # shares storage with the network's tensors
    for key, shift in shifts.items():
        match = NNES_WEIGHT.fullmatch(key)
        name = match and match["parameter"]
        if match is None or name not in parameters:
            shapes = {k: tuple(v.shape) for k, v in parameters.items()}
            raise ValueError(f"override {key!r} is not an NN-ES weight: expected "
                             f"nnes.<parameter>[i,j] with a parameter of {shapes}")
        index = tuple(int(i) for i in match["index"].split(","))
        shape = tuple(parameters[name].shape)
        if len(index) != len(shape) or any(i >= n for i, n in zip(index, shape, strict=True)):
            raise ValueError(f"override {key!r}: index {list(index)} is outside the shape {shape} "
                             f"of {name}")
        if not isinstance(shift, (int, float)) or isinstance(shift, bool):
            raise ValueError(f"override {key}={shift!r}: expected a number (the amount added)")
        with torch.no_grad():
            parameters[name][index] += shift
    return NNESController(network, base.basis, base.arm, mirrored=base.mirrored)


def parse_overrides(items: Iterable[str]) -> dict[str, Any]:
    """CLI ``FIELD=VALUE`` pairs (``arm.FIELD`` for ArmConfig fields, ``nnes.PARAM[i,j]=SHIFT``
    for an NN-ES weight), each value read as every ``--set`` value is
    (:func:`octobench.assignments.parse_value`)."""
    return parse_assignments(items)


def _nanmean(values: np.ndarray) -> float:
    """Mean of the finite values; NaN when there are none (e.g. steps per food of a policy that
    never collects). numpy's pairwise sum has a fixed order, so the mean is as exact as the
    values."""
    finite = values[np.isfinite(values)]
    return float(finite.mean()) if finite.size else math.nan


def _equal(reference: float, value: float) -> bool:
    """The same value, NaN equal to NaN (JSON keeps every float's bits: ``repr`` round-trips)."""
    if math.isnan(reference) or math.isnan(value):
        return math.isnan(reference) and math.isnan(value)
    return reference == value


def version_warnings(keys: Iterable[str], leaderboards: Path | None = None,
                     results: Path | None = None) -> list[str]:
    """One warning per package whose installed version differs from the manifest of a run behind
    the leaderboard rows of the checked units (the row's ``run_id``; by default the committed
    leaderboards and run manifests, found through the package)."""
    import pandas as pd

    leaderboards = committed_leaderboards() if leaderboards is None else leaderboards
    results = committed_results() if results is None else results
    runs: dict[str, set[str]] = {}
    for key in keys:
        env_id, policy, _ = key.split("|")
        path = leaderboard_file(leaderboards, env_id)
        if not path.is_file():
            continue
        board = pd.read_csv(path, dtype=str, keep_default_na=False)
        for run_id in board.loc[board["policy"] == policy, "run_id"]:
            runs.setdefault(run_id, set()).add(path.name)
    installed = package_versions()
    differ: dict[tuple[str, str | None], list[str]] = {}
    missing = []
    for run_id in sorted(runs):
        manifest = results / run_id / MANIFEST_NAME
        if not manifest.is_file():
            missing.append(f"warning: results/{run_id}/{MANIFEST_NAME} (the run behind "
                           f"{', '.join(sorted(runs[run_id]))}) is missing; its package versions "
                           f"cannot be compared")
            continue
        for name, version in sorted(read_manifest(manifest.parent).get("packages", {}).items()):
            if name in installed and installed[name] != version:
                differ.setdefault((name, version), []).append(f"results/{run_id}")
    lines = [f"warning: {name} {installed[name]} is installed, {version} in the manifest of "
             f"{', '.join(run_dirs)} (the run behind the leaderboard); figures may differ "
             f"from the leaderboard's (not a check failure)"
             for (name, version), run_dirs in sorted(differ.items(), key=lambda kv: kv[0][0])]
    return [*missing, *lines]


def default_reference(update: bool) -> Path:
    """The committed references; ValueError for ``update`` outside a source checkout (a wheel's
    copy is not the repository's file)."""
    path = committed_leaderboards() / REFERENCE_NAME
    if update and checkout_root() is None:
        raise ValueError(f"check --update would write {path}, the references installed with the "
                         f"package, not a checkout's; give the file to write: --reference PATH")
    return path


def check(update: bool = False, reference: Path | None = None, only: Iterable[str] | None = None,
          overrides: Mapping[str, Any] | None = None, policies: Iterable[str] | None = None,
          envs: Iterable[str] | None = None, leaderboards: Path | None = None,
          results: Path | None = None) -> tuple[str, bool]:
    """(report, passed). ``reference``: the file compared with (None: the committed references;
    required with ``policies``). With ``update`` the references are rewritten from this run (with
    ``only``, just those units' entries). ``only`` restricts the check to the matching units,
    ``overrides`` (ForagingConfig fields, ``arm.<field>``, ``nnes.<parameter>[i,j]``) mutates the
    evaluated envs (never with ``update``); ``policies`` and ``envs`` choose the units
    (:func:`check_units`)."""
    policies = None if policies is None else list(policies)
    envs = None if envs is None else list(envs)
    command = "octobench check" + (f" --policies {' '.join(policies)}" if policies else "") + (
        f" --envs {' '.join(envs)}" if envs else "") + (f" --reference {reference}" if reference else "")
    if policies and reference is None:
        raise ValueError(f"check --policies {' '.join(policies)} pins the metrics of your policies "
                         f"in a file of your own: give --reference PATH (create it with --update)")
    if envs is not None and not policies:
        raise ValueError("check --envs chooses the env ids of --policies; without --policies the "
                         "check runs its own units (select some with --only)")
    if update and overrides:
        raise ValueError("check --update with overrides would write references of a mutated "
                         "config; drop the overrides")
    reference = default_reference(update) if reference is None else Path(reference)
    only = None if only is None else list(only)
    _config_overrides(overrides)    # names a bad field before anything runs
    selected = [u.key for u in check_units(only, policies, envs)]
    if not selected:
        everything = [u.key for u in check_units(None, policies, envs)]
        raise ValueError(f"--only {only} matches no unit; units are {everything}" if only is not None
                         else f"no unit to check: {policies} support none of {envs or default_envs()}")
    now = current_values(only, overrides, policies, envs)
    warnings = version_warnings(now, leaderboards, results)
    if update:
        stored = {}
        if only is not None and reference.is_file():
            stored = json.loads(reference.read_text())["units"]
        stored.update(now)
        atomic_write_text(reference, json.dumps(
            {"packages": package_versions(), "units": dict(sorted(stored.items()))},
            indent=1, sort_keys=True) + "\n")
        return "\n".join([*warnings, f"wrote {len(now)} units to {reference}"]), True
    if not reference.is_file():
        return f"{reference} is missing; create it with `{command} --update`", False
    stored = json.loads(reference.read_text())["units"]
    if policies is not None:   # a file of several policies' units, checked a few at a time
        stored = {k: v for k, v in stored.items() if k.split("|")[1] in policies}
    if only is not None:
        stored = {k: v for k, v in stored.items() if k in set(selected)}
    lines, drifted = [], []
    for key in sorted(set(stored) | set(now)):
        if key not in now or key not in stored:
            drifted.append(f"{key}: {'no longer evaluated' if key not in now else 'no reference'}")
            continue
        if stored[key]["episode_seeds"] != now[key]["episode_seeds"]:
            drifted.append(f"{key}: references are of episodes {stored[key]['episode_seeds']}, "
                           f"the check runs {now[key]['episode_seeds']} (`{command} --update`)")
            continue
        ref_values, values = stored[key]["values"], now[key]["values"]
        for metric in sorted(set(ref_values) | set(values), key=_metric_order):
            if metric not in values or metric not in ref_values:
                missing = "not measured" if metric not in values else "no reference"
                drifted.append(f"{key} {metric}: {missing}")
                continue
            ref, val = ref_values[metric], values[metric]
            ok = _equal(ref, val)
            lines.append(f"{'ok   ' if ok else 'DRIFT'} {key:<52} {metric:<20} ref {ref!r:<24} "
                         f"now {val!r}")
            if not ok:
                drifted.append(f"{key} {metric}: {ref!r} -> {val!r} (must be equal)")
    mutated = f" with overrides {dict(overrides)}" if overrides else ""
    summary = (f"{len(now)} units, {len(lines)} metrics checked{mutated}: "
               + ("all equal to the references" if not drifted else f"{len(drifted)} drifted:"))
    return "\n".join([*lines, *warnings, summary, *drifted]), not drifted


def _metric_order(metric: str) -> tuple[int, str]:
    order = [*CHECKED, *OBSTACLE_METRIC_NAMES, "tip_distance"]
    return (order.index(metric), "") if metric in order else (len(order), metric)
