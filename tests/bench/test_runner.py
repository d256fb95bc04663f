"""The benchmark runner (docs/protocol.md 8): config validation, units, per-episode evaluation,
resumable runs."""

from __future__ import annotations

import dataclasses
import json
import math

import pytest

import octobench.envs
from octobench import provenance
from octobench.bench.core import baselines, results, runner
from octobench.bench.core.metrics import METRIC_NAMES, RECORD_KEYS
from octobench.bench.core.runner import BenchConfig, Unit, evaluate, run_bench, units
from octobench.testing import assert_same_records, check_batch_independence, check_seed

ONE, TWO, FOUR, E2E = ("octobench/forage-1arm-v0", "octobench/forage-2arm-v0",
                       "octobench/forage-4arm-v0", "octobench/forage-1arm-e2e-v0")
#: The manifests' git entry comes from the fake (tests/conftest.py): git never runs on the work tree.
pytestmark = pytest.mark.usefixtures("fake_git")


# ---- BenchConfig -------------------------------------------------------------------------------

def test_unknown_env_id_raises_key_error_listing_the_ids():
    with pytest.raises(KeyError) as err:
        BenchConfig(envs=("octobench/forage-9arm-v0",))
    for env_id in octobench.envs.REGISTRY:
        assert env_id in str(err.value)


def test_unknown_policy_raises_key_error():
    with pytest.raises(KeyError, match="greedy"):
        BenchConfig(envs=(ONE,), policies=("greedy", "greedier"))


@pytest.mark.parametrize("episodes", [0, -3, 2.5])
def test_bad_episode_counts_raise_value_error(episodes):
    with pytest.raises(ValueError, match="episodes"):
        BenchConfig(envs=(ONE,), episodes=episodes)


def test_zero_batch_size_raises_value_error_naming_the_field():
    with pytest.raises(ValueError, match="batch_size"):
        BenchConfig(envs=(ONE,), batch_size=0)


def test_episode_seeds_are_fixed_and_shared():
    assert BenchConfig(envs=(ONE,), episodes=4).episode_seeds == [0, 1, 2, 3]
    assert BenchConfig(envs=(TWO,), policies=("random",), episodes=4).episode_seeds == [0, 1, 2, 3]


# ---- units -------------------------------------------------------------------------------------

def test_units_skip_incompatible_pairs():
    todo, notes = units(BenchConfig(envs=(ONE, FOUR, E2E), policies=("random", "greedy", "q-policy")))
    pairs = {(u.env_id, u.policy) for u in todo}
    assert pairs == {(ONE, "random"), (ONE, "greedy"), (ONE, "q-policy"), (FOUR, "random"),
                     (FOUR, "greedy"), (E2E, "random")}
    assert all(u.train_seed == -1 and u.checkpoint is None for u in todo)
    assert notes == []   # incompatible pairs are skipped silently; notes are for missing checkpoints


def test_units_report_missing_checkpoints(tmp_path):
    config = BenchConfig(envs=(ONE,), policies=("greedy", "ppo-central"), train_seeds=(97, 7))
    todo, notes = units(config)
    assert [(u.policy, u.train_seed) for u in todo] == [("greedy", -1)]
    assert len(notes) == 2
    assert all("ppo-central" in n and ONE in n and "no checkpoint" in n for n in notes)
    assert any("seed 7" in n and "seed_7.pt" in n for n in notes)


def test_units_note_when_nothing_is_shipped(monkeypatch, tmp_path):
    empty = dataclasses.replace(baselines.baseline("ppo-decentral"), checkpoints=tmp_path)
    monkeypatch.setattr(baselines, "REGISTRY", baselines.BaselineRegistry(entry_points=lambda: []))
    baselines.register(empty)
    todo, notes = units(BenchConfig(envs=(TWO,), policies=("ppo-decentral",)))
    assert todo == [] and notes == [f"ppo-decentral on {TWO}: no shipped checkpoints"]


def test_units_take_checkpoint_overrides(tmp_path):
    ckpt = tmp_path / "mine.pt"
    ckpt.write_bytes(b"x")
    config = BenchConfig(envs=(ONE,), policies=("ppo-central",), train_seeds=(3,),
                         checkpoints={f"ppo-central|{ONE}|3": str(ckpt)})
    todo, notes = units(config)
    assert todo == [Unit(ONE, "ppo-central", 3, ckpt)] and notes == []


# ---- evaluate ----------------------------------------------------------------------------------

@pytest.mark.parametrize(("env_id", "policy"), [(ONE, "greedy"), (ONE, "q-policy"), (TWO, "random"),
                                                (FOUR, "greedy"), (E2E, "random")])
def test_evaluate_gives_one_record_per_episode_seed_with_the_metrics(env_id, policy):
    seeds = [0, 1, 2, 5]
    records = evaluate(Unit(env_id, policy, -1, None), seeds, batch_size=4)
    assert [r["episode_seed"] for r in records] == seeds
    cfg = octobench.envs.spec(env_id).config()
    for r in records:
        assert set(r) == set(RECORD_KEYS)
        assert (r["env_id"], r["policy"], r["train_seed"]) == (env_id, policy, -1)
        assert set(METRIC_NAMES) <= set(r)
        assert 0 <= r["food_collected"] <= cfg.n_food
        assert r["food_collected_pct"] == pytest.approx(100 * r["food_collected"] / cfg.n_food)
        assert 1 <= r["steps"] <= cfg.max_steps
        assert r["net_energy"] == pytest.approx(cfg.gamma * r["food_collected"] - r["muscle_energy"])
        assert r["muscle_energy"] >= 0 and r["wall_time_s"] >= 0
        if r["food_collected"]:
            assert r["steps_per_food"] == pytest.approx(r["steps"] / r["food_collected"])
            assert r["crawl_steps_per_food"] == pytest.approx(r["crawl_steps"] / r["food_collected"])
        else:
            assert math.isnan(r["steps_per_food"]) and math.isnan(r["crawl_steps_per_food"])


def test_evaluate_is_deterministic():
    for policy in ("greedy", "random"):
        check_seed(policy, TWO, episodes=6)


def test_greedy_one_arm_records_are_sensible():
    records = evaluate(Unit(ONE, "greedy", -1, None), list(range(6)))
    # greedy on one arm collects most of the food on the line (paper: comparable to Q)
    assert sum(r["food_collected_pct"] for r in records) / len(records) > 50


@pytest.mark.parametrize("env_id", [ONE, FOUR])
def test_an_episode_record_does_not_depend_on_the_batch_size_greedy(env_id):
    unit = Unit(env_id, "greedy", -1, None)
    seeds = list(range(10))
    assert_same_records(evaluate(unit, seeds, batch_size=3), evaluate(unit, seeds, batch_size=10))
    # and an episode evaluated alone matches it in a batch
    check_batch_independence("greedy", env_id, episodes=10)


def test_a_random_episode_repeats_for_the_same_batch_size():
    # Stochastic policies draw from one generator per batch (documented in bench.runner): an
    # episode repeats exactly for the same batch size and seeds, not across batch sizes.
    unit = Unit(ONE, "random", -1, None)
    seeds = list(range(10))
    assert_same_records(evaluate(unit, seeds, batch_size=3), evaluate(unit, seeds, batch_size=3))


# ---- run_bench ---------------------------------------------------------------------------------

CONFIG = BenchConfig(envs=(ONE,), policies=("greedy", "random"), episodes=6, batch_size=4)


def test_run_bench_writes_records_and_manifest(tmp_path, fake_git):
    run_dir = tmp_path / "run"
    store, manifest, skipped = run_bench(CONFIG, run_dir, progress=False)
    assert skipped == []
    records = store.records()
    assert len(records) == 12
    assert {(r["policy"], r["episode_seed"]) for r in records} == {
        (p, s) for p in ("greedy", "random") for s in range(6)}
    on_disk = json.loads((run_dir / "manifest.json").read_text())
    assert on_disk == manifest
    assert manifest["seeds"] == list(range(6))
    assert manifest["config"]["episodes"] == 6 and manifest["config"]["envs"] == [ONE]
    assert manifest["config"]["policies"] == ["greedy", "random"]
    assert manifest["config"]["episode_seeds"] == list(range(6))
    assert isinstance(manifest["wall_time_s"], float) and manifest["wall_time_s"] > 0
    assert manifest["git"] == fake_git
    assert manifest["run_id"] == "run"
    assert {u["policy"] for u in manifest["units"]} == {"greedy", "random"}
    # the stored records are the evaluation's records
    greedy = [r for r in records if r["policy"] == "greedy"]
    assert_same_records(greedy, evaluate(Unit(ONE, "greedy", -1, None), list(range(6)), 4))
    # a fresh store reads the same records back
    assert_same_records(results.EpisodeStore(run_dir).records(), records)


def test_the_manifest_keeps_the_commit_the_run_started_from(tmp_path, monkeypatch):
    commits = iter(["start01", "later02", "later03"])
    monkeypatch.setattr(provenance, "git_info",
                        lambda repo_dir=None: {"commit": next(commits), "dirty": False})
    _, manifest, _ = run_bench(CONFIG, tmp_path / "run", progress=False)
    assert manifest["git"]["commit"] == "start01"
    assert json.loads((tmp_path / "run" / "manifest.json").read_text())["git"]["commit"] == "start01"


def test_run_bench_notes_missing_checkpoints_in_the_manifest(tmp_path):
    config = BenchConfig(envs=(ONE,), policies=("greedy", "ppo-central"), episodes=2, train_seeds=(97,))
    _, manifest, skipped = run_bench(config, tmp_path / "run", progress=False)
    assert len(skipped) == 1 and "ppo-central" in skipped[0]
    assert manifest["skipped"] == skipped


def test_rerunning_without_resume_raises_file_exists(tmp_path):
    run_bench(CONFIG, tmp_path / "run", progress=False)
    with pytest.raises(FileExistsError, match="--resume"):
        run_bench(CONFIG, tmp_path / "run", progress=False)


def test_an_interrupted_run_resumes_without_reevaluating_stored_units(tmp_path, monkeypatch):
    real = runner.evaluate
    calls = []

    def interrupted(unit, seeds, batch_size=100):
        if calls:
            raise KeyboardInterrupt("simulated interruption")
        calls.append(unit.policy)
        return real(unit, seeds, batch_size)

    monkeypatch.setattr(runner, "evaluate", interrupted)
    run_dir = tmp_path / "run"
    with pytest.raises(KeyboardInterrupt):
        run_bench(CONFIG, run_dir, progress=False)
    assert calls == ["greedy"]
    assert len(results.EpisodeStore(run_dir).records()) == 6
    assert results.read_manifest(run_dir)["wall_time_s"] is None   # the run did not finish

    resumed = []

    def counting(unit, seeds, batch_size=100):
        resumed.append((unit.policy, list(seeds)))
        return real(unit, seeds, batch_size)

    monkeypatch.setattr(runner, "evaluate", counting)
    store, manifest, _ = run_bench(CONFIG, run_dir, resume=True, progress=False)
    assert resumed == [("random", list(range(6)))]
    assert len(store.records()) == 12 and manifest["wall_time_s"] is not None
    # the same records as an uninterrupted run
    monkeypatch.setattr(runner, "evaluate", real)
    fresh, _, _ = run_bench(CONFIG, tmp_path / "fresh", progress=False)
    assert_same_records(store.records(), fresh.records())

    # resuming a finished run evaluates nothing
    resumed.clear()
    monkeypatch.setattr(runner, "evaluate", counting)
    run_bench(CONFIG, run_dir, resume=True, progress=False)
    assert resumed == []


def test_resume_with_another_config_raises_value_error(tmp_path):
    run_bench(CONFIG, tmp_path / "run", progress=False)
    other = BenchConfig(envs=(ONE,), policies=("greedy", "random"), episodes=5, batch_size=4)
    with pytest.raises(ValueError, match="another config"):
        run_bench(other, tmp_path / "run", resume=True, progress=False)


def test_resume_into_an_empty_directory_is_a_fresh_run(tmp_path):
    store, _, _ = run_bench(CONFIG, tmp_path / "new", resume=True, progress=False)
    assert len(store.records()) == 12


def test_obstacle_records_hold_the_stuck_reaches_and_other_records_do_not():
    """The distinct stuck reaches (docs/model.md 6) reach the records of obstacle ids only (the
    dynamic one-arm id has ``diverged_reaches`` and no stuck reaches); two steps of greedy."""
    seeds = [1, 2]
    obstacle, _ = runner.evaluate_detailed(Unit("octobench/forage-4arm-obstacles-v0", "greedy",
                                                -1, None), seeds, 2, {"max_steps": 2})
    dynamic, _ = runner.evaluate_detailed(Unit("octobench/forage-1arm-dynamic-v0", "greedy", -1,
                                               None), seeds, 2, {"max_steps": 2})
    for r in obstacle:
        assert {"stuck_reaches", "stuck_final_shape", "diverged_reaches"} <= set(r)
        assert 0 <= r["stuck_final_shape"] <= r["stuck_reaches"] <= (
            r["obstacle_encounters"] - r["encounters_overcome"])
    for r in dynamic:
        assert "diverged_reaches" in r and not {"stuck_reaches", "stuck_final_shape"} & set(r)
