"""Iterative energy shaping (docs/model.md 3.2, paper Sec. motor_primitives) and L-BFGS-B on the same cost.

Both minimise the one cost J of :mod:`octobench.control.cost` over activations alpha (3, N-1) in
[0, 1] (rows LM1, LM2, TM on the interior points), for a target q (2,) in m relative to the arm base
(base at the origin along +x):

    J = sum_k sum_m w_k (alpha_mk - alpha0_mk)^2 + MU_TIP |x_tip(alpha) - q|^2 / L0^2,  w = l0_v / L0.

**Gradient: one forward-backward sweep, O(N).** Forward is the static map itself
(:func:`octobench.sim.statics.static_arm`, so the shape is bit for bit the environment's): muscle
tension t_j and couple c_k, dilatation e_j = 1 / (1 + t_j / EA_j), Voronoi dilatation
e_v,k = (e_k l0_k + e_{k+1} l0_{k+1}) / (2 l0_v,k), curvature kappa_k = c_k e_v,k^(5/2) / B_k,
theta_{k+1} = theta_k + kappa_k l0_v,k, x_{j+1} = x_j + e_j l0_j (cos theta_j, sin theta_j).
Backward, with g = dJ/dx_tip = 2 MU_TIP (x_tip - q) / L0^2 (the internal-force costate, constant
along the arm because the static arm carries no distributed load):

- couple costate, integrated from the tip to the base: r_k = x_tip - x_{k+1} = r_{k+1} + step_{k+1}
  (step_j = x_{j+1} - x_j); rotating element j turns everything distal to it, so
  dJ/dkappa_k = l0_v,k g . R90 r_k = l0_v,k (g_y r_x - g_x r_y);
- through kappa: dJ/dc_k = dJ/dkappa_k e_v^(5/2) / B_k and dJ/de_v,k = dJ/dkappa_k (5/2) c_k e_v^(3/2) / B_k;
- dilatations: dJ/de_j = g . step_j / e_j + sum over its Voronoi points k in {j-1, j} of
  dJ/de_v,k l0_j / (2 l0_v,k); then dJ/dt_j = -dJ/de_j e_j^2 / EA_j;
- activations, through the element averaging of :func:`octobench.sim.muscles.muscle_loads`
  (t_j = (1/2) sum over the neighbouring points of (a_LM1 + a_LM2) F_j - a_TM T_j) and c_k = C_k
  (a_LM1,k - a_LM2,k): dJ/da_LM1,k = 2 w_k (a - a0) + (F_k dJ/dt_k + F_{k+1} dJ/dt_{k+1}) / 2
  + C_k dJ/dc_k; LM2 the same with -C_k; TM: 2 w_k (a - a0) - (T_k dJ/dt_k + T_{k+1} dJ/dt_{k+1}) / 2.

``tests/control/test_es.py`` checks it against torch autograd through the twin static map.

**ES** is the paper's scheme: from alpha0, alpha <- clip(alpha - step grad J, 0, 1) with a fixed step,
until tip_error = |q - x_tip| / L0 < tol (1e-4) or ``max_iterations`` updates (the paper sweeps 100,
1,000, 10,000). The whole loop is one compiled call; the batched form runs targets in parallel
(``prange``) through the very same per-target kernel, so it equals the single call bit for bit.
**L-BFGS-B** (scipy) is the optimiser a user would pick instead, on the same J and gradient.

All constants reach the kernels as arguments, none frozen into numba's on-disk cache: the arm's
:class:`~octobench.sim.rod.RodParameters` and an :class:`ESSettings` (docs/model.md 3.1, 3.2).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit, prange
from scipy.optimize import Bounds, minimize
from threadpoolctl import threadpool_limits

from octobench.control.cost import MU_TIP, activation_energy_weights
from octobench.sim import ArmConfig, RodParameters, rod_parameters
from octobench.sim.statics import static_arm
from octobench.sim.validation import as_batch, check_activations, check_finite

#: Fixed step of the ES projected-gradient update (J is dimensionless, alpha in [0, 1]), chosen from
#: the Lipschitz constant L of grad J (its largest Hessian eigenvalue) and a measured stability limit:
#: - L: finite differences of the adjoint gradient at 500 points (random smooth activations, the
#:   straight arm, ES iterates; reachable targets and targets up to 1.5 L0 away) gave a median largest
#:   eigenvalue of 254 and a maximum of 2,136 (on extended arms: the sensitivities grow as about e^7),
#:   so the classical bound 2 / L_max is 9.4e-4;
#: - stability: ES with a given step run for 10,000 iterations on 900 problems (300 reachable targets
#:   from a straight arm, 300 from random smooth alpha0, 300 targets uniform in a disc of 1.3 L0)
#:   lowered J at every iteration for steps up to 1.0e-3; from 1.1e-3 on, J rose on some problems.
#: ES_STEP = 0.8 x the measured limit (= 1.7 / L_max). Results barely depend on it below the limit
#: (median final J at 10,000 iterations from a straight arm: 0.0602 at 8e-4, 0.0601 at 1e-3).
ES_STEP = 8.0e-4

#: ES stops once the tip is within this distance of the target, in arm lengths (paper: 0.01%).
ES_TOL = 1.0e-4

#: Default iteration cap of ES (the paper's most accurate setting).
ES_MAX_ITERATIONS = 10_000

#: L-BFGS-B: total iteration cap, restarts after a premature stop, and the projected-gradient bound
#: that counts as converged (see :func:`lbfgsb`); reached problems end near 1e-8.
LBFGSB_MAX_ITERATIONS = 3000
LBFGSB_RESTARTS = 3
LBFGSB_PGTOL = 1e-6


class ESResult(NamedTuple):
    """Result of ES or L-BFGS-B: scalars for one target, arrays with a leading batch axis for a batch."""

    alpha: np.ndarray
    """(3, N-1) or (B, 3, N-1) activations in [0, 1], rows LM1, LM2, TM."""
    tip_error_L0: float | np.ndarray
    """|q - x_tip(alpha)| / L0."""
    cost: float | np.ndarray
    """J(alpha; alpha0, q)."""
    iterations: int | np.ndarray
    """ES: gradient updates taken; L-BFGS-B: its iterations (scipy's ``nit``)."""
    converged: bool | np.ndarray
    """ES: tip_error_L0 < tol was reached; L-BFGS-B: scipy reported success."""


class ESSettings(NamedTuple):
    """What ES reads beside the arm: the cost J's terms (docs/model.md 3.1) and the iteration's
    (3.2). L-BFGS-B reads only the cost's."""

    weights: np.ndarray
    """(N-1,) w = l0_v / L0, the activation cost's weights per interior point."""
    mu_tip: float
    """MU_TIP, the weight of the tip's miss."""
    length: float
    """L0, the arm's rest length (m)."""
    max_iterations: int
    """Cap on gradient updates."""
    step: float
    """The fixed step (:data:`ES_STEP`)."""
    tol: float
    """Stop once tip_error / L0 < tol."""


def es_settings(p: RodParameters, max_iterations: int = ES_MAX_ITERATIONS, step: float = ES_STEP,
                tol: float = ES_TOL) -> ESSettings:
    """The :class:`ESSettings` of arm ``p`` (typed as the kernels take them)."""
    return ESSettings(activation_energy_weights(p), MU_TIP, float(p.rest_length.sum()),
                      int(max_iterations), float(step), float(tol))


class _Work(NamedTuple):
    """Preallocated work arrays of one arm (N elements)."""

    tension: np.ndarray
    couple: np.ndarray
    dilatation: np.ndarray
    curvature: np.ndarray
    theta: np.ndarray
    centreline: np.ndarray
    d_dilatation: np.ndarray


@njit(cache=True, error_model="numpy")
def _make_work(n):
    return _Work(np.empty(n), np.empty(n - 1), np.empty(n), np.empty(n - 1), np.empty(n),
                 np.empty((2, n + 1)), np.empty(n))


@njit(cache=True, error_model="numpy")
def _activation_cost(weights, alpha, alpha0):
    total = 0.0
    for m in range(3):
        for k in range(weights.shape[0]):
            d = alpha[m, k] - alpha0[m, k]
            total += d * d * weights[k]
    return total


@njit(cache=True, error_model="numpy")
def _cost(p, settings, qx, qy, alpha, alpha0, w):
    """J and tip_error / L0 at ``alpha`` (forward sweep only)."""
    weights, mu_tip, length = settings.weights, settings.mu_tip, settings.length
    static_arm(p, alpha, 0.0, 0.0, 0.0, w.tension, w.couple, w.dilatation, w.curvature, w.theta,
               w.centreline)
    n = w.theta.shape[0]
    dx = w.centreline[0, n] - qx
    dy = w.centreline[1, n] - qy
    miss = (dx * dx + dy * dy) / (length * length)
    return _activation_cost(weights, alpha, alpha0) + mu_tip * miss, math.sqrt(miss)


@njit(cache=True, error_model="numpy")
def _cost_gradient(p, settings, qx, qy, alpha, alpha0, grad, w):
    """J and tip_error / L0 at ``alpha``; fills ``grad`` (3, N-1) with dJ/dalpha (module docstring);
    ``settings`` an :class:`ESSettings` or its fields as a plain tuple (lbfgsb's: cheaper to dispatch)."""
    settings = ESSettings(*settings)
    cost, tip_error = _cost(p, settings, qx, qy, alpha, alpha0, w)
    weights, mu_tip, length = settings.weights, settings.mu_tip, settings.length
    n = w.theta.shape[0]
    x = w.centreline
    scale = 2.0 * mu_tip / (length * length)
    gx = scale * (x[0, n] - qx)
    gy = scale * (x[1, n] - qy)
    l0 = p.rest_length
    l0v = p.rest_voronoi_length
    de = w.d_dilatation
    for j in range(n):  # direct effect of e_j on the tip: step_j / e_j is its sensitivity
        de[j] = (gx * (x[0, j + 1] - x[0, j]) + gy * (x[1, j + 1] - x[1, j])) / w.dilatation[j]
    rx = 0.0
    ry = 0.0
    for k in range(n - 2, -1, -1):  # costates from the tip to the base
        rx += x[0, k + 2] - x[0, k + 1]
        ry += x[1, k + 2] - x[1, k + 1]
        d_kappa = l0v[k] * (gy * rx - gx * ry)
        ev = (w.dilatation[k] * l0[k] + w.dilatation[k + 1] * l0[k + 1]) / (2.0 * l0v[k])
        s = ev * math.sqrt(ev) / p.bend_stiffness[k]
        d_couple = d_kappa * ev * s
        d_ev = d_kappa * 2.5 * w.couple[k] * s / (2.0 * l0v[k])
        de[k] += d_ev * l0[k]
        de[k + 1] += d_ev * l0[k + 1]
        c = p.lm_couple[k] * d_couple
        grad[0, k] = c
        grad[1, k] = -c
    for j in range(n):  # dJ/dt_j, stored in place of dJ/de_j
        e = w.dilatation[j]
        de[j] = -de[j] * e * e / p.axial_stiffness[j]
    for k in range(n - 1):
        lm = 0.5 * (p.lm_force[k] * de[k] + p.lm_force[k + 1] * de[k + 1])
        tm = -0.5 * (p.tm_force[k] * de[k] + p.tm_force[k + 1] * de[k + 1])
        two_w = 2.0 * weights[k]
        grad[0, k] += lm + two_w * (alpha[0, k] - alpha0[0, k])
        grad[1, k] += lm + two_w * (alpha[1, k] - alpha0[1, k])
        grad[2, k] = tm + two_w * (alpha[2, k] - alpha0[2, k])
    return cost, tip_error


@njit(cache=True, error_model="numpy")
def _descend(p, settings, qx, qy, alpha0, alpha, grad, w):
    """ES from ``alpha`` (in place): returns (updates taken, converged, J, tip_error / L0)."""
    max_iterations, step, tol = settings.max_iterations, settings.step, settings.tol
    n_points = alpha.shape[1]
    for it in range(max_iterations):
        cost, tip_error = _cost_gradient(p, settings, qx, qy, alpha, alpha0, grad, w)
        if tip_error < tol:
            return it, True, cost, tip_error
        for m in range(3):
            for k in range(n_points):
                a = alpha[m, k] - step * grad[m, k]
                alpha[m, k] = min(max(a, 0.0), 1.0)
    cost, tip_error = _cost(p, settings, qx, qy, alpha, alpha0, w)
    return max_iterations, tip_error < tol, cost, tip_error


@njit(cache=True, error_model="numpy")
def _es_single(p, settings, qx, qy, alpha0, alpha):
    w = _make_work(p.rest_length.shape[0])
    grad = np.empty_like(alpha0)
    alpha[:] = alpha0
    return _descend(p, settings, qx, qy, alpha0, alpha, grad, w)


@njit(cache=True, error_model="numpy", parallel=True)
def _es_batch(p, settings, targets, alpha0, out):
    """ES for every target (B, 2) from ``alpha0`` (B, 3, N-1) into ``out``, an
    :class:`ESResult` of (B, ...) arrays."""
    for b in prange(targets.shape[0]):
        _es_row(p, settings, targets, alpha0, out, b)


@njit(cache=True, error_model="numpy")
def _es_row(p, settings, targets, alpha0, out, b):
    """Row ``b`` of :func:`_es_batch`, stored from a call of its own: stores made in a
    ``prange`` body into the arrays of a tuple argument can be lost (numba 0.68 drops them)."""
    it, ok, c, err = _es_single(p, settings, targets[b, 0], targets[b, 1], alpha0[b], out.alpha[b])
    out.iterations[b] = it
    out.converged[b] = ok
    out.cost[b] = c
    out.tip_error_L0[b] = err


@njit(cache=True, error_model="numpy")
def _cost_gradient_once(p, settings, qx, qy, alpha, alpha0, grad):
    return _cost_gradient(p, settings, qx, qy, alpha, alpha0, grad,
                          _make_work(p.rest_length.shape[0]))


# ------------------------------------------------------------------------------------------ Python API

def _params(arm: ArmConfig | RodParameters) -> RodParameters:
    return arm if isinstance(arm, RodParameters) else rod_parameters(arm)


def _target(target: object, name: str = "target") -> np.ndarray:
    return check_finite(np.asarray(target, dtype=np.float64), name, (2,))


def _alpha(alpha: object, n_points: int, name: str) -> np.ndarray:
    """A copy of one activation profile (3, n_points), checked finite and within [0, 1]."""
    a = check_finite(np.asarray(alpha, dtype=np.float64), name, (3, n_points)).copy()
    if a.min() < 0.0 or a.max() > 1.0:
        bad = tuple(int(i) for i in np.argwhere((a < 0.0) | (a > 1.0))[0])
        raise ValueError(f"{name}{list(bad)} = {float(a[bad])!r} is outside the allowed range [0, 1]")
    return a


def cost_and_gradient(params: ArmConfig | RodParameters, target: np.ndarray, alpha: np.ndarray,
                      alpha0: np.ndarray) -> tuple[float, np.ndarray]:
    """J(alpha; alpha0, q) and its exact gradient dJ/dalpha (3, N-1), by the adjoint sweep.

    ``target`` (2,) in m relative to the base; ``alpha``, ``alpha0`` (3, N-1) in [0, 1].
    """
    p = _params(params)
    n_points = p.rest_length.shape[0] - 1
    q = _target(target)
    a = _alpha(alpha, n_points, "alpha")
    grad = np.empty_like(a)
    cost, _ = _cost_gradient_once(p, es_settings(p), q[0], q[1], a,
                                  _alpha(alpha0, n_points, "alpha0"), grad)
    return float(cost), grad


def _check_run(max_iterations: int, step: float, tol: float) -> None:
    if isinstance(max_iterations, bool) or not isinstance(max_iterations, (int, np.integer)) \
            or max_iterations < 0:
        raise ValueError(f"max_iterations = {max_iterations!r}; expected an integer >= 0")
    if not (math.isfinite(step) and step > 0.0):
        raise ValueError(f"step = {step!r}; expected a finite value > 0")
    if not (math.isfinite(tol) and tol >= 0.0):
        raise ValueError(f"tol = {tol!r}; expected a finite value >= 0")


def energy_shaping(params: ArmConfig | RodParameters, target: np.ndarray, alpha0: np.ndarray,
                   max_iterations: int = ES_MAX_ITERATIONS, step: float = ES_STEP,
                   tol: float = ES_TOL) -> ESResult:
    """Iterative ES for one target: fixed-step projected gradient descent on J from ``alpha0``.

    Args:
        params: the arm (``ArmConfig`` or its ``RodParameters``).
        target: q (2,) in m, relative to the arm base (the arm points along +x).
        alpha0: (3, N-1) initial activations in [0, 1]; also the reference of the activation cost.
        max_iterations: cap on gradient updates (the paper sweeps 100, 1,000, 10,000).
        step: the fixed step (see :data:`ES_STEP`).
        tol: stop once tip_error / L0 < tol.

    With MU_TIP = 1000 the minimiser of J itself misses by about 1e-4 L0 (median 1.5e-4 over
    reachable targets from a straight arm), so the paper's tol = 1e-4 ends only about a quarter of
    such runs early; the others take all ``max_iterations`` updates.
    """
    p = _params(params)
    _check_run(max_iterations, step, tol)
    q = _target(target)
    a0 = _alpha(alpha0, p.rest_length.shape[0] - 1, "alpha0")
    alpha = np.empty_like(a0)
    it, ok, cost, err = _es_single(p, es_settings(p, max_iterations, step, tol), q[0], q[1], a0,
                                   alpha)
    return ESResult(alpha, float(err), float(cost), int(it), bool(ok))


def energy_shaping_batch(params: ArmConfig | RodParameters, targets: np.ndarray, alpha0: np.ndarray,
                         max_iterations: int = ES_MAX_ITERATIONS, step: float = ES_STEP,
                         tol: float = ES_TOL) -> ESResult:
    """:func:`energy_shaping` for B targets (B, 2) in parallel; ``alpha0`` is (3, N-1) for all or
    (B, 3, N-1). Returns arrays with a leading batch axis, each row equal to the single call."""
    p = _params(params)
    _check_run(max_iterations, step, tol)
    q = np.ascontiguousarray(as_batch(targets, "targets", 1))
    q = check_finite(q, "targets", (q.shape[0], 2))
    b = q.shape[0]
    a0 = as_batch(alpha0, "alpha0", 2)
    a0 = np.ascontiguousarray(np.broadcast_to(a0, (b, *a0.shape[1:])) if a0.shape[0] == 1 else a0)
    try:
        a0 = check_activations(a0, p.rest_length.shape[0] - 1, b)
    except ValueError as exc:
        raise ValueError(str(exc).replace("activations", "alpha0")) from None
    out = ESResult(np.empty_like(a0), np.empty(b), np.empty(b), np.empty(b, dtype=np.int64),
                   np.empty(b, dtype=np.bool_))
    _es_batch(p, es_settings(p, max_iterations, step, tol), q, a0, out)
    return out


def lbfgsb(params: ArmConfig | RodParameters, target: np.ndarray, alpha0: np.ndarray,
           max_iterations: int = LBFGSB_MAX_ITERATIONS, ftol: float = 1e-13, gtol: float = 1e-9,
           pgtol: float = LBFGSB_PGTOL, restarts: int = LBFGSB_RESTARTS) -> ESResult:
    """Minimise the same J with scipy's L-BFGS-B (bounds [0, 1], the adjoint gradient), from alpha0.

    ``ftol`` and ``gtol`` are scipy's. On this ill-conditioned J (Hessian eigenvalues from ~0.02 to
    ~2,000) scipy sometimes stops on its relative-reduction test after a stalled line search, with
    the projected gradient still ~1e-2 and J up to 2.4x that of ES (5 of 100 reachable problems).
    So it is restarted from where it stopped, with fresh curvature memory, up to ``restarts`` times
    while the largest projected-gradient component exceeds ``pgtol``; with that, J was at or below
    ES@10,000 on all 100. ``iterations`` is the total of scipy's ``nit``, at most ``max_iterations``;
    ``converged`` means the projected gradient ended below ``pgtol``.
    """
    p = _params(params)
    _check_run(max_iterations, 1.0, pgtol)
    if isinstance(restarts, bool) or not isinstance(restarts, (int, np.integer)) or restarts < 0:
        raise ValueError(f"restarts = {restarts!r}; expected an integer >= 0")
    n_points = p.rest_length.shape[0] - 1
    q = _target(target)
    a0 = _alpha(alpha0, n_points, "alpha0")
    settings = tuple(es_settings(p))  # the cost's terms read, the iteration's not
    work = _make_work(p.rest_length.shape[0])
    grad = np.empty_like(a0)

    def fun(x: np.ndarray) -> tuple[float, np.ndarray]:
        a = np.clip(x, 0.0, 1.0).reshape(3, n_points)  # scipy keeps x in bounds; clip guards round-off
        cost, _ = _cost_gradient(p, settings, q[0], q[1], a, a0, grad, work)
        return cost, grad.ravel().copy()

    bounds = Bounds(np.zeros(a0.size), np.ones(a0.size))
    x = a0.ravel().copy()
    iterations = 0
    projected = math.inf
    for _ in range(restarts + 1):
        budget = int(max_iterations) - iterations
        if budget <= 0:
            break
        # scipy's L-BFGS-B calls BLAS on 297-vectors; a multi-threaded BLAS makes it ~36x slower.
        with threadpool_limits(1, "blas"):
            res = minimize(fun, x, jac=True, method="L-BFGS-B", bounds=bounds, options={
                "maxiter": budget, "maxfun": 2 * budget + 20, "ftol": ftol, "gtol": gtol})
        x = np.clip(res.x, 0.0, 1.0)
        iterations += int(res.nit)
        g = res.jac
        projected = float(np.abs(np.where(((x <= 0.0) & (g > 0.0)) | ((x >= 1.0) & (g < 0.0)), 0.0, g)).max())
        if projected <= pgtol:
            break
    alpha = x.reshape(3, n_points)
    cost, err = _cost(p, ESSettings(*settings), q[0], q[1], alpha, a0, work)
    return ESResult(alpha, float(err), float(cost), iterations, projected <= pgtol)
