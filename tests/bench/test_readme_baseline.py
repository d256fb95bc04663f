"""The README's "Put your algorithm on the board" examples, run as written: the outside policy
through ``octobench.evaluate`` in a fresh interpreter, and the example baseline registered into the
registry and evaluated by its name, as ``baselines/team_greedy.py`` would be."""

from __future__ import annotations

import re
import subprocess
import sys
import types
from pathlib import Path

import numpy as np
import pytest

import octobench
from octobench import cli
from octobench.bench.core import baselines

README = Path(__file__).resolve().parents[2] / "README.md"
SECTION = "## Put your algorithm on the board"
ONE, FOUR, E2E = "octobench/forage-1arm-v0", "octobench/forage-4arm-v0", "octobench/forage-1arm-e2e-v0"


def section_blocks(language: str) -> list[str]:
    text = README.read_text()
    start = text.index(SECTION)
    end = text.find("\n## ", start + len(SECTION))
    return re.findall(rf"```{language}[^\n]*\n(.*?)```", text[start:end], flags=re.S)


def block(language: str, marker: str) -> str:
    found = [b for b in section_blocks(language) if marker in b]
    assert len(found) == 1, f"one ```{language} block with {marker!r} in {SECTION!r}"
    return found[0]


@pytest.fixture
def team_greedy(monkeypatch, in_tmp):
    """The example module, registered beside octobench's baselines in a fresh registry."""
    module = types.ModuleType("baselines.team_greedy")
    exec(compile(block("python", "BaselineSpec("), "baselines/team_greedy.py", "exec"), module.__dict__)
    monkeypatch.setattr(baselines, "REGISTRY", baselines.BaselineRegistry())
    baselines.register(module.SPEC)
    return module


def test_the_example_baseline_is_about_twenty_lines():
    code = [line for line in block("python", "BaselineSpec(").splitlines() if line.strip()]
    assert len(code) <= 25


def test_the_example_baseline_registers_and_is_evaluated_by_name(team_greedy, capsys):
    assert "team-greedy" in baselines.registered()
    assert "team-greedy" in baselines.compatible(FOUR) and "team-greedy" not in baselines.compatible(E2E)
    df = octobench.evaluate("team-greedy", ONE, episodes=4)
    assert set(df["policy"]) == {"team-greedy"} and sorted(set(df["episode_seed"])) == [0, 1, 2, 3]
    food = df[df["metric"] == "food_collected_pct"]["value"]
    assert food.between(0, 100).all() and food.mean() > 0
    # on one arm it is greedy exactly: the only arm reaches when it can
    greedy = octobench.evaluate("greedy", ONE, episodes=4)
    keep = ~df["metric"].eq("wall_time_s")
    np.testing.assert_array_equal(df.loc[keep, "value"], greedy.loc[keep, "value"])
    cli.main(["eval", "--policy", "team-greedy", "--env", FOUR, "--episodes", "2"])
    assert "| team-greedy" in capsys.readouterr().out
    cli.main(["bench", "--envs", ONE, E2E, "--policies", "team-greedy", "--episodes", "2",
              "--run-id", "example"])
    out = capsys.readouterr().out
    assert "run example: 2 episodes" in out and "| team-greedy" in out


def test_the_example_entry_point_names_the_registry_group():
    tomllib = pytest.importorskip("tomllib")
    (config,) = section_blocks("toml")
    groups = tomllib.loads(config)["project"]["entry-points"]
    assert list(groups) == [baselines.ENTRY_POINT_GROUP]


def test_the_outside_policy_example_runs_as_written(tmp_path):
    code = block("python", "octobench.evaluate(")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=tmp_path,
                         timeout=600)
    assert out.returncode == 0, out.stderr[-4000:]
    assert re.search(r"food collected: median \d+% over 100 episodes", out.stdout), out.stdout
