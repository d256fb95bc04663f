"""NN-ES queries for the reach primitive (docs/model.md 3.3, 3.4, 4.1), defined by octobench's own
fixed-order kernel.

:class:`NNESQuery` is the definition of an NN-ES answer: for mirrored weights, a target below the
arm as the mirrored query (:mod:`octobench.control.nnes`); encode the current activation on the
basis, 35 -> 128 -> 128 -> 128 -> 33 with ReLU, decode, clip, in float32 (float64 out), every
product one fused multiply-add chain per output, inner index in order, from zero, then the bias
(:mod:`octobench.fixed_order`). The torch network is what training fits; it is never consulted
at inference. A row's answer does not depend on the other rows of the call, on the thread count
or on the CPU (docs/protocol.md, "Same numbers everywhere"). On the CPU that made the v0 records,
MKL's sgemm summed in this same order, so the kernel reproduces them.

The kernels called from Python take their NamedTuples (:class:`Float32Basis`,
:class:`QueryWeights`) as plain tuples of the fields, built once, and rebuild them inside: numba's
dispatch types a plain tuple several times faster than a NamedTuple (docs/experiments.md).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import torch
from numba import njit, prange

from octobench.control.basis import ActivationBasis
from octobench.control.nnes import NNESController
from octobench.fixed_order import BLOCK_ROWS, PARALLEL_MIN_ROWS, chain_block


class Float32Basis(NamedTuple):
    """The activation basis (docs/model.md 3.3) as the kernels read it, float32 C arrays."""

    point_mean: np.ndarray
    """(P,) per-point mean of the activations."""
    point_std: np.ndarray
    """(P,) per-point std."""
    components_t: np.ndarray
    """(P, K) the components, transposed (the encode's matrix)."""
    components: np.ndarray
    """(K, P) the components (the decode's matrix)."""
    coeff_mean: np.ndarray
    """(K,) per-coefficient mean."""
    coeff_std: np.ndarray
    """(K,) per-coefficient std."""


class QueryWeights(NamedTuple):
    """What an NN-ES query reads (docs/model.md 3.4): the basis and the network's layers,
    float32."""

    basis: Float32Basis
    """Encode and decode."""
    weights_t: tuple[np.ndarray, ...]
    """Each linear layer's weight, transposed: (inputs, outputs), C-contiguous."""
    biases: tuple[np.ndarray, ...]
    """Each linear layer's bias (outputs,)."""
    mirrored: bool
    """Answer a target below the arm by the mirrored query (:mod:`octobench.control.nnes`)."""


class _Scratch(NamedTuple):
    """(BLOCK_ROWS, width) float32 work arrays of one block of rows (C-contiguous, so the chains
    run in SIMD lanes over outputs)."""

    h0: np.ndarray
    h1: np.ndarray
    z: np.ndarray
    coeff: np.ndarray
    alpha: np.ndarray


class NNESQuery:
    """``query(targets_L0, alpha0)``: (n, 2) targets in L0 and (n, 3, P) current activations ->
    (n, 3, P) float64 activations in [0, 1].

    Holds float32 copies of the controller's weights, taken when it is built."""

    def __init__(self, controller: NNESController) -> None:
        self.controller = controller
        layers = [m for m in controller.network.net if isinstance(m, torch.nn.Linear)]
        self._weights = QueryWeights(
            float32_basis(controller.basis),
            tuple(np.ascontiguousarray(m.weight.detach().numpy().T) for m in layers),
            tuple(m.bias.detach().numpy().copy() for m in layers),
            controller.mirrored)
        self._weight_fields = (tuple(self._weights.basis), *self._weights[1:])  # as the kernels take it
        self._shape = (3, controller.basis.n_points)

    def __call__(self, targets_L0: np.ndarray, alpha0: np.ndarray) -> np.ndarray:
        q = np.ascontiguousarray(targets_L0, dtype=np.float64)
        a = np.ascontiguousarray(alpha0, dtype=np.float64)
        out = np.empty((len(q), *self._shape))
        run = _forward_parallel if len(q) >= PARALLEL_MIN_ROWS else _forward_serial
        run(q, a, self._weight_fields, out)
        return out


class CoefficientDecoder:
    """``decode(coefficients)``: (n, 3K) standardised basis coefficients -> (n, 3, P) float64
    activations in [0, 1], NN-ES's decode in float32 with the fixed-order kernel (docs/model.md
    3.3). The end-to-end env's action decode."""

    def __init__(self, basis: ActivationBasis) -> None:
        self._basis = float32_basis(basis)
        self._basis_fields = tuple(self._basis)  # as the kernel takes it
        self._shape = (3, basis.n_points)

    def __call__(self, coefficients: np.ndarray) -> np.ndarray:
        c = np.ascontiguousarray(coefficients, dtype=np.float32)
        out = np.empty((len(c), *self._shape))
        width = 3 * len(self._basis.coeff_mean)
        if c.ndim != 2 or c.shape[1] != width:
            raise ValueError(f"coefficients of shape {c.shape}: expected (n, {width})")
        _decode_serial(c, self._basis_fields, out)
        return out


def float32_basis(basis: ActivationBasis) -> Float32Basis:
    """The basis as the kernels read it, in float32."""
    def f32(a):
        return np.ascontiguousarray(a, dtype=np.float32)
    return Float32Basis(f32(basis.point_mean), f32(basis.point_std), f32(basis.components.T),
                        f32(basis.components), f32(basis.coeff_mean), f32(basis.coeff_std))


@njit(cache=True)
def _decode_serial(c, basis, out):
    """Decode every row of ``c`` (n, 3K) into ``out`` (n, 3, P), :data:`BLOCK_ROWS` at a time;
    ``basis`` the fields of a :class:`Float32Basis`, as a plain tuple."""
    basis = Float32Basis(*basis)
    n_coeff, n_points = basis.components.shape
    block = np.empty((BLOCK_ROWS, 3 * n_coeff), np.float32)
    coeff = np.empty((BLOCK_ROWS, n_coeff), np.float32)
    alpha = np.empty((BLOCK_ROWS, n_points), np.float32)
    for start in range(0, c.shape[0], BLOCK_ROWS):
        rows = min(BLOCK_ROWS, c.shape[0] - start)
        for r in range(rows):
            for k in range(3 * n_coeff):
                block[r, k] = c[start + r, k]
        for m in range(3):
            decode_rows(block, start, rows, m, basis, coeff, alpha, out)


@njit(cache=True)
def decode_rows(c, start, rows, m, basis, coeff, alpha, out):
    """Muscle ``m`` of rows ``start..start+rows`` of ``out`` from the standardised coefficients
    ``c[r, m K : (m + 1) K]`` (block-local rows): de-standardise, project, de-standardise per
    point, clip to [0, 1] (docs/model.md 3.3), float32; ``basis`` a :class:`Float32Basis`,
    ``coeff`` and ``alpha`` scratch."""
    point_mean, point_std = basis.point_mean, basis.point_std
    components, coeff_mean, coeff_std = basis.components, basis.coeff_mean, basis.coeff_std
    n_coeff = coeff_mean.shape[0]
    zero, one = np.float32(0.0), np.float32(1.0)
    for r in range(rows):
        for k in range(n_coeff):
            scaled = c[r, m * n_coeff + k] * coeff_std[k]
            coeff[r, k] = scaled + coeff_mean[k]
    chain_block(coeff, components, alpha, rows)
    for r in range(rows):
        for p in range(point_mean.shape[0]):
            scaled = alpha[r, p] * point_std[p]
            value = scaled + point_mean[p]
            if value < zero:
                value = zero
            elif value > one:
                value = one
            out[start + r, m, p] = value


@njit(cache=True, inline="always")
def _below(targets, row):
    """Whether the target of ``row`` is below the arm, as the float32 network input reads it."""
    return np.float32(targets[row, 1]) < np.float32(0.0)


@njit(cache=True)
def _forward_block(targets, alpha0, start, rows, weights, out, scratch):
    """Rows ``start..start+rows`` (at most :data:`BLOCK_ROWS`) of the query (docs/model.md 3.4)
    with the :class:`QueryWeights` ``weights`` and the :class:`_Scratch` ``scratch``."""
    basis, weights_t, biases, mirrored = weights
    point_mean, point_std = basis.point_mean, basis.point_std
    components_t, coeff_mean, coeff_std = basis.components_t, basis.coeff_mean, basis.coeff_std
    h0, h1, z, coeff, alpha = scratch
    n_points = point_mean.shape[0]
    n_coeff = coeff_mean.shape[0]
    zero = np.float32(0.0)
    x = h0
    for r in range(rows):
        x[r, 0] = np.float32(targets[start + r, 0])
        x[r, 1] = np.float32(targets[start + r, 1])
        if mirrored and _below(targets, start + r):  # the mirrored query: y negated,
            x[r, 1] = -x[r, 1]                           # LM1 and LM2 swapped
    for m in range(3):  # encode: per point, project, per coefficient
        for r in range(rows):
            source = m
            if mirrored and m < 2 and _below(targets, start + r):
                source = 1 - m
            for p in range(n_points):
                z[r, p] = (np.float32(alpha0[start + r, source, p]) - point_mean[p]) / point_std[p]
        chain_block(z, components_t, coeff, rows)
        for r in range(rows):
            for k in range(n_coeff):
                x[r, 2 + m * n_coeff + k] = (coeff[r, k] - coeff_mean[k]) / coeff_std[k]
    for i in range(len(weights_t)):  # the network: x W^T, then the bias; ReLU between
        w = weights_t[i]
        y = h1 if i % 2 == 0 else h0
        chain_block(x, w, y, rows)
        b = biases[i]
        hidden = i < len(weights_t) - 1
        for r in range(rows):
            for j in range(w.shape[1]):
                value = y[r, j] + b[j]
                if hidden and value < zero:
                    value = zero
                y[r, j] = value
        x = y
    for m in range(3):  # decode
        decode_rows(x, start, rows, m, basis, coeff, alpha, out)
    if mirrored:  # the mirrored answers swapped back
        for r in range(rows):
            if _below(targets, start + r):
                for p in range(n_points):
                    lm1 = out[start + r, 0, p]
                    out[start + r, 0, p] = out[start + r, 1, p]
                    out[start + r, 1, p] = lm1


@njit(cache=True)
def _scratch(weights):
    """The :class:`_Scratch` of one block of rows of a query with ``weights``."""
    n_points, n_coeff = weights.basis.point_mean.shape[0], weights.basis.coeff_mean.shape[0]
    width = 2 + 3 * n_coeff
    for w in weights.weights_t:
        width = max(width, w.shape[1])
    return _Scratch(np.empty((BLOCK_ROWS, width), np.float32),
                    np.empty((BLOCK_ROWS, width), np.float32),
                    np.empty((BLOCK_ROWS, n_points), np.float32),
                    np.empty((BLOCK_ROWS, n_coeff), np.float32),
                    np.empty((BLOCK_ROWS, n_points), np.float32))


@njit(cache=True)
def _forward_serial(targets, alpha0, weights, out):
    """The query on one thread, :data:`BLOCK_ROWS` rows at a time; ``weights`` as
    :func:`_forward_parallel` takes them."""
    basis, weights_t, biases, mirrored = weights
    weights = QueryWeights(Float32Basis(*basis), weights_t, biases, mirrored)
    scratch = _scratch(weights)
    n = targets.shape[0]
    for start in range(0, n, BLOCK_ROWS):
        _forward_block(targets, alpha0, start, min(BLOCK_ROWS, n - start), weights, out, scratch)


@njit(cache=True, parallel=True)
def _forward_parallel(targets, alpha0, weights, out):
    """The query with blocks of rows on numba's threads (the same bits as on one). ``weights``
    are the fields of a :class:`QueryWeights`, its basis' too, as plain tuples; the body
    rebuilds them from their arrays, as numba's ``prange`` takes no nested tuple in."""
    n = targets.shape[0]
    basis, weights_t, biases, mirrored = weights
    point_mean, point_std, components_t, components, coeff_mean, coeff_std = basis
    for block in prange((n + BLOCK_ROWS - 1) // BLOCK_ROWS):
        block_weights = QueryWeights(Float32Basis(point_mean, point_std, components_t, components,
                                                  coeff_mean, coeff_std), weights_t, biases, mirrored)
        scratch = _scratch(block_weights)
        start = block * BLOCK_ROWS
        _forward_block(targets, alpha0, start, min(BLOCK_ROWS, n - start), block_weights, out,
                       scratch)
