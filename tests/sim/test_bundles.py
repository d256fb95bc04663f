"""The stepper's argument bundles: slicing one arm out keeps every field in its place.

Fields of one bundle often share a type (``tension_start`` and ``tension_target``), so a helper
that swapped two of them would still compile; filling every field with its own values catches it.
"""

import numpy as np
import pytest

from octobench.sim.bundles import (
    BoundaryConditions,
    ContactArrays,
    MuscleDrive,
    RodArrays,
    arm_boundary,
    arm_contact,
    arm_drive,
    arm_rod,
)

B, N, K = 3, 5, 2
SHAPES = {
    RodArrays: {"position": (B, 2, N + 1), "velocity": (B, 2, N + 1), "theta": (B, N),
                "omega": (B, N), "director": (B, 2, N)},
    MuscleDrive: {"tension_start": (B, N), "tension_target": (B, N), "couple_start": (B, N - 1),
                  "couple_target": (B, N - 1), "alpha_start": (B, 3, N - 1),
                  "alpha_target": (B, 3, N - 1), "ramp_elapsed": (B,), "ramp_time": (B,)},
    BoundaryConditions: {"tip_force": (B, 2), "clamped_end": (B,)},
    ContactArrays: {"obstacles": (B, K, 5), "reflex_on": (B,), "reflex_offset": (B, 3, N - 1),
                    "stats": (B, 5)},
}
SLICERS = {RodArrays: arm_rod, MuscleDrive: arm_drive, BoundaryConditions: arm_boundary,
           ContactArrays: arm_contact}
DTYPES = {"clamped_end": np.int64, "reflex_on": np.bool_}


def filled(bundle: type) -> tuple:
    """``bundle`` with field f filled with distinct values (the field's index times 1000 + i)."""
    fields = {}
    for f, (name, shape) in enumerate(SHAPES[bundle].items()):
        dtype = DTYPES.get(name, np.float64)
        if dtype is np.bool_:
            fields[name] = np.arange(B) % 2 == 1
        elif dtype is np.int64:
            fields[name] = np.arange(B, dtype=np.int64) % 2
        else:
            fields[name] = 1000.0 * f + np.arange(np.prod(shape)).reshape(shape)
    return bundle(**fields)


@pytest.mark.parametrize("bundle", list(SHAPES), ids=lambda c: c.__name__)
def test_arm_slice_keeps_every_field(bundle):
    assert tuple(SHAPES[bundle]) == bundle._fields
    whole = filled(bundle)
    for b in range(B):
        arm = SLICERS[bundle](whole, b)
        assert type(arm) is bundle
        for name in bundle._fields:
            assert np.array_equal(getattr(arm, name), getattr(whole, name)[b]), (name, b)
