"""The benchmark commands through ``octobench.cli.main``: bench, table, plot, leaderboard update,
eval and speed env. Each test runs in its own tmp directory (results/ and leaderboards/ land there)."""

from __future__ import annotations

import json

import pytest

from octobench import cli
from octobench.bench.core import results
from octobench.bench.report.leaderboard import leaderboard_file, validate_leaderboard

ONE = "octobench/forage-1arm-v0"
E2E = "octobench/forage-1arm-e2e-v0"
BENCH = ["bench", "--envs", ONE, "--policies", "greedy", "random", "--episodes", "3", "--run-id", "r1"]
PNG = b"\x89PNG\r\n\x1a\n"


pytestmark = pytest.mark.usefixtures("in_tmp")


@pytest.fixture
def run(capsys):
    cli.main(BENCH)
    return capsys.readouterr().out


def test_bench_prints_a_table_with_both_policies(run, tmp_path):
    assert "run r1: 6 episodes" in run
    assert f"## {ONE}" in run
    rows = [line for line in run.splitlines() if line.startswith("| ")]
    assert any(line.startswith("| greedy") for line in rows)
    assert any(line.startswith("| random") for line in rows)
    assert "food_collected_pct" in run and "net_energy" in run
    run_dir = tmp_path / "results" / "r1"
    assert (run_dir / "manifest.json").is_file() and (run_dir / "marl_eval.json").is_file()
    assert len(results.EpisodeStore(run_dir).records()) == 6
    marl = json.loads((run_dir / "marl_eval.json").read_text())
    assert set(marl["octobench"]["forage-1arm-v0"]) == {"greedy", "random"}


def test_table_reprints_the_run(run, capsys):
    cli.main(["table", "r1"])
    out = capsys.readouterr().out
    table = [line for line in out.splitlines() if line.startswith("| ")]
    assert table == [line for line in run.splitlines() if line.startswith("| ")]


def test_table_takes_a_run_directory(run, tmp_path, capsys):
    cli.main(["table", str(tmp_path / "results" / "r1")])
    assert "| greedy" in capsys.readouterr().out


def test_plot_writes_pngs(run, tmp_path, capsys):
    box = tmp_path / "results" / "r1" / "plots" / "forage-1arm-v0-box.png"
    box.unlink()
    cli.main(["plot", "r1"])
    out = capsys.readouterr().out.split()
    assert out == [str(box.relative_to(tmp_path))]
    assert box.read_bytes()[:8] == PNG


def test_leaderboard_update_writes_valid_files(run, tmp_path, capsys):
    cli.main(["leaderboard", "update", "r1", "--leaderboards", "leaderboards"])
    out = capsys.readouterr().out
    csv = leaderboard_file(tmp_path / "leaderboards", ONE)
    assert csv.name == "octobench__forage-1arm-v0.csv"
    assert csv.is_file() and csv.with_suffix(".md").is_file()
    assert "octobench__forage-1arm-v0.csv" in out
    board = validate_leaderboard(csv)
    assert sorted(board["policy"]) == ["greedy", "random"]
    assert set(board["run_id"]) == {"r1"} and set(board["episodes"]) == {3}
    assert "greedy" in csv.with_suffix(".md").read_text()
    # updating again replaces the rows rather than repeating them
    cli.main(["leaderboard", "update", "r1", "--leaderboards", "leaderboards"])
    assert len(validate_leaderboard(csv)) == 2


def test_bench_into_an_existing_run_exits_naming_resume(run):
    with pytest.raises(SystemExit) as err:
        cli.main(BENCH)
    assert "--resume" in str(err.value.code)


def test_bench_resume_of_a_finished_run_prints_it_again(run, capsys):
    cli.main([*BENCH, "--resume"])
    assert "| greedy" in capsys.readouterr().out


def test_bench_resume_with_other_arguments_exits(run):
    with pytest.raises(SystemExit) as err:
        cli.main([*BENCH[:-4], "--episodes", "4", "--run-id", "r1", "--resume"])
    assert "another config" in str(err.value.code)


@pytest.mark.parametrize(("args", "match"), [
    (["--envs", "octobench/forage-9arm-v0"], "is not registered"),
    (["--envs", ONE, "--policies", "greedier"], "greedier"),
    (["--envs", ONE, "--episodes", "0"], "episodes"),
])
def test_bench_bad_arguments_exit_with_a_message(args, match):
    with pytest.raises(SystemExit) as err:
        cli.main(["bench", *args, "--run-id", "bad"])
    assert match in str(err.value.code)


@pytest.mark.parametrize("args", [["--envs", E2E, "--policies", "greedy"],
                                  ["--envs", ONE, "--policies", "ppo-central", "--train-seeds", "99"]])
def test_bench_with_nothing_to_evaluate_says_so(args, capsys):
    cli.main(["bench", *args, "--episodes", "2", "--run-id", "empty"])
    assert "nothing to evaluate" in capsys.readouterr().out


def test_eval_prints_a_table(capsys):
    cli.main(["eval", "--policy", "greedy", "--env", ONE, "--episodes", "2"])
    out = capsys.readouterr().out
    assert f"## {ONE}" in out and "| greedy" in out


def test_eval_of_a_missing_checkpoint_exits_naming_the_file(tmp_path):
    with pytest.raises(SystemExit) as err:
        cli.main(["eval", "--policy", "ppo-central", "--env", ONE, "--episodes", "1", "--checkpoint",
                  str(tmp_path / "no.pt")])
    assert "no.pt" in str(err.value.code)


def test_eval_of_an_incompatible_pair_exits_naming_the_pair():
    with pytest.raises(SystemExit) as err:
        cli.main(["eval", "--policy", "greedy", "--env", E2E, "--episodes", "2"])
    message = str(err.value.code)
    assert "greedy" in message and E2E in message


@pytest.mark.parametrize("command", ["table", "plot"])
def test_table_and_plot_of_a_missing_run_exit(command, tmp_path):
    with pytest.raises(SystemExit):
        cli.main([command, "nope"])


def test_leaderboard_update_of_a_missing_run_names_the_run():
    with pytest.raises(SystemExit) as err:
        cli.main(["leaderboard", "update", "nope"])
    assert "nope" in str(err.value.code)


def test_speed_env_quick_json(capsys):
    cli.main(["speed", "env", "--quick", "--json"])
    result = json.loads(capsys.readouterr().out)
    for key in ("batched_static_agent_steps_per_s", "pettingzoo_static_steps_per_s", "dynamic_reach_ms"):
        assert isinstance(result[key], float) and result[key] > 0
    assert result["batch_size"] == 16


# ---- train: any baseline with a train function -------------------------------------------------

def _fake_trainer(*, env_id, seed, iterations, out_dir, progress):
    import pandas as pd

    from octobench.bench.core.baselines import TrainResult

    out_dir.mkdir(parents=True, exist_ok=True)
    (out_dir / "weights.bin").write_bytes(bytes([seed]))
    return TrainResult(checkpoint=out_dir / "weights.bin", iterations=iterations or 7, env_steps=11,
                       wall_s=0.5, stats={"iterations": iterations or 7}, config={"env_id": env_id},
                       curves=pd.DataFrame({"step": [0], "metric": ["net_energy"], "value": [1.0]}))


@pytest.fixture
def fake_trained(monkeypatch, tmp_path):
    """A trainable baseline that is not PPO, shipping into tmp_path/ckpts."""
    from octobench.bench.core import baselines

    monkeypatch.setattr(baselines, "REGISTRY", baselines.BaselineRegistry())
    baselines.register(baselines.BaselineSpec(
        name="fake", description="trains in no time", supports=lambda info: True,
        build=lambda info, checkpoint, seed: None, checkpoints=tmp_path / "ckpts", train=_fake_trainer))
    return tmp_path / "ckpts"


def test_train_serves_any_trainable_baseline_and_ships_it(fake_trained, tmp_path, capsys):
    cli.main(["train", "--policy", "fake", "--env", ONE, "--train-seed", "3", "--ship"])
    out = capsys.readouterr().out
    run = tmp_path / "results" / "train" / "fake" / "forage-1arm-v0" / "seed_3"
    shipped = fake_trained / "fake" / "forage-1arm-v0" / "seed_3.pt"
    assert "-> results/train/fake/forage-1arm-v0/seed_3/weights.bin" in out
    assert f"shipped as {shipped}" in out
    info = json.loads(shipped.with_suffix(".json").read_text())
    assert info == {"iterations": 7, "command": f"octobench train --policy fake --env {ONE} --train-seed 3 "
                                                    "--iterations 7 --ship",
                    "config": {"env_id": ONE}, "env_steps": 11, "wall_s": 0.5,
                    "git": {"commit": "0123abc", "dirty": False}}  # the commit it trained at
    assert json.loads((run / "train.json").read_text()) == {**info, "checkpoint": "weights.bin"}
    assert shipped.read_bytes() == bytes([3])
    assert (fake_trained / "fake" / "forage-1arm-v0" / "seed_3.curves.csv").is_file()
    assert (run / "curves.csv").is_file()


@pytest.mark.parametrize(("args", "match"), [
    (["--policy", "greedy", "--env", ONE], "greedy does not train"),
    (["--policy", "e2e", "--env", ONE], f"e2e does not train on {ONE}")])
def test_train_of_what_cannot_train_exits_naming_it(args, match):
    with pytest.raises(SystemExit, match=match):
        cli.main(["train", *args, "--iterations", "1"])


def test_train_of_ppo_writes_the_command_that_rebuilds_it(tmp_path, capsys):
    cli.main(["train", "--policy", "e2e", "--env", E2E, "--train-seed", "1", "--iterations", "1", "--out",
              str(tmp_path / "e2e")])
    info = json.loads((tmp_path / "e2e" / "train.json").read_text())
    assert info["command"] == f"octobench train --policy e2e --env {E2E} --train-seed 1 --iterations 1 --ship"
    assert info["config"]["policy"] == "e2e" and info["env_steps"] == 64 * 32
    assert (tmp_path / "e2e" / "checkpoint.pt").is_file() and (tmp_path / "e2e" / "curves.csv").is_file()


# ---- run ids are names; the results directory is --results DIR -----------------------------------

@pytest.mark.parametrize("run_id", ["../x", "/tmp/x", "a/b", "..", ".hidden", "a..b", ""])
@pytest.mark.parametrize("command", [
    ["bench", "--envs", ONE, "--policies", "greedy", "--episodes", "1"],
    ["eval", "--policy", "greedy", "--env", ONE, "--episodes", "1"],
    ["sweep", "--policies", "ppo-central", "--envs", ONE, "--iterations", "1"],
])
def test_a_run_id_with_a_path_in_it_is_refused_before_anything_is_written(command, run_id, tmp_path,
                                                                         capsys):
    with pytest.raises(SystemExit) as err:
        cli.main([*command, "--run-id", run_id])
    assert err.value.code == 2
    message = capsys.readouterr().err
    assert "argument --run-id" in message and repr(run_id) in message
    assert "letters, digits" in message and "--results DIR" in message
    assert list(tmp_path.iterdir()) == [] and not (tmp_path.parent / "x").exists()


def test_the_functions_refuse_a_path_too(tmp_path):
    from octobench.bench.commands.run import bench, eval_policy
    from octobench.bench.core.runner import BenchConfig

    with pytest.raises(ValueError, match=r"--run-id '\.\./x' is not a run name"):
        bench(BenchConfig(envs=(ONE,), policies=("greedy",), episodes=1), run_id="../x")
    with pytest.raises(ValueError, match="is not a run name"):
        eval_policy("greedy", ONE, None, 1, 0, run_id="/abs")
    assert list(tmp_path.iterdir()) == []


def test_results_dir_chooses_where_runs_go_and_are_read(tmp_path, capsys):
    out = tmp_path / "elsewhere"
    cli.main([*BENCH[:-2], "--run-id", "r2", "--results", str(out)])
    assert (out / "r2" / "manifest.json").is_file() and not (tmp_path / "results").exists()
    capsys.readouterr()
    cli.main(["table", "r2", "--results", str(out)])
    assert "| greedy" in capsys.readouterr().out
    with pytest.raises(SystemExit) as err:
        cli.main(["table", "r2"])                            # not in ./results
    assert "no run 'r2'" in str(err.value.code) and "--results DIR" in str(err.value.code)


def test_help_says_where_results_go(capsys):
    for command in ("bench", "sweep", "eval", "leaderboard"):
        with pytest.raises(SystemExit):
            cli.main([command, "--help"])
        assert "results/ in the working directory" in " ".join(capsys.readouterr().out.split())


def test_leaderboard_update_outside_a_checkout_needs_a_directory(run, monkeypatch, tmp_path):
    from octobench.bench.commands import boards

    monkeypatch.setattr(boards, "checkout_root", lambda: None)
    with pytest.raises(SystemExit) as err:
        cli.main(["leaderboard", "update", "r1"])
    assert "--leaderboards DIR" in str(err.value.code)
    cli.main(["leaderboard", "update", "r1", "--leaderboards", str(tmp_path / "mine")])
    assert leaderboard_file(tmp_path / "mine", ONE).is_file()
