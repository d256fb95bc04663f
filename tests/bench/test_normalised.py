"""Oracle references (octobench/studies/oracle_build.py) and the normalised scores
(octobench/bench/report/normalised.py)."""

import numpy as np
import pandas as pd
import pytest

from octobench.bench.core.metrics import LONG_COLUMNS
from octobench.bench.core.results import EpisodeStore
from octobench.bench.report import normalised
from octobench.bench.report.leaderboard import committed_run
from octobench.bench.report.normalised import add_normalised, reference, reference_id, reference_path
from octobench.studies.oracle_build import oracle_episodes

TWO_ARMS = "octobench/forage-2arm-v0"


@pytest.mark.parametrize(("env_id", "uses"), [
    (TWO_ARMS, TWO_ARMS),
    ("octobench/forage-2arm-dynamic-v0", TWO_ARMS),
    ("octobench/forage-4arm-obstacles-reflex-v1", "octobench/forage-4arm-v0"),
    ("octobench/forage-4arm-obstacles-static-v1", "octobench/forage-4arm-v0"),
    ("octobench/forage-8arm-v0", "octobench/forage-8arm-v0"),
    ("octobench/forage-2arm-sparse-v0", "octobench/forage-2arm-sparse-v0"),
    # each release's ids use that release's tables (their NN-ES spends the oracle's reach energy)
    ("octobench/forage-2arm-v1", "octobench/forage-2arm-v1"),
    ("octobench/forage-4arm-dynamic-v1", "octobench/forage-4arm-v1"),
    ("octobench/forage-4arm-obstacles-reflex-v2", "octobench/forage-4arm-v1"),
    ("octobench/forage-4arm-obstacles-static-v2", "octobench/forage-4arm-v1"),
    ("octobench/forage-2arm-sparse-v1", "octobench/forage-2arm-sparse-v1"),
    ("octobench/forage-1arm-e2e-v0", "octobench/forage-1arm-v1"),
])
def test_each_id_uses_its_food_layouts_reference(env_id, uses):
    assert reference_id(env_id) == uses


def _long(env_id, rows):
    """Long-format records of policy "p" from (episode_seed, food_collected, net_energy)."""
    out = []
    for seed, food, net in rows:
        out += [{"env_id": env_id, "policy": "p", "train_seed": -1, "episode_seed": seed,
                 "metric": metric, "value": float(value)}
                for metric, value in (("food_collected", food), ("net_energy", net))]
    return pd.DataFrame(out, columns=list(LONG_COLUMNS))


def test_add_normalised_puts_the_oracle_at_100_and_1_and_random_at_0():
    table = reference(TWO_ARMS)
    bound = table.set_index("episode_seed")["food_bound"]
    low, high = table["random_net_energy"].mean(), table["oracle_net_energy"].mean()
    df = _long(TWO_ARMS, [(0, bound[0], high), (1, bound[1] // 2, low), (500, 3, 0.0)])
    out = add_normalised(df).set_index(["episode_seed", "metric"])["value"]
    assert out[(0, "food_vs_oracle_pct")] == pytest.approx(100.0)
    assert out[(1, "food_vs_oracle_pct")] == pytest.approx(100.0 * (bound[1] // 2) / bound[1])
    assert out[(0, "net_energy_normalised")] == pytest.approx(1.0)
    assert out[(1, "net_energy_normalised")] == pytest.approx(0.0)
    assert (500, "food_vs_oracle_pct") not in out.index  # a seed outside the reference
    assert len(add_normalised(add_normalised(df))) == len(add_normalised(df))  # idempotent


def test_an_id_without_a_reference_gets_no_normalised_rows(monkeypatch, tmp_path):
    monkeypatch.setattr(normalised, "reference_path", lambda env_id: tmp_path / "none.csv")
    df = _long(TWO_ARMS, [(0, 5, 1.0)])
    assert add_normalised(df).equals(df)


def test_the_shipped_reference_is_what_the_command_rebuilds():
    # the oracle columns episode by episode; the random baseline's draws depend on the batch
    # (100 episodes at once, as the benchmark runs it), so its column is compared with the
    # committed leaderboard run's random records of the same 100 episodes
    oracle = oracle_episodes(TWO_ARMS, [0, 1, 2])
    shipped = pd.read_csv(reference_path(TWO_ARMS))
    pd.testing.assert_frame_equal(oracle, shipped[oracle.columns].iloc[:3], check_dtype=False)
    run = EpisodeStore(committed_run(TWO_ARMS, "random")).frame()
    random = run[(run["env_id"] == TWO_ARMS) & (run["policy"] == "random")
                 & (run["metric"] == "net_energy")].sort_values("episode_seed")
    np.testing.assert_allclose(random["value"].to_numpy(), shipped["random_net_energy"].to_numpy())


@pytest.mark.parametrize("env_id", sorted({reference_id(f"octobench/forage-{arms}-{version}")
                                            for arms in ("1arm", "2arm", "4arm", "8arm", "2arm-sparse")
                                            for version in ("v0", "v1")}))
def test_the_executed_oracle_collects_its_bound_and_beats_random(env_id):
    table = reference(env_id)
    assert len(table) == 100 and table["exact"].all()
    assert (table["oracle_food"] <= table["food_bound"]).all()
    assert (table["food_bound"] <= table["coverable"]).all()
    assert table["oracle_net_energy"].mean() > table["random_net_energy"].mean()


def test_no_committed_episode_beats_the_food_bound(committed_runs):
    # the bound is an upper bound on every policy's food: the records of every committed
    # leaderboard's run, of every id with a reference (dynamic and obstacle ids included), stay
    # at or below 100%
    checked = 0
    for run in committed_runs:
        df = add_normalised(EpisodeStore(run).frame())
        values = df.loc[df["metric"] == "food_vs_oracle_pct", "value"]
        assert values.max() <= 100.0 + 1e-9
        checked += len(values)
    assert checked > 5000
    assert np.isfinite(values).all()
