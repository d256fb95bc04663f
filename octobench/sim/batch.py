"""`ArmBatch`: the Python face of the simulator, B arms advanced together by one compiled call.

The arrays live in the NamedTuples of :mod:`octobench.sim.bundles` (the axis convention of
``octobench.sim`` is written there): batch first, element axis last, float64, SI units.

>>> import numpy as np
>>> from octobench.sim import ArmBatch, ArmConfig
>>> arms = ArmBatch(ArmConfig(), n_arms=2)
>>> alpha = np.zeros((2, 3, 99)); alpha[0, 0] = 0.3      # arm 0: LM1 at 30 %
>>> arms.set_activations(alpha)
>>> arms.advance(0.5)                                      # 0.5 s of simulated time
>>> arms.tip_positions.shape
(2, 2)
"""

from __future__ import annotations

import math

import numpy as np

from octobench.sim.arm_contact import ArmContact
from octobench.sim.bundles import (
    BoundaryConditions,
    ContactArrays,
    MuscleDrive,
    ReflexSettings,
    RodArrays,
    RodState,
)
from octobench.sim.config import ArmConfig
from octobench.sim.constants import STABILITY_LIMIT_DT
from octobench.sim.contact import CONTACT_STATS
from octobench.sim.errors import SimulationDivergedError
from octobench.sim.kernels import HEALTH_QUANTITIES
from octobench.sim.muscles import muscle_loads
from octobench.sim.rod import rod_parameters
from octobench.sim.settle import SettleProgress, SettleSettings, settle_batch
from octobench.sim.statics import static_map
from octobench.sim.stepper import (
    advance_batch,
    blend,
    energies,
    ramp_fraction,
)
from octobench.sim.validation import (
    as_batch,
    check_activations,
    check_duration,
    check_finite,
    check_indices,
)

BASE, TIP = 0, 1
_CLAMP_CODES = {"base": BASE, "tip": TIP}


class ArmBatch(ArmContact):
    """B planar Cosserat arms (docs/model.md 1.3) with muscles, a clamped end and an optional tip force.

    Every arm starts straight and at rest, its base at ``base_position`` (m) pointing along
    ``base_angle`` (rad). Activations, tip forces, the clamped end, the obstacles and the reflex
    are held until changed; :meth:`advance` integrates all arms over a duration in one compiled
    call.
    """

    def __init__(self, config: ArmConfig | None = None, n_arms: int = 1,
                 base_position: np.ndarray | None = None,
                 base_angle: np.ndarray | float | None = None) -> None:
        if not isinstance(n_arms, (int, np.integer)) or isinstance(n_arms, bool) or n_arms < 1:
            raise ValueError(f"n_arms = {n_arms!r} is invalid: expected an integer >= 1")
        self.config = config if config is not None else ArmConfig()
        if not isinstance(self.config, ArmConfig):
            raise TypeError(f"config must be an ArmConfig, got {type(self.config).__name__}")
        self.params = rod_parameters(self.config)
        self.n_arms = int(n_arms)
        n = self.config.n_elements
        self._n = n
        # The stepper's bundles (octobench.sim.bundles), held for the batch's lifetime; only
        # set_obstacles replaces an array (the obstacles grow), and set_reflex the settings.
        self._rod = RodArrays(
            position=np.zeros((n_arms, 2, n + 1)), velocity=np.zeros((n_arms, 2, n + 1)),
            theta=np.zeros((n_arms, n)), omega=np.zeros((n_arms, n)),
            director=np.zeros((n_arms, 2, n)))
        self._state = RodState(*self._rod[:4])  # the same arrays, without the director cache
        self._drive = MuscleDrive(
            tension_start=np.zeros((n_arms, n)), tension_target=np.zeros((n_arms, n)),
            couple_start=np.zeros((n_arms, n - 1)), couple_target=np.zeros((n_arms, n - 1)),
            alpha_start=np.zeros((n_arms, 3, n - 1)), alpha_target=np.zeros((n_arms, 3, n - 1)),
            ramp_elapsed=np.zeros(n_arms), ramp_time=np.zeros(n_arms))
        self._ends = BoundaryConditions(tip_force=np.zeros((n_arms, 2)),
                                        clamped_end=np.zeros(n_arms, dtype=np.int64))
        self._contact = ContactArrays(
            obstacles=np.zeros((n_arms, 0, 5)), reflex_on=np.zeros(n_arms, dtype=np.bool_),
            reflex_offset=np.zeros((n_arms, 3, n - 1)),
            stats=np.zeros((n_arms, len(CONTACT_STATS))))
        self._reflex = ReflexSettings(increase=0.0, muscle_time=0.5)
        self._time = np.zeros(n_arms)
        self.reset(base_position=base_position, base_angle=base_angle)

    # ---- set-up -------------------------------------------------------------------------------
    def reset(self, indices: object = None, base_position: np.ndarray | None = None,
              base_angle: np.ndarray | float | None = None) -> None:
        """Make the selected arms straight, at rest, unactivated, base-clamped, at time 0, with
        no obstacles, the reflex off and the contact statistics cleared."""
        idx = check_indices(indices, self.n_arms)
        k = idx.size
        pos = np.zeros((k, 2)) if base_position is None else check_finite(
            np.broadcast_to(np.asarray(base_position, dtype=np.float64), (k, 2)).copy(),
            "base_position", (k, 2))
        ang = np.zeros(k) if base_angle is None else check_finite(
            np.broadcast_to(np.asarray(base_angle, dtype=np.float64), (k,)).copy(),
            "base_angle", (k,))
        s = np.concatenate([[0.0], np.cumsum(self.params.rest_length)])
        direction = np.stack([np.cos(ang), np.sin(ang)], axis=1)
        self._state.position[idx] = pos[:, :, None] + direction[:, :, None] * s[None, None, :]
        self._state.velocity[idx] = 0.0
        self._state.theta[idx] = ang[:, None]
        self._state.omega[idx] = 0.0
        d, c = self._drive, self._contact
        for array in (d.alpha_target, d.alpha_start, d.tension_start, d.tension_target,
                      d.couple_start, d.couple_target, c.reflex_offset, c.obstacles):
            array[idx] = 0.0
        c.reflex_on[idx] = False
        self.reset_contact_stats(idx)
        d.ramp_elapsed[idx] = 0.0
        self._ends.tip_force[idx] = 0.0
        self._ends.clamped_end[idx] = BASE
        self._time[idx] = 0.0

    def set_activations(self, activations: np.ndarray, indices: object = None,
                        ramp_time: float | None = None) -> None:
        """Command muscle activations (B, 3, N-1) in [0, 1] (rows LM1, LM2, TM) from now on.

        The muscles move from their present activation to the commanded one linearly over
        ``ramp_time`` seconds of simulated time (default ``config.activation_ramp_time``; a
        stand-in for muscle activation dynamics; 0 gives a step). A single (3, N-1) profile is
        applied to every selected arm."""
        if ramp_time is None:
            ramp_time = self.config.activation_ramp_time
        if not (isinstance(ramp_time, (int, float)) and math.isfinite(ramp_time) and ramp_time >= 0):
            raise ValueError(f"ramp_time = {ramp_time!r} is invalid: expected a finite number >= 0 s")
        idx = check_indices(indices, self.n_arms)
        alpha = as_batch(activations, "activations", 2)
        if alpha.shape[0] == 1 and idx.size > 1:  # one profile for every selected arm
            alpha = np.repeat(alpha, idx.size, axis=0)
        alpha = check_activations(alpha, self._n - 1, idx.size)
        d = self._drive
        for row, b in enumerate(idx):
            fraction = ramp_fraction(d.ramp_elapsed[b], d.ramp_time[b])
            blend(d.tension_start[b], d.tension_target[b], fraction, d.tension_start[b])
            blend(d.couple_start[b], d.couple_target[b], fraction, d.couple_start[b])
            for m in range(3):
                blend(d.alpha_start[b, m], d.alpha_target[b, m], fraction, d.alpha_start[b, m])
            muscle_loads(alpha[row], self.params.lm_force, self.params.tm_force,
                         self.params.lm_couple, d.tension_target[b], d.couple_target[b])
        d.ramp_elapsed[idx] = 0.0
        d.ramp_time[idx] = ramp_time
        d.alpha_target[idx] = alpha

    def set_tip_force(self, force: np.ndarray, indices: object = None) -> None:
        """Hold an external force (B, 2) in N on each selected arm's tip node."""
        idx = check_indices(indices, self.n_arms)
        self._ends.tip_force[idx] = check_finite(as_batch(force, "force", 1), "force", (idx.size, 2))

    def set_clamped_end(self, end: str, indices: object = None) -> None:
        """Clamp the ``"base"`` (reaching) or the ``"tip"`` (second half of a crawl, docs/model.md 4.2).

        The newly clamped node and element stop where they are; the other end becomes free.
        With the tip clamped, the 1 mm tip element carries the inertia of the whole arm, and
        PyElastica's stretch force E A (e - 1) / e saturates at E A: relaxing a full TM extension
        diverges with a 0.1 s ramp at any dt and holds with ``set_activations(..., ramp_time=0.5)``
        (``tests/sim/test_invariants.py``)."""
        if end not in _CLAMP_CODES:
            raise ValueError(f"end = {end!r} is invalid: expected one of {sorted(_CLAMP_CODES)}")
        idx = check_indices(indices, self.n_arms)
        code = _CLAMP_CODES[end]
        self._ends.clamped_end[idx] = code
        node, element = (0, 0) if code == BASE else (self._n, self._n - 1)
        self._state.velocity[idx, :, node] = 0.0
        self._state.omega[idx, element] = 0.0

    def set_state(self, state: RodState, indices: object = None) -> None:
        """Overwrite the dynamic state of the selected arms (validated, copied)."""
        idx = check_indices(indices, self.n_arms)
        k, n = idx.size, self._n
        shapes = {"position": (k, 2, n + 1), "velocity": (k, 2, n + 1), "theta": (k, n),
                  "omega": (k, n)}
        checked = [check_finite(np.asarray(getattr(state, f), dtype=np.float64), f"state.{f}", s)
                   for f, s in shapes.items()]
        for target, value in zip(self._state, checked, strict=True):
            target[idx] = value

    def set_static_equilibrium(self, indices: object = None) -> None:
        """Put the selected arms at rest in the static equilibrium of their commanded activations
        (any activation ramp is completed), keeping each base where it is (docs/model.md 1.4)."""
        idx = check_indices(indices, self.n_arms)
        d = self._drive
        d.tension_start[idx] = d.tension_target[idx]
        d.couple_start[idx] = d.couple_target[idx]
        d.alpha_start[idx] = d.alpha_target[idx]
        shape = static_map(self.params, d.alpha_target[idx],
                           self._state.position[idx, :, 0], self._state.theta[idx, 0])
        self.set_state(RodState(shape.centreline, np.zeros_like(shape.centreline),
                                shape.theta, np.zeros_like(shape.theta)), idx)

    # ---- time stepping ------------------------------------------------------------------------
    def advance(self, duration: float) -> None:
        """Integrate every arm over ``duration`` seconds in ceil(duration / dt) equal steps
        (so the step never exceeds ``config.dt``).

        Raises :class:`SimulationDivergedError` naming the arm that diverged first, the time and
        the quantity; the whole batch is then restored to its state before the call."""
        check_duration(duration, "duration")
        if duration == 0:
            return
        backup = self._backup()
        self._integrate(duration, backup)

    def advance_until_settled(self, max_duration: float, sample_every: float,
                              settle_speed: float, min_duration: float = 0.0
                              ) -> tuple[np.ndarray, np.ndarray]:
        """Advance each arm in samples of ``sample_every`` s until none of its nodes moves faster
        than ``settle_speed`` (m/s), but at least ``min_duration`` and at most ``max_duration`` s;
        an arm that has settled is held where it is while the others go on, so each arm's motion
        is independent of the rest of the batch.

        Returns the tip of every arm at the end of each sample, (S, B, 2) in m (a settled arm's
        tip repeats), and the time each arm advanced (B,). The whole call is one compiled call,
        ``prange`` over the arms (:func:`~octobench.sim.settle.settle_batch`), bit for bit a loop
        of :meth:`advance` calls of one sample each; on divergence the whole batch is restored to
        its state before the call and the error names the failure that loop would meet first."""
        for name, value in (("max_duration", max_duration), ("sample_every", sample_every),
                            ("settle_speed", settle_speed), ("min_duration", min_duration)):
            check_duration(value, name)
        if sample_every == 0:
            raise ValueError("sample_every = 0 is invalid: expected a finite number > 0 s")
        n_samples = max(1, math.ceil(max_duration / sample_every - 1e-9))
        progress = SettleProgress.zeros(self.n_arms)
        tips = self.advance_settling(progress, np.arange(self.n_arms), n_samples, n_samples,
                                     sample_every, settle_speed, min_duration)
        return tips, progress.elapsed

    def advance_settling(self, progress: SettleProgress, rows: np.ndarray, max_samples: int,
                         slice_samples: int, sample_every: float, settle_speed: float,
                         min_duration: float) -> np.ndarray:
        """:meth:`advance_until_settled` by slices, for callers that change one arm's commands
        while others move: advance the arms ``rows`` by at most ``slice_samples`` samples each
        within their settle runs of at most ``max_samples`` samples, which ``progress`` records
        (:class:`~octobench.sim.settle.SettleProgress`: ``restart`` an arm's run after commanding
        it). Arms are independent, so an arm's motion is bit for bit the same however its run is
        sliced. Returns the tips (S, B, 2) in m after each sample of the call (meaningful in
        ``rows`` only; an arm's repeats after its last sample). Arguments are trusted (no
        checks); on divergence the batch and ``progress`` are restored and the error names the
        failure a sample-by-sample loop would meet first."""
        rows = np.asarray(rows, dtype=np.int64)
        n_steps, dt = self._substeps(sample_every)
        tips = np.empty((slice_samples, self.n_arms, 2))
        status = np.zeros((self.n_arms, 4))
        backup = self._backup(rows)
        saved = [a[rows] for a in progress]
        settings = SettleSettings(n_steps, dt, float(sample_every), int(max_samples),
                                  int(slice_samples), float(settle_speed), float(min_duration))
        ran = settle_batch(self.params, self._rod, self._drive, self._ends, self._contact,
                           self._reflex, settings, rows, self._time, progress, tips, status)
        failed = rows[status[rows, 0] != 0]
        if failed.size:
            for target, value in zip(progress, saved, strict=True):
                target[rows] = value
            first = failed[np.lexsort((failed, status[failed, 1], status[failed, 3]))[0]]
            self._fail(first, status[first, :3], dt, backup)
        return tips[:ran]

    def _backup(self, rows: np.ndarray | slice = slice(None)) -> tuple:
        """What a call changes in the arms ``rows`` (default all): restored when it diverges."""
        return (rows, [a[rows].copy() for a in self._changed()])

    def _changed(self) -> tuple:
        """The arrays a compiled call writes."""
        return (*self._state, self._time, self._drive.ramp_elapsed, self._contact.stats,
                self._contact.reflex_offset)

    def _integrate(self, duration: float, backup: tuple,
                   active: np.ndarray | None = None) -> None:
        """One compiled call over ``duration`` for the ``active`` arms (default all); on
        divergence restore ``backup`` and raise."""
        n_steps, dt = self._substeps(duration)
        status = np.zeros((self.n_arms, 3))
        if active is None:
            active = np.ones(self.n_arms, dtype=np.bool_)
        advance_batch(self.params, self._rod, self._drive, self._ends, self._contact,
                      self._reflex, n_steps, dt, status, active)
        failed = np.flatnonzero(status[:, 0])
        if failed.size:
            arm = int(failed[np.argmin(status[failed, 1])])  # the earliest to diverge
            self._fail(arm, status[arm], dt, backup)
        self._time[active] += duration
        self._drive.ramp_elapsed[active] += duration

    def _substeps(self, duration: float) -> tuple[int, float]:
        """ceil(duration / dt) equal substeps of at most ``config.dt``: (count, length)."""
        n_steps = max(1, math.ceil(duration / self.config.dt - 1e-9))
        return n_steps, duration / n_steps

    def _fail(self, arm: int, status: np.ndarray, dt: float, backup: tuple) -> None:
        """Restore ``backup`` and raise the divergence of ``arm``: ``status`` is (code, substep,
        value) of its failed health check, the substep counted from its clock's present time."""
        code, step, value = status
        t_fail = self._time[arm] + step * dt
        rows, arrays = backup
        for target, saved in zip(self._changed(), arrays, strict=True):
            target[rows] = saved
        raise SimulationDivergedError(
            int(arm), float(t_fail), HEALTH_QUANTITIES[int(code)], float(value),
            f"dt = {dt:.3g} s; the explicit stability limit of the default arm is about "
            f"{STABILITY_LIMIT_DT:.2g} s. The batch was restored to its state before the call.")

    # ---- read-out (copies) --------------------------------------------------------------------
    @property
    def state(self) -> RodState:
        return self._state.copy()

    @property
    def time(self) -> np.ndarray:
        """(B,) simulated time since each arm's reset (s)."""
        return self._time.copy()

    @property
    def activations(self) -> np.ndarray:
        return self._drive.alpha_target.copy()

    @property
    def clamped_end(self) -> list[str]:
        return ["base" if c == BASE else "tip" for c in self._ends.clamped_end]

    @property
    def centrelines(self) -> np.ndarray:
        """(B, 2, N+1) node positions (m)."""
        return self._state.position.copy()

    @property
    def tip_positions(self) -> np.ndarray:
        """(B, 2) tip node positions (m)."""
        return self._state.position[:, :, -1].copy()

    @property
    def velocities(self) -> np.ndarray:
        """(B, 2, N+1) node velocities (m/s)."""
        return self._state.velocity.copy()

    def energies(self) -> dict[str, np.ndarray]:
        """Per-arm energies (J): ``kinetic``, ``elastic`` and ``total`` (B,) each, plus the parts
        ``translational``, ``rotational``, ``stretch_shear`` and ``bending``."""
        out = np.zeros((self.n_arms, 4))
        energies(self.params, self._state, out)
        parts = dict(zip(("translational", "rotational", "stretch_shear", "bending"), out.T, strict=True))
        parts["kinetic"] = out[:, 0] + out[:, 1]
        parts["elastic"] = out[:, 2] + out[:, 3]
        parts["total"] = parts["kinetic"] + parts["elastic"]
        return parts
