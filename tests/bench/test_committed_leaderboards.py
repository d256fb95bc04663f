"""The committed leaderboards: fixed schema, and every row names a committed run manifest."""

import json
from pathlib import Path

import pandas as pd
import pytest

from octobench.bench.report.leaderboard import validate_leaderboard

ROOT = Path(__file__).resolve().parents[2]
BOARDS = sorted((ROOT / "leaderboards").glob("*.csv"))


def test_the_benchmark_ids_have_leaderboards():
    names = {p.stem for p in BOARDS}
    for env in ("forage-1arm-v0", "forage-2arm-v0", "forage-4arm-v0", "forage-1arm-e2e-v0",
                "forage-8arm-v0", "forage-2arm-sparse-v0"):
        assert f"octobench__{env}" in names


@pytest.mark.parametrize("path", BOARDS, ids=lambda p: p.stem)
def test_a_leaderboard_has_the_schema_and_cites_its_run(path):
    validate_leaderboard(path)
    board = pd.read_csv(path)
    assert path.with_suffix(".md").is_file()
    for run_id, commit in zip(board["run_id"], board["commit"], strict=True):
        manifest = json.loads((ROOT / "results" / run_id / "manifest.json").read_text())
        assert manifest["git"]["commit"].startswith(commit) and not manifest["git"]["dirty"]
        assert (ROOT / "results" / run_id / "episodes").is_dir()
