"""``octobench check``: CI regression on metrics.

Re-evaluates the deterministic baselines (random with its seeded generator, greedy, q-policy)
and every shipped checkpoint on fixed episodes and compares the per-unit means with
``leaderboards/reference.json``. Every metric outside its tolerance is named and the command
exits non-zero. ``--update`` rewrites the references (commit them with the change that moved
them, and say why).

Units (``check_units``): every compatible (policy, training seed) of the static benchmark ids on
episode seeds 0..CHECK_EPISODES-1 (the random end-to-end unit on ``EPISODES``), and
``EXTRA_UNITS``: greedy on a few episodes of the dynamic and obstacle ids, the only units that
run the simulator, the contact and the reflex.

Metrics (``CHECKED``, means over the unit's episodes): food collected (%), steps, crawl steps,
steps per food, muscle energy, net energy, the team return and every arm's own return
(``return_arm_<i>``; only the returns see Phi), in the obstacle ids the encounters and those
overcome, and ``tip_distance`` (``runner.evaluate_detailed``): where each arm's tip ends each
step, the one value that moves with the arm's physics (muscle forces, simulator, reflex) when no
capture changes.

Tolerances (``TOLERANCES``, each reason also beside its entry), from measurements of every unit's
per-episode values on this project's machine (``tests/bench/test_check.py::
test_float_paths_of_other_machines_stay_within_tolerance`` repeats them):

- Two processes, torch and numba on 1 thread instead of 2, torch's own kernels at AVX2 instead
  of AVX-512 (``ATEN_CPU_CAPABILITY``), numpy's loops and OpenBLAS without AVX-512, and numba's
  code generated for an AVX2 CPU (``NUMBA_CPU_NAME=haswell``; no fastmath, so no fused
  multiply-adds): all bit for bit identical.
- MKL's sgemm on its AVX2 path (``MKL_ENABLE_INSTRUCTIONS=AVX2``, what an AVX2-only or an AMD
  CPU runs) rounds the float32 NN-ES and PPO outputs differently: the float sums moved by up to
  1.5e-7 on a unit's mean (energy units, or L0 for ``tip_distance``; 5e-8 relative per
  episode), in 34 of the 35 units. No count moved: no capture, crawl, encounter or episode
  length changed in any of the 888 episodes.

So integer counts (and the ratios and percentages made of them) are exact: once the captures
are decided they follow from deterministic rules, and no capture was within float noise of the
radius. The float sums pass within 1e-5 absolute or 1e-7 relative (the larger): 70 times the
largest float-path difference measured, and at least 2,000 times below what the smallest
mutations of ``tests/bench/test_check.py`` do to the metric that shows them best (over all
units: Phi + 1% moves a return by up to 1.6, gamma + 0.2% by 0.4, the capture radius - 2% by
0.02, the LM force + 1% a tip distance by 0.31, the reflex increase - 10% by 0.07). A capture
that does flip on some machine fails the check on a count: a real change of the result,
reported, not absorbed (review it, then ``--update``).

``check`` also names each package whose installed version differs from the manifest of the run
behind the leaderboard rows of the checked units (``run_id`` of ``leaderboards/<env>.csv`` ->
``results/<run_id>/manifest.json``), as a warning that does not fail the check.

Mutation runs: ``check(only=..., overrides=...)`` (CLI ``--only`` and ``--set``) re-evaluates the
matching units with ForagingConfig fields overridden (``arm.<field>`` for ArmConfig fields,
simulated under the shipped NN-ES and workspace of the default arm) against the unchanged
references; ``tests/bench/test_check.py`` shows this way that each constant is watched.
"""

from __future__ import annotations

import ast
import dataclasses
import fnmatch
import json
import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from octobench.bench.leaderboard import compact_ranges, leaderboard_file
from octobench.bench.metrics import FLOAT, METRICS, METRICS_DECLARED, OBSTACLE_METRIC_NAMES
from octobench.bench.results import MANIFEST_NAME, package_versions, read_manifest
from octobench.bench.runner import DEFAULT_ENVS, BenchConfig, Unit, evaluate_detailed, units
from octobench.files import atomic_write_text

CHECK_EPISODES = 20
REFERENCE = Path("leaderboards") / "reference.json"
LEADERBOARDS = Path("leaderboards")
RESULTS = Path("results")
#: (env id, policy, episode seeds) beyond the static ids: the simulator's units. Greedy is
#: deterministic and needs no checkpoint; a few episodes each keep ``octobench check`` under a
#: minute on 2 cores (warm numba cache).
EXTRA_UNITS: tuple[tuple[str, str, tuple[int, ...]], ...] = (
    ("octobench/forage-1arm-dynamic-v0", "greedy", (0, 1)),
    ("octobench/forage-2arm-dynamic-v0", "greedy", (0,)),
    ("octobench/forage-4arm-dynamic-v0", "greedy", (0,)),
    # episode 1: an arm meets an obstacle at step 90; the reflex gets it past (all 40 items),
    # without it the episode ends at 27; episode 2: an arm stays stuck from step 71, the reflex
    # firing at each try (its tips move with the reflex increase)
    ("octobench/forage-4arm-obstacles-v0", "greedy", (1, 2)),
    ("octobench/forage-4arm-obstacles-reflex-v0", "greedy", (1, 2)),
    # v1, episode 0: 3 stuck reaches without the reflex, none with it; episode 2: an arm stuck
    # from the start to the end of the episode (7 items) with and without the reflex
    ("octobench/forage-4arm-obstacles-v1", "greedy", (0, 2)),
    ("octobench/forage-4arm-obstacles-reflex-v1", "greedy", (0, 2)),
)
#: Static units on more than CHECK_EPISODES episodes. The capture radius only moves a capture
#: whose miss lies between the old and the new radius; NN-ES misses stay far below 0.05 L0 (a
#: radius 10% smaller or larger changed no capture of the other static units), only random
#: muscle activations land tips at all distances: 300 random end-to-end episodes hold 51 captures,
#: 9 of them with a miss in (0.045, 0.05] L0 (about 4 s of the check).
EPISODES: dict[str, int] = {"octobench/forage-1arm-e2e-v0|random|-1": 300}
#: Record metrics compared: those whose declaration (:data:`~octobench.bench.metrics.METRICS`)
#: has a tolerance; ``return_arm_<i>`` is added per arm, the obstacle metrics in obstacle ids.
CHECKED = tuple(m.name for m in METRICS if m.tolerance is not None)
#: metric -> (absolute, relative) tolerance; a value passes within the larger (both 0: exact).
#: Record metrics take theirs from their declaration: EXACT for the integer counts (and the
#: ratios of them), which follow from deterministic rules once the captures are decided (no
#: capture, crawl or step count moved across processes or float paths: module docstring);
#: FLOAT for the float64 sums of energies computed from float32 NN-ES / PPO outputs (another
#: CPU's MKL sgemm moved them by 1.5e-7 at most; 1e-5 absolute, 1e-7 relative for the large
#: sums). The check's own values are float sums too.
TOLERANCES: dict[str, tuple[float, float]] = {
    **{m.name: m.tolerance for m in METRICS_DECLARED if m.tolerance is not None},
    "return_arm": FLOAT,              # every return_arm_<i>
    # arm shapes from the static map or the simulator, driven by float32 NN-ES activations
    "tip_distance": FLOAT,
}
#: Environment variables that switch a float path another machine may take; the slow test
#: ``test_float_paths_of_other_machines_stay_within_tolerance`` runs the check under each.
FLOAT_PATHS: dict[str, dict[str, str]] = {
    "1 thread": {"OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1", "NUMBA_NUM_THREADS": "1"},
    "torch kernels AVX2": {"ATEN_CPU_CAPABILITY": "avx2"},
    "MKL AVX2": {"MKL_ENABLE_INSTRUCTIONS": "AVX2"},
    "numpy and OpenBLAS AVX2": {"NPY_DISABLE_CPU_FEATURES": "X86_V4 AVX512_ICL AVX512_SPR",
                                "OPENBLAS_CORETYPE": "Haswell"},
    "numba for an AVX2 CPU": {"NUMBA_CPU_NAME": "haswell"},   # with its own NUMBA_CACHE_DIR
}


def tolerance(metric: str) -> tuple[float, float]:
    return TOLERANCES["return_arm" if metric.startswith("return_arm_") else metric]


@dataclass(frozen=True)
class CheckUnit:
    unit: Unit
    episode_seeds: tuple[int, ...]

    @property
    def key(self) -> str:
        return _key(self.unit)


def _key(unit: Unit) -> str:
    return f"{unit.env_id}|{unit.policy}|{unit.train_seed}"


def check_units(only: Iterable[str] | None = None) -> list[CheckUnit]:
    """The units of the check, or those whose key ("env|policy|seed") matches one of ``only``
    (a glob, or a substring of the key)."""
    static = BenchConfig(envs=DEFAULT_ENVS, episodes=CHECK_EPISODES)
    todo = [CheckUnit(u, tuple(range(EPISODES.get(_key(u), CHECK_EPISODES))))
            for u in units(static)[0]]
    todo += [CheckUnit(Unit(env_id, policy, -1, None), seeds) for env_id, policy, seeds in EXTRA_UNITS]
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


def current_values(only: Iterable[str] | None = None, overrides: Mapping[str, Any] | None = None
                   ) -> dict[str, dict[str, Any]]:
    """unit key -> {"episode_seeds": "0-19", "values": metric -> mean over those episodes}."""
    out = {}
    for cu in check_units(only):
        seeds = list(cu.episode_seeds)
        records, details = evaluate_detailed(cu.unit, seeds, batch_size=len(seeds),
                                             overrides=_config_overrides(overrides))
        out[cu.key] = {"episode_seeds": compact_ranges(seeds),
                       "values": unit_values(records, details)}
    return out


def _config_overrides(overrides: Mapping[str, Any] | None) -> dict[str, Any] | None:
    """``{"gamma": 5.01, "arm.lm_max_force": 0.505}`` -> make_batch overrides (``arm`` an
    ArmConfig)."""
    if not overrides:
        return None
    from octobench.sim import ArmConfig
    from octobench.tasks import ForagingConfig

    out = {k: v for k, v in overrides.items() if not k.startswith("arm.")}
    arm = {k.removeprefix("arm."): v for k, v in overrides.items() if k.startswith("arm.")}
    task_fields = set(ForagingConfig.field_names()) - {"arm"}    # the arm by its fields
    unknown = sorted(set(out) - task_fields)
    arm_fields = {f.name for f in dataclasses.fields(ArmConfig)}
    unknown += sorted(f"arm.{k}" for k in set(arm) - arm_fields)
    if unknown:
        raise ValueError(f"overrides {unknown} are not ForagingConfig fields "
                         f"({sorted(task_fields)}) or arm.<field> "
                         f"of ArmConfig ({sorted(arm_fields)})")
    if arm:
        out["arm"] = ArmConfig().replace(**arm)
    return out


def parse_overrides(items: Iterable[str]) -> dict[str, Any]:
    """CLI ``FIELD=VALUE`` pairs (``arm.FIELD`` for ArmConfig fields); values are Python literals."""
    out = {}
    for item in items:
        name, sep, text = item.partition("=")
        if not sep or not name:
            raise ValueError(f"--set {item!r} is invalid: expected FIELD=VALUE")
        try:
            out[name] = ast.literal_eval(text)
        except (ValueError, SyntaxError):
            out[name] = text
    return out


def _nanmean(values: np.ndarray) -> float:
    """Mean of the finite values; NaN when there are none (e.g. steps per food of a policy that
    never collects)."""
    finite = values[np.isfinite(values)]
    return float(finite.mean()) if finite.size else math.nan


def _within(reference: float, value: float, tol: tuple[float, float]) -> bool:
    if math.isnan(reference) or math.isnan(value):
        return math.isnan(reference) and math.isnan(value)
    absolute, relative = tol
    return abs(value - reference) <= max(absolute, relative * abs(reference))


def version_warnings(keys: Iterable[str], leaderboards: Path = LEADERBOARDS,
                     results: Path = RESULTS) -> list[str]:
    """One warning per package whose installed version differs from the manifest of a run behind
    the leaderboard rows of the checked units (the row's ``run_id``)."""
    import pandas as pd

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
            missing.append(f"warning: {manifest} (the run behind {', '.join(sorted(runs[run_id]))}) "
                           f"is missing; its package versions cannot be compared")
            continue
        for name, version in sorted(read_manifest(manifest.parent).get("packages", {}).items()):
            if name in installed and installed[name] != version:
                differ.setdefault((name, version), []).append(str(manifest.parent))
    lines = [f"warning: {name} {installed[name]} is installed, {version} in the manifest of "
             f"{', '.join(run_dirs)} (the run behind the leaderboard); figures may differ "
             f"from the leaderboard's (not a check failure)"
             for (name, version), run_dirs in sorted(differ.items(), key=lambda kv: kv[0][0])]
    return [*missing, *lines]


def check(update: bool = False, reference: Path = REFERENCE, only: Iterable[str] | None = None,
          overrides: Mapping[str, Any] | None = None, leaderboards: Path = LEADERBOARDS,
          results: Path = RESULTS) -> tuple[str, bool]:
    """(report, passed). With ``update`` the references are rewritten from this run (with
    ``only``, just those units' entries). ``only`` restricts the check to the matching units,
    ``overrides`` (ForagingConfig fields, ``arm.<field>`` for ArmConfig fields) mutates the
    evaluated envs (never with ``update``)."""
    if update and overrides:
        raise ValueError("check --update with overrides would write references of a mutated "
                         "config; drop the overrides")
    only = None if only is None else list(only)
    _config_overrides(overrides)    # names a bad field before anything runs
    selected = [u.key for u in check_units(only)]
    if only is not None and not selected:
        raise ValueError(f"--only {only} matches no unit; units are {[u.key for u in check_units()]}")
    now = current_values(only, overrides)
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
        return f"{reference} is missing; create it with `octobench check --update`", False
    stored = json.loads(reference.read_text())["units"]
    if only is not None:
        stored = {k: v for k, v in stored.items() if k in set(selected)}
    lines, drifted = [], []
    for key in sorted(set(stored) | set(now)):
        if key not in now or key not in stored:
            drifted.append(f"{key}: {'no longer evaluated' if key not in now else 'no reference'}")
            continue
        if stored[key]["episode_seeds"] != now[key]["episode_seeds"]:
            drifted.append(f"{key}: references are of episodes {stored[key]['episode_seeds']}, "
                           f"the check runs {now[key]['episode_seeds']} (`octobench check --update`)")
            continue
        ref_values, values = stored[key]["values"], now[key]["values"]
        for metric in sorted(set(ref_values) | set(values), key=_metric_order):
            if metric not in values or metric not in ref_values:
                missing = "not measured" if metric not in values else "no reference"
                drifted.append(f"{key} {metric}: {missing}")
                continue
            ref, val, tol = ref_values[metric], values[metric], tolerance(metric)
            ok = _within(ref, val, tol)
            lines.append(f"{'ok   ' if ok else 'DRIFT'} {key:<52} {metric:<20} ref {ref:12.6f} "
                         f"now {val:12.6f}")
            if not ok:
                drifted.append(f"{key} {metric}: {ref!r} -> {val!r} ({_describe(tol)})")
    mutated = f" with overrides {dict(overrides)}" if overrides else ""
    summary = (f"{len(now)} units, {len(lines)} metrics checked{mutated}: "
               + ("all within tolerance" if not drifted else f"{len(drifted)} drifted:"))
    return "\n".join([*lines, *warnings, summary, *drifted]), not drifted


def _metric_order(metric: str) -> tuple[int, str]:
    order = [*CHECKED, *OBSTACLE_METRIC_NAMES, "tip_distance"]
    return (order.index(metric), "") if metric in order else (len(order), metric)


def _describe(tol: tuple[float, float]) -> str:
    absolute, relative = tol
    if not absolute and not relative:
        return "must be exact"
    parts = [f"abs {absolute:g}"] * bool(absolute) + [f"rel {relative:g}"] * bool(relative)
    return "tolerance " + " or ".join(parts)
