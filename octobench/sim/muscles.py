"""Muscle loads of docs/model.md 1.2 (paper eq. muscle_forces and the LM couple), shared by the dynamic
stepper and the static map so both integrate one definition.

Activations ``alpha`` have shape (3, N-1): rows LM1 (top, +b side), LM2 (bottom, -b side), TM, on
the Voronoi points. An element takes the mean of its two neighbouring points; the two end elements
take half of their one neighbour.
"""

from __future__ import annotations

from numba import njit

LM1, LM2, TM = 0, 1, 2


@njit(cache=True, error_model="numpy")
def muscle_loads(alpha, lm_force, tm_force, lm_couple, tension, couple):
    """Fill the muscle tension per element and the rest muscle couple per Voronoi point.

    ``tension[j]`` (N, positive compresses the arm): sum_m T_m alpha_m sigma_m A_m with T = +1 for
    LM1, LM2 and T = -1 for TM. ``couple[k]`` (N m): phi sigma A (alpha_LM1 - alpha_LM2) at rest;
    the stepper divides it by sqrt(e_v) (the offset phi shrinks with the radius, r / sqrt(e)).
    Sign: a positive couple curls the arm towards +b (LM1 curls it up).
    """
    n = tension.shape[0]
    for j in range(n):
        lm = 0.0
        tm = 0.0
        if j > 0:
            lm += alpha[LM1, j - 1] + alpha[LM2, j - 1]
            tm += alpha[TM, j - 1]
        if j < n - 1:
            lm += alpha[LM1, j] + alpha[LM2, j]
            tm += alpha[TM, j]
        tension[j] = 0.5 * (lm * lm_force[j] - tm * tm_force[j])
    for k in range(n - 1):
        couple[k] = lm_couple[k] * (alpha[LM1, k] - alpha[LM2, k])
