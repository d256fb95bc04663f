"""``octobench check`` (CI regression on metrics, docs/protocol.md 8.2): references written,
compared for equality, drift named, the package-version warning, the committed references found
from any directory, outside policies pinned in their author's file, and mutations of the task,
arm, obstacle and NN-ES constants caught by name.

Cost (2 cores, warm numba cache): the default tests evaluate a few cheap static units, the 300
random end-to-end episodes and a few obstacle episodes with and without the reflex. Marked slow:
the full check against the committed references, and the check under forced code paths (other
CPUs' instruction sets, numba for a generic CPU, thread counts).
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from octobench.bench.commands import check as check_module
from octobench.bench.commands.check import (
    CHECK_EPISODES,
    EPISODES,
    EXTRA_UNITS,
    REFERENCE_NAME,
    check,
    check_units,
    current_values,
    default_reference,
    parse_overrides,
    shifted_controller,
    version_warnings,
)
from octobench.provenance import package_versions
from tests.portability import VARIATIONS, variation_env

ROOT = Path(__file__).resolve().parents[2]

ONE_GREEDY = "octobench/forage-1arm-v1|greedy|-1"
ONE_RANDOM = "octobench/forage-1arm-v1|random|-1"
TWO_Q = "octobench/forage-2arm-v1|q-policy|-1"
E2E_RANDOM = "octobench/forage-1arm-e2e-v0|random|-1"
REFLEX = "octobench/forage-4arm-obstacles-reflex-v0|greedy|-1"
V2 = "octobench/forage-4arm-obstacles-v2|greedy|-1"
V1_REFLEX = "octobench/forage-4arm-obstacles-reflex-v1|greedy|-1"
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
    assert "octobench/forage-4arm-v1|q-policy|-1" not in keys          # incompatible: not a unit
    assert "octobench/forage-4arm-v1|ppo-decentral|2" in keys          # every shipped checkpoint
    for env_id, policy, seeds in EXTRA_UNITS:
        assert keys[f"{env_id}|{policy}|-1"].episode_seeds == seeds
    assert {"dynamic" in k for k in keys} == {True, False} and REFLEX in keys
    assert keys[ONE_GREEDY].episode_seeds == tuple(range(CHECK_EPISODES))
    assert keys[E2E_RANDOM].episode_seeds == tuple(range(EPISODES[E2E_RANDOM]))
    assert [u.key for u in check_units(["1arm-v1|greedy"])] == [ONE_GREEDY]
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


def test_current_values_are_the_means_over_the_check_episodes():
    from octobench.bench.core.runner import Unit, evaluate

    now = current_values([ONE_GREEDY, TWO_Q])
    assert set(now) == {ONE_GREEDY, TWO_Q}
    for key, env_id, policy in ((ONE_GREEDY, "octobench/forage-1arm-v1", "greedy"),
                                (TWO_Q, "octobench/forage-2arm-v1", "q-policy")):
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
    assert "all equal to the references" in report and "DRIFT" not in report
    # every value printed as repr prints it: the bits compared
    ref = json.loads(written[0].read_text())["units"][ONE_GREEDY]["values"]["muscle_energy"]
    assert f"ref {ref!r} " in report and f"now {ref!r}" in report


@pytest.fixture
def cached(written, monkeypatch):
    """Skip the re-evaluation in the tamper tests: the current values are the stored ones."""
    stored = json.loads(written[0].read_text())["units"]
    monkeypatch.setattr(check_module, "current_values",
                        lambda only=None, overrides=None, policies=None, envs=None: json.loads(json.dumps(
                            {k: v for k, v in stored.items() if k in CHEAP})))


def _tampered(written, tmp_path, key, metric, value):
    stored = json.loads(written[0].read_text())
    stored["units"][key]["values"][metric] = value
    path = tmp_path / "tampered.json"
    path.write_text(json.dumps(stored))
    return path


@pytest.mark.parametrize("metric", ["food_collected_pct", "steps", "crawl_steps", "steps_per_food",
                                    "muscle_energy", "net_energy", "return", "return_arm_0",
                                    "tip_distance"])
@pytest.mark.parametrize("direction", [math.inf, -math.inf])
def test_a_value_one_float_step_away_fails_naming_unit_and_metric(written, values, cached, tmp_path,
                                                                 metric, direction):
    now = values[ONE_GREEDY][metric]
    moved = float(np.nextafter(now, direction))    # the smallest difference a float can hold
    report, ok = check(reference=_tampered(written, tmp_path, ONE_GREEDY, metric, moved), only=CHEAP)
    assert not ok
    drift = [line for line in report.splitlines() if line.startswith("DRIFT")]
    assert len(drift) == 1 and ONE_GREEDY in drift[0] and f" {metric} " in drift[0]
    assert f"{ONE_GREEDY} {metric}: {moved!r} -> {now!r} (must be equal)" in report
    assert "1 drifted" in report


def test_nan_equals_nan_and_nothing_else(written, cached, tmp_path):
    """steps per food is NaN for a unit that collects nothing: NaN in both passes, a number
    against NaN fails."""
    report, ok = check(reference=_tampered(written, tmp_path, ONE_GREEDY, "steps_per_food",
                                           math.nan), only=CHEAP)
    assert not ok and f"{ONE_GREEDY} steps_per_food: nan -> " in report
    assert check_module._equal(math.nan, math.nan) and not check_module._equal(math.nan, 0.0)
    assert check_module._equal(0.0, -0.0)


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
    (boards / "octobench__forage-1arm-v1.csv").write_text(
        "env_id,policy,run_id\noctobench/forage-1arm-v1,greedy,run-a\n"
        "octobench/forage-1arm-v1,random,run-b\n")
    (results / "run-a").mkdir(parents=True)
    (results / "run-a" / "manifest.json").write_text(json.dumps({"packages": packages}))
    return boards, results


def test_a_package_version_unlike_the_leaderboard_run_warns_naming_both_versions(tmp_path, cached):
    installed = package_versions()
    boards, results = _run_with_packages(tmp_path, {**installed, "numpy": "0.0.1"})
    warnings = version_warnings([ONE_GREEDY], boards, results)
    assert len(warnings) == 1
    assert "numpy" in warnings[0] and "0.0.1" in warnings[0] and installed["numpy"] in warnings[0]
    assert "results/run-a " in warnings[0]    # the same text from any directory and install
    # the warning does not fail the check
    report, ok = check(reference=_copy(tmp_path), only=CHEAP, leaderboards=boards, results=results)
    assert ok, report
    assert any(line.startswith("warning: numpy") for line in report.splitlines())
    # the random row's run has no manifest: said, not fatal
    assert any("run-b" in w and "missing" in w for w in version_warnings([ONE_RANDOM], boards, results))


def test_matching_versions_do_not_warn(tmp_path):
    boards, results = _run_with_packages(tmp_path, package_versions())
    assert version_warnings([ONE_GREEDY], boards, results) == []
    assert version_warnings(["octobench/forage-2arm-v1|greedy|-1"], boards, results) == []


def _copy(tmp_path):
    """The cached references (``cached``'s current values) as a reference file."""
    path = tmp_path / "copy.json"
    path.write_text(json.dumps({"units": check_module.current_values()}))
    return path


# ---- the committed references, from any directory ---------------------------------------------

def test_the_committed_references_are_found_through_the_package(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    path = default_reference(update=False)
    assert path.name == REFERENCE_NAME and path.samefile(ROOT / "leaderboards" / REFERENCE_NAME)
    assert default_reference(update=True).samefile(path)    # a source checkout may rewrite it


def test_update_outside_a_checkout_needs_a_reference_path(tmp_path, monkeypatch):
    """A wheel install: --update would write into the installed package; it refuses before
    anything runs, naming --reference."""
    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(check_module, "checkout_root", lambda: None)
    monkeypatch.setattr(check_module, "current_values", lambda *a, **k: pytest.fail("evaluated"))
    before = (ROOT / "leaderboards" / REFERENCE_NAME).read_bytes()
    with pytest.raises(ValueError, match=r"--reference PATH"):
        check(update=True, only=CHEAP)
    assert (ROOT / "leaderboards" / REFERENCE_NAME).read_bytes() == before
    assert list(tmp_path.iterdir()) == []


# ---- outside policies ----------------------------------------------------------------------------

POLICY = """import numpy as np


class NearFood:
    def act(self, observations):
        distance = observations[..., 0]
        return ((distance == 0) | (distance > {threshold})).astype(np.int64)


def make_policy():
    return NearFood()


make_policy.supports = lambda info: info.control == "hierarchical"
"""


def test_an_outside_policy_is_pinned_in_its_authors_file_and_a_mutation_fails(tmp_path, monkeypatch,
                                                                               capsys):
    """``octobench check --policies module:factory --reference PATH [--update]`` from the
    author's directory: update, check (equal), then the policy changed fails naming the metric."""
    from octobench import cli

    monkeypatch.chdir(tmp_path)
    (tmp_path / "my_policy.py").write_text(POLICY.format(threshold=0.8))
    monkeypatch.delitem(sys.modules, "my_policy", raising=False)
    args = ["check", "--policies", "my_policy:make_policy", "--envs", "octobench/forage-1arm-v1",
            "octobench/forage-1arm-e2e-v0", "--reference", "pinned.json"]
    cli.main([*args, "--update"])
    assert "wrote 1 units to pinned.json" in capsys.readouterr().out     # e2e: not supported
    pinned = json.loads((tmp_path / "pinned.json").read_text())["units"]
    assert list(pinned) == ["octobench/forage-1arm-v1|my_policy:make_policy|-1"]
    assert pinned[next(iter(pinned))]["episode_seeds"] == f"0-{CHECK_EPISODES - 1}"
    cli.main(args)
    out = capsys.readouterr().out
    assert "1 units, 9 metrics checked: all equal to the references" in out
    (tmp_path / "my_policy.py").write_text(POLICY.format(threshold=0.7))
    monkeypatch.delitem(sys.modules, "my_policy")
    with pytest.raises(SystemExit) as exit_info:
        cli.main(args)
    assert exit_info.value.code == 1
    out = capsys.readouterr().out
    assert "DRIFT octobench/forage-1arm-v1|my_policy:make_policy|-1" in out and "drifted:" in out
    assert "octobench/forage-1arm-v1|my_policy:make_policy|-1 net_energy: " in out


def test_outside_policies_need_a_reference_file_of_their_own(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(check_module, "current_values", lambda *a, **k: pytest.fail("evaluated"))
    with pytest.raises(ValueError, match="--reference PATH"):
        check(policies=["tests.bench.test_outside:make_policy"])
    with pytest.raises(ValueError, match="--envs chooses the env ids of --policies"):
        check(envs=["octobench/forage-1arm-v1"], reference=tmp_path / "r.json")
    missing = tmp_path / "none.json"
    monkeypatch.setattr(check_module, "current_values", lambda *a, **k: {})
    report, ok = check(policies=["tests.bench.test_outside:make_policy"], reference=missing,
                       envs=["octobench/forage-1arm-v1"])
    assert not ok and (f"create it with `octobench check --policies tests.bench.test_outside:"
                       f"make_policy --envs octobench/forage-1arm-v1 --reference {missing} "
                       f"--update`") in report


# ---- mutations ---------------------------------------------------------------------------------

#: (overrides, units that can see them, metrics the check must name). Each runs for real through
#: the config (or, for ``nnes.``, a shifted copy of the shipped network): the constants reach the
#: reward, the capture test, the static map, the NN-ES and the simulator's kernels as arguments
#: (none is compiled into a kernel), so numba's cache is no concern.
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
    # one food item fewer: greedy still collects them all (100%), in fewer steps
    ({"n_food": 19}, [ONE_GREEDY], {"steps", "steps_per_food", "muscle_energy", "net_energy",
                                    "return", "tip_distance"}),
    # one weight of the shipped NN-ES's first layer + 1e-4 (float32): the energy moves by 4e-6
    # and the tips by 1.5e-6 L0, 1e-7 relative (within the tolerances the check had before it
    # became exact); no capture changes
    ({"nnes.net.0.weight[0,0]": 1e-4}, [ONE_GREEDY], {"muscle_energy", "net_energy", "return",
                                                       "tip_distance"}),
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


def test_a_bad_nnes_weight_is_named():
    with pytest.raises(ValueError, match=r"not an NN-ES weight.*net\.6\.weight"):
        shifted_controller({"nnes.net.9.weight[0,0]": 1e-4})
    with pytest.raises(ValueError, match=r"index \[0, 200\] is outside the shape \(33, 128\)"):
        shifted_controller({"nnes.net.6.weight[0,200]": 1e-4})
    with pytest.raises(ValueError, match="nnes.<parameter>"):
        check(only=CHEAP, overrides={"nnes.net": 1e-4})


def test_the_shifted_network_differs_in_that_weight_alone():
    from octobench.control import default_controller

    shifted = shifted_controller({"nnes.net.0.weight[0,0]": 1e-4}).network.state_dict()
    shipped = default_controller().network.state_dict()
    for name, tensor in shipped.items():
        differ = (shifted[name] != tensor).nonzero().tolist()
        assert differ == ([[0, 0]] if name == "net.0.weight" else []), name
    shift = float(shifted["net.0.weight"][0, 0]) - float(shipped["net.0.weight"][0, 0])
    assert shift == pytest.approx(1e-4, rel=1e-3)


@pytest.fixture(scope="module")
def obstacle_reference(tmp_path_factory):
    """References of the reflex and obstacle units (about 7 s per unit on 2 cores)."""
    reference = tmp_path_factory.mktemp("obstacles") / "ref.json"
    assert check(update=True, reference=reference, only=[REFLEX, V2, V1_REFLEX])[1]
    return reference


#: The obstacle mutations: (overrides, unit, metrics the check must name). The reflex acts only
#: in contact: in the v0 unit's episode 2 an arm stays stuck with the reflex firing, and its tips
#: move with the increase (episode 1's encounter does not see 0.45: its muscle saturates at 1).
OBSTACLE_MUTATIONS = [
    ({"reflex_increase": 0.45}, REFLEX, {"tip_distance"}),
    # the v2 layout: every sphere's radius - 2% (the v2 ids draw (0.025, 0.05) L0)
    ({"obstacle_size": (0.0245, 0.049)}, V2, {"obstacle_encounters", "tip_distance"}),
    # the v1 reflex increase 1.0 -> 0.95
    # (the stuck arm's tips alone see it, by 0.03 L0)
    ({"reflex_increase": 0.95}, V1_REFLEX, {"tip_distance"}),
]


@pytest.mark.parametrize("overrides, key, expected", OBSTACLE_MUTATIONS,
                         ids=["reflex-v0", "obstacle-size-v2", "reflex-v1"])
def test_a_mutated_obstacle_or_reflex_fails_the_check_naming_the_metric(obstacle_reference, overrides,
                                                                        key, expected):
    report, ok = check(reference=obstacle_reference, only=[key], overrides=overrides)
    assert not ok, report
    assert expected <= _drifted(report, key), report


@pytest.mark.slow
def test_the_committed_references_pass():
    """``make check``: every unit against ``leaderboards/reference.json``."""
    report, ok = check()
    assert ok, report


#: A unit of each kind: static NN-ES (1, 2 and 4 arms), PPO, end-to-end PPO, the simulator, and
#: obstacles with the reflex.
FORCED_PATH_UNITS = [ONE_GREEDY, TWO_Q, "octobench/forage-4arm-v1|ppo-central|0",
                     "octobench/forage-1arm-e2e-v0|e2e|0", "octobench/forage-4arm-dynamic-v1|greedy|-1",
                     V1_REFLEX]
def _check_command(*args: str) -> list[str]:
    return [str(Path(sys.executable).parent / "octobench"), "check", "--only", *FORCED_PATH_UNITS,
            *args]


@pytest.fixture(scope="module")
def host_reference(tmp_path_factory):
    """The check's values of FORCED_PATH_UNITS in a fresh process on this machine's own paths."""
    path = tmp_path_factory.mktemp("host") / "ref.json"
    done = subprocess.run(_check_command("--update", "--reference", str(path)), capture_output=True,
                          text=True, cwd=path.parent)
    assert done.returncode == 0, done.stdout[-4000:] + done.stderr[-4000:]
    return path


@pytest.mark.slow
@pytest.mark.parametrize("name", [name for name in VARIATIONS if name != "host"])
def test_the_check_is_exact_on_forced_code_paths(name, host_reference, tmp_path):
    """``octobench check`` of a unit of each kind, in a fresh process on another code path, equals
    its values on this machine's own paths bit for bit. About 15 s per path (1-2 minutes for the
    numba path, which compiles into its own cache)."""
    env = variation_env(name, tmp_path)
    done = subprocess.run(_check_command("--reference", str(host_reference)), env=env,
                          capture_output=True, text=True, cwd=tmp_path)
    assert done.returncode == 0, (name, done.stdout[-4000:], done.stderr[-4000:])
    assert f"{len(FORCED_PATH_UNITS)} units" in done.stdout and "all equal" in done.stdout


def test_the_legacy_units_are_checked_without_the_legacy_id_warning(recwarn, monkeypatch):
    from octobench.envs import LegacyIdWarning, registry

    monkeypatch.setattr(registry, "_WARNED_LEGACY", set())   # as in a fresh process
    legacy = "octobench/forage-4arm-v0|greedy|-1"
    assert set(current_values([legacy])) == {legacy}
    assert not [w for w in recwarn if issubclass(w.category, LegacyIdWarning)]
