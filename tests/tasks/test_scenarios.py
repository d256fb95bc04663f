"""Scenarios and the food sampler (docs/protocol.md 5.1-5.2), with the shipped workspace W; config
validation."""

import numpy as np
import pytest

from octobench.control import default_workspace
from octobench.tasks import ForagingConfig, forage_1arm, forage_2arm, forage_4arm, sample_food, scenarios
from octobench.tasks.geometry import inside_polygon
from octobench.tasks.scenarios import grid_points_in_arena
from tests.tasks import Box

W = default_workspace()
SEEDS = range(6)
ARENA_SCENARIOS = {"2arm": forage_2arm(), "4arm": forage_4arm()}
BAND_SCENARIOS = {"1arm": forage_1arm(), "1arm_+z": forage_1arm(arm_directions_deg=(90.0,)),
                  "1arm_-x_offset": forage_1arm(arm_directions_deg=(180.0,), start=(1.0, -2.0))}
ALL_SCENARIOS = {**ARENA_SCENARIOS, **BAND_SCENARIOS}


def _grid_indices(config, xz):
    """Integer grid coordinates of (K, 2) points relative to the start (asserting they are on it)."""
    rel = (np.asarray(xz) - np.asarray(config.start)) / config.crawl_step
    ij = np.rint(rel)
    np.testing.assert_allclose(rel, ij, atol=1e-9)
    return ij.astype(int)


def test_crawl_step():
    assert forage_1arm().crawl_step == pytest.approx(0.2806, abs=1e-4)


@pytest.mark.parametrize("name", ALL_SCENARIOS)
def test_sample_food_is_deterministic_from_the_seed(name):
    config = ALL_SCENARIOS[name]
    a = sample_food(config, W, np.random.default_rng(3))
    b = sample_food(config, W, np.random.default_rng(3))
    c = sample_food(config, W, np.random.default_rng(4))
    assert a.shape == (config.n_food, 3)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)


@pytest.mark.parametrize("name", ARENA_SCENARIOS)
def test_arena_layout(name):
    config = ARENA_SCENARIOS[name]
    for seed in SEEDS:
        food = sample_food(config, W, np.random.default_rng(seed))
        xz = food[:, (0, 2)]
        ij = _grid_indices(config, xz)
        assert len({tuple(p) for p in ij}) == config.n_food, "items share a grid point"
        assert not np.any(np.all(ij == 0, axis=1)), "an item at the start"
        assert inside_polygon(xz, np.asarray(config.arena)).all()


@pytest.mark.parametrize("name", ARENA_SCENARIOS)
def test_grid_points_in_arena_are_all_of_them(name):
    config = ARENA_SCENARIOS[name]
    points = grid_points_in_arena(config)
    ij = _grid_indices(config, points)
    # brute force over a window that holds the whole arena
    ii, jj = np.meshgrid(np.arange(-40, 41), np.arange(-40, 41), indexing="ij")
    grid = np.stack([ii.ravel(), jj.ravel()], axis=1)
    xz = np.asarray(config.start) + config.crawl_step * grid
    expected = grid[inside_polygon(xz, np.asarray(config.arena)) & np.any(grid != 0, axis=1)]
    assert {tuple(p) for p in ij} == {tuple(p) for p in expected}
    assert len(ij) == len(expected)


@pytest.mark.parametrize("name", ARENA_SCENARIOS)
def test_arena_with_every_grid_point_taken(name):
    config = ARENA_SCENARIOS[name]
    k = len(grid_points_in_arena(config))
    full = sample_food(ForagingConfig(**{**_fields(config), "n_food": k}), W, np.random.default_rng(0))
    assert len({tuple(p) for p in _grid_indices(config, full[:, (0, 2)])}) == k
    with pytest.raises(ValueError, match=f"n_food = {k + 1}"):
        sample_food(ForagingConfig(**{**_fields(config), "n_food": k + 1}), W, np.random.default_rng(0))


def test_n_food_larger_than_the_grid_raises_naming_n_food():
    with pytest.raises(ValueError, match=r"ForagingConfig\.n_food = 10000"):
        sample_food(forage_4arm(n_food=10_000), W, np.random.default_rng(0))


@pytest.mark.parametrize("name", BAND_SCENARIOS)
def test_band_layout(name):
    config = BAND_SCENARIOS[name]
    d = config.directions[0]
    for seed in SEEDS:
        food = sample_food(config, W, np.random.default_rng(seed))
        rel = food[:, (0, 2)] - np.asarray(config.start)
        forward = rel @ d
        lateral = rel[:, 1] * d[0] - rel[:, 0] * d[1]
        np.testing.assert_allclose(lateral, 0.0, atol=1e-12)     # on arm 0's line
        assert np.all(forward > 0) and np.all(forward <= config.band_length)   # ahead, in the band
        _grid_indices(config, food[:, (0, 2)])                   # on the grid
        assert not W.contains(np.stack([forward, food[:, 1]], axis=1)).any(), "reachable at start"


@pytest.mark.parametrize("name", ALL_SCENARIOS)
def test_heights_are_in_range_and_reachable_from_some_column(name):
    config = ALL_SCENARIOS[name]
    y_max = W.extent[3]
    columns = config.crawl_step * np.arange(1, 30)
    for seed in SEEDS:
        y = sample_food(config, W, np.random.default_rng(seed))[:, 1]
        assert np.all(y >= 0.0) and np.all(y <= y_max)
        points = np.stack(np.broadcast_arrays(columns[None, :], y[:, None]), axis=-1)
        assert W.contains(points).any(axis=1).all()




def test_band_too_short_for_an_unreachable_column_raises_naming_the_field(monkeypatch):
    monkeypatch.setattr(scenarios, "MAX_DRAWS", 50)
    # Column 1 (0.28 L0) is the only one of the band and lies in W at every height. (With the
    # shipped W, band_length 0.5 also raises, after the full MAX_DRAWS loop: about 18 s.)
    with pytest.raises(ValueError, match="band_length = 0.5"):
        sample_food(forage_1arm(band_length=0.5), Box(0.0, 0.6, 0.0, 1.0), np.random.default_rng(0))


def test_band_shorter_than_one_crawl_step_raises_naming_the_field():
    with pytest.raises(ValueError, match="band_length"):
        sample_food(forage_1arm(band_length=0.2), W, np.random.default_rng(0))


def _fields(config):
    return {name: getattr(config, name) for name in ForagingConfig.field_names()}


@pytest.mark.parametrize(("overrides", "field", "value"), [
    ({"n_food": 0}, "n_food", "0"),
    ({"n_food": 2.5}, "n_food", "2.5"),
    ({"n_food": True}, "n_food", "True"),
    ({"observed_food": -1}, "observed_food", "-1"),
    ({"max_steps": 0}, "max_steps", "0"),
    ({"arm_directions_deg": ()}, "arm_directions_deg", "()"),
    ({"arm_directions_deg": (0.0, 360.0)}, "arm_directions_deg", "(0.0, 360.0)"),
    ({"arm_directions_deg": (0.0, float("nan"))}, "arm_directions_deg", "(0.0, nan)"),
    ({"food_layout": "grid"}, "food_layout", "'grid'"),
    ({"physics": "fast"}, "physics", "'fast'"),
    ({"band_length": 0.0}, "band_length", "0.0"),
    ({"capture_radius": -0.1}, "capture_radius", "-0.1"),
    ({"dynamic_budget_s": float("inf")}, "dynamic_budget_s", "inf"),
    ({"gamma": -5.0}, "gamma", "-5.0"),
    ({"phi": float("nan")}, "phi", "nan"),
    ({"start": (0.0, float("inf"))}, "start", "(0.0, inf)"),
    ({"arena": ((0.0, 0.0), (1.0, 0.0))}, "arena", "((0.0, 0.0), (1.0, 0.0))"),
    ({"food_layout": "arena"}, "arena", "None"),
    ({"arm": "default"}, "arm", "'default'"),
])
def test_config_validation_names_the_field_and_the_value(overrides, field, value):
    with pytest.raises(ValueError) as info:
        ForagingConfig(**overrides)
    message = str(info.value)
    assert message.startswith(f"ForagingConfig.{field} = {value} is invalid"), message


def test_scenario_defaults():
    one, two, four = forage_1arm(), forage_2arm(), forage_4arm()
    assert (one.n_arms, one.n_food, one.observed_food, one.max_steps, one.arena) == (1, 20, 5, 180, None)
    assert (two.n_arms, two.n_food, two.observed_food, two.start) == (2, 20, 10, (0.0, 0.0))
    assert (four.n_arms, four.n_food, four.observed_food) == (4, 40, 5)
    assert one.gamma == 5.0 and one.phi == 1.0 and one.crawl_energy == 1.0
    assert one.band_length == 8.0 and one.capture_radius == 0.05
    assert two.observation_size == 2 * 10 + 1 + 2 + 2
