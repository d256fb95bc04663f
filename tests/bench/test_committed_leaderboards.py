"""The committed leaderboards: fixed schema, and every row names a committed run manifest, which
``committed_run`` finds through the package."""

import json

import pandas as pd
import pytest

from octobench.bench.core.results import committed_results
from octobench.bench.core.runner import default_envs
from octobench.bench.report.leaderboard import (
    committed_leaderboards,
    committed_run,
    leaderboard_file,
    validate_leaderboard,
)

BOARDS = sorted(committed_leaderboards().glob("*.csv"))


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
    for policy, run_id, commit in zip(board["policy"], board["run_id"], board["commit"], strict=True):
        run = committed_run(board["env_id"].iloc[0], policy)
        assert run == committed_results() / run_id
        manifest = json.loads((run / "manifest.json").read_text())
        assert manifest["run_id"] == run_id
        assert manifest["git"]["commit"].startswith(commit) and not manifest["git"]["dirty"]
        assert (run / "episodes").is_dir()


def test_committed_run_names_what_it_cannot_find():
    with pytest.raises(FileNotFoundError, match="forage-2arm-dynamic-v0 has no committed leaderboard"):
        committed_run("octobench/forage-2arm-dynamic-v0")
    with pytest.raises(ValueError, match="no row of policy 'nope'.*'greedy'"):
        committed_run("octobench/forage-1arm-v0", "nope")
