"""``octobench check`` (CI regression on metrics): references written, compared, drift named, the
package-version warning, and mutations of the task and arm constants caught by name.

Cost (2 cores, warm numba cache): the default tests evaluate a few cheap static units, the 300
random end-to-end episodes and the two obstacle episodes with the reflex: about 17 s in all, 11 s
of it the mutations (8 s the reflex's). Marked slow: the full check against the committed
references (25 s) and the float paths of other machines behind the tolerances (about 1 minute).
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from octobench.bench import check as check_module
from octobench.bench.check import (
    CHECK_EPISODES,
    EPISODES,
    EXTRA_UNITS,
    FLOAT_PATHS,
    TOLERANCES,
    check,
    check_units,
    current_values,
    parse_overrides,
    tolerance,
    version_warnings,
)
from octobench.bench.results import package_versions

ONE_GREEDY = "octobench/forage-1arm-v0|greedy|-1"
ONE_RANDOM = "octobench/forage-1arm-v0|random|-1"
TWO_Q = "octobench/forage-2arm-v0|q-policy|-1"
E2E_RANDOM = "octobench/forage-1arm-e2e-v0|random|-1"
REFLEX = "octobench/forage-4arm-obstacles-reflex-v0|greedy|-1"
CHEAP = [ONE_GREEDY, ONE_RANDOM, TWO_Q]


@pytest.fixture(scope="module")
def written(tmp_path_factory):
    """A reference file written by ``check(update=True)`` for the cheap units and the 300 random
    end-to-end episodes."""
    reference = tmp_path_factory.mktemp("check") / "ref.json"
    report, ok = check(update=True, reference=reference, only=[*CHEAP, E2E_RANDOM])
    return reference, report, ok


@pytest.fixture(scope="module")
def values(written):
    return {key: unit["values"] for key, unit in json.loads(written[0].read_text())["units"].items()}


# ---- the units and metrics ---------------------------------------------------------------------

def test_the_units_are_every_static_unit_and_the_simulator_units():
    keys = {u.key: u for u in check_units()}
    assert ONE_GREEDY in keys and E2E_RANDOM in keys and TWO_Q in keys
    assert "octobench/forage-4arm-v0|q-policy|-1" not in keys          # incompatible: not a unit
    assert "octobench/forage-4arm-v0|ppo-decentral|2" in keys          # every shipped checkpoint
    for env_id, policy, seeds in EXTRA_UNITS:
        assert keys[f"{env_id}|{policy}|-1"].episode_seeds == seeds
    assert {"dynamic" in k for k in keys} == {True, False} and REFLEX in keys
    assert keys[ONE_GREEDY].episode_seeds == tuple(range(CHECK_EPISODES))
    assert keys[E2E_RANDOM].episode_seeds == tuple(range(EPISODES[E2E_RANDOM]))
    assert [u.key for u in check_units(["1arm-v0|greedy"])] == [ONE_GREEDY]
    assert [u.key for u in check_units(["*obstacles-reflex-v0*"])] == [REFLEX]


def test_update_writes_the_selected_units_with_every_metric(written, values):
    reference, report, ok = written
    assert ok and str(reference) in report and f"wrote {len(values)} units" in report
    stored = json.loads(reference.read_text())
    assert stored["packages"] == package_versions()
    assert stored["units"][ONE_GREEDY]["episode_seeds"] == f"0-{CHECK_EPISODES - 1}"
    assert set(values) == {*CHEAP, E2E_RANDOM}
    assert {"return", "return_arm_0", "tip_distance", "food_collected_pct"} <= set(values[ONE_GREEDY])
    assert {"return_arm_0", "return_arm_1"} <= set(values[TWO_Q])
    assert "return_arm_2" not in values[TWO_Q]
    for metrics in values.values():
        for metric in metrics:
            tolerance(metric)                   # every metric has a tolerance


def test_counts_are_exact_and_float_sums_relative():
    for metric in ("food_collected_pct", "steps", "crawl_steps", "steps_per_food",
                   "obstacle_encounters", "encounters_overcome"):
        assert TOLERANCES[metric] == (0.0, 0.0)
    for metric in ("muscle_energy", "net_energy", "return", "return_arm_3", "tip_distance"):
        assert tolerance(metric) == (1e-5, 1e-7)


def test_current_values_are_the_means_over_the_check_episodes():
    from octobench.bench.runner import Unit, evaluate

    now = current_values([ONE_GREEDY, TWO_Q])
    assert set(now) == {ONE_GREEDY, TWO_Q}
    for key, env_id, policy in ((ONE_GREEDY, "octobench/forage-1arm-v0", "greedy"),
                                (TWO_Q, "octobench/forage-2arm-v0", "q-policy")):
        records = evaluate(Unit(env_id, policy, -1, None), list(range(CHECK_EPISODES)))
        for metric in ("food_collected_pct", "steps", "muscle_energy", "net_energy", "return"):
            assert now[key]["values"][metric] == pytest.approx(
                float(np.nanmean([r[metric] for r in records])), rel=1e-12)
    arms = [now[TWO_Q]["values"][f"return_arm_{i}"] for i in range(2)]
    assert sum(arms) == pytest.approx(now[TWO_Q]["values"]["return"], rel=1e-12)
    assert now[ONE_GREEDY]["values"]["return_arm_0"] == pytest.approx(
        now[ONE_GREEDY]["values"]["return"], rel=1e-12)


# ---- comparing ---------------------------------------------------------------------------------

def test_check_passes_against_its_own_references(written):
    report, ok = check(reference=written[0], only=CHEAP)  # same code, same numbers
    assert ok, report
    assert "all within tolerance" in report and "DRIFT" not in report


@pytest.fixture
def cached(written, monkeypatch):
    """Skip the re-evaluation in the tamper tests: the current values are the stored ones."""
    stored = json.loads(written[0].read_text())["units"]
    monkeypatch.setattr(check_module, "current_values",
                        lambda only=None, overrides=None: json.loads(json.dumps(
                            {k: v for k, v in stored.items() if k in CHEAP})))


def _tampered(written, tmp_path, key, metric, value):
    stored = json.loads(written[0].read_text())
    stored["units"][key]["values"][metric] = value
    path = tmp_path / "tampered.json"
    path.write_text(json.dumps(stored))
    return path


def _shift(metric: str, now: float, factor: float) -> float:
    """``factor`` times the tolerance of ``metric`` at ``now``; the smallest float step when
    the metric is exact."""
    absolute, relative = tolerance(metric)
    allowed = max(absolute, relative * abs(now))
    return factor * allowed if allowed else float(np.nextafter(now, math.inf) - now)


@pytest.mark.parametrize("metric", ["food_collected_pct", "steps", "crawl_steps", "steps_per_food",
                                    "muscle_energy", "net_energy", "return", "return_arm_0",
                                    "tip_distance"])
def test_a_value_beyond_its_tolerance_fails_naming_unit_and_metric(written, values, cached, tmp_path,
                                                                  metric):
    now = values[ONE_GREEDY][metric]
    path = _tampered(written, tmp_path, ONE_GREEDY, metric, now + _shift(metric, now, 2.0))
    report, ok = check(reference=path, only=CHEAP)
    assert not ok
    drift = [line for line in report.splitlines() if line.startswith("DRIFT")]
    assert len(drift) == 1 and ONE_GREEDY in drift[0] and f" {metric} " in drift[0]
    assert f"{ONE_GREEDY} {metric}:" in report and "1 drifted" in report


@pytest.mark.parametrize("metric", ["muscle_energy", "net_energy", "return", "tip_distance"])
def test_a_value_within_its_tolerance_passes(written, values, cached, tmp_path, metric):
    now = values[ONE_GREEDY][metric]
    report, ok = check(reference=_tampered(written, tmp_path, ONE_GREEDY, metric,
                                           now - _shift(metric, now, 0.5)), only=CHEAP)
    assert ok, report


def test_missing_and_extra_units_and_metrics_fail(written, cached, tmp_path):
    stored = json.loads(written[0].read_text())
    del stored["units"][ONE_GREEDY]
    stored["units"][TWO_Q]["values"]["return_arm_2"] = 1.0
    del stored["units"][ONE_RANDOM]["values"]["return"]
    path = tmp_path / "units.json"
    path.write_text(json.dumps(stored))
    report, ok = check(reference=path, only=CHEAP)
    assert not ok
    assert f"{ONE_GREEDY}: no reference" in report
    assert f"{TWO_Q} return_arm_2: not measured" in report
    assert f"{ONE_RANDOM} return: no reference" in report


def test_references_of_other_episodes_fail_naming_them(written, cached, tmp_path):
    stored = json.loads(written[0].read_text())
    stored["units"][ONE_GREEDY]["episode_seeds"] = "0-9"
    path = tmp_path / "episodes.json"
    path.write_text(json.dumps(stored))
    report, ok = check(reference=path, only=CHEAP)
    assert not ok and f"{ONE_GREEDY}: references are of episodes 0-9" in report


def test_units_outside_only_are_not_reported(written, cached, tmp_path):
    report, ok = check(reference=written[0], only=CHEAP)   # the file also holds E2E_RANDOM
    assert ok, report
    assert E2E_RANDOM not in report


def test_missing_reference_is_not_ok_and_names_update(tmp_path, cached):
    report, ok = check(reference=tmp_path / "nowhere.json", only=CHEAP)
    assert not ok and "--update" in report and "nowhere.json" in report


def test_update_with_only_merges_into_the_references(written, cached, tmp_path):
    path = tmp_path / "merged.json"
    path.write_text(written[0].read_text())
    stored = json.loads(path.read_text())
    stored["units"][ONE_GREEDY]["values"]["return"] = 0.0
    path.write_text(json.dumps(stored))
    check(update=True, reference=path, only=[ONE_GREEDY])
    merged = json.loads(path.read_text())["units"]
    assert set(merged) == {*CHEAP, E2E_RANDOM}                 # the others kept
    assert merged[ONE_GREEDY]["values"]["return"] != 0.0       # the selected one rewritten


def test_bad_selections_and_mutated_updates_raise(tmp_path):
    with pytest.raises(ValueError, match="matches no unit"):
        check(reference=tmp_path / "r.json", only=["no-such-unit"])
    with pytest.raises(ValueError, match="mutated"):
        check(update=True, reference=tmp_path / "r.json", only=CHEAP, overrides={"gamma": 6.0})


def test_parse_overrides():
    assert parse_overrides(["gamma=5.01", "arm.lm_max_force=0.505", "reflex=True"]) == {
        "gamma": 5.01, "arm.lm_max_force": 0.505, "reflex": True}
    with pytest.raises(ValueError, match="FIELD=VALUE"):
        parse_overrides(["gamma"])


# ---- package versions --------------------------------------------------------------------------

def _run_with_packages(tmp_path, packages):
    boards, results = tmp_path / "leaderboards", tmp_path / "results"
    boards.mkdir()
    (boards / "octobench__forage-1arm-v0.csv").write_text(
        "env_id,policy,run_id\noctobench/forage-1arm-v0,greedy,run-a\n"
        "octobench/forage-1arm-v0,random,run-b\n")
    (results / "run-a").mkdir(parents=True)
    (results / "run-a" / "manifest.json").write_text(json.dumps({"packages": packages}))
    return boards, results


def test_a_package_version_unlike_the_leaderboard_run_warns_naming_both_versions(tmp_path, cached):
    installed = package_versions()
    boards, results = _run_with_packages(tmp_path, {**installed, "numpy": "0.0.1"})
    warnings = version_warnings([ONE_GREEDY], boards, results)
    assert len(warnings) == 1
    assert "numpy" in warnings[0] and "0.0.1" in warnings[0] and installed["numpy"] in warnings[0]
    assert str(results / "run-a") in warnings[0]
    # the warning does not fail the check
    report, ok = check(reference=_copy(tmp_path), only=CHEAP, leaderboards=boards, results=results)
    assert ok, report
    assert any(line.startswith("warning: numpy") for line in report.splitlines())
    # the random row's run has no manifest: said, not fatal
    assert any("run-b" in w and "missing" in w for w in version_warnings([ONE_RANDOM], boards, results))


def test_matching_versions_do_not_warn(tmp_path):
    boards, results = _run_with_packages(tmp_path, package_versions())
    assert version_warnings([ONE_GREEDY], boards, results) == []
    assert version_warnings(["octobench/forage-2arm-v0|greedy|-1"], boards, results) == []


def _copy(tmp_path):
    """The cached references (``cached``'s current values) as a reference file."""
    path = tmp_path / "copy.json"
    path.write_text(json.dumps({"units": check_module.current_values()}))
    return path


# ---- mutations ---------------------------------------------------------------------------------

#: (overrides, units that can see them, metrics the check must name). Each runs for real through
#: the config: the constants reach the reward, the capture test, the static map and the
#: simulator's kernels as arguments (none is compiled into a kernel), so numba's cache is no
#: concern. The mutation is small; where the metrics cannot see a smaller one it is said.
MUTATIONS = [
    # Phi is paid when every arm reaches and none collects: the random policy pays it
    ({"phi": 1.01}, [ONE_RANDOM], {"return", "return_arm_0"}),
    ({"gamma": 5.01}, [ONE_GREEDY], {"net_energy", "return", "return_arm_0"}),
    ({"crawl_energy": 1.01}, [ONE_GREEDY], {"muscle_energy", "net_energy", "return"}),
    # only random end-to-end tips land near the radius (EPISODES); 0.049 moves one capture of
    # the 300 episodes, 0.045 moves 9
    ({"capture_radius": 0.045}, [E2E_RANDOM], {"food_collected_pct", "return"}),
    # the shipped NN-ES and workspace stay those of the default arm; the static map moves the
    # tips (no capture of these episodes changes at +1%)
    ({"arm.lm_max_force": 0.505}, [ONE_GREEDY], {"tip_distance"}),
    # full TM sets the crawl step Delta_r, so the food grid moves with it
    ({"arm.tm_max_force": 1.01}, [ONE_GREEDY], {"muscle_energy", "return", "tip_distance"}),
]


def _drifted(report: str, key: str) -> set[str]:
    return {line.split()[2] for line in report.splitlines()
            if line.startswith("DRIFT") and line.split()[1] == key}


@pytest.mark.parametrize("overrides, only, expected", MUTATIONS,
                         ids=[next(iter(m[0])) for m in MUTATIONS])
def test_a_mutated_constant_fails_the_check_naming_the_metric(written, overrides, only, expected):
    report, ok = check(reference=written[0], only=only, overrides=overrides)
    assert not ok, report
    named = set().union(*(_drifted(report, key) for key in only))
    assert expected <= named, report
    assert f"with overrides {overrides}" in report


def test_a_mutated_reflex_increase_fails_the_check_naming_the_metric(tmp_path):
    """The reflex acts only in contact: the obstacle episodes of EXTRA_UNITS (about 7 s per
    evaluation on 2 cores, twice). In episode 2 an arm stays stuck with the reflex firing, and
    its tips move with the increase (0.45 and 0.55 both show); episode 1's encounter does not
    see 0.45 (its muscle saturates at 1), only 0.4 and less."""
    reference = tmp_path / "ref.json"
    assert check(update=True, reference=reference, only=[REFLEX])[1]
    report, ok = check(reference=reference, only=[REFLEX], overrides={"reflex_increase": 0.45})
    assert not ok, report
    assert "tip_distance" in _drifted(report, REFLEX), report


@pytest.mark.slow
def test_the_committed_references_pass():
    """``make check``: every unit against ``leaderboards/reference.json``."""
    report, ok = check()
    assert ok, report


#: A unit of each kind for the float-path test: static NN-ES (1, 2 and 4 arms), PPO, end-to-end
#: PPO and the simulator.
FLOAT_PATH_UNITS = [ONE_GREEDY, TWO_Q, "octobench/forage-4arm-v0|ppo-central|0",
                    "octobench/forage-1arm-e2e-v0|e2e|0", "octobench/forage-4arm-dynamic-v0|greedy|-1"]


@pytest.mark.slow
@pytest.mark.parametrize("name", list(FLOAT_PATHS))
def test_float_paths_of_other_machines_stay_within_tolerance(name, tmp_path):
    """The measurement behind TOLERANCES: the check's values in a fresh process on another float
    path (FLOAT_PATHS) against this process's: counts equal, float sums within tolerance. About
    10 s per path (25 s for the numba path, which compiles into its own cache)."""
    here = current_values(FLOAT_PATH_UNITS)
    env = {**os.environ, **FLOAT_PATHS[name]}
    if "NUMBA_CPU_NAME" in env:
        env["NUMBA_CACHE_DIR"] = str(tmp_path / "numba")
    code = ("import json, sys; from octobench.bench.check import current_values; "
            "print(json.dumps(current_values(sys.argv[1:])))")
    done = subprocess.run([sys.executable, "-c", code, *FLOAT_PATH_UNITS], env=env, check=True,
                          capture_output=True, text=True, cwd=Path(__file__).resolve().parents[2])
    there = json.loads(done.stdout.splitlines()[-1])
    for key in FLOAT_PATH_UNITS:
        for metric, value in here[key]["values"].items():
            assert check_module._within(value, there[key]["values"][metric], tolerance(metric)), (
                name, key, metric, value, there[key]["values"][metric])
