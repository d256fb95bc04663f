"""Figures build from long-format frames with the expected panels."""

import numpy as np
import pandas as pd
import pytest
from matplotlib.figure import Figure

import octobench.envs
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


def _obstacle_records(env_ids):
    """Synthetic records of three ids relabelled as ``env_ids`` (the obstacle experiment's)."""
    ids = ("octobench/forage-1arm-v1", "octobench/forage-2arm-v1", "octobench/forage-4arm-v1")
    df = long_format(synthetic_records(episodes=6, env_ids=ids))
    names = dict(zip(ids, env_ids, strict=True))
    return df[df["env_id"].isin(names)].assign(env_id=lambda d: d["env_id"].map(names))


def test_obstacle_boxes_of_the_current_release_one_panel_with_each_condition():
    df = _obstacle_records(("octobench/forage-4arm-dynamic-v1", "octobench/forage-4arm-obstacles-v2",
                            "octobench/forage-4arm-obstacles-reflex-v2"))
    fig = obstacle_boxes(df)
    assert [ax.get_title() for ax in fig.axes] == ["v2: in the arms' way"]
    legend = [t.get_text() for t in fig.axes[0].get_legend().get_texts()]
    assert legend == ["no obstacles", "obstacles, no reflex", "obstacles + reflex"]
    boxes = [p for p in fig.axes[0].patches if type(p).__name__ == "PathPatch"]
    assert len(boxes) == df["policy"].nunique() * 3
    with pytest.raises(ValueError, match="at least two"):
        obstacle_boxes(df[df["env_id"] == "octobench/forage-4arm-dynamic-v1"])


def test_obstacle_boxes_one_panel_per_layout_and_the_free_condition_in_each(monkeypatch):
    free, a, b = "octobench/forage-4arm-dynamic-v1", "octobench/forage-4arm-obstacles-v2", \
        "octobench/forage-4arm-obstacles-reflex-v2"
    monkeypatch.setattr(octobench.envs, "figure_labels", lambda: {
        free: ("", "no obstacles"), a: ("layout A", "obstacles"), b: ("layout B", "obstacles")})
    df = _obstacle_records((free, a, b))
    fig = obstacle_boxes(df)
    assert [ax.get_title() for ax in fig.axes] == ["layout A", "layout B"]
    for ax in fig.axes:  # the free condition in each panel, one box per policy and condition
        assert [t.get_text() for t in ax.get_legend().get_texts()] == ["no obstacles", "obstacles"]
        boxes = [p for p in ax.patches if type(p).__name__ == "PathPatch"]
        assert len(boxes) == df["policy"].nunique() * 2
