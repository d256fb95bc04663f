"""The committed leaderboards: fixed schema, and every row names a committed run manifest."""

import json
from pathlib import Path

import pandas as pd
import pytest

from octobench.bench.core.runner import default_envs
from octobench.bench.report.leaderboard import leaderboard_file, validate_leaderboard

ROOT = Path(__file__).resolve().parents[2]
BOARDS = sorted((ROOT / "leaderboards").glob("*.csv"))


def test_the_benchmark_ids_have_leaderboards():
    names = {p.stem for p in BOARDS}
    assert len(default_envs()) == 6
    for env_id in default_envs():
        assert leaderboard_file(".", env_id).stem in names


@pytest.mark.parametrize("path", BOARDS, ids=lambda p: p.stem)
def test_a_leaderboard_has_the_schema_and_cites_its_run(path):
    validate_leaderboard(path)
    board = pd.read_csv(path)
    assert path.with_suffix(".md").is_file()
    for run_id, commit in zip(board["run_id"], board["commit"], strict=True):
        manifest = json.loads((ROOT / "results" / run_id / "manifest.json").read_text())
        assert manifest["git"]["commit"].startswith(commit) and not manifest["git"]["dirty"]
        assert (ROOT / "results" / run_id / "episodes").is_dir()
