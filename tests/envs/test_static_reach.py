"""The batch's static reach and arm shapes against the plain computation: ``reacher.static`` on
every reaching arm, and every shape rewritten at every step (what the batch did before it skipped
the arms with nothing to reach and the rows that already hold their shape)."""

from __future__ import annotations

import numpy as np

from octobench.envs import make_batch
from octobench.tasks import CRAWL, REACH


def plain_shapes(batch, candidates, actions: np.ndarray) -> np.ndarray:
    """Rest shape, then every reaching arm's static centreline, then crawled arms extended."""
    n = batch.config.arm.n_elements
    shapes = np.zeros(batch.shapes.shape)
    shapes[:, :, 0, :] = np.linspace(0.0, 1.0, n + 1)
    full = batch.reacher.static(candidates.targets, candidates.valid, batch.config.capture_radius)
    shapes[candidates.env, candidates.arm] = full.centreline
    shapes[actions == CRAWL, 0, :] *= 1.0 + batch.config.crawl_step
    return shapes, full


def test_static_reach_and_shapes_are_the_plain_computation_bit_for_bit():
    batch = make_batch("octobench/forage-4arm-v0", 12)
    batch.reset(seeds=list(range(12)))
    rng = np.random.default_rng(3)
    busy_steps = 0
    for step in range(120):
        actions = (rng.random((12, 4)) < 0.3).astype(np.int64)
        candidates = batch.task.reach_candidates(actions == REACH)
        expected, full = plain_shapes(batch, candidates, actions)
        outcome = batch._reach(candidates)
        np.testing.assert_array_equal(outcome.captured, full.captured)
        assert outcome.energy.tobytes() == full.energy.tobytes()
        out = batch.step(actions)
        assert out.shapes.tobytes() == expected.tobytes(), step
        busy_steps += bool(candidates.valid.any())
        done = np.flatnonzero(out.terminated | out.truncated)
        if done.size or step % 40 == 39:
            rows = done if done.size else np.array([step % 12])
            batch.reset(rows)
            n = batch.config.arm.n_elements
            assert np.array_equal(batch.shapes[rows, :, 0], np.broadcast_to(
                np.linspace(0.0, 1.0, n + 1), batch.shapes[rows, :, 0].shape))
    assert busy_steps > 10


def test_static_contact_record_is_shared_and_read_only():
    batch = make_batch("octobench/forage-4arm-v0", 2)
    batch.reset(seeds=[0, 1])
    first = batch.step(np.zeros((2, 4), np.int64)).contact
    second = batch.step(np.ones((2, 4), np.int64)).contact
    assert first is second
    for array in first:
        assert not array.flags.writeable
    assert np.isnan(first.contact_s).all() and not first.encounters.any()


def test_a_deep_copy_of_the_env_continues_like_it():
    import copy

    from octobench.envs import make

    env = make("octobench/forage-4arm-v0", max_cycles=25)
    env.reset(seed=2)
    twin = copy.deepcopy(env)
    rng = np.random.default_rng(1)
    for _ in range(60):
        if not env.agents:
            env.reset()
            twin.reset()
        actions = {a: int(rng.integers(2)) for a in env.agents}
        a, b = env.step(actions), twin.step(actions)
        for part_a, part_b in zip(a[1:], b[1:], strict=True):
            assert part_a == part_b
        assert all(np.array_equal(a[0][k], b[0][k]) for k in a[0])
        assert np.array_equal(env.batch.shapes, twin.batch.shapes)
        assert env.batch.step_checked is not twin.batch.step_checked
        assert a[4]["arm_0"]["episode_steps"] <= 25


def test_a_deep_copy_of_the_batch_reports_its_own_shapes():
    import copy

    batch = make_batch("octobench/forage-4arm-v0", 2)
    batch.reset(seeds=[0, 1])
    batch.step(np.zeros((2, 4), np.int64))
    twin = copy.deepcopy(batch)
    out = twin.step(np.ones((2, 4), np.int64))
    assert np.shares_memory(out.shapes, twin.shapes) and not out.shapes.flags.writeable
    np.testing.assert_array_equal(out.shapes, twin.shapes)
