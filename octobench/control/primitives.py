"""The behavioural primitive *reach all* (docs/model.md 4.1, paper Sec. behavioral_primitives), batched
over many arms, in static and dynamic physics.

Greedy order: from the current activation, NN-ES computes the activation for every remaining
target (:class:`~octobench.control.inference.NNESQuery`, octobench's fixed-order kernel); the
arm takes the one whose activation *increase* costs least (paper eq. Ereach, (1/L0) integral
sum_m max(alpha - alpha_prev, 0)^2 ds, relaxing is free), makes it current and repeats until
every target in W was attempted. Each arm starts straight (alpha = 0).

- static: a target is captured when the static tip of the commanded activation lies within the
  capture radius of it.
- dynamic: each motor step runs in :class:`~octobench.sim.ArmBatch` from the state the previous
  one left, through the default activation ramp, until no node of that arm moves faster than the
  settle speed or the time budget passes (each arm stops on its own, so an arm's motion does not
  depend on the other arms of the batch); a target is captured when the simulated tip comes within the
  radius at any sampled instant (every ``DYNAMIC_SAMPLE_S``).

*crawl* (docs/model.md 4.2) has a fixed cost and moves the head on the grid, so the task applies it and
its motion is not simulated (docs/protocol.md 5.6 allows this; a simulated crawl release needs a slow ramp,
see :meth:`octobench.sim.ArmBatch.set_clamped_end`).
"""

from __future__ import annotations

import math
from collections import OrderedDict
from typing import NamedTuple

import numpy as np

from octobench.control.cost import activation_energy_weights, activation_increase
from octobench.control.inference import NNESQuery
from octobench.control.nnes import NNESController
from octobench.control.sections import shape_overlaps_any
from octobench.sim import (
    NO_SECTION,
    ArmBatch,
    ArmConfig,
    SimulationDivergedError,
    rod_parameters,
    static_map,
)
from octobench.sim.settle import SettleProgress

__all__ = ["DYNAMIC_MEMO_SIZE", "DYNAMIC_SAMPLE_S", "DYNAMIC_SLICE_SAMPLES", "ReachContact",
           "ReachOutcome", "Reacher"]

#: Dynamic physics: how often the simulated tip is checked against the targets (s).
DYNAMIC_SAMPLE_S = 0.005
#: Dynamic physics, pipelined schedule: samples per compiled call between two rounds of queries
#: (0.1 s of simulated time; see :meth:`Reacher._run_reaches`).
DYNAMIC_SLICE_SAMPLES = 20
#: Dynamic physics: how many arm outcomes :meth:`Reacher.dynamic` remembers (about 4 kB each).
DYNAMIC_MEMO_SIZE = 8192


class ReachOutcome(NamedTuple):
    captured: np.ndarray
    """(A, M) bool."""
    energy: np.ndarray
    """(A,) E_r."""
    activation: np.ndarray
    """(A, 3, N-1) the last commanded activation."""
    centreline: np.ndarray
    """(A, 2, N+1) the arm's final shape in its frame (L0)."""
    sim_time: np.ndarray
    """(A,) simulated seconds (0 in static physics)."""
    contact: ReachContact | None = None
    """Dynamic physics with obstacles: what the arms felt."""
    diverged: np.ndarray | None = None
    """(A,) bool: the arm's simulation diverged, which ended its reach (:meth:`Reacher.dynamic`);
    all False in static physics."""


class ReachContact(NamedTuple):
    """Per reaching arm (A,), over its whole *reach all* (dynamic physics with obstacles); the
    last two fields per target (A, M) (docs/model.md 6, stuck reaches)."""

    encounters: np.ndarray
    """Motor steps (one per target) in which the arm touched an obstacle."""
    overcome: np.ndarray
    """Those of the encounters whose target was captured anyway."""
    reflex: np.ndarray
    """bool: the reflex fired."""
    force: np.ndarray
    """Largest total contact force (N), 0 without contact."""
    contact_s: np.ndarray
    """Most proximal point that touched, arc length from the base in L0; NaN without contact."""
    touched: np.ndarray
    """(A, M) bool: the motor step for that target touched an obstacle (an encounter)."""
    final_blocked: np.ndarray
    """(A, M) bool: the static shape of the activation commanded for that target overlaps one of
    the arm's sections, node radii included (:func:`~octobench.control.sections.shape_overlaps`);
    False for targets not attempted (padding, or after a divergence)."""

    #: The fields per arm (A,), in order; the others are per target (A, M).
    PER_ARM = ("encounters", "overcome", "reflex", "force", "contact_s")

    @classmethod
    def empty(cls, shape: int | tuple[int, ...], n_targets: int = 0) -> ReachContact:
        """Nothing felt: per-arm arrays of ``shape``, per-target ones of ``shape + (n_targets,)``."""
        shape = (shape,) if isinstance(shape, (int, np.integer)) else tuple(shape)
        targets = (*shape, n_targets)
        return cls(np.zeros(shape, np.int64), np.zeros(shape, np.int64), np.zeros(shape, bool),
                   np.zeros(shape), np.full(shape, np.nan), np.zeros(targets, bool),
                   np.zeros(targets, bool))


class Reacher:
    """*reach all* for one arm design: ``static(targets, valid)`` and ``dynamic(...)``."""

    def __init__(self, controller: NNESController, arm: ArmConfig | None = None) -> None:
        self.controller = controller
        self.query = NNESQuery(controller)
        self.arm = arm or controller.arm
        self.params = rod_parameters(self.arm)
        self.weights = activation_energy_weights(self.params)
        self._batches: dict[int, ArmBatch] = {}
        self._memo: OrderedDict[bytes, tuple] = OrderedDict()

    # ---- the greedy choice, shared by both physics modes -----------------------------------
    def _next_targets(self, alpha: np.ndarray, targets: np.ndarray, remaining: np.ndarray
                      ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """For every arm with targets left: (arm, item, new activation, cost) of the cheapest."""
        a, m = np.nonzero(remaining)
        new = self.query(targets[a, m], alpha[a])
        cost = activation_increase(new, alpha[a], self.weights)
        order = np.lexsort((m, cost, a))              # by arm, then cost, then item (ties)
        first = order[np.r_[True, a[order][1:] != a[order][:-1]]]
        return a[first], m[first], new[first], cost[first]

    def _start(self, valid: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        n_arms = valid.shape[0]
        return (np.zeros((n_arms, 3, self.arm.n_voronoi)), np.zeros(n_arms),
                np.zeros(valid.shape, dtype=bool), valid.copy())

    def static(self, targets: np.ndarray, valid: np.ndarray, capture_radius: float,
               obstacles: np.ndarray | None = None) -> ReachOutcome:
        """Static physics for A arms: ``targets`` (A, M, 2) in L0 (arm frame), ``valid`` (A, M).
        With ``obstacles`` (A, K, 5) (sections in the arm frame, L0), a target whose static shape
        overlaps one of its arm's sections is not captured (the final-shape check of
        :mod:`octobench.control.sections`; docs/model.md 6, static physics with obstacles); the
        arm still takes that activation and pays for it. No contact is reported."""
        alpha, energy, captured, remaining = self._start(valid)
        length = self.arm.length
        felt = obstacles is not None and bool((obstacles[..., 0] != NO_SECTION).any())
        while remaining.any():
            a, m, new, cost = self._next_targets(alpha, targets, remaining)
            alpha[a], remaining[a, m] = new, False
            energy[a] += cost
            shapes = static_map(self.params, new).centreline / length
            captured[a, m] = np.hypot(*(shapes[:, :, -1] - targets[a, m]).T) <= capture_radius
            if felt:
                captured[a, m] &= ~shape_overlaps_any(shapes, self.params.node_radius / length,
                                                      obstacles[a])
        shape = static_map(self.params, alpha).centreline / length if len(alpha) else \
            np.zeros((0, 2, self.arm.n_elements + 1))
        return ReachOutcome(captured, energy, alpha, shape, np.zeros(len(alpha)), None,
                            np.zeros(len(alpha), dtype=bool))

    def _batch(self, n: int) -> ArmBatch:
        if n not in self._batches:
            self._batches[n] = ArmBatch(self.arm, n)
        batch = self._batches[n]
        batch.reset()
        return batch

    def dynamic(self, targets: np.ndarray, valid: np.ndarray, capture_radius: float,
                budget_s: float, settle_speed: float, obstacles: np.ndarray | None = None,
                reflex: bool = False, reflex_increase: float = 0.5, reflex_time: float = 0.5
                ) -> ReachOutcome:
        """Dynamic physics: the same greedy sequence executed in the simulator (all A arms in
        one :class:`ArmBatch`). ``settle_speed`` in L0/s, ``budget_s`` per motor step.
        ``obstacles`` (A, K, 5): the sections each arm's plane cuts, in its frame (L0; rows as
        in :mod:`octobench.sim.contact`), felt through the penalty contact, with the sensory
        ``reflex`` if asked (docs/model.md 6).

        **Decision (divergence is per arm).** When an arm's simulation diverges
        (:class:`~octobench.sim.SimulationDivergedError`, which the simulator still raises), that
        arm alone fails: the motor step in flight captures nothing (even if the tip passed its
        target earlier in that step), its reach ends there (the targets not yet attempted are
        not attempted), and its outcome keeps what the motor steps before it did: their
        captures, the energy of every motor step commanded (the diverging one included: its
        muscles were commanded), the diverging step's activation, the shape the last completed
        motor step left (straight if none), the simulated time of the completed steps, and
        their contact (the diverging step is not counted as an encounter). ``diverged`` flags
        it. The other arms run on bit for bit as without the diverging arm.

        Every arm starts straight and moves on its own (see :meth:`_simulate`), so an arm's
        outcome is a function of its own targets, obstacles and settings: outcomes are memoised
        (the last :data:`DYNAMIC_MEMO_SIZE`), and a reach repeated from the same place, an arm
        stuck on an obstacle tried again, costs nothing and returns the same numbers."""
        n_arms = len(targets)
        if obstacles is None:
            obstacles = np.zeros((n_arms, 0, 5))
        settings = np.array([capture_radius, budget_s, settle_speed, float(bool(reflex)),
                             reflex_increase, reflex_time]).tobytes()
        keys = [b"".join((np.flatnonzero(valid[i]).tobytes(), targets[i][valid[i]].tobytes(),
                          obstacles[i].tobytes(), settings)) for i in range(n_arms)]
        unseen = [i for i, key in enumerate(keys) if key not in self._memo]
        if unseen:
            fresh = self._simulate(targets[unseen], valid[unseen], capture_radius, budget_s,
                                   settle_speed, obstacles[unseen], reflex, reflex_increase,
                                   reflex_time)
            for j, i in enumerate(unseen):
                self._memo[keys[i]] = _memo_row(fresh, j, valid[i])
        for key in keys:
            self._memo.move_to_end(key)
        while len(self._memo) > DYNAMIC_MEMO_SIZE:
            self._memo.popitem(last=False)
        return _from_memo([self._memo[key] for key in keys], valid, self.arm.n_elements)

    def _simulate(self, targets: np.ndarray, valid: np.ndarray, capture_radius: float,
                  budget_s: float, settle_speed: float, obstacles: np.ndarray, reflex: bool,
                  reflex_increase: float, reflex_time: float) -> ReachOutcome:
        """:meth:`dynamic` without the memo: the pipelined schedule of :meth:`_run_reaches`."""
        return self._run_reaches(targets, valid, capture_radius, budget_s, settle_speed,
                                 obstacles, reflex, reflex_increase, reflex_time, lockstep=False)

    def _run_reaches(self, targets: np.ndarray, valid: np.ndarray, capture_radius: float,
                     budget_s: float, settle_speed: float, obstacles: np.ndarray, reflex: bool,
                     reflex_increase: float, reflex_time: float, lockstep: bool) -> ReachOutcome:
        """Every arm's greedy sequence of motor steps in one :class:`ArmBatch`. An arm's shape is
        taken when its last motor step ends, so nothing of an arm's outcome depends on the other
        arms of the batch.

        **Decision (schedule).** Pipelined (``lockstep=False``), an arm starts its next motor
        step as soon as its last one has settled: the batch advances by slices of
        :data:`DYNAMIC_SLICE_SAMPLES` samples in one compiled call (``prange`` over the arms in flight), and
        between slices the arms whose step ended get their next NN-ES query. In lockstep, the
        schedule the outcomes were first recorded with, every motor step waits for the batch's
        slowest arm and the arms already done settle again. Each arm sees the same commands and
        samples either way (arms are independent, queries row-stable), so the outcomes are bit
        for bit the same; only which divergence is met first may differ, so a divergence is
        reported as the lockstep schedule meets it."""
        alpha, energy, captured, remaining = self._start(valid)
        n_arms, length = len(alpha), self.arm.length
        sim_time = np.zeros(n_arms)
        diverged = np.zeros(n_arms, dtype=bool)
        shape = np.zeros((n_arms, 2, self.arm.n_elements + 1))
        shape[:, 0] = np.linspace(0.0, 1.0, self.arm.n_elements + 1)
        felt = bool((obstacles[..., 0] != NO_SECTION).any())
        contact = ReachContact.empty(n_arms, valid.shape[1]) if felt else None
        moving = np.flatnonzero(valid.any(axis=1))  # arms with nothing to reach stay straight
        if moving.size == 0:
            return ReachOutcome(captured, energy, alpha, shape, sim_time, contact, diverged)
        batch = self._batch(moving.size)
        if felt:
            batch.set_obstacles(_sections_in_m(obstacles[moving], length))
            batch.set_reflex(bool(reflex), reflex_increase, reflex_time)
        row = np.full(n_arms, -1)
        every = np.arange(moving.size)
        row[moving] = every
        live = np.ones(moving.size, dtype=bool)      # batch rows that have not diverged
        max_samples = max(1, math.ceil(budget_s / DYNAMIC_SAMPLE_S - 1e-9))
        slice_samples = max_samples if lockstep else DYNAMIC_SLICE_SAMPLES
        progress = SettleProgress.zeros(moving.size)
        commanded: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []  # (arms, items, alpha)
        item = np.zeros(n_arms, dtype=np.int64)      # the target of the motor step in flight
        hit = np.zeros(n_arms, dtype=bool)
        flying = np.zeros(n_arms, dtype=bool)
        while flying.any() or remaining.any():
            idle = remaining.any(axis=1) & ~flying
            if idle.any() and not (lockstep and flying.any()):
                a, m, new, cost = self._next_targets(alpha, targets, remaining & idle[:, None])
                alpha[a], remaining[a, m] = new, False
                energy[a] += cost
                batch.set_activations(new, indices=row[a])
                batch.reset_contact_stats(row[a])
                item[a], hit[a], flying[a] = m, False, True
                if felt:
                    commanded.append((a, m, new))
                progress.restart(every[live] if lockstep else row[a])  # lockstep: the done too
            a = np.flatnonzero(flying)
            tips, failed = _advance_healthy(
                batch, progress, every[live] if lockstep else row[a], max_samples, slice_samples,
                settle_speed * length, self.arm.activation_ramp_time)
            if failed.size:  # those arms' reaches end (docstring of ``dynamic``)
                lost = moving[failed]
                live[failed], diverged[lost] = False, True
                flying[lost], remaining[lost] = False, False
                a = np.flatnonzero(flying)
            miss = np.hypot(*np.moveaxis(tips[:, row[a]] / length - targets[a, item[a]], -1, 0))
            hit[a] |= (miss <= capture_radius).any(axis=0)
            ended = a[progress.done[row[a]]]
            captured[ended, item[ended]] |= hit[ended]
            sim_time[ended] += progress.elapsed[row[ended]]
            if felt:
                _add_contact(contact, ended, item[ended], hit[ended], batch.contact_stats,
                             row[ended], self.arm.n_elements)
            flying[ended] = False
            if ended.size:  # the last completed motor step's shape: the final one in the end
                shape[ended] = batch.centrelines[row[ended]] / length
        if felt and commanded:
            self._mark_final_blocked(contact, commanded, obstacles)
        return ReachOutcome(captured, energy, alpha, shape, sim_time, contact, diverged)

    def _mark_final_blocked(self, contact: ReachContact, commanded: list, obstacles: np.ndarray
                            ) -> None:
        """``contact.final_blocked`` of every target commanded: its static shape against the
        arm's sections (one static map of them all; docs/model.md 6, stuck reaches)."""
        arms, items, alpha = (np.concatenate(parts) for parts in zip(*commanded, strict=True))
        length = self.arm.length
        shapes = static_map(self.params, alpha).centreline / length
        contact.final_blocked[arms, items] = shape_overlaps_any(
            shapes, self.params.node_radius / length, obstacles[arms])


def _advance_healthy(batch: ArmBatch, progress: SettleProgress, rows: np.ndarray,
                     max_samples: int, slice_samples: int, settle_speed: float,
                     min_duration: float) -> tuple[np.ndarray, np.ndarray]:
    """``batch.advance_settling`` of ``rows`` (speed in m/s), repeated without each row that
    diverges (a failed call restores every row it advanced): the tips (S, B, 2) of the last
    call, meaningful in the rows that did not diverge, and those that did."""
    failed = []
    while rows.size:
        try:
            tips = batch.advance_settling(progress, rows, max_samples, slice_samples,
                                          DYNAMIC_SAMPLE_S, settle_speed, min_duration)
            return tips, np.array(failed, dtype=np.int64)
        except SimulationDivergedError as error:
            failed.append(error.arm)
            rows = rows[rows != error.arm]
    return np.zeros((0, batch.n_arms, 2)), np.array(failed, dtype=np.int64)


def _memo_row(outcome: ReachOutcome, j: int, valid: np.ndarray) -> tuple:
    """Arm ``j`` of ``outcome``: (captured of its valid items, energy, activation, shape, sim
    time, contact values or None (the per-target ones of its valid items), diverged), copied so
    the memo holds no views of whole batches."""
    c = outcome.contact
    n = len(ReachContact.PER_ARM)
    return (outcome.captured[j][valid], outcome.energy[j], outcome.activation[j].copy(),
            outcome.centreline[j].copy(), outcome.sim_time[j],
            None if c is None else tuple(field[j] if k < n else field[j][valid]
                                         for k, field in enumerate(c)),
            bool(outcome.diverged[j]))


def _from_memo(rows: list[tuple], valid: np.ndarray, n_elements: int) -> ReachOutcome:
    n_arms = len(rows)
    captured = np.zeros(valid.shape, dtype=bool)
    for i, row in enumerate(rows):
        captured[i][valid[i]] = row[0]
    energy, sim_time = (np.array([row[k] for row in rows], dtype=np.float64) for k in (1, 4))
    activation = np.array([row[2] for row in rows]).reshape(n_arms, 3, n_elements - 1)
    shape = np.array([row[3] for row in rows]).reshape(n_arms, 2, n_elements + 1)
    contact = None
    if any(row[5] is not None for row in rows):
        contact = ReachContact.empty(n_arms, valid.shape[1])
        n = len(ReachContact.PER_ARM)
        for i, row in enumerate(rows):
            if row[5] is not None:
                for k, (field, value) in enumerate(zip(contact, row[5], strict=True)):
                    if k < n:
                        field[i] = value
                    else:
                        field[i][valid[i]] = value
    diverged = np.array([row[6] for row in rows], dtype=bool)
    return ReachOutcome(captured, energy, activation, shape, sim_time, contact, diverged)


def _sections_in_m(sections: np.ndarray, length: float) -> np.ndarray:
    """Obstacle sections from L0 to m (the kind column is left alone)."""
    out = sections * length
    out[..., 0] = sections[..., 0]
    return out


def _add_contact(contact: ReachContact, arms: np.ndarray, items: np.ndarray, hit: np.ndarray,
                 stats: dict, rows: np.ndarray, n_elements: int) -> None:
    """Fold one motor step's contact statistics (batch rows ``rows``; the arms ``arms`` going
    for ``items``) into ``contact``."""
    touched = stats["contact_steps"][rows] > 0
    contact.touched[arms, items] = touched
    contact.encounters[arms] += touched
    contact.overcome[arms] += touched & hit
    contact.reflex[arms] |= stats["reflex_steps"][rows] > 0
    contact.force[arms] = np.maximum(contact.force[arms], stats["max_force_n"][rows])
    s = np.where(touched, stats["first_contact_node"][rows] / n_elements, np.nan)
    contact.contact_s[arms] = np.fmin(contact.contact_s[arms], s)
