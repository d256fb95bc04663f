"""Leaderboard schema, merge/replace, markdown rendering and validation."""

import numpy as np
import pandas as pd
import pytest

from octobench.bench.core.metrics import long_format
from octobench.bench.report.leaderboard import (
    LEADERBOARD_COLUMNS,
    LeaderboardSchemaError,
    compact_ranges,
    leaderboard_file,
    leaderboard_rows,
    update_leaderboard,
    validate_leaderboard,
)
from tests.bench import synthetic_records

ENV1, ENV2 = "octobench/forage-1arm-v0", "octobench/forage-2arm-v0"
MANIFEST = {"run_id": "run-a", "git": {"commit": "0123456789abcdef0123", "dirty": False}}


@pytest.fixture(scope="module")
def rows() -> pd.DataFrame:
    df = long_format(synthetic_records(env_ids=(ENV1, ENV2), episodes=10))
    return leaderboard_rows(df, MANIFEST, n_boot=200)


def test_schema_of_rows(rows):
    assert tuple(rows.columns) == LEADERBOARD_COLUMNS
    assert LEADERBOARD_COLUMNS[:4] == ("env_id", "policy", "checkpoints", "episodes")
    assert LEADERBOARD_COLUMNS[-3:] == ("run_id", "commit", "episode_seeds")
    assert "net_energy_ci_high" in LEADERBOARD_COLUMNS and "steps_per_food_iqm" not in LEADERBOARD_COLUMNS
    assert len(rows) == 6 and not rows.duplicated(["env_id", "policy"]).any()
    ppo = rows[(rows.env_id == ENV1) & (rows.policy == "ppo")].iloc[0]
    rnd = rows[(rows.env_id == ENV1) & (rows.policy == "random")].iloc[0]
    assert (ppo.checkpoints, ppo.episodes, ppo.episode_seeds) == ("seeds 0,1,2", 30, "0-9")
    commit = MANIFEST["git"]["commit"]
    assert (rnd.checkpoints, rnd.episodes, rnd.run_id, rnd.commit) == ("-", 10, "run-a", commit)
    assert ppo.net_energy_ci_low <= ppo.net_energy_iqm <= ppo.net_energy_ci_high
    assert np.isnan(rnd.net_energy_iqm) and np.isnan(rnd.food_collected_pct_ci_low)
    assert rnd.food_collected_pct_q25 <= rnd.food_collected_pct_median <= rnd.food_collected_pct_q75


def test_compact_ranges():
    assert compact_ranges([5, 0, 1, 2, 7, 8, 2]) == "0-2,5,7-8"
    assert compact_ranges(range(100)) == "0-99" and compact_ranges([]) == "-"


def test_update_writes_csv_and_md_then_merges(tmp_path, rows):
    paths = update_leaderboard(tmp_path, rows)
    assert paths == [leaderboard_file(tmp_path, ENV1), leaderboard_file(tmp_path, ENV2)]
    assert paths[0].name == "octobench__forage-1arm-v0.csv"
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(
        [p.name for p in paths] + [p.with_suffix(".md").name for p in paths])  # no temp files
    board = validate_leaderboard(paths[0])
    assert list(board.policy) == ["ppo", "greedy", "random"]  # ranked by net_energy_median
    md = paths[0].with_suffix(".md").read_text()
    assert md.startswith(f"# Leaderboard: {ENV1}")
    assert all(word in md for word in ("ppo", "greedy", "random", "run-a"))
    assert md.count("\n|") == 2 + 3

    # a new run re-evaluates ppo on ENV1 and adds a policy: ppo replaced, greedy/random kept
    new = rows[(rows.env_id == ENV1) & (rows.policy == "ppo")].copy()
    new["run_id"], new["net_energy_median"] = "run-b", -1e6
    extra = new.copy()
    extra["policy"], extra["net_energy_median"] = "qlearn", 0.0
    update_leaderboard(tmp_path, pd.concat([new, extra]))
    board = validate_leaderboard(paths[0])
    assert board.policy.iloc[-1] == "ppo" and board.net_energy_median.is_monotonic_decreasing
    assert board.set_index("policy").loc["ppo", "run_id"] == "run-b"
    assert board.set_index("policy").loc["greedy", "run_id"] == "run-a"
    assert len(board) == 4 and "qlearn" in paths[0].with_suffix(".md").read_text()
    assert len(validate_leaderboard(paths[1])) == 3  # the other env untouched


def test_round_trip_keeps_values(tmp_path, rows):
    (path, _) = update_leaderboard(tmp_path, rows)
    board = validate_leaderboard(path).set_index("policy").sort_index()
    want = rows[rows.env_id == ENV1].set_index("policy").sort_index()
    pd.testing.assert_frame_equal(board, want, check_like=False)


def test_validate_rejects_missing_column(tmp_path, rows):
    (path, _) = update_leaderboard(tmp_path, rows)
    pd.read_csv(path).drop(columns="net_energy_q25").to_csv(path, index=False)
    with pytest.raises(LeaderboardSchemaError, match=r"octobench__forage-1arm-v0\.csv.*net_energy_q25"):
        validate_leaderboard(path)


@pytest.mark.parametrize("edit, column", [
    (lambda b: b.assign(extra=1), "extra"),
    (lambda b: b.assign(episodes="many"), "episodes"),
    (lambda b: b.assign(env_id=ENV2), "env_id"),
    (lambda b: b[list(reversed(b.columns))], "env_id"),
    (lambda b: pd.concat([b, b.iloc[:1]]), "policy"),
])
def test_validate_names_the_bad_column(tmp_path, rows, edit, column):
    (path, _) = update_leaderboard(tmp_path, rows)
    edit(pd.read_csv(path)).to_csv(path, index=False)
    with pytest.raises(LeaderboardSchemaError, match=column):
        validate_leaderboard(path)


def test_rebuild_reproduces_the_committed_boards_byte_for_byte(tmp_path):
    """``octobench leaderboard rebuild`` re-aggregates each committed board from the runs it
    cites: with the schema unchanged, every CSV and .md comes out as committed (after a new
    leaderboard column it rewrites them all in the new schema)."""
    from octobench import cli
    from octobench.bench.report.leaderboard import committed_leaderboards

    committed = sorted([*committed_leaderboards().glob("*.csv"),
                        *committed_leaderboards().glob("*.md")])
    for path in committed:
        (tmp_path / path.name).write_bytes(path.read_bytes())
    (tmp_path / committed[-1].name).write_text("stale\n")  # a .md: rewritten, not kept
    with pytest.raises(SystemExit, match="takes no RUN"):
        cli.main(["leaderboard", "rebuild", "leaderboard-v7", "--leaderboards", str(tmp_path)])
    cli.main(["leaderboard", "rebuild", "--leaderboards", str(tmp_path)])
    for path in committed:
        assert (tmp_path / path.name).read_bytes() == path.read_bytes(), path.name
