"""Hand-computed episodes of the foraging MDP (docs/protocol.md 5.3-5.4): reward arithmetic, Phi, crawls,
termination, truncation, the episode accumulators and partial resets.

W and V are rectangles here, so every outcome is computed by hand; the reach executor is replaced
by hand-made :class:`ReachResult` values (which items each reaching arm captured, its energy).
"""

import numpy as np
import pytest

from octobench.tasks import (
    CRAWL,
    REACH,
    ForagingConfig,
    ForagingTask,
    ReachResult,
    forage_1arm,
    forage_2arm,
    forage_4arm,
    sample_food,
)
from tests.tasks import Box

S = forage_1arm().crawl_step  # Delta_r (L0)




W = Box(0.0, 0.6, 0.0, 1.0)   # columns 1 and 2 (0.28, 0.56 L0) ahead are in reach
V = Box(0.0, 1.2, 0.0, 2.0)


def make_task(config, food, num_envs=1):
    """A task whose every row holds the hand-placed ``food`` (T, 3) world (x, y, z)."""
    task = ForagingTask(config, num_envs, W, V)
    task.food[:] = np.asarray(food, dtype=np.float64)
    task.alive[:] = True
    return task


def play(task, actions, capture=(), energy=None):
    """One step. ``actions`` (B, I); ``capture``: food indices the reaching arms catch, in every
    row, or (env, food) pairs; ``energy``: {(env, arm): E_r} for reaching arms (0 if absent)."""
    actions = np.atleast_2d(np.asarray(actions))
    candidates = task.reach_candidates(actions == REACH)
    pairs = {c if isinstance(c, tuple) else (b, c) for c in capture for b in range(task.num_envs)}
    captured = np.array([[(int(b), int(f)) in pairs for f in row]
                         for b, row in zip(candidates.env, candidates.food, strict=True)],
                        dtype=bool).reshape(candidates.food.shape) & candidates.valid
    energy = energy or {}
    e = np.array([energy.get((int(b), int(a)), 0.0) for b, a in zip(candidates.env, candidates.arm,
                                                                     strict=True)])
    out = task.step(actions, candidates, ReachResult(captured, e))
    np.testing.assert_allclose(out.rewards.sum(axis=1), out.team_reward, atol=1e-12)
    np.testing.assert_array_equal(task.prev_actions, actions)
    return candidates, out


# ---- 1 arm -----------------------------------------------------------------------------------
def test_one_arm_episode_by_hand():
    config = forage_1arm(n_food=3, max_steps=5)
    food = [(3 * S, 0.5, 0.0), (4 * S, 0.2, 0.0), (4 * S, 0.8, 0.0)]
    task = make_task(config, food)

    # 1: reach with nothing in W: no candidate, E_r = 0, Phi
    cand, out = play(task, [[REACH]])
    assert cand.targets.shape == (1, 0, 2) and cand.env.tolist() == [0] and cand.arm.tolist() == [0]
    np.testing.assert_allclose(out.team_reward, [-1.0])
    np.testing.assert_allclose(out.rewards, [[-1.0]])
    assert out.phi.tolist() == [True] and out.cancelled.tolist() == [False]

    # 2, 3: crawls cost E_c = 1, move the head by Delta_r, no Phi
    for k in (1, 2):
        _, out = play(task, [[CRAWL]])
        np.testing.assert_allclose(out.team_reward, [-1.0])
        np.testing.assert_allclose(out.energy, [[1.0]])
        assert out.phi.tolist() == [False]
        np.testing.assert_allclose(task.head, [[k * S, 0.0]])
    assert not out.terminated[0] and not out.truncated[0]

    # 4: the three items are at forward S, 2S, 2S: all candidates, two caught with E_r = 0.7
    cand, out = play(task, [[REACH]], capture=(0, 2), energy={(0, 0): 0.7})
    assert cand.food.tolist() == [[0, 1, 2]] and cand.valid.all()
    np.testing.assert_allclose(cand.targets[0], [[S, 0.5], [2 * S, 0.2], [2 * S, 0.8]])
    np.testing.assert_allclose(out.team_reward, [-0.7 + 5.0 * 2])
    assert out.collected.tolist() == [[2]] and out.phi.tolist() == [False]
    assert task.alive.tolist() == [[False, True, False]]

    # 5: the last item; terminated, not truncated although max_steps is reached
    cand, out = play(task, [[REACH]], capture=(1,), energy={(0, 0): 0.4})
    assert cand.food.tolist() == [[1]]
    np.testing.assert_allclose(out.team_reward, [-0.4 + 5.0])
    assert out.terminated.tolist() == [True] and out.truncated.tolist() == [False]

    ep = task.episode
    assert ep["return"][0] == pytest.approx(-1 - 1 - 1 + 9.3 + 4.6)
    assert ep["food_collected"][0] == 3
    assert ep["muscle_energy"][0] == pytest.approx(0 + 1 + 1 + 0.7 + 0.4)
    assert ep["crawl_steps"][0] == 2 and ep["steps"][0] == 5


def test_reach_that_misses_pays_energy_and_phi():
    task = make_task(forage_1arm(n_food=1), [(S, 0.5, 0.0)])
    cand, out = play(task, [[REACH]], capture=(), energy={(0, 0): 0.3})
    assert cand.food.tolist() == [[0]]
    np.testing.assert_allclose(out.team_reward, [-0.3 - 1.0])
    assert out.collected.tolist() == [[0]] and out.phi.tolist() == [True]
    assert task.alive.tolist() == [[True]]


def test_truncation_at_max_steps():
    task = make_task(forage_1arm(n_food=1, max_steps=3), [(5 * S, 0.5, 0.0)])
    for step in (1, 2, 3):
        _, out = play(task, [[REACH]])
        assert out.terminated.tolist() == [False]
        assert out.truncated.tolist() == [step == 3]
    assert task.episode["return"][0] == pytest.approx(-3.0)


def test_crawl_cancelled_by_the_arena_stays_and_pays():
    config = ForagingConfig(arena=((0.0, -0.1), (0.5, -0.1), (0.5, 0.1), (0.0, 0.1)), n_food=1)
    task = make_task(config, [(5 * S, 0.5, 0.0)])
    _, out = play(task, [[CRAWL]])                               # to S = 0.28: inside
    assert out.cancelled.tolist() == [False] and out.phi.tolist() == [False]
    _, out = play(task, [[CRAWL]])                               # to 2S = 0.56: outside
    assert out.cancelled.tolist() == [True] and out.phi.tolist() == [True]
    np.testing.assert_allclose(out.team_reward, [-1.0 - 1.0])
    np.testing.assert_allclose(out.energy, [[1.0]])
    np.testing.assert_allclose(task.head, [[S, 0.0]])
    assert task.crawl_counts.tolist() == [[1]]
    assert task.episode["crawl_steps"][0] == 2 and task.episode["muscle_energy"][0] == 2.0


def test_config_constants_are_used():
    config = forage_1arm(n_food=2, gamma=3.0, phi=2.5, crawl_energy=0.5)
    task = make_task(config, [(S, 0.5, 0.0), (2 * S, 0.5, 0.0)])
    _, out = play(task, [[REACH]], energy={(0, 0): 0.2})
    np.testing.assert_allclose(out.team_reward, [-0.2 - 2.5])
    _, out = play(task, [[CRAWL]])
    np.testing.assert_allclose(out.team_reward, [-0.5])
    np.testing.assert_allclose(out.energy, [[0.5]])
    _, out = play(task, [[REACH]], capture=(1,), energy={(0, 0): 0.1})
    np.testing.assert_allclose(out.team_reward, [-0.1 + 3.0])


# ---- 2 arms ----------------------------------------------------------------------------------
def test_two_arm_episode_by_hand():
    food = [(2 * S, 0.3, 0.0), (S, 0.5, 3 * S)]
    task = make_task(forage_2arm(n_food=2), food)

    # 1: arm 0 reaches (before the crawl) and catches item 0; arm 1 crawls +z
    cand, out = play(task, [[REACH, CRAWL]], capture=(0,), energy={(0, 0): 0.3})
    assert cand.arm.tolist() == [0] and cand.food.tolist() == [[0]]
    np.testing.assert_allclose(out.rewards, [[-0.3 + 5.0, -1.0]])
    np.testing.assert_allclose(out.team_reward, [3.7])
    np.testing.assert_allclose(out.energy, [[0.3, 1.0]])
    np.testing.assert_allclose(task.head, [[0.0, S]])
    assert out.phi.tolist() == [False]

    # 2: both reach, item 1 lies in neither plane: Phi once, split evenly
    cand, out = play(task, [[REACH, REACH]])
    assert cand.arm.tolist() == [0, 1] and not cand.valid.any()
    np.testing.assert_allclose(out.rewards, [[-0.5, -0.5]])
    np.testing.assert_allclose(out.team_reward, [-1.0])
    assert out.phi.tolist() == [True]

    # 3: arm 0 crawls +x, arm 1 reaches and spends energy for nothing: no Phi (a crawl happened)
    _, out = play(task, [[CRAWL, REACH]], energy={(0, 1): 0.05})
    np.testing.assert_allclose(out.rewards, [[-1.0, -0.05]])
    assert out.phi.tolist() == [False]
    np.testing.assert_allclose(task.head, [[S, S]])

    # 4: item 1 is now 2S ahead of arm 1: caught, the episode ends
    cand, out = play(task, [[REACH, REACH]], capture=(1,), energy={(0, 1): 0.25})
    assert cand.arm.tolist() == [0, 1] and cand.food.tolist() == [[-1], [1]]
    np.testing.assert_allclose(cand.targets[1, 0], [2 * S, 0.5])
    np.testing.assert_allclose(out.rewards, [[0.0, 4.75]])
    assert out.phi.tolist() == [False] and out.terminated.tolist() == [True]
    assert out.collected.tolist() == [[0, 1]]

    ep = task.episode
    assert ep["return"][0] == pytest.approx(3.7 - 1.0 - 1.05 + 4.75)
    assert ep["food_collected"][0] == 2
    assert ep["muscle_energy"][0] == pytest.approx(0.3 + 1.0 + 0.0 + 1.0 + 0.05 + 0.25)
    assert ep["crawl_steps"][0] == 2 and ep["steps"][0] == 4


def test_both_arms_crawl_moves_by_the_sum():
    task = make_task(forage_2arm(n_food=1), [(5 * S, 0.5, 5 * S)])
    _, out = play(task, [[CRAWL, CRAWL]])
    np.testing.assert_allclose(task.head, [[S, S]])
    np.testing.assert_allclose(out.team_reward, [-2.0])
    assert out.phi.tolist() == [False]


# ---- 4 arms ----------------------------------------------------------------------------------
FOUR_FOOD = [(2 * S, 0.4, 0.0), (0.0, 0.6, -S)]   # ahead of arm 0; ahead of arm 3 (-z)


@pytest.mark.parametrize("actions", [[CRAWL, REACH, CRAWL, REACH], [REACH, CRAWL, REACH, CRAWL],
                                     [CRAWL, CRAWL, CRAWL, CRAWL]])
def test_opposite_crawls_cancel_out(actions):
    task = make_task(forage_4arm(n_food=2), FOUR_FOOD)
    _, out = play(task, [actions], energy={(0, a): 0.1 for a in range(4)})
    crawl = np.array(actions) == CRAWL
    own = np.where(crawl, -1.0, -0.1)
    np.testing.assert_allclose(out.rewards, [own - 0.25])
    np.testing.assert_allclose(out.team_reward, [own.sum() - 1.0])
    assert out.phi.tolist() == [True] and out.cancelled.tolist() == [False]
    np.testing.assert_allclose(task.head, [[0.0, 0.0]])
    assert task.crawl_counts.tolist() == [[0, 0, 0, 0]]


def test_opposite_crawls_cancel_out_even_when_an_arm_collects():
    task = make_task(forage_4arm(n_food=2), FOUR_FOOD)
    _, out = play(task, [[REACH, CRAWL, REACH, CRAWL]], capture=(0,), energy={(0, 0): 0.3})
    np.testing.assert_allclose(out.rewards, [[4.7 - 0.25, -1.25, -0.25, -1.25]])
    np.testing.assert_allclose(out.team_reward, [4.7 - 2.0 - 1.0])


def test_three_crawls_move_by_the_sum():
    task = make_task(forage_4arm(n_food=2), FOUR_FOOD)
    _, out = play(task, [[CRAWL, CRAWL, CRAWL, REACH]], capture=(1,), energy={(0, 3): 0.2})
    # arm 3 reaches from the start (item 1 is S ahead of it), then the head moves +z
    np.testing.assert_allclose(task.head, [[0.0, S]])
    np.testing.assert_allclose(out.rewards, [[-1.0, -1.0, -1.0, 4.8]])
    assert out.phi.tolist() == [False] and out.collected.tolist() == [[0, 0, 0, 1]]


def test_four_arms_all_reach():
    task = make_task(forage_4arm(n_food=2), FOUR_FOOD)
    cand, out = play(task, [[REACH] * 4], energy={(0, 0): 0.2, (0, 3): 0.1})
    assert cand.food.tolist() == [[0], [-1], [-1], [1]]
    np.testing.assert_allclose(out.team_reward, [-0.3 - 1.0])
    np.testing.assert_allclose(out.rewards, [[-0.45, -0.25, -0.25, -0.35]])
    cand, out = play(task, [[REACH] * 4], capture=(0, 1), energy={(0, 0): 0.2, (0, 3): 0.1})
    np.testing.assert_allclose(out.team_reward, [-0.3 + 10.0])
    assert out.phi.tolist() == [False] and out.terminated.tolist() == [True]


def test_crawl_cancelled_at_the_square_wall():
    task = make_task(forage_4arm(n_food=2), FOUR_FOOD)
    for _ in range(10):                                           # -x to -10 S = -2.81
        play(task, [[REACH, REACH, CRAWL, REACH]])
    np.testing.assert_allclose(task.head, [[-10 * S, 0.0]])
    assert task.wall_flags().tolist() == [[False, False, True, False]]
    _, out = play(task, [[REACH, REACH, CRAWL, REACH]], energy={(0, 1): 0.1})
    assert out.cancelled.tolist() == [True] and out.phi.tolist() == [True]
    np.testing.assert_allclose(task.head, [[-10 * S, 0.0]])
    np.testing.assert_allclose(out.rewards, [[-0.25, -0.35, -1.25, -0.25]])
    np.testing.assert_allclose(out.team_reward, [-1.1 - 1.0])   # Phi once, though all-but-one reached
    # a move that stays inside goes on: +x back
    _, out = play(task, [[CRAWL, REACH, REACH, REACH]])
    np.testing.assert_allclose(task.head, [[-9 * S, 0.0]])
    assert out.cancelled.tolist() == [False]


# ---- batches and resets ----------------------------------------------------------------------
def test_rows_are_independent_and_partial_reset_leaves_the_others():
    config = forage_4arm(n_food=2)
    task = make_task(config, FOUR_FOOD, num_envs=3)
    actions = np.array([[CRAWL, REACH, REACH, REACH], [REACH, CRAWL, REACH, REACH],
                        [REACH, REACH, REACH, REACH]])
    _, out = play(task, actions, capture=[(2, 0)], energy={(2, 0): 0.2})
    np.testing.assert_allclose(task.head, [[S, 0.0], [0.0, S], [0.0, 0.0]])
    np.testing.assert_allclose(out.team_reward, [-1.0, -1.0, 4.8])
    _, out = play(task, actions)
    before = {name: np.copy(getattr(task, name)) for name in ("food", "alive", "crawl_counts",
                                                              "steps", "prev_actions")}
    episode = {k: v.copy() for k, v in task.episode.items()}

    task.reset(indices=[1], seeds=[5])
    for name, value in before.items():
        now = getattr(task, name)
        np.testing.assert_array_equal(now[[0, 2]], value[[0, 2]], err_msg=name)
    for k, v in episode.items():
        np.testing.assert_array_equal(task.episode[k][[0, 2]], v[[0, 2]], err_msg=k)
        assert task.episode[k][1] == 0.0
    np.testing.assert_array_equal(task.food[1], sample_food(config, W, np.random.default_rng(5)))
    assert task.alive[1].all() and task.steps[1] == 0 and not task.crawl_counts[1].any()
    assert not task.prev_actions[1].any()
    np.testing.assert_allclose(task.head[1], [0.0, 0.0])

    mask = np.array([True, False, False])
    task.reset(indices=mask, seeds=[6])
    np.testing.assert_array_equal(task.food[0], sample_food(config, W, np.random.default_rng(6)))
    assert task.steps.tolist() == [0, 0, 2]


def test_reset_seeds_reproduce_the_sampler():
    config = forage_2arm()
    task = ForagingTask(config, 2, W, V)
    task.reset(seeds=[11, 12])
    for row, seed in enumerate((11, 12)):
        np.testing.assert_array_equal(task.food[row], sample_food(config, W, np.random.default_rng(seed)))
    with pytest.raises(ValueError, match="seeds"):
        task.reset(indices=[0], seeds=[1, 2])
    with pytest.raises(ValueError, match="indices"):
        task.reset(indices=[2])
