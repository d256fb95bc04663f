"""``octobench reflex losses`` (octobench.studies.food_loss): the ablations and their arithmetic."""

from __future__ import annotations

import numpy as np
import pytest

from octobench.bench.core.runner import eval_unit, evaluate_detailed
from octobench.studies import food_loss

SHORT = {"max_steps": 4}


@pytest.fixture(scope="module")
def table():
    return food_loss.food_losses("octobench/forage-4arm-obstacles-v0", ["greedy"], episodes=3,
                                 batch_size=3, progress=False, overrides=SHORT)


def test_losses_add_up_and_no_obstacles_is_the_dynamic_id(table):
    row = table.iloc[0]
    parts = row[["loss_blocked_crawls", "loss_hidden_food", "loss_contact", "loss_interaction"]]
    assert row["loss_total"] == pytest.approx(parts.sum(), abs=0.02)
    assert row["loss_total"] == pytest.approx(row["food_no_obstacles"] - row["food_obstacles"],
                                              abs=0.01)
    # without obstacles the obstacle id is the dynamic 4-arm id, episode for episode
    dynamic, _ = evaluate_detailed(eval_unit("greedy", "octobench/forage-4arm-dynamic-v0"),
                                   [0, 1, 2], 3, SHORT)
    assert row["food_no_obstacles"] == pytest.approx(
        np.mean([r["food_collected_pct"] for r in dynamic]), abs=0.005)


def test_a_plain_id_is_refused():
    with pytest.raises(ValueError, match="env_id = 'octobench/forage-4arm-v0' is invalid"):
        food_loss.food_losses("octobench/forage-4arm-v0", ["greedy"], episodes=1)


def test_v1_crawls_are_not_blocked_so_that_loss_is_zero():
    row = food_loss.food_losses("octobench/forage-4arm-obstacles-v1", ["greedy"], episodes=2,
                                batch_size=2, progress=False, overrides=SHORT).iloc[0]
    assert row["food_crawls_not_blocked"] == row["food_obstacles"]
    assert row["food_neither"] == row["food_food_not_hidden"]
    assert row["loss_blocked_crawls"] == 0.0


def test_cli_writes_the_table(monkeypatch, tmp_path, capsys):
    import functools

    import pandas as pd

    from octobench.cli import main

    monkeypatch.setattr(food_loss, "food_losses",
                        functools.partial(food_loss.food_losses, overrides=SHORT, progress=False))
    out = tmp_path / "losses.csv"
    main(["reflex", "losses", "--env", "octobench/forage-4arm-obstacles-v1", "--policies",
          "greedy", "--episodes", "1", "--out", str(out)])
    table = pd.read_csv(out)
    assert table["policy"].tolist() == ["greedy"] and table["commit"].str.len().iloc[0] >= 40
    assert "loss_contact" in capsys.readouterr().out
