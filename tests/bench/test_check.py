"""``octobench check`` (CI regression on metrics): references written, compared, drift named."""

from __future__ import annotations

import json

import pytest

from octobench.bench import check as check_module
from octobench.bench.check import CHECK_EPISODES, TOLERANCES, check, current_values

ONE_GREEDY = "octobench/forage-1arm-v0|greedy|-1"


@pytest.fixture(scope="module")
def written(tmp_path_factory):
    """A reference file written by ``check(update=True)`` (every default unit, CHECK_EPISODES each)."""
    reference = tmp_path_factory.mktemp("check") / "ref.json"
    report, ok = check(update=True, reference=reference)
    return reference, report, ok


@pytest.fixture(scope="module")
def values(written):
    return json.loads(written[0].read_text())["units"]


def test_update_writes_every_default_unit(written, values):
    reference, report, ok = written
    assert ok and str(reference) in report
    stored = json.loads(reference.read_text())
    assert stored["episodes"] == CHECK_EPISODES
    assert ONE_GREEDY in values
    assert "octobench/forage-4arm-v0|q-policy|-1" not in values          # incompatible: not a unit
    assert "octobench/forage-1arm-e2e-v0|random|-1" in values
    for metrics in values.values():
        assert set(metrics) == set(TOLERANCES)
    assert f"wrote {len(values)} units" in report


def test_check_passes_against_its_own_references(written):
    reference = written[0]
    report, ok = check(reference=reference)   # re-evaluates everything: same code, same numbers
    assert ok, report
    assert "all within tolerance" in report and "DRIFT" not in report


@pytest.fixture
def cached(values, monkeypatch):
    """Skip the re-evaluation in the tamper tests: the current values are the stored ones."""
    monkeypatch.setattr(check_module, "current_values", lambda: json.loads(json.dumps(values)))


def _tampered(written, tmp_path, key, metric, value):
    stored = json.loads(written[0].read_text())
    stored["units"][key][metric] = value
    path = tmp_path / "tampered.json"
    path.write_text(json.dumps(stored))
    return path


@pytest.mark.parametrize("metric", list(TOLERANCES))
def test_a_value_beyond_its_tolerance_fails_naming_unit_and_metric(written, values, cached, tmp_path,
                                                                  metric):
    absolute, relative = TOLERANCES[metric]
    now = values[ONE_GREEDY][metric]
    shift = 2 * max(absolute, relative * abs(now)) + 1e-6
    path = _tampered(written, tmp_path, ONE_GREEDY, metric, now + shift)
    report, ok = check(reference=path)
    assert not ok
    drift = [line for line in report.splitlines() if line.startswith("DRIFT")]
    assert len(drift) == 1 and ONE_GREEDY in drift[0] and metric in drift[0]
    assert f"{ONE_GREEDY} {metric}:" in report and "1 drifted" in report


@pytest.mark.parametrize("metric", list(TOLERANCES))
def test_a_value_within_its_tolerance_passes(written, values, cached, tmp_path, metric):
    absolute, relative = TOLERANCES[metric]
    now = values[ONE_GREEDY][metric]
    shift = 0.5 * max(absolute, relative * abs(now))
    report, ok = check(reference=_tampered(written, tmp_path, ONE_GREEDY, metric, now - shift))
    assert ok, report


def test_missing_and_extra_units_fail(written, cached, tmp_path):
    stored = json.loads(written[0].read_text())
    del stored["units"][ONE_GREEDY]
    stored["units"]["octobench/forage-1arm-v0|gone|-1"] = dict.fromkeys(TOLERANCES, 0.0)
    path = tmp_path / "units.json"
    path.write_text(json.dumps(stored))
    report, ok = check(reference=path)
    assert not ok
    assert f"{ONE_GREEDY}: no reference" in report
    assert "octobench/forage-1arm-v0|gone|-1: no longer evaluated" in report


def test_missing_reference_is_not_ok_and_names_update(tmp_path, cached):
    report, ok = check(reference=tmp_path / "nowhere.json")
    assert not ok and "--update" in report and "nowhere.json" in report


def test_current_values_are_the_means_over_the_check_episodes(monkeypatch):
    """One unit, recomputed from the runner's records."""
    import numpy as np

    from octobench.bench.runner import BenchConfig, Unit, evaluate

    monkeypatch.setattr(check_module, "DEFAULT_ENVS", ("octobench/forage-1arm-v0",))
    monkeypatch.setattr(check_module, "BenchConfig", lambda envs, episodes: BenchConfig(
        envs=envs, policies=("greedy",), episodes=episodes))
    now = current_values()
    assert list(now) == [ONE_GREEDY]
    records = evaluate(Unit("octobench/forage-1arm-v0", "greedy", -1, None), list(range(CHECK_EPISODES)))
    for metric in TOLERANCES:
        assert now[ONE_GREEDY][metric] == pytest.approx(float(np.nanmean([r[metric] for r in records])))
