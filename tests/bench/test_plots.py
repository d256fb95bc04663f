"""Figures build from long-format frames with the expected panels."""

import numpy as np
import pandas as pd
import pytest
from matplotlib.figure import Figure

from octobench.bench.core.metrics import long_format
from octobench.bench.report.plots import BOX_METRICS, box_plots, learning_curves, obstacle_boxes
from tests.bench import synthetic_records

ENV = "octobench/forage-1arm-v0"


def test_box_plots_one_panel_per_metric(tmp_path):
    df = long_format(synthetic_records(episodes=8))
    fig = box_plots(df, ENV)
    assert isinstance(fig, Figure) and len(fig.axes) == len(BOX_METRICS) == 4
    ticks = [t.get_text() for t in fig.axes[0].get_xticklabels()]
    assert ticks == ["greedy", "ppo", "random"]  # order of first appearance (long_format sorts)
    assert [ax.get_title() for ax in fig.axes] == [
        "net energy", "steps per food", "crawl steps per food", "% food collected"]
    fig.savefig(tmp_path / "box.png")
    assert len(box_plots(df, ENV, metrics=("net_energy",), order=["ppo", "random"]).axes) == 1
    fig = box_plots(df, ENV, order=["ppo", "random", "greedy"])
    assert [t.get_text() for t in fig.axes[0].get_xticklabels()] == ["ppo", "random", "greedy"]
    with pytest.raises(ValueError, match="no rows"):
        box_plots(df, "octobench/nope-v0")


def test_learning_curves_grid():
    rng = np.random.default_rng(0)
    rows = [
        {"policy": policy, "env_id": env_id, "train_seed": seed, "step": step, "metric": metric,
         "value": float(step * (1 + k) + rng.normal())}
        for env_id in (ENV, "octobench/forage-2arm-v0")
        for k, policy in enumerate(("ppo", "mappo"))
        for seed in range(3)
        for step in range(0, 40, 10)
        for metric in ("return", "net_energy")
    ]
    fig = learning_curves(pd.DataFrame(rows))
    assert isinstance(fig, Figure) and len(fig.axes) == 2 * 2
    assert fig.axes[0].get_legend() is not None and fig.axes[1].get_legend() is None
    assert len(fig.axes[0].collections) == 2  # one CI band per policy
    with pytest.raises(KeyError, match="train_seed"):
        learning_curves(pd.DataFrame(rows).drop(columns="train_seed"))


def test_obstacle_boxes_one_panel_per_layout_and_the_free_condition_in_each():
    ids = ("octobench/forage-1arm-v0", "octobench/forage-2arm-v0", "octobench/forage-4arm-v0")
    df = long_format(synthetic_records(episodes=6, env_ids=ids))
    env_ids = dict(zip(ids, ("octobench/forage-4arm-dynamic-v0",
                             "octobench/forage-4arm-obstacles-v0",
                             "octobench/forage-4arm-obstacles-reflex-v1"), strict=True))
    df = df[df["env_id"].isin(env_ids)].assign(env_id=lambda d: d["env_id"].map(env_ids))
    fig = obstacle_boxes(df)
    assert [ax.get_title() for ax in fig.axes] == ["v0: uniform, crawls blocked",
                                                   "v1: in the arms' way"]
    legends = [[t.get_text() for t in ax.get_legend().get_texts()] for ax in fig.axes]
    assert legends == [["no obstacles", "obstacles, no reflex"],
                       ["no obstacles", "obstacles + reflex"]]
    for ax in fig.axes:  # one box per policy and condition
        boxes = [p for p in ax.patches if type(p).__name__ == "PathPatch"]
        assert len(boxes) == df["policy"].nunique() * 2
    with pytest.raises(ValueError, match="at least two"):
        obstacle_boxes(df[df["env_id"] == "octobench/forage-4arm-dynamic-v0"])
