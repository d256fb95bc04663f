"""The command line: argument handling and the three simulator commands."""

import json

import pytest

from octobench import cli
from octobench.sim import ArmConfig
from octobench.validation import sim_report


def test_set_overrides_are_typed_from_the_dataclass():
    assert cli.parse_overrides(ArmConfig, ["dt=1e-4", "n_elements=50", "drag=true"]) == {
        "dt": 1e-4, "n_elements": 50, "drag": True}
    typed = cli.parse_overrides(ArmConfig, ["length=1", "drag=0"])   # an int for a float, 0 for False
    assert typed == {"length": 1.0, "drag": False} and type(typed["length"]) is float


@pytest.mark.parametrize(("item", "match"), [
    ("dt", "expected FIELD=VALUE"),
    ("lenght=1", "ArmConfig has no such field"),
    ("n_elements=many", "expected a value of type int"),
    ("drag=maybe", "expected a value of type bool"),
])
def test_bad_overrides_name_the_problem(item, match):
    with pytest.raises(SystemExit, match=match):
        cli.parse_overrides(ArmConfig, [item])


def test_invalid_config_values_exit_with_the_config_message(capsys):
    with pytest.raises(SystemExit, match=r"ArmConfig.dt = -1.0 is invalid"):
        cli.main(["demo", "sim", "--set", "dt=-1"])


def test_demo_writes_a_png_and_reports_the_reach(tmp_path, capsys):
    out = tmp_path / "demo.png"
    cli.main(["demo", "sim", "--out", str(out), "--json"])
    result = json.loads(capsys.readouterr().out)
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert len(result["tips_L0"]) == len(result["times_s"]) == 13
    assert result["final_err_vs_static_L0"] < 0.01  # 3 s: the reach has nearly settled


def test_speed_without_pyelastica_reports_octobench_alone(monkeypatch):
    monkeypatch.setattr(sim_report, "_elastica", lambda: None)
    monkeypatch.setattr(sim_report, "_octobench_rate", lambda config, n_arms, n_steps: 1.0)
    monkeypatch.setattr(sim_report, "_best_wall", lambda run, repeats=3: 1.0)
    result = sim_report.speed_sim(ArmConfig(n_elements=10))
    assert "pip install pyelastica==1.0.0" in result["pyelastica"]
    assert "ratio_same_dt" not in result
    assert set(result["batch_scaling"]) == {"1", "16", "256"}


def test_version_names_the_package_version(capsys):
    import octobench

    with pytest.raises(SystemExit) as done:
        cli.main(["--version"])
    assert done.value.code == 0
    assert capsys.readouterr().out.strip() == f"octobench {octobench.__version__}"


def test_the_top_level_help_shows_every_command_with_an_example(capsys):
    with pytest.raises(SystemExit):
        cli.main(["--help"])
    shown = capsys.readouterr().out
    commands = next(a for a in cli.build_parser()._actions if a.dest == "command").choices
    missing = [name for name in commands if f"octobench {name} " not in shown
               and f"octobench {name}|" not in shown and f"|{name} " not in shown]
    assert missing == []


def test_a_redirected_log_gets_no_progress_bar(tmp_path):
    import subprocess
    import sys
    from pathlib import Path

    done = subprocess.run([str(Path(sys.executable).parent / "octobench"), "eval", "--policy",
                           "random", "--env", "octobench/forage-1arm-v0", "--episodes", "2",
                           "--run-id", "quiet", "--results", str(tmp_path)],
                          capture_output=True, text=True, cwd=tmp_path)
    assert done.returncode == 0, done.stderr[-2000:]
    assert "unit/s" not in done.stderr and "it/s" not in done.stderr and "%|" not in done.stderr
