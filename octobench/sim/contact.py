"""Contact with rigid obstacles and the local sensory reflex (docs/model.md 6), as compiled kernels.

An obstacle is given to each arm as the section its plane cuts, one row ``[kind, p0, p1, p2, p3]``
in the arm's plane coordinates (m): :data:`CIRCLE` ``(x_c, y_c, radius, -)`` (a sphere's section)
or :data:`RECTANGLE` ``(x_min, x_max, y_min, y_max)`` (an axis-aligned box's); :data:`NO_SECTION`
rows are ignored, so one padded (K, 5) array serves every arm.

- Contact: node i of radius r_i at distance d from the surface (negative inside) overlaps by
  r_i - d; while it does, a penalty spring-damper pushes it out along the outward normal n with
  max(0, k_i (r_i - d) - c_i v.n), never pulling (frictionless: the arm can slide along).
- Reflex (paper Sec. "Foraging with four arms", docs/model.md 6): when a node senses contact, at the most
  proximal contact node s_c the muscles distal to s_c (s_c included) relax, and on the proximal
  part the longitudinal muscle on the contact side (LM1 when the obstacle is on the +b side)
  gets ``increase`` more activation (capped at 1) while the other two relax. The waves are
  instantaneous: the reflex's command follows the contact state at every time step. The
  muscles follow the command at a bounded rate (:func:`follow`), as an offset on the prescribed
  activation that decays to 0 once contact ends.
"""

from __future__ import annotations

import math

from numba import njit

from octobench.sim.muscles import LM1, LM2, TM

NO_SECTION, CIRCLE, RECTANGLE = 0, 1, 2
#: Contact read-out accumulated over a call, per arm (``ArmBatch.contact_stats``).
CONTACT_STATS = ("contact_steps", "reflex_steps", "max_penetration_m", "max_force_n",
                 "first_contact_node")

_inline = njit(cache=True, error_model="numpy", inline="always")
_jit = njit(cache=True, error_model="numpy")


@_inline
def section_distance(row, px, py):
    """Signed distance (m, negative inside) from (px, py) to a section's surface, and the
    outward unit normal at the closest surface point."""
    if row[0] == CIRCLE:
        dx = px - row[1]
        dy = py - row[2]
        dist = math.sqrt(dx * dx + dy * dy)
        if dist == 0.0:
            return -row[3], 0.0, 1.0
        return dist - row[3], dx / dist, dy / dist
    cx = 0.5 * (row[1] + row[2])
    cy = 0.5 * (row[3] + row[4])
    sx = 1.0 if px >= cx else -1.0
    sy = 1.0 if py >= cy else -1.0
    qx = abs(px - cx) - 0.5 * (row[2] - row[1])
    qy = abs(py - cy) - 0.5 * (row[4] - row[3])
    if qx > 0.0 or qy > 0.0:
        ox = max(qx, 0.0)
        oy = max(qy, 0.0)
        dist = math.sqrt(ox * ox + oy * oy)
        return dist, sx * ox / dist, sy * oy / dist
    if qx > qy:
        return qx, sx, 0.0
    return qy, 0.0, sy


@_jit
def add_contact_forces(x, v, director, obstacles, node_radius, stiffness, damping,
                       external_force):
    """Add the penalty force of every overlapping (node, section) pair to ``external_force``.

    Returns (most proximal contact node or -1, its contact-side muscle LM1 or LM2, deepest
    overlap (m), total normal force (N))."""
    first = -1
    side = LM1
    deepest = 0.0
    total = 0.0
    n_nodes = x.shape[1]
    for i in range(n_nodes):
        r = node_radius[i]
        for k in range(obstacles.shape[0]):
            if obstacles[k, 0] == NO_SECTION:
                continue
            d, nx, ny = section_distance(obstacles[k], x[0, i], x[1, i])
            overlap = r - d
            if overlap <= 0.0:
                continue
            f = stiffness[i] * overlap - damping[i] * (v[0, i] * nx + v[1, i] * ny)
            if f > 0.0:
                external_force[0, i] += f * nx
                external_force[1, i] += f * ny
                total += f
            deepest = max(deepest, overlap)
            if first < 0:
                first = i
                j = min(i, n_nodes - 2)  # the element starting at the node (the tip: the last)
                # The obstacle lies on the +b side when the outward normal points along -b.
                side = LM1 if director[1, j] * nx - director[0, j] * ny > 0.0 else LM2
    return first, side, deepest, total


@_jit
def reflex_activation(alpha, first, side, increase, out):
    """``out`` = the reflex's activation (3, N-1) for prescribed ``alpha`` and contact at node
    ``first`` (Voronoi point k sits at node k + 1); ``first`` < 0 copies ``alpha``."""
    other = LM2 if side == LM1 else LM1
    for k in range(alpha.shape[1]):
        if first < 0:
            out[LM1, k] = alpha[LM1, k]
            out[LM2, k] = alpha[LM2, k]
            out[TM, k] = alpha[TM, k]
        elif k + 1 < first:
            out[side, k] = min(1.0, alpha[side, k] + increase)
            out[other, k] = 0.0
            out[TM, k] = 0.0
        else:
            out[LM1, k] = 0.0
            out[LM2, k] = 0.0
            out[TM, k] = 0.0


@_jit
def follow(command, prescribed, max_change, offset):
    """Move ``offset`` towards ``command - prescribed`` by at most ``max_change`` per entry and
    overwrite ``command`` with the muscles' activation, ``prescribed + offset`` in [0, 1]; True
    while some entry has not arrived."""
    behind = False
    for m in range(command.shape[0]):
        for k in range(command.shape[1]):
            gap = command[m, k] - prescribed[m, k] - offset[m, k]
            if gap > max_change:
                offset[m, k] += max_change
                behind = True
            elif gap < -max_change:
                offset[m, k] -= max_change
                behind = True
            else:
                offset[m, k] = command[m, k] - prescribed[m, k]
            command[m, k] = min(1.0, max(0.0, prescribed[m, k] + offset[m, k]))
    return behind
