"""The stepper: one compiled call advances a batch of arms through a whole control interval.

Position Verlet (PyElastica's ``PositionVerlet``), per substep and per arm:

1. drift half a step: x += dt/2 v, theta += dt/2 omega;
2. loads at the midpoint: per node the external force (tip force, obstacle contact, optional
   drag) and, with the reflex on, the muscle loads of the reflex's activation
   (:mod:`octobench.sim.contact`); per element the strains, internal force (elastic + muscle
   tension), shear couple and unsteady-dilatation torque; per Voronoi point the bending + muscle
   couple;
3. kick: v += dt F / m, omega += dt e tau / J, then analytic damping and the clamp;
4. drift half a step; every HEALTH_CHECK_EVERY steps, the divergence check.

``prange`` runs over the batch once, at the top; nothing allocates inside the substep loop. The
arguments travel in the NamedTuples of :mod:`octobench.sim.bundles` (the axis convention is
written there).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from octobench.sim.bundles import arm_boundary, arm_contact, arm_drive, arm_rod
from octobench.sim.constants import HEALTH_CHECK_EVERY
from octobench.sim.contact import NO_SECTION, add_contact_forces, follow, reflex_activation
from octobench.sim.kernels import (
    add_fluid_drag,
    apply_clamp,
    drift,
    element_loads,
    health_check,
    kick,
    sync_directors,
    voronoi_couples,
)
from octobench.sim.muscles import muscle_loads


@njit(cache=True, error_model="numpy")
def ramp_fraction(elapsed, ramp_time):
    """How far (0..1) a linear activation ramp of ``ramp_time`` s is after ``elapsed`` s."""
    if ramp_time <= 0.0 or elapsed >= ramp_time:
        return 1.0
    return elapsed / ramp_time


@njit(cache=True, error_model="numpy")
def blend(start, target, fraction, out):
    """out = start + fraction (target - start): muscle loads are linear in the activations."""
    for j in range(out.shape[0]):
        out[j] = start[j] + fraction * (target[j] - start[j])


@njit(cache=True, error_model="numpy")
def advance_arm(p, rod, drive, ends, contact, reflex, n_steps, dt, status):
    """Advance one arm by ``n_steps`` steps of ``dt``; ``status`` (3,) receives (code, step,
    value) of a failed health check, code 0 when none failed.

    The bundles are one arm's (:mod:`octobench.sim.bundles` without the batch axis): ``rod``
    (:class:`RodArrays`) is integrated in place; ``drive`` (:class:`MuscleDrive`) ramps the
    muscle loads linearly from ``*_start`` to ``*_target`` over ``ramp_time`` s, of which
    ``ramp_elapsed`` have passed (evaluated at each step's midpoint); ``ends``
    (:class:`BoundaryConditions`) holds the clamped end and the tip force. With
    ``contact.reflex_on`` the loads follow the ramped ``alpha_*`` plus ``contact.reflex_offset``,
    the reflex's change to it, which tracks the reflex's command at a full swing per
    ``reflex.muscle_time`` s (:class:`ReflexSettings`; the reflex signal is instantaneous, the
    muscles are not: a step change would whip the thin tip past the strain bounds); without
    contact the offset decays to 0 at that rate and the prescribed ramp runs unchanged.
    ``contact.obstacles`` (K, 5) are the sections in the arm's plane; ``contact.stats``
    accumulates :data:`~octobench.sim.contact.CONTACT_STATS`. On a failed health check the arm
    stops where it is (the caller restores the batch)."""
    x = rod.position
    v = rod.velocity
    theta = rod.theta
    omega = rod.omega
    director = rod.director
    tension_start = drive.tension_start
    tension_target = drive.tension_target
    couple_start = drive.couple_start
    couple_target = drive.couple_target
    alpha_start = drive.alpha_start
    alpha_target = drive.alpha_target
    ramp_elapsed = drive.ramp_elapsed
    ramp_time = drive.ramp_time
    tip_force = ends.tip_force
    obstacles = contact.obstacles
    reflex_offset = contact.reflex_offset
    stats = contact.stats
    n = theta.shape[0]
    muscle_tension = tension_target.copy()
    muscle_couple = couple_target.copy()
    stress = np.zeros((2, n))
    couple = np.zeros(n - 1)
    element_torque = np.zeros(n)
    length = np.zeros(n)
    dilatation = np.zeros(n)
    external_force = np.zeros((2, n + 1))
    dt_inv_mass = dt * p.inv_mass
    dt_inv_inertia = dt * p.inv_inertia
    node_decay = np.exp(-0.5 * p.node_damping_rate * dt)
    element_decay = np.exp(-0.5 * p.element_damping_rate * dt)
    drag = p.drag_normal > 0.0 or p.drag_tangential > 0.0
    has_obstacles = False
    for k in range(obstacles.shape[0]):
        has_obstacles |= obstacles[k, 0] != NO_SECTION
    offset = False
    for m in range(3):
        for k in range(reflex_offset.shape[1]):
            offset |= reflex_offset[m, k] != 0.0
    # without obstacles the reflex never fires
    reflex_on = contact.reflex_on and (has_obstacles or offset)
    alpha_now = alpha_target.copy()
    alpha_reflex = alpha_target.copy()
    max_change = dt / reflex.muscle_time if reflex.muscle_time > 0.0 else 1.0
    tracking = True  # the offset differs from the reflex's command
    h = 0.5 * dt
    sync_directors(theta, director)
    status[0] = 0.0
    blended = False
    for step in range(n_steps):
        ramping = ramp_elapsed + step * dt < ramp_time
        if ramping:
            fraction = ramp_fraction(ramp_elapsed + (step + 0.5) * dt, ramp_time)
            if reflex_on:
                for m in range(3):
                    blend(alpha_start[m], alpha_target[m], fraction, alpha_now[m])
            else:
                blend(tension_start, tension_target, fraction, muscle_tension)
                blend(couple_start, couple_target, fraction, muscle_couple)
            blended = True
        elif blended:
            if reflex_on:
                alpha_now[:] = alpha_target
            else:
                muscle_tension[:] = tension_target
                muscle_couple[:] = couple_target
        drift(x, v, theta, omega, director, h)
        if drag or has_obstacles or step == 0:
            external_force[:] = 0.0
            external_force[0, n] = tip_force[0]
            external_force[1, n] = tip_force[1]
        if has_obstacles:
            first, side, deepest, total = add_contact_forces(
                x, v, director, obstacles, p.node_radius, p.contact_stiffness, p.contact_damping,
                external_force)
            if first >= 0:
                stats[0] += 1.0
                stats[1] += 1.0 if reflex_on else 0.0
                stats[2] = max(stats[2], deepest)
                stats[3] = max(stats[3], total)
                stats[4] = min(stats[4], first)
            if reflex_on:
                if first >= 0 or ramping or blended or tracking:
                    reflex_activation(alpha_now, first, side, reflex.increase, alpha_reflex)
                    tracking = follow(alpha_reflex, alpha_now, max_change, reflex_offset)
                    muscle_loads(alpha_reflex, p.lm_force, p.tm_force, p.lm_couple,
                                 muscle_tension, muscle_couple)
        if not ramping:
            blended = False
        element_loads(x, v, omega, director, p.inv_rest_length, p.axial_stiffness,
                      p.shear_stiffness, p.inertia, muscle_tension, stress, length, dilatation,
                      element_torque)
        voronoi_couples(theta, length, p.inv_rest_voronoi_length, p.bend_stiffness,
                        muscle_couple, couple)
        if drag:
            add_fluid_drag(x, v, length, p.element_radius, p.drag_normal, p.drag_tangential,
                           external_force)
        kick(stress, couple, element_torque, external_force, dilatation, dt_inv_mass,
             dt_inv_inertia, node_decay, element_decay, v, omega)
        apply_clamp(ends.clamped_end, v, omega)
        drift(x, v, theta, omega, director, h)
        if step % HEALTH_CHECK_EVERY == HEALTH_CHECK_EVERY - 1 or step == n_steps - 1:
            code, value = health_check(x, director, omega, theta, dilatation, p.inv_rest_length, h)
            if code != 0:
                status[0] = code
                status[1] = step + 1
                status[2] = value
                return


@njit(cache=True, parallel=True, error_model="numpy")
def advance_batch(p, rod, drive, ends, contact, reflex, n_steps, dt, status, active):
    """Advance every arm b of the batch with ``active[b]`` (B,) by ``n_steps`` steps of ``dt``;
    the others stay as they are. The bundles (:class:`RodArrays`, :class:`MuscleDrive`,
    :class:`BoundaryConditions`, :class:`ContactArrays`) carry the batch axis first,
    ``reflex`` (:class:`ReflexSettings`) is shared; ``status`` (B, 3) as in :func:`advance_arm`."""
    for b in prange(rod.position.shape[0]):
        if not active[b]:
            continue
        advance_arm(p, arm_rod(rod, b), arm_drive(drive, b), arm_boundary(ends, b),
                    arm_contact(contact, b), reflex, n_steps, dt, status[b])


@njit(cache=True, error_model="numpy")
def contact_force_field(p, rod, obstacles, out):
    """The contact force on every node (B, 2, N+1) of the arms in state ``rod`` (a
    :class:`RodState` or :class:`RodArrays`) against ``obstacles`` (B, K, 5); zero without
    contact."""
    x = rod.position
    v = rod.velocity
    theta = rod.theta
    director = np.empty((2, theta.shape[1]))
    for b in range(x.shape[0]):
        out[b] = 0.0
        sync_directors(theta[b], director)
        add_contact_forces(x[b], v[b], director, obstacles[b], p.node_radius,
                           p.contact_stiffness, p.contact_damping, out[b])


@njit(cache=True, error_model="numpy")
def energies(p, rod, out):
    """Kinetic and elastic energy (J) of each arm of state ``rod`` (a :class:`RodState` or
    :class:`RodArrays`): out[b] = (translational, rotational, stretch and shear, bending).
    Elastic terms are PyElastica's quadratic forms, 1/2 sigma.S sigma l0 and 1/2 B kappa^2 l0_v
    (no muscle work)."""
    x = rod.position
    v = rod.velocity
    theta = rod.theta
    omega = rod.omega
    for b in range(x.shape[0]):
        kin_t = 0.0
        for i in range(x.shape[2]):
            kin_t += 0.5 * (v[b, 0, i] ** 2 + v[b, 1, i] ** 2) / p.inv_mass[i]
        kin_r = 0.0
        shear = 0.0
        n = theta.shape[1]
        for j in range(n):
            kin_r += 0.5 * omega[b, j] ** 2 / p.inv_inertia[j]
            c = math.cos(theta[b, j])
            s = math.sin(theta[b, j])
            ex = x[b, 0, j + 1] - x[b, 0, j]
            ey = x[b, 1, j + 1] - x[b, 1, j]
            nu1 = (ex * c + ey * s) / p.rest_length[j] - 1.0
            nu2 = (-ex * s + ey * c) / p.rest_length[j]
            shear += 0.5 * (p.axial_stiffness[j] * nu1**2 + p.shear_stiffness[j] * nu2**2) \
                * p.rest_length[j]
        bend = 0.0
        for k in range(n - 1):
            kappa = (theta[b, k + 1] - theta[b, k]) / p.rest_voronoi_length[k]
            bend += 0.5 * p.bend_stiffness[k] * kappa**2 * p.rest_voronoi_length[k]
        out[b, 0] = kin_t
        out[b, 1] = kin_r
        out[b, 2] = shear
        out[b, 3] = bend
