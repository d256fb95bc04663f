"""`StepOutput` carries everything a step produced (contact, shapes, the episode statistics), so
no consumer reads the batch's internals."""

import numpy as np
import pytest

import octobench
from octobench.tasks import EPISODE_STATS


def test_the_step_output_keeps_a_finished_episode_after_its_row_is_reset():
    batch = octobench.make_batch("octobench/forage-1arm-v0", 3)
    batch.reset(seeds=[0, 1, 2])
    rng = np.random.default_rng(0)
    returns = np.zeros(3)
    while True:
        out = batch.step(rng.integers(0, 2, size=(3, 1)))
        returns += out.team_reward
        done = out.terminated | out.truncated
        if done.any():
            break
    assert set(out.episode) == {*EPISODE_STATS, "arm_return"}
    np.testing.assert_allclose(out.episode["return"], returns)
    np.testing.assert_array_equal(out.episode["arm_return"].sum(axis=1), out.episode["return"])
    kept = {k: v.copy() for k, v in out.episode.items()}
    batch.reset(indices=np.flatnonzero(done))
    for name, values in out.episode.items():
        np.testing.assert_array_equal(values, kept[name], err_msg=name)
    assert (batch.episode_stats()["steps"][done] == 0).all()


def test_the_step_output_carries_contact_and_read_only_shapes():
    batch = octobench.make_batch("octobench/forage-2arm-v0", 2)
    batch.reset(seeds=[0, 1])
    out = batch.step(np.zeros((2, 2), dtype=int))
    assert out.shapes.shape == (2, 2, 2, batch.config.arm.n_elements + 1)
    np.testing.assert_array_equal(out.shapes, batch.shapes)
    with pytest.raises(ValueError, match="read-only"):
        out.shapes[0, 0, 0, 0] = 1.0
    assert out.contact.encounters.shape == (2, 2) and not out.contact.encounters.any()
