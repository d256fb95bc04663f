"""The NamedTuples of arrays that the simulator's state and inputs travel in, and the one axis
convention of ``octobench.sim``.

Axis convention (everywhere in ``octobench.sim``): batch axis first, element axis last, float64,
SI units; positions are in each arm's own plane (x forward along the straight arm, y up). The
kernels of one arm (:mod:`octobench.sim.kernels`, :func:`octobench.sim.stepper.advance_arm`) see
the same arrays without the leading batch axis (``arm_*`` below slice one arm out of a bundle);
grid locations and sign conventions are in :mod:`octobench.sim.rod` and
:mod:`octobench.sim.kernels`.

The shapes below use B arms and N elements (N+1 nodes, N-1 Voronoi points). The stepper takes
the constant :class:`~octobench.sim.rod.RodParameters` ``p`` and one bundle per concern:
:class:`RodArrays` (integrated), :class:`MuscleDrive` (read; the activation ramp),
:class:`BoundaryConditions` (read), :class:`ContactArrays` (obstacles read, offset and
statistics updated) and :class:`ReflexSettings` (scalars shared by the batch). numba types a
NamedTuple of arrays as a heterogeneous tuple: it is unboxed once per call, at the entry of the
compiled call, and passed by value inside it. numba's on-disk cache of the stepper does not
notice edits to this module: after changing a bundle, delete ``octobench/sim/__pycache__``.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

_inline = njit(cache=True, error_model="numpy", inline="always")


class RodState(NamedTuple):
    """Dynamic state of a batch of arms (the public read-out, :attr:`ArmBatch.state`)."""

    position: np.ndarray
    """(B, 2, N+1) node positions (m)."""
    velocity: np.ndarray
    """(B, 2, N+1) node velocities (m/s)."""
    theta: np.ndarray
    """(B, N) element director angles (rad)."""
    omega: np.ndarray
    """(B, N) element angular velocities (rad/s)."""

    def copy(self) -> RodState:
        return RodState(*(a.copy() for a in self))


class RodArrays(NamedTuple):
    """What the stepper integrates: the arrays of :class:`RodState` and the director cache."""

    position: np.ndarray
    """(B, 2, N+1) node positions (m)."""
    velocity: np.ndarray
    """(B, 2, N+1) node velocities (m/s)."""
    theta: np.ndarray
    """(B, N) element director angles (rad)."""
    omega: np.ndarray
    """(B, N) element angular velocities (rad/s)."""
    director: np.ndarray
    """(B, 2, N) cache of (cos theta, sin theta), reset from theta at the start of each call."""


class MuscleDrive(NamedTuple):
    """The muscle loads ramping linearly from ``*_start`` to ``*_target`` over ``ramp_time`` s,
    of which ``ramp_elapsed`` have passed; the activations are the reflex's input."""

    tension_start: np.ndarray
    """(B, N) muscle tension per element at the ramp's start (N, positive compresses)."""
    tension_target: np.ndarray
    """(B, N) muscle tension of the commanded activations (N)."""
    couple_start: np.ndarray
    """(B, N-1) rest muscle couple per Voronoi point at the ramp's start (N m)."""
    couple_target: np.ndarray
    """(B, N-1) rest muscle couple of the commanded activations (N m)."""
    alpha_start: np.ndarray
    """(B, 3, N-1) activations (rows LM1, LM2, TM) in [0, 1] at the ramp's start."""
    alpha_target: np.ndarray
    """(B, 3, N-1) commanded activations in [0, 1]."""
    ramp_elapsed: np.ndarray
    """(B,) time since the activations were commanded (s)."""
    ramp_time: np.ndarray
    """(B,) duration of the ramp (s; 0: a step)."""


class BoundaryConditions(NamedTuple):
    """The clamped end and the load on the free end."""

    tip_force: np.ndarray
    """(B, 2) external force on the tip node (N)."""
    clamped_end: np.ndarray
    """(B,) int64: 0 clamps the base (node 0, element 0), 1 the tip (node N, element N-1)."""


class ContactArrays(NamedTuple):
    """Obstacles, the reflex switch and what contact leaves behind (:mod:`~octobench.sim.contact`)."""

    obstacles: np.ndarray
    """(B, K, 5) obstacle sections in each arm's plane, rows ``[kind, p0..p3]`` (m)."""
    reflex_on: np.ndarray
    """(B,) bool: the reflex is switched on."""
    reflex_offset: np.ndarray
    """(B, 3, N-1) the reflex's change to the prescribed activations, updated by the stepper."""
    stats: np.ndarray
    """(B, len(CONTACT_STATS)) contact statistics, accumulated by the stepper."""


class ReflexSettings(NamedTuple):
    """Reflex parameters shared by the whole batch (scalars)."""

    increase: float
    """Extra activation of the contact-side longitudinal muscle, in [0, 1]."""
    muscle_time: float
    """Time for a full swing of the muscles when the reflex switches (s; 0: at once)."""


@_inline
def arm_rod(rod, b):
    """Arm ``b`` of a :class:`RodArrays` (views)."""
    return RodArrays(rod.position[b], rod.velocity[b], rod.theta[b], rod.omega[b],
                     rod.director[b])


@_inline
def arm_drive(drive, b):
    """Arm ``b`` of a :class:`MuscleDrive` (views and scalars)."""
    return MuscleDrive(drive.tension_start[b], drive.tension_target[b], drive.couple_start[b],
                       drive.couple_target[b], drive.alpha_start[b], drive.alpha_target[b],
                       drive.ramp_elapsed[b], drive.ramp_time[b])


@_inline
def arm_boundary(ends, b):
    """Arm ``b`` of a :class:`BoundaryConditions` (a view and a scalar)."""
    return BoundaryConditions(ends.tip_force[b], ends.clamped_end[b])


@_inline
def arm_contact(contact, b):
    """Arm ``b`` of a :class:`ContactArrays` (views and a scalar)."""
    return ContactArrays(contact.obstacles[b], contact.reflex_on[b], contact.reflex_offset[b],
                         contact.stats[b])
