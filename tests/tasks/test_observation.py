"""Per-arm observations (docs/protocol.md 5.5) for hand-placed food, with rectangles for W and V."""

import numpy as np

from octobench.tasks import (
    CRAWL,
    REACH,
    ForagingTask,
    ObservationLayout,
    ReachResult,
    forage_1arm,
    forage_2arm,
)
from tests.tasks import Box

S = forage_1arm().crawl_step




W = Box(0.0, 0.6, 0.0, 1.0)
V = Box(0.0, 1.2, 0.0, 2.0)

# head at the start (0, 0); arm 0 along +x, arm 1 along +z
FOOD = np.array([
    (3 * S, 0.4, 0.0),       # 0: arm 0, forward 3S, in V
    (S, 0.2, 0.0),           # 1: arm 0, forward S (the closest)
    (5 * S, 0.1, 0.0),       # 2: arm 0's line, beyond V (1.40 > 1.2)
    (-1.2 * S, 0.1, 0.0),    # 3: behind arm 0's base, in no plane
    (0.0, 0.3, 2 * S),       # 4: arm 1, forward 2S
    (2 * S, 0.9, 0.0),       # 5: arm 0, forward 2S, farther than item 0 (1.06 > 0.93)
])


def pair(forward, height):
    return [np.hypot(forward, height), np.arctan2(height, forward) / np.pi]


def make_task(food=FOOD, observed_food=2, num_envs=1):
    task = ForagingTask(forage_2arm(n_food=len(food), observed_food=observed_food), num_envs, W, V)
    task.food[:] = food
    task.alive[:] = True
    return task


def step(task, actions):
    actions = np.atleast_2d(actions)
    candidates = task.reach_candidates(actions == REACH)
    none = np.zeros(candidates.valid.shape, dtype=bool)
    return task.step(actions, candidates, ReachResult(none, np.zeros(len(candidates.env))))


def test_closest_observable_items_sorted_with_zero_padding():
    task = make_task()
    lay = task.layout
    obs = task.observations()
    assert obs.shape == (1, 2, lay.size) and obs.dtype == np.float32
    assert lay.size == task.config.observation_size == 2 * 2 + 1 + 2 + 2
    # arm 0 sees items 1, 0, 5 in that order and keeps F = 2; 2 (beyond V), 3 (behind), 4 (other
    # plane) are not observed
    np.testing.assert_allclose(obs[0, 0, lay.food], pair(S, 0.2) + pair(3 * S, 0.4), rtol=1e-6)
    # arm 1 sees item 4 only, then a zero pair
    np.testing.assert_allclose(obs[0, 1, lay.food], pair(2 * S, 0.3) + [0.0, 0.0], rtol=1e-6)


def test_more_slots_than_items_in_view():
    task = make_task(observed_food=5)
    lay = task.layout
    obs = task.observations()[0]
    # sorted by distance: item 1 (0.34), item 0 (0.93), item 5 (1.06)
    expected0 = pair(S, 0.2) + pair(3 * S, 0.4) + pair(2 * S, 0.9) + [0.0] * 4
    np.testing.assert_allclose(obs[0, lay.food], expected0, rtol=1e-6)
    np.testing.assert_allclose(obs[1, lay.food], pair(2 * S, 0.3) + [0.0] * 8, rtol=1e-6)


def test_collected_items_leave_the_view():
    task = make_task()
    task.alive[0, 1] = False
    obs = task.observations()[0]
    np.testing.assert_allclose(obs[0, task.layout.food], pair(3 * S, 0.4) + pair(2 * S, 0.9), rtol=1e-6)


def test_item_behind_the_base_or_at_the_head_is_not_observed():
    food = np.array([(-S, 0.2, 0.0), (0.0, 0.5, 0.0), (0.0, 0.5, -S)])  # behind +x, at the head, behind +z
    task = make_task(food=food, observed_food=3)
    obs = task.observations()[0]
    assert not obs[:, task.layout.food].any()
    _, _, in_plane = task.arm_coordinates()
    assert not in_plane.any()


def test_food_positions_inverts_the_encoding():
    task = make_task(observed_food=3)
    xy, mask = task.layout.food_positions(task.observations())
    assert xy.shape == (1, 2, 3, 2) and mask.tolist() == [[[True, True, True], [True, False, False]]]
    np.testing.assert_allclose(xy[0, 0], [[S, 0.2], [3 * S, 0.4], [2 * S, 0.9]], atol=1e-6)
    np.testing.assert_allclose(xy[0, 1, 0], [2 * S, 0.3], atol=1e-6)
    np.testing.assert_array_equal(xy[0, 1, 1:], 0.0)
    lay = ObservationLayout(observed_food=1, n_arms=3)
    obs = np.zeros(lay.size)
    obs[lay.food] = [2.0, 0.25]
    xy, mask = lay.food_positions(obs)
    np.testing.assert_allclose(xy, [[np.sqrt(2.0), np.sqrt(2.0)]])
    assert mask.tolist() == [True]


def test_layout_slices():
    lay = ObservationLayout(observed_food=5, n_arms=4)
    assert lay.food == slice(0, 10) and lay.wall == 10
    assert lay.previous_actions == slice(11, 15) and lay.nearest == slice(15, 17) and lay.size == 17


def test_wall_flag_and_previous_actions():
    task = make_task()
    lay = task.layout
    obs = task.observations()[0]
    assert obs[:, lay.wall].tolist() == [0.0, 0.0]
    assert not obs[:, lay.previous_actions].any()
    for _ in range(7):                         # +x along the hexagon's bottom edge to 7 S = 1.96
        step(task, [CRAWL, REACH])
    np.testing.assert_allclose(task.head, [[7 * S, 0.0]])
    obs = task.observations()[0]
    # the next +x crawl (2.24, 0) leaves the hexagon, the +z crawl (1.96, 0.28) does not
    assert obs[:, lay.wall].tolist() == [1.0, 0.0]
    assert obs[0, lay.previous_actions].tolist() == [1.0, 0.0]
    assert obs[1, lay.previous_actions].tolist() == [1.0, 0.0]
    step(task, [REACH, CRAWL])
    assert task.observations()[0][:, lay.previous_actions].tolist() == [[0.0, 1.0], [0.0, 1.0]]


def test_nearest_item_in_each_arm_frame():
    task = make_task()
    lay = task.layout
    obs = task.observations()[0]
    # nearest horizontally: item 1 at (S, 0): +x frame (S, 0), +z frame (0, -S)
    np.testing.assert_allclose(obs[0, lay.nearest], [S, 0.0], atol=1e-7)
    np.testing.assert_allclose(obs[1, lay.nearest], [0.0, -S], atol=1e-7)
    task.alive[0, 1] = False
    obs = task.observations()[0]
    # then item 3 at (-1.2 S, 0), behind arm 0 and observable by no arm
    np.testing.assert_allclose(obs[0, lay.nearest], [-1.2 * S, 0.0], atol=1e-7)
    np.testing.assert_allclose(obs[1, lay.nearest], [0.0, 1.2 * S], atol=1e-7)
    task.alive[:] = False
    obs = task.observations()[0]
    assert not obs[:, lay.food].any() and not obs[:, lay.nearest].any()


def test_nearest_follows_the_head():
    task = make_task()
    step(task, [REACH, CRAWL])                 # head to (0, S): item 4 at (0, 2S) is S away
    obs = task.observations()[0]
    np.testing.assert_allclose(obs[0, task.layout.nearest], [0.0, S], atol=1e-7)
    np.testing.assert_allclose(obs[1, task.layout.nearest], [S, 0.0], atol=1e-7)
    # arm 1 sees item 4 at forward S now; arm 0's line z = S holds nothing
    np.testing.assert_allclose(obs[1, task.layout.food], pair(S, 0.3) + [0.0, 0.0], rtol=1e-6)
    assert not obs[0, task.layout.food].any()


def test_state_is_the_concatenation_of_the_arms_observations():
    task = make_task(num_envs=2)
    task.alive[1, :3] = False
    obs, state = task.observations(), task.state()
    assert state.shape == (2, 2 * task.layout.size) and state.dtype == np.float32
    np.testing.assert_array_equal(state, np.concatenate([obs[:, 0], obs[:, 1]], axis=1))
    assert not np.array_equal(obs[0], obs[1])


def test_fewer_food_items_than_observed_slots():
    task = make_task(food=FOOD[:2], observed_food=5)
    obs = task.observations()[0]
    np.testing.assert_allclose(obs[0, task.layout.food], pair(S, 0.2) + pair(3 * S, 0.4) + [0.0] * 6,
                               rtol=1e-6)
