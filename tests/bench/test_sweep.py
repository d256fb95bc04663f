"""``octobench sweep``: a training of the sweep gives the weights ``octobench train``
gives, on Ray as locally; settings are labelled rows; a resumed sweep does not retrain."""

from __future__ import annotations

import json

import pandas as pd
import pytest
import torch

from octobench import cli
from octobench.bench.commands.run import RunFailedError
from octobench.bench.commands.sweep import (
    SweepConfig,
    Training,
    parse_grid,
    parse_seeds,
    parse_settings,
    sweep,
)
from octobench.bench.commands.train import train_run
from octobench.bench.core.executors import RayExecutor
from octobench.bench.core.results import EpisodeStore, read_manifest
from octobench.bench.core.runner import evaluate
from octobench.bench.report.aggregate import equal_weight_iqm
from octobench.bench.report.normalised import add_normalised
from octobench.testing import assert_same_records

ONE = "octobench/forage-1arm-v0"


def weights(path):
    return torch.load(path, weights_only=False)["actor_state_dict"]


def test_a_sweep_on_ray_trains_what_octobench_train_trains(cluster, tmp_path):
    config = SweepConfig(policies=("ppo-central",), envs=(ONE,), seeds=(0, 1), iterations=2,
                         episodes=3)
    text = sweep(config, run_id="grid", root=tmp_path, progress=False, executor=RayExecutor())
    assert "ppo-central octobench/forage-1arm-v0 seed 1: 4096 steps" in text
    run = tmp_path / "grid"
    manifest = read_manifest(run)
    assert manifest["executor"] == "ray" and manifest["failed"] == []
    assert [t["seed"] for t in manifest["trainings"]] == [0, 1]
    alone = train_run("ppo-central", ONE, 1, 2, tmp_path / "alone")
    swept = Training("ppo-central", ONE, 1).directory(run) / "checkpoint.pt"
    expected = weights(tmp_path / "alone" / alone["checkpoint"])
    assert all(torch.equal(value, weights(swept)[key]) for key, value in expected.items())
    stored = [r for r in EpisodeStore(run).records() if r["train_seed"] == 1]
    direct = evaluate(Training("ppo-central", ONE, 1).unit(swept), [0, 1, 2])
    assert_same_records(stored, direct)
    assert (run / "plots" / "learning-curves.png").is_file()
    (run / "plots" / "learning-curves.png").unlink()
    cli.main(["plot", str(run)])                                # octobench plot: the same curves
    assert (run / "plots" / "learning-curves.png").is_file()


def test_settings_are_labelled_rows_and_resume_does_not_retrain(tmp_path, capsys):
    args = ["sweep", "--policies", "ppo-central", "--envs", ONE, "--train-seeds", "0",
            "--set", "learning_rate=0.001,0.0003", "--iterations", "1", "--episodes", "2",
            "--run-id", "lr", "--results", str(tmp_path)]
    cli.main(args)
    out = capsys.readouterr().out
    assert "ppo-central[learning_rate=0.001]" in out and "ppo-central[learning_rate=0.0003]" in out
    assert "--set learning_rate=0.0003 --ship" in out             # the command that rebuilds it
    policies = set(EpisodeStore(tmp_path / "lr").frame()["policy"])
    assert policies == {"ppo-central[learning_rate=0.001]", "ppo-central[learning_rate=0.0003]"}
    cli.main(["table", "--tuning", "lr", "--results", str(tmp_path)])  # the protocol's choice
    tuning = capsys.readouterr().out
    frame = EpisodeStore(tmp_path / "lr").frame()
    energy = frame[frame["metric"] == "net_energy"].groupby("policy")["value"].mean()
    best = energy.idxmax().split("[")[1].rstrip("]")
    assert f"## ppo-central on {ONE}: chose {best}" in tuning
    assert tuning.count("| learning_rate=") == 2
    done = sorted((tmp_path / "lr").rglob("train.json"))
    before = {p: p.stat().st_mtime_ns for p in done}
    cli.main([*args, "--resume"])
    assert {p: p.stat().st_mtime_ns for p in done} == before and len(done) == 2


def test_a_validation_sweep_scores_on_episodes_no_board_reports(tmp_path, capsys):
    """``--validation`` (tuning): the checkpoints are evaluated on seeds 100000 + k, not on the
    benchmark's 0..99, and such a sweep cannot be shipped."""
    args = ["sweep", "--policies", "ppo-central", "--envs", ONE, "--train-seeds", "7",
            "--iterations", "1", "--episodes", "2", "--validation", "--run-id", "tune",
            "--results", str(tmp_path)]
    cli.main(args)
    frame = EpisodeStore(tmp_path / "tune").frame()
    assert sorted(set(frame["episode_seed"])) == [100_000, 100_001]
    assert read_manifest(tmp_path / "tune")["seeds"] == [100_000, 100_001]
    with pytest.raises(ValueError, match="run a --validation sweep without --ship"):
        sweep(SweepConfig(policies=("ppo-central",), envs=(ONE,), validation=True), ship=True)


def test_snapshots_are_evaluated_as_units_of_their_own_and_tabled_at_equal_budgets(tmp_path,
                                                                                    capsys):
    """``--snapshots``: each training also saves its policy on the way; the records name it
    ``<policy>@<env steps asked>``, and train.json and the manifest say how many it trained.
    ``leaderboard budgets`` tables both budgets per id and plots them."""
    args = ["sweep", "--policies", "ppo-central", "--envs", ONE, "--train-seeds", "0-1",
            "--iterations", "3", "--episodes", "2", "--snapshots", "2049", "--run-id", "snap",
            "--results", str(tmp_path)]
    cli.main(args)
    run = tmp_path / "snap"
    assert set(EpisodeStore(run).frame()["policy"]) == {"ppo-central", "ppo-central@2049"}
    trainings = read_manifest(run)["trainings"]
    assert [t["snapshots"] for t in trainings] == [[{"at": 2049, "env_steps": 4096,
                                                     "checkpoint": "snapshot_2049.pt"}]] * 2
    assert (Training("ppo-central", ONE, 0).directory(run) / "snapshot_2049.pt").is_file()
    capsys.readouterr()
    cli.main(["leaderboard", "budgets", "snap", "--results", str(tmp_path),
              "--leaderboards", str(tmp_path / "boards")])
    out = capsys.readouterr().out
    assert "0.00205M" in out and "0.00614M" in out  # budgets in M, three digits
    table = pd.read_csv(tmp_path / "boards" / "budgets" / "budgets.csv")
    food = table[table["metric"] == "food_vs_oracle_pct"]
    assert food[["budget", "env_steps", "seeds"]].values.tolist() == [["0.00205M", 4096, 2],
                                                                      ["0.00614M", 6144, 2]]
    md = (tmp_path / "boards" / "budgets" / "octobench__forage-1arm-v0.md").read_text()
    assert "| ppo-central |" in md and "4,096 / 6,144" in md
    assert (tmp_path / "boards" / "budgets" / "sample-efficiency.png").is_file()
    iqm = pd.read_csv(tmp_path / "boards" / "budgets" / "aggregate.csv")  # across ids, per budget
    food = iqm[iqm["kind"] == "food_vs_oracle"]
    assert food[["budget", "policy", "episodes"]].values.tolist() == [
        ["0.00205M", "ppo-central", 4], ["0.00614M", "ppo-central", 4]]
    records = add_normalised(EpisodeStore(run).frame())
    snapshot = records[(records["policy"] == "ppo-central@2049")
                       & (records["metric"] == "food_vs_oracle_pct")]["value"] / 100
    assert food["iqm"].iloc[0] == pytest.approx(equal_weight_iqm(snapshot.to_numpy(), [4]))
    assert "## 0.00205M env steps" in (tmp_path / "boards" / "budgets" / "aggregate.md").read_text()
    boards = ["--results", str(tmp_path), "--leaderboards", str(tmp_path / "boards")]
    cli.main(["leaderboard", "update", "snap", "--policies", "ppo-central", *boards])  # no snapshot
    board = pd.read_csv(tmp_path / "boards" / "octobench__forage-1arm-v0.csv")
    assert set(board["policy"]) == {"ppo-central"}
    with pytest.raises(SystemExit, match=r"no episodes of --policies \['ppo'\]; its policies: "
                                         r"\['ppo-central', 'ppo-central@2049'\]"):
        cli.main(["leaderboard", "update", "snap", "--policies", "ppo", *boards])
    with pytest.raises(SystemExit, match="takes one RUN or more"):
        cli.main(["leaderboard", "budgets", "--results", str(tmp_path)])


def test_a_campaign_runs_in_chunks_and_keeps_its_first_calls_commit(tmp_path):
    """``--limit N``: a call trains at most N trainings and evaluates nothing while some are
    pending; ``--resume`` continues. The manifest keeps the first call's commit and lists every
    call's; each train.json records its own commit."""
    config = SweepConfig(policies=("ppo-central",), envs=(ONE,), seeds=(0, 1), iterations=1,
                         episodes=2)
    text = sweep(config, run_id="chunks", root=tmp_path, progress=False, limit=1)
    assert "1 of 2 trainings done (1 this call); continue with --resume" in text
    run = tmp_path / "chunks"
    first = read_manifest(run)
    assert first["pending"] == ["ppo-central octobench/forage-1arm-v0 seed 1"]
    assert not (run / "episodes").exists() or not any((run / "episodes").iterdir())
    text = sweep(config, run_id="chunks", root=tmp_path, progress=False, resume=True, limit=5)
    manifest = read_manifest(run)
    assert "pending" not in manifest and len(manifest["trainings"]) == 2
    assert [c["created"] for c in manifest["calls"]][0] == first["created"] == manifest["created"]
    assert len(manifest["calls"]) == 2 and manifest["git"] == first["git"]
    assert set(EpisodeStore(run).frame()["train_seed"]) == {0, 1}
    assert all("git" in json.loads(p.read_text()) for p in run.rglob("train.json"))
    with pytest.raises(ValueError, match="sweep limit = 0 is invalid"):
        sweep(config, run_id="chunks", root=tmp_path, progress=False, resume=True, limit=0)


def test_a_training_that_fails_is_reported(tmp_path):
    config = SweepConfig(policies=("ppo-central",), envs=(ONE,), seeds=(0,), iterations=1,
                         episodes=2, grid={"no_such_setting": [1]})
    with pytest.raises(RunFailedError, match="training settings \\['no_such_setting'\\] are "
                       "invalid for ppo-central"):
        sweep(config, run_id="bad", root=tmp_path, progress=False)
    assert read_manifest(tmp_path / "bad")["failed"][0]["unit"].startswith("train ppo-central[")


def test_arguments_are_checked():
    assert parse_seeds(["0-2", "5"]) == (0, 1, 2, 5)
    assert parse_grid(["actor_hidden=[64,64],[32,32]", "learning_rate=1e-3"]) == {
        "actor_hidden": [[64, 64], [32, 32]], "learning_rate": [0.001]}
    with pytest.raises(ValueError, match="`octobench train` takes one per setting"):
        parse_settings(["learning_rate=0.1,0.2"])
    with pytest.raises(ValueError, match="--train-seeds '3-1' is invalid"):
        parse_seeds(["3-1"])
    with pytest.raises(ValueError, match="expected FIELD=VALUE"):
        parse_grid(["learning_rate"])
    with pytest.raises(ValueError, match="'greedy' does not train"):
        SweepConfig(policies=("greedy",), envs=(ONE,))
    with pytest.raises(ValueError, match="run it without --set"):
        sweep(SweepConfig(policies=("ppo-central",), envs=(ONE,), grid={"gamma": [0.9]}),
              ship=True)


def test_a_long_settings_label_gets_a_short_distinct_folder():
    plain = Training("ppo-central", ONE, 0, (("learning_rate", 0.001),))
    assert plain.folder.parts[-2] == "learning_rate=0.001"
    many = tuple((f"setting_{k}", "x" * 40) for k in range(8))
    long, other = Training("ppo-central", ONE, 0, many), Training("ppo-central", ONE, 0, many[:-1])
    names = long.folder.parts[-2], other.folder.parts[-2]
    assert all(len(name) <= 96 for name in names) and names[0] != names[1]
    assert names[0].startswith("setting_0=")
