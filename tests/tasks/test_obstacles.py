"""Obstacles in the task layer (docs/model.md 6): placement, plane sections, occlusion, footprints, blocked
crawls, hidden food, the encounter counters and the config fields. Hand-computed cases use
rectangles for W and V (tests.tasks.Box); the sampler uses the shipped W."""

import dataclasses

import numpy as np
import pytest

from octobench.control import default_workspace
from octobench.envs.registry import OBSTACLES_V1
from octobench.tasks import (
    CIRCLE,
    CRAWL,
    EPISODE_STATS,
    NO_SECTION,
    REACH,
    RECTANGLE,
    ForagingConfig,
    ForagingTask,
    Obstacles,
    ReachResult,
    forage_2arm,
    forage_4arm,
    forage_4arm_obstacles,
    in_footprint,
    occluded,
    plane_sections,
    sample_food,
    sample_obstacles,
)
from octobench.tasks import obstacles as obstacle_module
from octobench.tasks.geometry import inside_polygon
from tests.tasks import Box

W = default_workspace()
S = forage_4arm().crawl_step
SPHERE, BOX = 0, 1
W_BOX = Box(0.0, 0.6, 0.0, 1.0)
V_BOX = Box(0.0, 1.2, 0.0, 2.0)
GRID_DIRECTIONS = np.array([[1.0, 0.0], [0.0, 1.0], [-1.0, 0.0]])  # +x, +z, -x


def batch(*rows):
    """Obstacles of one episode (leading B = 1) from rows (shape, centre, half size or radius)."""
    return Obstacles(np.array([[r[0] for r in rows]], dtype=np.int64),
                     np.array([[r[1] for r in rows]], dtype=np.float64),
                     np.array([[np.broadcast_to(r[2], 3) for r in rows]], dtype=np.float64))


def draw(config, seed):
    rng = np.random.default_rng(seed)
    food = sample_food(config, W, rng)
    return food, sample_obstacles(config, food, W, rng)


# ---- sampling --------------------------------------------------------------------------------
def test_sampling_is_deterministic_from_the_seed():
    config = forage_4arm_obstacles()
    _, a = draw(config, 3)
    _, b = draw(config, 3)
    _, c = draw(config, 4)
    assert a.shape.shape == (8,) and a.centre.shape == (8, 3) and a.half_size.shape == (8, 3)
    for x, y in zip(a, b, strict=True):
        np.testing.assert_array_equal(x, y)
    assert not np.array_equal(a.centre, c.centre)


@pytest.mark.parametrize("config", [forage_4arm_obstacles(),
                                    forage_2arm(physics="dynamic", n_obstacles=6, start=(2.0 * S, 0.0))],
                         ids=["4arm", "2arm_hexagon"])
def test_placement_keeps_the_clearances_over_many_seeds(config):
    clearance, (s_min, s_max) = config.obstacle_clearance, config.obstacle_size
    arm_top = config.arm.base_radius / config.arm.length
    assert arm_top == pytest.approx(0.06)
    shapes = []
    for seed in range(50):
        food, obs = draw(config, seed)
        shapes.append(obs.shape)
        sphere = obs.shape == SPHERE
        c, h = obs.centre, obs.half_size
        assert np.all((h >= s_min) & (h <= s_max))
        assert np.all(h[sphere] == h[sphere, :1]), "a sphere with unequal half sizes"
        # 3D gap to every food item, computed per shape
        rel = food[None, :, :] - c[:, None, :]
        gap = np.where(sphere[:, None], np.linalg.norm(rel, axis=-1) - h[:, None, 0],
                       np.linalg.norm(np.maximum(np.abs(rel) - h[:, None, :], 0.0), axis=-1))
        assert gap.min() >= clearance
        # footprint gap to the start
        rel = np.asarray(config.start) - c[:, (0, 2)]
        gap = np.where(sphere, np.linalg.norm(rel, axis=-1) - h[:, 0],
                       np.linalg.norm(np.maximum(np.abs(rel) - h[:, (0, 2)], 0.0), axis=-1))
        assert gap.min() >= clearance
        assert np.all(c[:, 1] - h[:, 1] >= arm_top + clearance - 1e-12), "too low"
        assert np.all(c[:, 1] <= W.extent[3])
        assert inside_polygon(c[:, (0, 2)], np.asarray(config.arena)).all()
    assert set(np.concatenate(shapes).tolist()) == {SPHERE, BOX}


def test_in_the_way_placement_guards_items_across_their_reach():
    """Layout "in_the_way" (the v1 ids): each sphere lies on a grid line through an item, at or
    beyond it seen from the base of that line, floats above the arm and keeps the clearances."""
    config = forage_4arm_obstacles(**OBSTACLES_V1)
    (s_min, s_max), clearance = config.obstacle_size, config.obstacle_clearance
    arm_top = config.arm.base_radius / config.arm.length
    guarded = 0
    for seed in range(30):
        food, obs = draw(config, seed)
        c, r = obs.centre, obs.half_size[:, 0]
        assert np.all(obs.shape == SPHERE) and np.all((r >= s_min) & (r <= s_max))
        assert np.all(c[:, 1] - r >= arm_top + clearance - 1e-12), "too low"
        gap = np.linalg.norm(food[None, :, :] - c[:, None, :], axis=-1) - r[:, None]
        assert gap.min() >= clearance
        # on the x line (same z) or the z line (same x) of some item, within BEYOND of it
        # horizontally plus what the lower elevation adds (at most the item's height)
        for k in range(len(c)):
            same_line = (np.abs(food[:, 2] - c[k, 2]) < 1e-9) | (np.abs(food[:, 0] - c[k, 0]) < 1e-9)
            horizontal = np.hypot(food[:, 0] - c[k, 0], food[:, 2] - c[k, 2])
            near = same_line & (horizontal <= obstacle_module.BEYOND + food[:, 1] + 1e-9)
            assert near.any(), (seed, k)
            guarded += 1
    assert guarded == 30 * config.n_obstacles
    _, again = draw(config, 29)
    np.testing.assert_array_equal(again.centre, obs.centre)


def test_v0_layout_is_unchanged_by_the_v1_fields():
    """The uniform layout draws the same obstacles whatever footprints_block_crawls says when
    the start is clear anyway (v0 history: same seeds, same obstacles)."""
    _, a = draw(forage_4arm_obstacles(), 5)
    _, b = draw(forage_4arm_obstacles(obstacle_layout="uniform"), 5)
    for x, y in zip(a, b, strict=True):
        np.testing.assert_array_equal(x, y)


@pytest.mark.parametrize(("shapes", "code"), [(("sphere",), SPHERE), (("box",), BOX)])
def test_obstacle_shapes_restrict_the_draw(shapes, code):
    _, obs = draw(forage_4arm_obstacles(obstacle_shapes=shapes), 0)
    assert np.all(obs.shape == code)


def test_food_is_the_same_with_and_without_obstacles():
    seeds = [0, 1, 2]
    plain = ForagingTask(forage_4arm(), 3, W, W)
    plain.reset(seeds=seeds)
    with_obstacles = ForagingTask(forage_4arm_obstacles(), 3, W, W)
    with_obstacles.reset(seeds=seeds)
    np.testing.assert_array_equal(plain.food, with_obstacles.food)
    _, expected = draw(forage_4arm_obstacles(), 1)       # row 1 draws the obstacles of seed 1
    for array, value in zip(with_obstacles.obstacles, expected, strict=True):
        np.testing.assert_array_equal(array[1], value)
    assert with_obstacles.sections().shape == (3, 4, 8, 5)
    assert plain.obstacles.centre.shape == (3, 0, 3) and plain.sections().shape == (3, 4, 0, 5)
    assert plain.reach_candidates(np.ones((3, 4), dtype=bool)).obstacles.shape == (12, 0, 5)


def test_obstacles_that_cannot_fit_raise_naming_the_field(monkeypatch):
    with pytest.raises(ValueError, match=r"ForagingConfig\.obstacle_size = \(1\.2, 1\.3\)"):
        draw(forage_4arm_obstacles(obstacle_size=(1.2, 1.3)), 0)   # W's top is 1.15 L0
    monkeypatch.setattr(obstacle_module, "MAX_DRAWS", 20)
    # every centre of the square [-0.7, 0.7]^2 is within 0.9 L0 of the start's footprint gap
    small = ((-0.7, -0.7), (0.7, -0.7), (0.7, 0.7), (-0.7, 0.7))
    with pytest.raises(ValueError, match=r"ForagingConfig\.n_obstacles = 8"):
        draw(forage_4arm_obstacles(arena=small, n_food=10, obstacle_clearance=0.9), 0)


# ---- sections, occlusion, footprints ---------------------------------------------------------
def test_sphere_sections():
    obs = batch((SPHERE, (1.0, 0.5, 0.3), 0.5))
    rows = plane_sections(obs, np.zeros((1, 2)), GRID_DIRECTIONS)
    assert rows.shape == (1, 3, 1, 5)
    r = np.sqrt(0.5**2 - 0.3**2)                        # cut 0.3 off-centre
    np.testing.assert_allclose(rows[0, 0, 0], [CIRCLE, 1.0, 0.5, r, 0.0])
    np.testing.assert_array_equal(rows[0, 1, 0], np.zeros(5))   # +z plane: 1 L0 beside it
    np.testing.assert_allclose(rows[0, 2, 0], [CIRCLE, -1.0, 0.5, r, 0.0])  # behind the -x base


def test_box_sections_on_grid_and_diagonal_planes():
    # footprint x in [0.7, 1.3], z in [0.5, 1.5]; height [0.3, 0.5]
    box = (BOX, (1.0, 0.4, 1.0), (0.3, 0.1, 0.5))
    obs = Obstacles(*(np.concatenate([a] * 3) for a in batch(box)))
    heads = np.array([[0.0, 1.0], [1.0, -0.5], [0.2, 0.0]])
    c = np.sqrt(0.5)
    directions = np.vstack([GRID_DIRECTIONS, [[c, c]]])
    rows = plane_sections(obs, heads, directions)[:, :, 0]          # (B, I, 5)
    expected = np.zeros((3, 4, 5))
    expected[0, 0] = [RECTANGLE, 0.7, 1.3, 0.3, 0.5]                 # +x at z = 1
    expected[0, 2] = [RECTANGLE, -1.3, -0.7, 0.3, 0.5]               # -x at z = 1: behind
    expected[1, 1] = [RECTANGLE, 1.0, 2.0, 0.3, 0.5]                 # +z at x = 1
    expected[2, 3] = [RECTANGLE, 0.5 / c, 1.1 / c, 0.3, 0.5]          # 45 deg from (0.2, 0)
    np.testing.assert_allclose(rows, expected, atol=1e-12)
    assert np.all(rows[..., 0][expected[..., 0] == 0] == NO_SECTION)


def sections(*rows):
    """(1, 1, K, 5) sections of one arm."""
    return np.array(rows, dtype=np.float64).reshape(1, 1, len(rows), 5)


def hidden(rows, items):
    items = np.asarray(items, dtype=np.float64)
    return occluded(rows, items[None, None, :, 0], items[None, None, :, 1])[0, 0].tolist()


def test_occlusion_by_a_circle():
    circle = sections([CIRCLE, 1.0, 0.5, 0.2, 0.0])
    # behind it | beside it (0.5 below) | in front of it (the line, not the segment, would cross)
    assert hidden(circle, [(2.0, 1.0), (2.0, 0.0), (0.5, 0.25)]) == [True, False, False]
    # the radius is the threshold: the segment to (2, 0) passes 0.19 or 0.21 from the centre
    assert hidden(sections([CIRCLE, 1.0, 0.19, 0.2, 0.0]), [(2.0, 0.0)]) == [True]
    assert hidden(sections([CIRCLE, 1.0, 0.21, 0.2, 0.0]), [(2.0, 0.0)]) == [False]


def test_occlusion_by_a_rectangle():
    rect = sections([RECTANGLE, 1.0, 1.5, 0.2, 0.4])
    # through it | below it | short of it | above it
    items = [(2.0, 0.6), (2.0, 0.2), (0.8, 0.24), (1.0, 1.0)]
    assert hidden(rect, items) == [True, False, False, False]
    # height 0: the segment is parallel to the height slab
    low = sections([RECTANGLE, 1.0, 1.5, -0.1, 0.1])
    assert hidden(low, [(2.0, 0.0), (0.9, 0.0), (2.0, 0.3)]) == [True, False, False]
    assert hidden(sections([RECTANGLE, 1.0, 1.5, 0.05, 0.2]), [(2.0, 0.0)]) == [False]


def test_no_section_rows_hide_nothing():
    # an all-zero row would otherwise be a rectangle touching the base
    rows = sections([NO_SECTION, 0, 0, 0, 0], [CIRCLE, 5.0, 5.0, 0.1, 0.0])
    assert hidden(rows, [(1.0, 0.0), (0.5, 0.5)]) == [False, False]


def test_footprints_are_disks_and_rectangles():
    sphere = batch((SPHERE, (0.0, 0.5, 0.0), 1.0))
    box = batch((BOX, (0.0, 0.5, 0.0), (1.0, 0.2, 1.0)))
    points = np.array([[[0.8, 0.8], [1.0, 0.0], [0.0, -1.01]]])     # (1, 3, 2)
    assert in_footprint(sphere, points).tolist() == [[False, True, False]]
    assert in_footprint(box, points).tolist() == [[True, True, False]]
    assert in_footprint(box, points[:, 0]).tolist() == [True]        # (B, 2) -> (B,)


# ---- the task --------------------------------------------------------------------------------
def obstacle_task(rows, food):
    """A 4-arm task (head at the origin) holding hand-placed food (T, 3) and obstacles."""
    config = forage_4arm(physics="dynamic", n_obstacles=len(rows), n_food=len(food))
    task = ForagingTask(config, 1, W_BOX, V_BOX)
    task.food[:] = np.asarray(food, dtype=np.float64)
    task.alive[:] = True
    for array, value in zip(task.obstacles, batch(*rows), strict=True):
        array[:] = value
    return task


def step(task, actions, result=None):
    actions = np.atleast_2d(actions)
    candidates = task.reach_candidates(actions == REACH)
    if result is None:
        result = ReachResult(np.zeros(candidates.valid.shape, dtype=bool), np.zeros(len(candidates.env)))
    return task.step(actions, candidates, result)


def test_crawl_into_a_footprint_is_cancelled():
    rows = [(BOX, (S + 0.05, 0.5, 0.0), (0.1, 0.2, 0.1)),          # covers (S, 0): the +x crawl
            (SPHERE, (-S, 0.5, 0.0), 0.1)]                          # covers (-S, 0): the -x crawl
    task = obstacle_task(rows, [(2 * S, 0.3, 2 * S)])
    assert task.wall_flags().tolist() == [[True, False, True, False]]
    assert task.observations()[0, :, task.layout.wall].tolist() == [1.0, 0.0, 1.0, 0.0]

    out = step(task, [CRAWL, REACH, REACH, REACH])
    assert out.blocked.tolist() == [True] and out.cancelled.tolist() == [True]
    assert out.phi.tolist() == [True]
    np.testing.assert_allclose(out.team_reward, [-1.0 - 1.0])      # crawl cost and Phi
    np.testing.assert_allclose(out.energy, [[1.0, 0.0, 0.0, 0.0]])
    np.testing.assert_array_equal(task.head, [[0.0, 0.0]])

    out = step(task, [CRAWL, CRAWL, REACH, REACH])                  # to (S, S): clear of both
    assert out.blocked.tolist() == [False] and out.cancelled.tolist() == [False]
    assert out.phi.tolist() == [False]
    np.testing.assert_allclose(task.head, [[S, S]])

    task.crawl_counts[:] = [[10, 0, 0, 0]]                          # head at (10 S, 0) = (2.81, 0)
    out = step(task, [CRAWL, REACH, REACH, REACH])                  # out of the arena, no obstacle
    assert out.cancelled.tolist() == [True] and out.blocked.tolist() == [False]


@pytest.mark.parametrize("compiled", [True, False])
def test_footprints_that_do_not_block_let_the_crawl_through(compiled):
    rows = [(BOX, (S + 0.05, 0.5, 0.0), (0.1, 0.2, 0.1))]             # covers (S, 0)
    config = forage_4arm(physics="dynamic", n_obstacles=1, n_food=1, footprints_block_crawls=False)
    task = ForagingTask(config, 1, W_BOX, V_BOX, compiled=compiled)
    task.food[:] = [(2 * S, 0.3, 2 * S)]
    task.alive[:] = True
    for array, value in zip(task.obstacles, batch(*rows), strict=True):
        array[:] = value
    assert task.wall_flags().tolist() == [[False, False, False, False]]
    assert task.observations()[0, :, task.layout.wall].tolist() == [0.0] * 4
    out = step(task, [CRAWL, REACH, REACH, REACH])
    assert out.blocked.tolist() == [False] and out.cancelled.tolist() == [False]
    np.testing.assert_allclose(task.head, [[S, 0.0]])                 # under the floating box


def test_an_occluded_item_is_not_observed_but_is_still_a_candidate():
    # arm 0 (+x): item 0 at (2S, 0.3) lies behind the sphere at (S, 0.2); item 1 at (S, 0.8) is clear
    food = [(2 * S, 0.3, 0.0), (S, 0.8, 0.0)]
    task = obstacle_task([(SPHERE, (S, 0.2, 0.0), 0.1)], food)
    plain = ForagingTask(forage_4arm(n_food=2), 1, W_BOX, V_BOX)
    plain.food[:], plain.alive[:] = food, True

    def seen(t):
        return t.observations()[0, 0, t.layout.food].reshape(-1, 2)

    np.testing.assert_allclose(seen(plain)[:2, 0], [np.hypot(2 * S, 0.3), np.hypot(S, 0.8)], rtol=1e-6)
    observed = seen(task)
    np.testing.assert_allclose(observed[0], [np.hypot(S, 0.8), np.arctan2(0.8, S) / np.pi], rtol=1e-6)
    np.testing.assert_array_equal(observed[1:], 0.0)

    assert task.reachable()[0, 0].tolist() == [True, True]
    candidates = task.reach_candidates(np.ones((1, 4), dtype=bool))
    assert candidates.food[0].tolist() == [0, 1] and candidates.valid[0].all()
    assert candidates.obstacles.shape == (4, 1, 5)
    np.testing.assert_allclose(candidates.obstacles[:, 0], [[CIRCLE, S, 0.2, 0.1, 0.0], [0] * 5,
                                                            [CIRCLE, -S, 0.2, 0.1, 0.0], [0] * 5])

    # obstacles_hide_food=False (the losses' ablation) observes what the plain task observes
    task.config = dataclasses.replace(task.config, obstacles_hide_food=False)
    np.testing.assert_array_equal(seen(task), seen(plain))


def test_encounters_accumulate_per_episode():
    assert EPISODE_STATS[5:7] == ("obstacle_encounters", "encounters_overcome")
    task = obstacle_task([(SPHERE, (S, 0.2, 0.0), 0.1)], [(2 * S, 0.3, 0.0)])
    candidates = task.reach_candidates(np.ones((1, 4), dtype=bool))
    none = np.zeros(candidates.valid.shape, dtype=bool)
    result = ReachResult(none, np.zeros(4), encounters=np.array([2, 0, 1, 0]),
                         overcome=np.array([1, 0, 0, 0]), diverged=np.array([0, 1, 0, 1], bool))
    task.step(np.zeros((1, 4), dtype=np.int64), candidates, result)
    step(task, [REACH] * 4)                                         # no counts given: adds 0
    assert task.episode["obstacle_encounters"].tolist() == [3.0]
    assert task.episode["encounters_overcome"].tolist() == [1.0]
    assert task.episode["diverged_reaches"].tolist() == [2.0]
    task.reset()
    assert task.episode["obstacle_encounters"].tolist() == [0.0]
    assert task.episode["diverged_reaches"].tolist() == [0.0]


# ---- config --------------------------------------------------------------------------------
def test_obstacle_scenario_and_defaults():
    config = forage_4arm_obstacles()
    assert (config.n_obstacles, config.physics, config.n_arms, config.n_food) == (8, "dynamic", 4, 40)
    assert config.obstacle_shapes == ("sphere", "box") and config.obstacle_size == (0.15, 0.3)
    assert config.obstacle_clearance == 0.1 and not config.reflex and config.reflex_increase == 0.5
    assert forage_4arm().n_obstacles == 0
    assert forage_4arm_obstacles(reflex=True, reflex_increase=1.0).reflex


@pytest.mark.parametrize(("overrides", "field", "value", "hint"), [
    ({"arena": None, "food_layout": "band"}, "n_obstacles", "8", "arena"),
    ({"n_obstacles": -1}, "n_obstacles", "-1", ">= 0"),
    ({"n_obstacles": 1.0}, "n_obstacles", "1.0", ">= 0"),
    ({"obstacle_shapes": ("sphere", "cube")}, "obstacle_shapes", "('sphere', 'cube')", "box"),
    ({"obstacle_shapes": ()}, "obstacle_shapes", "()", "non-empty"),
    ({"obstacle_shapes": "box"}, "obstacle_shapes", "'box'", "tuple"),
    ({"obstacle_size": (0.3, 0.1)}, "obstacle_size", "(0.3, 0.1)", "min <= max"),
    ({"obstacle_size": (0.0, 0.1)}, "obstacle_size", "(0.0, 0.1)", "0 < min"),
    ({"obstacle_size": (0.1,)}, "obstacle_size", "(0.1,)", "pair"),
    ({"obstacle_clearance": 0.0}, "obstacle_clearance", "0.0", "> 0"),
    ({"reflex": 1}, "reflex", "1", "True or False"),
    ({"reflex_increase": 1.5}, "reflex_increase", "1.5", "[0, 1]"),
    ({"reflex_increase": -0.1}, "reflex_increase", "-0.1", "[0, 1]"),
    ({"obstacle_layout": "grid"}, "obstacle_layout", "'grid'", "in_the_way"),
    ({"footprints_block_crawls": 0}, "footprints_block_crawls", "0", "True or False"),
])
def test_obstacle_config_validation(overrides, field, value, hint):
    with pytest.raises(ValueError) as info:
        forage_4arm_obstacles(**overrides)
    message = str(info.value)
    assert message.startswith(f"ForagingConfig.{field} = {value} is invalid"), message
    assert hint in message


def test_static_physics_takes_obstacles_but_not_the_reflex():
    assert forage_4arm_obstacles(physics="static").n_obstacles == 8
    with pytest.raises(ValueError, match=r"^ForagingConfig\.reflex = True is invalid.*dynamic"):
        forage_4arm_obstacles(physics="static", reflex=True)


def test_reflex_needs_dynamic_physics():
    with pytest.raises(ValueError, match=r"^ForagingConfig\.reflex = True is invalid.*dynamic"):
        ForagingConfig(reflex=True)
    assert ForagingConfig(reflex=True, physics="dynamic").reflex
