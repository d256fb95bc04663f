"""Numerical constants and tolerances of the simulator, in one place.

numba freezes these into the compiled kernels and its on-disk cache does not notice when they
change: after editing this file, delete ``octobench/sim/__pycache__`` (``make clean-cache``).

Physical defaults live in :class:`octobench.sim.config.ArmConfig`; this module holds the numbers
that are properties of the *numerics*: the default time step, the stability limit it was chosen
against, and the bounds that declare a simulation diverged.
"""

from __future__ import annotations

#: Explicit stability limit of position Verlet for the default arm (s), rounded down. Measured by
#: :func:`octobench.validation.sim_studies.stability_limit` (``octobench validate sim --json``, field
#: ``measured_stability_limit_dt``: 3.46e-4 s): the largest dt, bisected to 1e-5 s, at which step
#: activations of full LM1 and of full TM from rest stay within the divergence bounds for 0.5 s.
STABILITY_LIMIT_DT = 3.4e-4

#: Default time step (s): 0.59 of the stability limit. The convergence study
#: (:func:`octobench.validation.sim_studies.dt_convergence_error`) runs a 2 s reach at this dt and at
#: REFERENCE_DT and takes the largest centreline difference over time and nodes: 6.0e-6 L0 with the
#: default 0.1 s activation ramp (9e-7 at dt = 5e-5, 7.2e-6 at 3e-4), and 3.4e-4 L0 for a step
#: activation (7.7e-5 at dt = 5e-5, 1.06e-3 at 3e-4): within DT_CONVERGENCE_TOL_L0 either way.
DEFAULT_DT = 2.0e-4

#: Reference time step of the convergence study (s): the authors' PyElastica setting.
REFERENCE_DT = 1.0e-5

#: Bound on the centreline difference between the default dt and REFERENCE_DT, in arm lengths.
DT_CONVERGENCE_TOL_L0 = 1.0e-3

#: Divergence bounds, checked every ``HEALTH_CHECK_EVERY`` steps: element dilatation e outside
#: [MIN_DILATATION, MAX_DILATATION], a shear strain |nu_2| above MAX_SHEAR, a bend angle between
#: neighbouring elements above MAX_BEND_ANGLE (rad), or any non-finite position.
MIN_DILATATION = 0.2
MAX_DILATATION = 5.0
MAX_SHEAR = 2.0
MAX_BEND_ANGLE = 3.0
HEALTH_CHECK_EVERY = 16

#: Bound on the director rotation in one half step, |omega dt / 2| (rad). The drift rotates the
#: director cache with an 11th-order Taylor series (no trig in the hot loop); its error is below
#: 2e-15 under this bound, and an element turning 0.3 rad in half a step has diverged anyway.
MAX_ROTATION_PER_STEP = 0.3
