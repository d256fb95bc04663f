"""The oracle plans (octobench/tasks/oracle.py) on hand-built episodes, and the exact DP against a
brute force over every monotone head path."""

import itertools

import numpy as np
import pytest

from octobench.tasks import forage_2arm, forage_4arm
from octobench.tasks.oracle import coverage, lattice, plan, relaxed_food
from tests.tasks import Box

STEP = forage_2arm().crawl_step
#: W of one grid step ahead only: an item at grid (i, j) is covered from (i - 1, j) by the +x arm
#: and from (i, j - 1) by the +z arm.
ONE_AHEAD = Box(0.5 * STEP, 1.5 * STEP, 0.0, 1.0)


def square(n):
    """The arena [0, n] x [0, n] grid steps."""
    side = n * STEP
    return ((0.0, 0.0), (side, 0.0), (side, side), (0.0, side))


def items(*grid_points, height=0.2):
    return np.array([[i * STEP, height, j * STEP] for i, j in grid_points])


def two_arms(n=4, **overrides):
    return forage_2arm(arena=square(n), n_food=1, **overrides)


def test_dp_goes_where_the_most_items_are():
    # (2, 0) and (3, 0) need the head along row 0; (0, 2) needs it up column 0: a monotone path
    # gets one side only, the row's two items
    food = items((2, 0), (3, 0), (0, 2))
    p = plan(two_arms(), food, ONE_AHEAD)
    assert (p.food, p.coverable, p.exact, p.method) == (2, 3, True, "dp")
    grid = lattice(two_arms(), food)
    assert relaxed_food(two_arms(), grid, coverage(two_arms(), food, ONE_AHEAD, grid.heads),
                        p.actions) == (2, len(p.actions))


def test_dp_counts_an_item_covered_from_several_nodes_once():
    # W covers 1 and 2 steps ahead. (2, 0) from (0, 0) or (1, 0) by the +x arm; (0, 4) from
    # (0, 2) or (0, 3) by the +z arm; (1, 3) from (0, 3) by +x or from (1, 1), (1, 2) by +z. Up
    # column 0 to (0, 3) covers all three, (0, 4) twice
    wide = Box(0.5 * STEP, 2.5 * STEP, 0.0, 1.0)
    food = items((2, 0), (1, 3), (0, 4))
    p = plan(two_arms(), food, wide)
    assert p.food == 3 == brute_force(two_arms(), food, wide)
    assert int((p.actions == 1).sum()) == 3  # the fewest crawls: three up column 0


def brute_force(config, food, workspace):
    """Most items over every monotone path from the start (moves (1,0), (0,1), (1,1))."""
    grid = lattice(config, food)
    cover = coverage(config, food, workspace, grid.heads)
    where = grid.index()
    best = 0
    stack = [(0, np.zeros(len(food), dtype=bool))]
    while stack:
        node, got = stack.pop()
        got = got | cover[node].any(axis=0)
        best = max(best, int(got.sum()))
        i, j = grid.nodes[node]
        for di, dj in ((1, 0), (0, 1), (1, 1)):
            nxt = where.get((int(i + di), int(j + dj)))
            if nxt is not None:
                stack.append((nxt, got))
    return best


@pytest.mark.parametrize("seed", range(12))
def test_dp_equals_the_brute_force_on_random_episodes(seed):
    rng = np.random.default_rng(seed)
    config = two_arms(n=5)
    lo = rng.uniform(0.4, 1.2)
    workspace = Box(lo * STEP, (lo + rng.uniform(0.5, 3.0)) * STEP, 0.0, rng.uniform(0.3, 1.0))
    points = rng.choice(36, size=8, replace=False)
    food = np.array([[(k // 6) * STEP, rng.uniform(0.0, 1.0), (k % 6) * STEP] for k in points])
    p = plan(config, food, workspace)
    assert p.exact and p.food == brute_force(config, food, workspace)
    grid = lattice(config, food)
    assert relaxed_food(config, grid, coverage(config, food, workspace, grid.heads),
                        p.actions)[0] == p.food


def test_net_energy_plan_leaves_an_item_that_costs_more_crawls_than_it_is_worth():
    # one item next to the start, one 5 crawls further along the row: gamma = 5 pays for 5 crawls
    # exactly, so with E_c = 1.5 the net-energy plan stops after the first; the food plan does not
    config = two_arms(n=8, crawl_energy=1.5)
    food = items((1, 0), (7, 0))
    assert plan(config, food, ONE_AHEAD).food == 2
    energy = plan(config, food, ONE_AHEAD, "net_energy")
    assert energy.food == 1 and not energy.exact
    assert int((energy.actions == 1).sum()) == 0
    with pytest.raises(ValueError, match="objective = 'energy' is invalid"):
        plan(config, food, ONE_AHEAD, "energy")


def test_tour_collects_every_coverable_item_of_four_arms_and_marks_a_short_horizon():
    config = forage_4arm(arena=((-4 * STEP, -4 * STEP), (4 * STEP, -4 * STEP), (4 * STEP, 4 * STEP),
                                (-4 * STEP, 4 * STEP)), n_food=1)
    food = items((3, 0), (-3, 2), (0, -4), (2, 2))
    p = plan(config, food, ONE_AHEAD)
    assert (p.method, p.food, p.coverable, p.exact) == ("tour", 4, 4, True)
    grid = lattice(config, food)
    assert relaxed_food(config, grid, coverage(config, food, ONE_AHEAD, grid.heads),
                        p.actions)[0] == 4
    short = plan(config.__class__(**{**{f: getattr(config, f) for f in config.field_names()},
                                     "max_steps": 3}), food, ONE_AHEAD)
    assert short.food < 4 and not short.exact and len(short.actions) <= 3


def test_a_move_and_a_reach_share_a_step_when_their_arms_differ():
    # (2, 0) is covered by the +x arm from (1, 0), (1, 2) by the +z arm from (1, 1)
    food = items((2, 0), (1, 2))
    p = plan(two_arms(), food, ONE_AHEAD)
    assert p.food == 2
    # at (1, 0) the +x arm reaches (2, 0) while the +z arm crawls to (1, 1), where +z reaches
    # (1, 2): the head's two moves and two reaches take 3 steps
    assert len(p.actions) == 3


def test_lattice_of_the_band_and_the_arena():
    from octobench.tasks import forage_1arm

    config = forage_1arm()
    food = items((3, 0), (5, 0))
    grid = lattice(config, food)
    assert grid.nodes[:, 1].max() == 0 and grid.nodes[:, 0].max() == 6
    assert list(map(tuple, lattice(two_arms(n=2), food).nodes)) == [
        (0, 0), (0, 1), (1, 0), (0, 2), (1, 1), (2, 0), (1, 2), (2, 1), (2, 2)]


def test_8arm_moves_only_along_the_grid_axes():
    from octobench.tasks import forage_8arm

    grid = lattice(forage_8arm(), items((1, 0)))
    displacements = {m for m, _ in grid.moves}
    assert displacements == {(a, b) for a, b in itertools.product((-1, 0, 1), repeat=2)} - {(0, 0)}
    assert all(not mask[1::2].any() for _, mask in grid.moves)  # the diagonal arms never crawl
