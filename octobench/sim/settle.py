"""The sampled advance of the dynamic reach (docs/model.md 1.3, 4.1) in one compiled call.

A settle run advances an arm in samples of ``n_steps`` substeps until none of its nodes moves
faster than the settle speed (at or after a minimum duration) or the samples run out: one motor
step of the reach primitive. Every sample is one call of
:func:`~octobench.sim.stepper.advance_arm`, exactly what :meth:`ArmBatch.advance` of one sample
makes of it (directors re-synchronised from theta, the ramp's elapsed time and the arm's clock
advanced by the sample's duration, in the same floating-point order), so a run is bit for bit a
loop of such calls with the settle test in between, however it is sliced.

**Decision.** ``prange`` runs over the arms, each arm through its samples on its own: arms are
independent (an arm whose run ended is held while the others go on), so no arm waits for the
slowest at every sample and the Python cost per sample is gone. An arm that fails a health check
stops where it is; the caller picks the earliest failure (sample, then substep, then arm index,
the one a sample-by-sample loop meets first) and restores the batch.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit, prange

from octobench.sim.bundles import arm_boundary, arm_contact, arm_drive, arm_rod
from octobench.sim.stepper import advance_arm


class SettleProgress(NamedTuple):
    """Where each arm (B,) stands in its settle run (one motor step of the reach primitive)."""

    samples: np.ndarray
    """int64: samples run since the run began."""
    elapsed: np.ndarray
    """Simulated time since the run began (s)."""
    done: np.ndarray
    """bool: the run has ended (settled, or out of samples)."""
    ran: np.ndarray
    """int64: samples run by the last call."""

    @classmethod
    def zeros(cls, n_arms: int) -> SettleProgress:
        return cls(np.zeros(n_arms, np.int64), np.zeros(n_arms), np.zeros(n_arms, np.bool_),
                   np.zeros(n_arms, np.int64))

    def restart(self, rows: np.ndarray) -> None:
        """Begin a new run for the arms ``rows``."""
        self.samples[rows] = 0
        self.elapsed[rows] = 0.0
        self.done[rows] = False


class SettleSettings(NamedTuple):
    """How a settle run advances and when it ends (docs/model.md 4.1): scalars shared by the
    batch."""

    n_steps: int
    """Substeps per sample."""
    dt: float
    """Substep (s)."""
    sample_every: float
    """Duration of one sample (s); ``dt`` is it over ``n_steps``."""
    max_samples: int
    """Samples of a whole run at most."""
    slice_samples: int
    """Samples one call runs at most."""
    settle_speed: float
    """The run ends once no node moves faster than this (m/s) ..."""
    min_duration: float
    """... at the end of a sample at or after this time into the run (s)."""


@njit(cache=True, error_model="numpy")
def max_node_speed(v):
    """Largest node speed sqrt(v_x^2 + v_y^2) of one arm's velocities (2, N+1) (m/s); NaN if any
    is NaN, as ``numpy.max`` gives it."""
    fastest = 0.0
    for i in range(v.shape[1]):
        speed = math.sqrt(v[0, i] * v[0, i] + v[1, i] * v[1, i])
        if speed > fastest:
            fastest = speed
        elif math.isnan(speed):
            return speed
    return fastest


@njit(cache=True, parallel=True, error_model="numpy")
def settle_batch(p, rod, drive, ends, contact, reflex, settings, rows, clock, progress, tips,
                 status):
    """Advance the arms ``rows`` (int64 indices) by at most ``slice_samples`` samples of
    ``n_steps`` substeps of ``dt`` (``sample_every`` s each) each, within the settle run that
    ``progress`` (:class:`SettleProgress`) records: a run ends once the arm's fastest node is no
    faster than ``settle_speed`` (m/s) at the end of a sample at or after ``min_duration`` s into
    the run, or after ``max_samples`` samples (the fields of ``settings``, a
    :class:`SettleSettings`). Returns how many samples the call ran (the most of any row); an
    arm whose run has ended is left alone.

    Bundles as in :func:`~octobench.sim.stepper.advance_batch`. Per arm (B,): ``clock`` (s) and
    ``drive.ramp_elapsed`` grow by ``sample_every`` per sample, as ``progress.elapsed`` does;
    ``tips`` (slice_samples, B, 2) the tip after each sample of the call (m), repeated after the
    arm's last one up to the returned count; ``status`` (B, 4) a failed health check as (code,
    substep, value, sample of the call), code 0 if none."""
    n_steps, dt, sample_every, max_samples, slice_samples, settle_speed, min_duration = settings
    ramp_elapsed = drive.ramp_elapsed
    samples, elapsed, done, ran = progress
    for i in prange(rows.shape[0]):
        b = rows[i]
        v = rod.velocity[b]
        x = rod.position[b]
        status[b, 0] = 0.0
        ran[b] = 0
        while ran[b] < slice_samples and not done[b]:
            advance_arm(p, arm_rod(rod, b), arm_drive(drive, b), arm_boundary(ends, b),
                        arm_contact(contact, b), reflex, n_steps, dt, status[b])
            if status[b, 0] != 0.0:
                status[b, 3] = ran[b]
                break
            clock[b] += sample_every
            ramp_elapsed[b] += sample_every
            elapsed[b] += sample_every
            tips[ran[b], b, 0] = x[0, -1]
            tips[ran[b], b, 1] = x[1, -1]
            ran[b] += 1
            samples[b] += 1
            if samples[b] * sample_every >= min_duration - 1e-12:
                done[b] = not max_node_speed(v) > settle_speed
            done[b] |= samples[b] == max_samples
    most = 0
    for i in range(rows.shape[0]):
        most = max(most, ran[rows[i]])
    for i in range(rows.shape[0]):
        b = rows[i]
        for k in range(max(ran[b], 1), most):
            tips[k, b, 0] = tips[k - 1, b, 0]
            tips[k, b, 1] = tips[k - 1, b, 1]
    return most
