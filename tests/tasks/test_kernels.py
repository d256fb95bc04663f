"""The compiled step (octobench.tasks.kernels) against the NumPy reference (octobench.tasks.reference),
byte for byte: two tasks with the same seeds, one ``compiled=False``, stepped side by side over
many random steps with random reach outcomes, obstacles, episode ends and partial resets."""

from __future__ import annotations

import numpy as np
import pytest

from octobench.control import default_workspace
from octobench.envs.registry import OBSTACLES_V1
from octobench.tasks import (
    REACH,
    ForagingTask,
    ReachResult,
    forage_1arm,
    forage_2arm,
    forage_4arm,
    forage_4arm_obstacles,
    pointwise,
)
from octobench.tasks.geometry import inside_polygon
from octobench.tasks.obstacles import Obstacles, in_footprint, occluded, plane_sections

W = default_workspace()
V = W.attention()
CONFIGS = {
    "1arm": forage_1arm(),
    "2arm": forage_2arm(),
    "4arm": forage_4arm(),
    "4arm-few-food": forage_4arm(n_food=6, max_steps=40),
    "3arm-offset": forage_4arm(arm_directions_deg=(0.0, 90.0, 180.0), start=(0.2806, 0.0),
                               observed_food=3),
    "4arm-obstacles": forage_4arm_obstacles(n_food=12, max_steps=60),
    "4arm-obstacles-v1": forage_4arm_obstacles(**OBSTACLES_V1, n_food=12, max_steps=60),
    "4arm-obstacles-seen": forage_4arm_obstacles(obstacles_hide_food=False, n_food=12, max_steps=60),
}


def assert_same(x, y, what: str) -> None:
    """Equal dtype, shape and bytes (so -0.0 and 0.0 differ, and NaN equals NaN)."""
    if isinstance(x, dict):
        assert x.keys() == y.keys(), what
        for key in x:
            assert_same(x[key], y[key], f"{what}[{key}]")
        return
    x, y = np.asarray(x), np.asarray(y)
    assert x.dtype == y.dtype and x.shape == y.shape, (what, x.dtype, y.dtype, x.shape, y.shape)
    assert x.tobytes() == y.tobytes(), (what, x, y)


def assert_states_same(a: ForagingTask, b: ForagingTask, when: str) -> None:
    for name in ("food", "alive", "crawl_counts", "steps", "prev_actions", "arm_returns"):
        assert_same(getattr(a, name), getattr(b, name), f"{when} {name}")
    assert_same(a.episode, b.episode, f"{when} episode")
    for x, y in zip(a.obstacles, b.obstacles, strict=True):
        assert_same(x, y, f"{when} obstacles")


def random_result(candidates, rng: np.random.Generator, contact: bool) -> ReachResult:
    """Each valid item captured with probability 0.7, energies at all scales, contact counts."""
    captured = candidates.valid & (rng.random(candidates.valid.shape) < 0.7)
    energy = rng.random(len(candidates.env)) * 10.0 ** rng.integers(-3, 2, len(candidates.env))
    if not contact:
        return ReachResult(captured, energy)
    return ReachResult(captured, energy, rng.integers(0, 3, len(candidates.env)),
                       rng.integers(0, 2, len(candidates.env)))


@pytest.mark.parametrize("name", list(CONFIGS))
def test_compiled_step_is_the_reference_byte_for_byte(name):
    config, b = CONFIGS[name], 6
    compiled = ForagingTask(config, b, W, V)
    ref = ForagingTask(config, b, W, V, compiled=False)
    assert compiled.grids is not None and ref.grids is None
    seeds = list(range(100, 100 + b))
    compiled.reset(seeds=seeds)
    ref.reset(seeds=seeds)
    rng = np.random.default_rng(7)
    ended = 0
    for step in range(250):
        when = f"{name} step {step}"
        assert_same(compiled.observations(), ref.observations(), f"{when} observations")
        assert_same(compiled.state(), ref.state(), f"{when} state")
        crawl = rng.random((b, config.n_arms)) < 0.4
        actions = np.where(crawl, 1, 0).astype(np.int64)
        within = step % 7 != 3  # the end-to-end env's candidates too
        cand = compiled.reach_candidates(actions == REACH, within_workspace=within)
        cand_ref = ref.reach_candidates(actions == REACH, within_workspace=within)
        for field, x, y in zip(cand._fields, cand, cand_ref, strict=True):
            assert_same(x, y, f"{when} candidates.{field}")
        result = random_result(cand, rng, contact=config.n_obstacles > 0)
        out, out_ref = compiled.step(actions, cand, result), ref.step(actions, cand_ref, result)
        for field, x, y in zip(out._fields, out, out_ref, strict=True):
            if x is not None or y is not None:
                assert_same(x, y, f"{when} out.{field}")
        assert_states_same(compiled, ref, when)
        done = np.flatnonzero(out.terminated | out.truncated)
        ended += done.size
        if done.size:  # new seeds for some rows, the rows' own generators for the others
            new = [int(s) if rng.random() < 0.5 else None for s in rng.integers(0, 1000, done.size)]
            compiled.reset(done, new)
            ref.reset(done, new)
        if step % 50 == 49:  # a partial reset of running rows
            rows = rng.choice(b, 2, replace=False)
            compiled.reset(rows)
            ref.reset(rows)
        assert_states_same(compiled, ref, f"{when} after resets")
    assert ended > 0


def test_state_written_between_steps_is_read_by_the_kernels():
    config = forage_4arm()
    compiled, ref = ForagingTask(config, 2, W, V), ForagingTask(config, 2, W, V, compiled=False)
    for task in (compiled, ref):
        task.reset(seeds=[1, 2])
        task.crawl_counts[:] = [[3, 0, 0, 1], [0, 10, 0, 0]]  # the second at the arena's edge
        task.alive[0, ::3] = False
        task.food[1, 0] = (0.2806 * 10, 0.3, 0.2806 * 10)
    assert_same(compiled.observations(), ref.observations(), "observations")
    actions = np.array([[1, 1, 0, 0], [0, 1, 0, 0]])
    cand, cand_ref = compiled.reach_candidates(actions == REACH), ref.reach_candidates(actions == REACH)
    result = ReachResult(cand.valid.copy(), np.ones(len(cand.env)))
    out, out_ref = compiled.step(actions, cand, result), ref.step(actions, cand_ref, result)
    assert out.cancelled.tolist() == [False, True]
    for field, x, y in zip(out._fields, out, out_ref, strict=True):
        assert_same(x, y, field)


def test_max_steps_replaced_in_the_config_is_used():
    import dataclasses

    task = ForagingTask(forage_4arm(), 1, W, V)
    task.config = dataclasses.replace(task.config, max_steps=2)
    actions = np.zeros((1, 4), np.int64)
    for expected in (False, True):
        cand = task.reach_candidates(actions == REACH)
        out = task.step(actions, cand, ReachResult(cand.valid & False, np.zeros(len(cand.env))))
        assert out.truncated.tolist() == [expected]


# ---- the per-point functions against their NumPy forms, edge cases included -------------------
def test_inside_polygon_matches_numpy_on_and_near_the_boundary():
    rng = np.random.default_rng(0)
    hexagon = np.array(forage_2arm().arena, dtype=np.float64)
    edges = hexagon + rng.random((6, 1)) * (np.roll(hexagon, -1, axis=0) - hexagon)
    points = np.concatenate([rng.uniform(-1, 7, (2000, 2)), hexagon, edges,
                             edges + 1e-9 * rng.normal(size=edges.shape),
                             np.round(rng.uniform(-1, 7, (500, 2)) / 0.2806) * 0.2806])
    expected = inside_polygon(points, hexagon)
    got = np.array([pointwise.inside_polygon(hexagon, x, z) for x, z in points])
    np.testing.assert_array_equal(got, expected)
    assert pointwise.inside_polygon(np.zeros((0, 2)), 1e300, -1e300)


def random_obstacles(rng: np.random.Generator, k: int) -> Obstacles:
    shape = rng.integers(0, 2, (1, k))
    centre = rng.uniform(-1.5, 1.5, (1, k, 3))
    half = rng.uniform(0.1, 0.4, (1, k, 3))
    half[shape == 0] = half[shape == 0][:, :1]
    return Obstacles(shape, centre, half)


def test_footprints_sections_and_occlusion_match_numpy():
    rng = np.random.default_rng(1)
    directions = forage_4arm().directions
    for _ in range(20):
        obs = random_obstacles(rng, 6)
        points = np.concatenate([rng.uniform(-2, 2, (300, 2)),
                                 obs.centre[0][:, (0, 2)] + obs.half_size[0][:, (0, 2)]])
        expected = in_footprint(obs, points[None])[0]
        got = [pointwise.in_footprint(obs.shape[0], obs.centre[0], obs.half_size[0], x, z)
               for x, z in points]
        np.testing.assert_array_equal(got, expected)
        head = np.round(rng.uniform(-1, 1, (1, 2)) / 0.2806) * 0.2806
        sections = plane_sections(obs, head, directions)           # (1, I, K, 5)
        row = np.empty(5)
        for i, (d0, d1) in enumerate(directions):
            for k in range(6):
                pointwise.plane_section(obs.shape[0, k], obs.centre[0, k], obs.half_size[0, k],
                                        head[0, 0], head[0, 1], d0, d1, row)
                assert_same(row, sections[0, i, k], f"section {i} {k}")
        forward, height = rng.uniform(-0.5, 2.0, (2, 1, 4, 200))
        expected = occluded(sections, forward, height)
        got = np.array([[pointwise.occluded(sections[0, i], f, h)
                         for f, h in zip(forward[0, i], height[0, i], strict=True)]
                        for i in range(4)])
        np.testing.assert_array_equal(got, expected[0])


def test_grid_cells_match_the_workspace():
    rng = np.random.default_rng(2)
    points = np.concatenate([rng.uniform(-0.5, 1.5, (3000, 2)),
                             np.round(rng.uniform(-0.5, 1.5, (500, 2)) / W.cell) * W.cell,
                             [[np.nan, 0.5], [0.5, np.inf], [1e300, 0.1], [-1e300, 0.1]]])
    for region in (W, V):
        got = [pointwise.in_grid(region.grid, region.origin_index, region.cell, f, h)
               for f, h in points]
        np.testing.assert_array_equal(got, region.contains(points))


@pytest.mark.parametrize("n", [1, 3, 7, 8, 9, 16, 17, 130, 300])
def test_pairwise_sum_is_numpys(n):
    rng = np.random.default_rng(n)
    for _ in range(50):
        x = rng.normal(size=n) * 10.0 ** rng.integers(-8, 8, n)
        assert pointwise.pairwise_sum(x) == x.sum()
    assert np.signbit(pointwise.pairwise_sum(np.full(n, -0.0))) == np.signbit(np.full(n, -0.0).sum())


@pytest.mark.parametrize("clone", ["deepcopy", "pickle"])
def test_copies_of_a_task_continue_like_it(clone):
    import copy
    import pickle

    task = ForagingTask(forage_4arm(max_steps=30), 3, W, V)
    task.reset(seeds=[4, 5, 6])
    twin = copy.deepcopy(task) if clone == "deepcopy" else pickle.loads(pickle.dumps(task))
    rng = np.random.default_rng(0)
    for step in range(70):
        actions = (rng.random((3, 4)) < 0.4).astype(np.int64)
        outs = []
        for t in (task, twin):
            cand = t.reach_candidates(actions == REACH)
            outs.append(t.step(actions, cand, ReachResult(cand.valid.copy(), np.ones(len(cand.env)))))
            done = np.flatnonzero(outs[-1].terminated | outs[-1].truncated)
            t.reset(done)
        for field, x, y in zip(outs[0]._fields, *outs, strict=True):
            if x is not None:
                assert_same(x, y, f"step {step} {field}")
        assert_states_same(task, twin, f"step {step}")
        assert task.steps.max() <= 30
