"""The worked examples of the declarations (docs/development.md): a new episode statistic with
its metric is 2 edits, a new benchmarked id is 2 edits; everything else derives from them."""

from __future__ import annotations

import numpy as np
import pettingzoo
import pytest
import torch
from pettingzoo.test import parallel_api_test

import octobench
from baselines.ppo_settings import PPOConfig, settings_for
from octobench.bench.core import metrics
from octobench.bench.core.runner import default_envs, evaluate_policy
from octobench.bench.report import leaderboard
from octobench.envs import REGISTRY, EnvSpec, RslRlVecEnv, figure_labels, register
from octobench.tasks import SCENARIOS, Stat, forage_4arm, scenario, stats

TWO_ARMS = "octobench/forage-2arm-v0"
#: Arm 0 (+x) crawls, arm 1 reaches: from the hexagon's corner, arm 0's crawls leave the arena
#: after its bottom edge (2 L0), and every crawl from there on is cancelled.
CRAWL_ARM_0 = np.array([1, 0])


class CrawlArm0:
    def act(self, observations: np.ndarray) -> np.ndarray:
        return np.tile(CRAWL_ARM_0, (len(observations), 1))


@pytest.fixture
def cancelled_crawls(monkeypatch):
    """The new statistic and its metric: 2 edits.

    1. ``octobench/tasks/stats.py``, one more :class:`Stat` at the end of ``STATS``: the steps
       whose crawl was cancelled, the sum of ``StepOutput.cancelled`` the env batch keeps.
    2. ``octobench/bench/core/metrics.py``, one more ``Metric`` in ``METRICS_DECLARED``, shown
       on the leaderboard after its other columns; a later records revision than the others,
       so optional (the committed runs lack it).

    Here the two tuples are patched instead of edited; the names a module derives from them
    when it is imported are derived again, as importing the edited modules would.
    """
    new_stat = Stat("cancelled_crawls", int, "decision steps whose crawl was cancelled",
                    keeper="batch", since=4, summed_from="cancelled")
    monkeypatch.setattr(stats, "STATS", (*stats.STATS, new_stat))                   # edit 1
    new_metric = metrics.Metric(
        "cancelled_crawls", "decision steps whose crawl was cancelled (count)", False,
        lambda e: e["cancelled_crawls"], {"leaderboard": 7}, since=4)
    declared = (*metrics.METRICS_DECLARED, new_metric)
    monkeypatch.setattr(metrics, "METRICS_DECLARED", declared)                       # edit 2
    optional = tuple(m for m in declared if m.optional and not m.derived)
    monkeypatch.setattr(metrics, "OPTIONAL_METRICS", optional)
    monkeypatch.setattr(metrics, "OPTIONAL_METRIC_NAMES", tuple(m.name for m in optional))
    return new_metric


def test_a_new_statistic_flows_to_the_infos_the_rsl_rl_log_the_record_and_the_boards(
        cancelled_crawls, monkeypatch, tmp_path):
    env = octobench.make(TWO_ARMS, max_cycles=20)
    _, infos = env.reset(seed=0)
    assert infos["arm_0"]["episode_cancelled_crawls"] == 0
    cancelled = 0
    while env.agents:
        _, _, _, _, infos = env.step(dict(zip(env.agents, CRAWL_ARM_0.tolist(), strict=True)))
        cancelled += infos["arm_0"]["cancelled"]
        assert infos["arm_1"]["episode_cancelled_crawls"] == cancelled
    assert cancelled > 0

    vec = RslRlVecEnv(TWO_ARMS, 1, seed=0, max_cycles=20)
    for _ in range(20):
        _, _, _, extras = vec.step(torch.from_numpy(CRAWL_ARM_0[None].astype(np.float32)))
    assert extras["log"]["Episode/cancelled_crawls"].tolist() == [float(cancelled)]

    records = evaluate_policy(CrawlArm0(), TWO_ARMS, episodes=2)
    assert all(r["cancelled_crawls"] > 0 for r in records)
    assert metrics.validate_record(records[0])["cancelled_crawls"] == records[0]["cancelled_crawls"]
    older = {k: v for k, v in records[0].items() if k != "cancelled_crawls"}
    assert "cancelled_crawls" not in metrics.validate_record(older)  # optional: older lack it

    assert metrics.shown_in("leaderboard")[-1] == "cancelled_crawls"
    new_columns = ["cancelled_crawls_median", "cancelled_crawls_q25", "cancelled_crawls_q75"]
    columns = leaderboard._metric_columns()
    assert columns[-3:] == new_columns
    # the board's schema, as importing the edited declaration derives it
    schema = (*leaderboard.LEADERBOARD_COLUMNS[:4], *columns, *leaderboard.LEADERBOARD_COLUMNS[-3:])
    monkeypatch.setattr(leaderboard, "IQR_METRICS", metrics.shown_in("leaderboard"))
    monkeypatch.setattr(leaderboard, "LEADERBOARD_COLUMNS", schema)
    monkeypatch.setattr(leaderboard, "FLOAT_COLUMNS", tuple(columns))
    rows = leaderboard.leaderboard_rows(metrics.long_format(records), {"run_id": "worked"},
                                        n_boot=10)
    assert rows.loc[0, "cancelled_crawls_median"] == np.median([r["cancelled_crawls"]
                                                                for r in records])
    board = leaderboard.write_leaderboards(tmp_path, rows)[0]
    assert leaderboard.validate_leaderboard(board).columns[-6:-3].tolist() == new_columns


THREE_ARMS = "octobench/forage-3arm-v0"


@pytest.fixture
def three_arms():
    """The new benchmarked id: 2 edits.

    1. ``octobench/tasks/scenarios.py``, its scenario: a config builder under ``@scenario``.
    2. ``octobench/envs/registry.py``, its ``EnvSpec`` in ``_register_defaults``: flagged
       ``benchmarked``, trained with the 4-arm PPO settings, a condition of the obstacle figure.

    Here both go through the same public calls from the test, and are taken back after it.
    """
    @scenario("3arm")                                                                  # edit 1
    def forage_3arm(**overrides: object):
        return forage_4arm(**{"arm_directions_deg": (0.0, 90.0, 180.0), **overrides})

    register(EnvSpec(THREE_ARMS, "3arm", benchmarked=True,                            # edit 2
                     tuned_like="octobench/forage-4arm-v0", figure_labels=("", "three arms"),
                     description="3 arms, static physics"))
    yield THREE_ARMS
    del SCENARIOS["3arm"], REGISTRY[THREE_ARMS], pettingzoo.parallel_registry[THREE_ARMS]


def test_a_new_id_is_makeable_benchmarked_labelled_and_tuned(three_arms):
    env = octobench.make(three_arms)
    assert env.possible_agents == ["arm_0", "arm_1", "arm_2"]
    parallel_api_test(octobench.make(three_arms, max_cycles=8), num_cycles=10)
    assert pettingzoo.make("parallel", three_arms).config == env.config

    assert default_envs()[-1] == three_arms
    assert all(REGISTRY[e].benchmarked for e in default_envs())
    assert "octobench/forage-4arm-dynamic-v0" not in default_envs()   # not flagged: opt-in
    assert figure_labels()[three_arms] == ("", "three arms")
    for policy in ("ppo-central", "ppo-decentral"):
        tuned = settings_for(policy, "octobench/forage-4arm-v0")
        assert settings_for(policy, three_arms) == tuned
        config = PPOConfig.for_env(policy, three_arms)
        assert all(getattr(config, name) == value for name, value in tuned.items())
