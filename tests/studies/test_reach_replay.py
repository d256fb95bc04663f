"""``octobench reflex replay`` (octobench.studies.reach_replay, octobench.validation.reflex_replay):
the protocol's obstacle placement, the final-shape classifier, determinism and the CLI."""

from __future__ import annotations

import functools
import json

import numpy as np
import pytest

import octobench.envs
from octobench.cli import main
from octobench.sim import CIRCLE, static_map
from octobench.studies import reach_replay
from octobench.validation import reflex_replay as rr


@pytest.fixture(scope="module")
def reacher():
    return octobench.envs.make_batch(reach_replay.PHYSICS_ENV, 1).reacher


def test_placement_follows_the_protocol():
    rng = np.random.default_rng(3)
    targets = np.stack([rng.uniform(0.2, 0.9, (500, 2)), rng.uniform(0.0, 0.8, (500, 2))], -1)
    last = rng.integers(0, 2, 500)
    sections, kept = rr.place_obstacles(targets, last, np.random.default_rng(0), (0.03, 0.04))
    assert sections.shape == (500, 1, 5)
    row = sections[:, 0]
    target = targets[np.arange(500), last]
    gap = np.hypot(row[:, 1], row[:, 2]) - np.hypot(*target.T)
    angle, elevation = np.arctan2(row[:, 2], row[:, 1]), np.arctan2(target[:, 1], target[:, 0])
    assert (row[:, 0] == CIRCLE).all() and (row[:, 4] == 0).all()     # a perpendicular cylinder
    assert gap.min() >= 0 and gap.max() <= rr.BEYOND and gap.max() > 0.9 * rr.BEYOND
    assert (angle >= -1e-12).all() and (angle <= elevation + 1e-12).all()
    assert row[:, 3].min() >= 0.03 and row[:, 3].max() <= 0.04
    again, _ = rr.place_obstacles(targets, last, np.random.default_rng(0), (0.03, 0.04))
    np.testing.assert_array_equal(sections, again)
    with pytest.raises(ValueError, match="radius_range"):
        rr.place_obstacles(targets, last, rng, (0.05, 0.01))


def test_cylinders_across_the_resting_arm_are_redrawn(reacher):
    """Low targets make the protocol's angle near 0: without ``rest_radius`` many circles overlap
    the straight resting arm; with it they are redrawn clear, the others keep their first draw,
    and only targets too low for any clear circle stay across it, flagged."""
    rng = np.random.default_rng(4)
    targets = np.stack([rng.uniform(0.3, 0.9, (300, 1)), rng.uniform(0.0, 0.4, (300, 1))], -1)
    last = np.zeros(300, dtype=np.int64)
    radius = reacher.params.node_radius / reacher.arm.length
    free, all_kept = rr.place_obstacles(targets, last, np.random.default_rng(0), (0.025, 0.05))
    clear, kept = rr.place_obstacles(targets, last, np.random.default_rng(0), (0.025, 0.05), radius)
    across = rr.on_resting_arm(free[:, 0], radius)
    assert all_kept.all() and 30 < across.sum() < 300
    assert (kept == ~rr.on_resting_arm(clear[:, 0], radius)).all()
    assert 0 < (~kept).sum() < across.sum()
    assert targets[~kept, 0, 1].max() < targets[kept, 0, 1].max()     # only low targets fail
    np.testing.assert_array_equal(clear[~across], free[~across])
    assert not np.array_equal(clear[across & kept], free[across & kept])


def test_greedy_sequence_is_reach_alls_order(reacher):
    rng = np.random.default_rng(1)
    targets = np.stack([rng.uniform(0.3, 0.8, (5, 3)), rng.uniform(0.1, 0.6, (5, 3))], -1)
    valid = np.array([[1, 1, 1], [1, 0, 0], [1, 1, 0], [0, 1, 1], [1, 0, 1]], bool)
    step, commanded = rr.greedy_sequence(reacher, targets, valid)
    assert ((step >= 0) == valid).all()
    last = step.argmax(axis=1)
    static = reacher.static(targets, valid, 0.05)
    np.testing.assert_array_equal(commanded[np.arange(5), last], static.activation)


def test_final_shape_classifier(reacher):
    """A circle on the static shape for the target is final-shape blocked; the reflex demo's
    circle (on the path only: the arm gets stuck on it, its rest shape passes beside) is not."""
    target = np.array([[[0.5, 0.5]]])
    _, commanded = rr.greedy_sequence(reacher, target, np.ones((1, 1), bool))
    length = reacher.arm.length
    shape = static_map(reacher.params, commanded[:, 0]).centreline[0] / length
    radius = reacher.params.node_radius / length
    middle = shape[:, shape.shape[1] // 2]
    on_shape = np.array([CIRCLE, middle[0] + 0.03, middle[1], 0.05, 0.0])
    path_only = np.array([CIRCLE, 0.8, 0.28, 0.1, 0.0])
    assert rr.shape_overlaps(shape, radius, on_shape)
    assert not rr.shape_overlaps(shape, radius, path_only)
    rest = np.stack([np.linspace(0, 1, shape.shape[1]), np.zeros(shape.shape[1])])
    assert rr.shape_overlaps(rest, radius, np.array([2, 0.4, 0.6, 0.03, 0.3]))  # rectangles
    assert not rr.shape_overlaps(rest, radius, np.array([2, 0.4, 0.6, 0.2, 0.3]))


@pytest.fixture(scope="module")
def small():
    return functools.partial(reach_replay.reflex_replay, episodes=1, out=None, max_reaches=6)


def test_small_replay_is_deterministic(small):
    first, second = small(), small()
    for result in (first, second):
        result.pop("wall_s"), result.pop("record_wall_s")
    assert json.dumps(first) == json.dumps(second)
    assert first["reaches"] == 6 and first["targets"] >= 6
    for key in ("capture_no_reflex", "capture_reflex", "recovered_fraction",
                "stuck_path_only_overcome"):
        assert set(first[key]) == {"value", "low", "high", "n"}
    assert first["radius_range"] == list(rr.RADIUS_RANGE)


def test_cli_json(monkeypatch, tmp_path, capsys):
    monkeypatch.setattr(reach_replay, "reflex_replay",
                        functools.partial(reach_replay.reflex_replay, max_reaches=4))
    main(["reflex", "replay", "--episodes", "1", "--radius", "0.03", "0.04", "--out",
          str(tmp_path), "--json"])
    result = json.loads(capsys.readouterr().out)
    assert result["reaches"] == 4 and result["radius_range"] == [0.03, 0.04]
    assert (tmp_path / "capture.png").is_file()
    assert json.loads((tmp_path / "summary.json").read_text()) == result
