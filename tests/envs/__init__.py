"""Shared helpers of the env tests."""

import numpy as np
from gymnasium import spaces


def random_actions(env, rng: np.random.Generator) -> dict:
    """A random valid action for every live agent, drawn from ``rng`` (not the spaces' own)."""
    actions = {}
    for agent in env.agents:
        space = env.action_space(agent)
        if isinstance(space, spaces.Discrete):
            actions[agent] = int(rng.integers(2))
        else:
            actions[agent] = rng.uniform(space.low, space.high).astype(np.float32)
    return actions


def assert_dicts_equal(a: dict, b: dict) -> None:
    """Same keys, and per key the same array (bit for bit) or the same value."""
    assert a.keys() == b.keys()
    for key in a:
        if isinstance(a[key], np.ndarray):
            np.testing.assert_array_equal(a[key], b[key])
        else:
            assert a[key] == b[key]


def assert_step_outputs_equal(a, b) -> None:
    """Two ``StepOutput``s bit for bit: every array field, the episode statistics and the
    contact record."""
    assert a._fields == b._fields
    for name, x, y in zip(a._fields, a, b, strict=True):
        if isinstance(x, dict):
            assert_dicts_equal(x, y)
        elif isinstance(x, tuple):  # ReachContact
            for part_x, part_y in zip(x, y, strict=True):
                np.testing.assert_array_equal(part_x, part_y, err_msg=name)
        else:
            np.testing.assert_array_equal(x, y, err_msg=name)
