"""The rule-based baselines (docs/protocol.md 7) on hand-made observations, and what the baseline
registry holds of them."""

from __future__ import annotations

import numpy as np
import pytest

from baselines.checkpoints import CHECKPOINTS
from baselines.greedy import GreedyPolicy
from baselines.q_policy import QPolicy
from baselines.random_policy import RandomConfig, RandomPolicy
from octobench.bench.core.baselines import baseline, compatible, registered
from octobench.envs import EnvInfo

ONE, TWO, FOUR, E2E = ("octobench/forage-1arm-v0", "octobench/forage-2arm-v0",
                       "octobench/forage-4arm-v0", "octobench/forage-1arm-e2e-v0")
INSIDE_STAYS = (0.5, 0.3)   # in W, and still in W after one crawl (0.22, 0.3)
INSIDE_LEAVES = (0.2, 0.3)  # in W, behind the base after one crawl
OUTSIDE = (1.4, 0.0)        # observable, not reachable
OUTSIDE_HIGH = (2.0, 0.5)


@pytest.fixture(scope="module")
def infos():
    return {env_id: EnvInfo.of(env_id) for env_id in (ONE, TWO, FOUR, E2E)}


def obs_of(info: EnvInfo, arms: list[dict]) -> np.ndarray:
    """One (1, I, obs) observation; each arm: {"food": [(forward, height), ...], "wall": 0/1,
    "nearest": (forward, lateral)}."""
    lay = info.layout
    out = np.zeros((1, lay.n_arms, lay.size), dtype=np.float32)
    for i, arm in enumerate(arms):
        items = sorted(arm.get("food", []), key=lambda q: np.hypot(*q))
        for k, (f, h) in enumerate(items):
            out[0, i, 2 * k] = np.hypot(f, h)
            out[0, i, 2 * k + 1] = np.arctan2(h, f) / np.pi
        out[0, i, lay.wall] = arm.get("wall", 0)
        out[0, i, lay.nearest] = arm.get("nearest", (0.0, 0.0))
    return out


def test_reference_points_are_where_the_tests_assume(infos):
    info = infos[ONE]
    w, step = info.workspace, info.config.crawl_step
    assert w.contains(np.array([INSIDE_STAYS, INSIDE_LEAVES])).all()
    assert not w.contains(np.array([OUTSIDE, OUTSIDE_HIGH])).any()
    assert w.contains(np.array([INSIDE_STAYS[0] - step, INSIDE_STAYS[1]]))
    assert INSIDE_LEAVES[0] - step < 0
    assert 0.27 < step < 0.29


def test_hand_made_observations_read_back(infos):
    info = infos[TWO]
    obs = obs_of(info, [{"food": [OUTSIDE, INSIDE_STAYS]}, {}])
    xy, present = info.layout.food_positions(obs)
    np.testing.assert_allclose(xy[0, 0, :2], [INSIDE_STAYS, OUTSIDE], atol=1e-6)
    assert present[0, 0].sum() == 2 and not present[0, 1].any()
    assert info.reachable(obs).tolist() == [[True, False]]


# ---- greedy ------------------------------------------------------------------------------------

@pytest.mark.parametrize(("food", "expected"), [
    ([], 1), ([OUTSIDE], 1), ([OUTSIDE_HIGH, OUTSIDE], 1),
    ([INSIDE_STAYS], 0), ([INSIDE_LEAVES], 0), ([OUTSIDE, INSIDE_STAYS], 0),
])
def test_greedy_one_arm(infos, food, expected):
    policy = GreedyPolicy(infos[ONE])
    actions = policy.act(obs_of(infos[ONE], [{"food": food}]))
    assert actions.dtype == np.int64 and actions.shape == (1, 1)
    assert actions[0, 0] == expected


@pytest.mark.parametrize(("food0", "food1", "expected"), [
    ([], [], [1, 1]),
    ([INSIDE_STAYS], [], [0, 1]),
    ([], [OUTSIDE, INSIDE_LEAVES], [1, 0]),
    ([INSIDE_STAYS], [INSIDE_LEAVES], [0, 0]),
    ([OUTSIDE], [OUTSIDE_HIGH], [1, 1]),
])
def test_greedy_two_arms_every_arm_without_reach_crawls(infos, food0, food1, expected):
    actions = GreedyPolicy(infos[TWO]).act(obs_of(infos[TWO], [{"food": food0}, {"food": food1}]))
    assert actions.tolist() == [expected]


def test_greedy_four_arms_one_crawler_the_arm_facing_the_nearest_item(infos):
    info = infos[FOUR]
    policy = GreedyPolicy(info)
    # nearest item at +z: arm 1 (+z) sees it at forward +1, arm 3 (-z) at -1, arms 0/2 at 0.
    arms = [{"nearest": (0.0, 1.0)}, {"nearest": (1.0, 0.0)}, {"nearest": (0.0, -1.0)},
            {"nearest": (-1.0, 0.0)}]
    assert policy.act(obs_of(info, arms)).tolist() == [[0, 1, 0, 0]]
    # that arm is at the wall: the next best forward coordinate crawls instead
    arms[1]["wall"] = 1
    arms[0]["nearest"], arms[2]["nearest"] = (0.3, 1.0), (0.2, -1.0)
    assert policy.act(obs_of(info, arms)).tolist() == [[1, 0, 0, 0]]


def test_greedy_four_arms_ties_go_to_the_lowest_index(infos):
    info = infos[FOUR]
    arms = [{"nearest": (0.5, 0.0)}, {"nearest": (0.5, 0.0)}, {"nearest": (0.5, 0.0)}, {}]
    assert GreedyPolicy(info).act(obs_of(info, arms)).tolist() == [[1, 0, 0, 0]]


def test_greedy_four_arms_reachers_reach_and_one_other_arm_crawls(infos):
    """Rule 1 and 3: arms with reachable food reach; the crawler is chosen among the others."""
    info = infos[FOUR]
    arms = [{"food": [INSIDE_STAYS], "nearest": (2.0, 0.0)}, {"nearest": (0.0, 2.0)},
            {"nearest": (-2.0, 0.0), "food": [OUTSIDE]}, {"nearest": (0.0, -2.0)}]
    actions = GreedyPolicy(info).act(obs_of(info, arms))
    assert actions[0, 0] == 0                       # reachable food: reach, never crawl
    assert actions.sum() == 1                       # exactly one crawler
    assert actions.tolist() == [[0, 1, 0, 0]]       # largest forward coordinate among arms 1-3 (tie 1/3: 1)


def test_greedy_four_arms_nobody_crawls_when_no_crawl_is_allowed(infos):
    info = infos[FOUR]
    arms = [{"food": [INSIDE_STAYS]}, {"wall": 1, "nearest": (1.0, 0.0)}, {"food": [INSIDE_LEAVES]},
            {"wall": 1}]
    assert GreedyPolicy(info).act(obs_of(info, arms)).tolist() == [[0, 0, 0, 0]]


def test_greedy_four_arms_batched_at_most_one_crawler_per_row(infos):
    info = infos[FOUR]
    rng = np.random.default_rng(3)
    rows = []
    for _ in range(64):
        arms = []
        for _ in range(4):
            food = [INSIDE_STAYS] if rng.random() < 0.3 else [OUTSIDE] if rng.random() < 0.5 else []
            arms.append({"food": food, "wall": int(rng.random() < 0.2),
                         "nearest": tuple(rng.uniform(-2, 2, 2))})
        rows.append(obs_of(info, arms)[0])
    obs = np.stack(rows)
    actions = GreedyPolicy(info).act(obs)
    reach = info.reachable(obs)
    blocked = obs[..., info.layout.wall] > 0.5
    assert actions.shape == (64, 4)
    assert (actions.sum(axis=1) <= 1).all()
    assert not (actions.astype(bool) & (reach | blocked)).any()
    allowed = ~reach & ~blocked
    assert ((actions.sum(axis=1) == 1) == allowed.any(axis=1)).all()
    forward = obs[..., info.layout.nearest.start]
    for b in np.flatnonzero(allowed.any(axis=1)):
        chosen = int(np.argmax(actions[b]))
        assert forward[b, chosen] == forward[b][allowed[b]].max()


# ---- Q-policy ----------------------------------------------------------------------------------

@pytest.mark.parametrize(("food", "expected"), [
    ([], 1),                                   # nothing in view: crawl
    ([OUTSIDE], 1),                            # nothing reachable: crawl
    ([INSIDE_STAYS], 1),                       # stays in W after one crawl: wait (crawl)
    ([INSIDE_LEAVES], 0),                      # would leave: reach
    ([INSIDE_STAYS, INSIDE_LEAVES], 0),        # one of them would leave: reach all
    ([INSIDE_STAYS, OUTSIDE], 1),
])
def test_q_policy_one_arm(infos, food, expected):
    actions = QPolicy(infos[ONE]).act(obs_of(infos[ONE], [{"food": food}]))
    assert actions.dtype == np.int64 and actions.tolist() == [[expected]]


def test_q_policy_one_arm_single_items_across_w_follow_the_documented_rule(infos):
    """Reach exactly when the item's position after one crawl is behind the base or outside W."""
    info = infos[ONE]
    w, step = info.workspace, info.config.crawl_step
    f, h = np.meshgrid(np.arange(0.025, 1.4, 0.03), np.arange(0.005, 1.2, 0.03))  # off the cell edges
    points = np.stack([f.ravel(), h.ravel()], axis=-1)
    points = points[w.contains(points)]
    obs = np.concatenate([obs_of(info, [{"food": [tuple(q)]}]) for q in points])
    seen = info.layout.food_positions(obs)[0][:, 0, 0]   # what the float32 observation says
    assert w.contains(seen).all()
    after = seen - np.array([step, 0.0])
    expected = ((after[:, 0] <= 0) | ~w.contains(after)).astype(np.int64)
    assert 0 < expected.sum() < len(expected)
    np.testing.assert_array_equal(QPolicy(info).act(obs)[:, 0], 1 - expected)


@pytest.mark.parametrize(("food0", "food1", "expected"), [
    ([], [], [1, 1]),                                 # no reachable food anywhere: both crawl
    ([OUTSIDE], [], [1, 1]),
    ([INSIDE_STAYS], [], [0, 1]),                     # the other arm crawls: this plane's items go
    ([INSIDE_LEAVES], [], [0, 1]),
    ([], [INSIDE_STAYS], [1, 0]),
    ([INSIDE_STAYS], [INSIDE_STAYS], [1, 0]),         # both would wait: only arm 0 waits
    ([INSIDE_LEAVES], [INSIDE_STAYS], [0, 1]),        # arm 0 must reach, arm 1 waits
    ([INSIDE_STAYS], [INSIDE_LEAVES], [1, 0]),
    ([INSIDE_LEAVES], [INSIDE_LEAVES], [0, 0]),       # both must reach
])
def test_q_policy_two_arms_per_plane_rule(infos, food0, food1, expected):
    obs = obs_of(infos[TWO], [{"food": food0}, {"food": food1}])
    assert QPolicy(infos[TWO]).act(obs).tolist() == [expected]


def test_q_policy_two_arms_batched_at_most_one_arm_waits(infos):
    info = infos[TWO]
    choices = [[], [OUTSIDE], [INSIDE_STAYS], [INSIDE_LEAVES]]
    rows = [obs_of(info, [{"food": a}, {"food": b}])[0] for a in choices for b in choices]
    obs = np.stack(rows)
    actions = QPolicy(info).act(obs)
    reach = info.reachable(obs)
    waits = reach & (actions == 1)
    assert (waits.sum(axis=1) <= 1).all()
    assert (actions[~reach] == 1).all()              # arms without reachable food crawl
    # an arm with reachable food never waits while the other arm crawls
    crawls = actions == 1
    assert not (waits & crawls[:, ::-1]).any()


def test_q_policy_more_than_two_arms_raises(infos):
    with pytest.raises(ValueError, match="at most 2 arms"):
        QPolicy(infos[FOUR])


# ---- random ------------------------------------------------------------------------------------

def test_random_crawls_half_the_time_and_repeats_from_its_seed(infos):
    info = infos[FOUR]
    obs = np.zeros((500, 4, info.layout.size), dtype=np.float32)
    a = RandomPolicy(info, RandomConfig(seed=7))
    draws = np.concatenate([a.act(obs) for _ in range(10)])     # 20000 draws
    assert set(np.unique(draws)) <= {0, 1} and draws.dtype == np.int64
    assert abs(draws.mean() - 0.5) < 0.02
    b = RandomPolicy(info, RandomConfig(seed=7))
    np.testing.assert_array_equal(draws, np.concatenate([b.act(obs) for _ in range(10)]))
    c = RandomPolicy(info, RandomConfig(seed=8))
    assert not np.array_equal(draws, np.concatenate([c.act(obs) for _ in range(10)]))


def test_random_crawl_probability_is_honoured(infos):
    obs = np.zeros((4000, 1, infos[ONE].layout.size), dtype=np.float32)
    draws = RandomPolicy(infos[ONE], RandomConfig(crawl_probability=0.2, seed=1)).act(obs)
    assert abs(draws.mean() - 0.2) < 0.03


def test_random_e2e_actions_lie_in_the_box(infos):
    info = infos[E2E]
    space = info.action_space
    obs = np.zeros((2000, 1, info.layout.size), dtype=np.float32)
    actions = RandomPolicy(info, RandomConfig(seed=0)).act(obs)
    assert actions.shape == (2000, 1, space.shape[0])
    assert (actions >= space.low).all() and (actions <= space.high).all()
    assert all(space.contains(a.astype(space.dtype)) for a in actions[:50, 0])
    crawl = actions[..., -1]
    assert set(np.unique(crawl)) == {-0.5, 0.5}
    assert abs((crawl > 0).mean() - 0.5) < 0.04
    # the coefficients cover their range, not a corner of it
    coefficients = actions[..., :-1]
    assert coefficients.min() < space.low[0] + 0.1 and coefficients.max() > space.high[0] - 0.1
    again = RandomPolicy(info, RandomConfig(seed=0)).act(obs)
    np.testing.assert_array_equal(actions, again)


# ---- registry ----------------------------------------------------------------------------------

def test_compatible_four_arms_excludes_q_policy_and_e2e():
    names = compatible(FOUR)
    assert "q-policy" not in names and "e2e" not in names
    assert {"random", "greedy", "ppo-central", "ppo-decentral"} <= set(names)


def shipped_on(env_id: str) -> set[str]:
    """The registered trained baselines with shipped checkpoints for ``env_id``."""
    return {name for name, spec in registered().items()
            if spec.trains and spec.shipped_seeds(spec.checkpoint_env(env_id))}


def test_compatible_one_and_two_arms_are_the_rules_and_what_is_shipped_there():
    rules = {"random", "greedy", "q-policy"}   # docs/protocol.md 7: each acts on 1 and 2 arms
    assert set(compatible(ONE)) == rules | shipped_on(ONE)
    assert set(compatible(TWO)) == rules | shipped_on(TWO)
    assert {"ppo-central", "ppo-decentral"} <= shipped_on(ONE)
    # 2 arms also has shipped BenchMARL checkpoints (those baselines support ids that have them)
    assert {name for name in registered() if name.startswith("benchmarl-")} <= shipped_on(TWO)


def test_compatible_e2e_is_random_and_e2e_only():
    assert sorted(compatible(E2E)) == ["e2e", "random"]


def test_unknown_baseline_name_lists_the_names():
    with pytest.raises(KeyError) as err:
        baseline("nope")
    for name in registered():
        assert name in str(err.value)


def test_registry_builds_the_rule_policies(infos):
    assert isinstance(baseline("greedy").build(infos[ONE], None, 0), GreedyPolicy)
    assert isinstance(baseline("q-policy").build(infos[TWO], None, 0), QPolicy)
    policy = baseline("random").build(infos[ONE], None, 5)
    assert isinstance(policy, RandomPolicy) and policy.config.seed == 5
    with pytest.raises(ValueError, match="checkpoint"):
        baseline("ppo-central").build(infos[ONE], None, 0)
    # the trained baselines are those that ship checkpoints, and octobench trains each of them
    # (`octobench train`; the BenchMARL ones also python -m octobench.integrations.benchmarl)
    trained = [n for n, s in registered().items() if s.trains]
    assert sorted(trained) == sorted(p.name for p in CHECKPOINTS.iterdir() if p.is_dir())
    assert [n for n, s in registered().items() if s.train is not None] == trained
    assert {"ppo-central", "ppo-decentral", "e2e"} <= set(trained)
