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
