"""Shared helpers of the env tests (``random_actions``: octobench.testing's)."""

import numpy as np

from octobench.testing import random_actions

__all__ = ["assert_dicts_equal", "assert_step_outputs_equal", "random_actions"]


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
