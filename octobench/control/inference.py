"""NN-ES queries for the reach primitive in one compiled call (docs/model.md 3.3, 3.4, 4.1).

:class:`PaddedQuery` answers what ``row_stable(controller.solve_torch, targets, alpha0)`` answers
(float32, padded to :data:`MIN_QUERY_ROWS` rows, float64 out), bit for bit, without torch's
dispatch: one numba call on the real rows only, instead of some twenty torch operations on eight
rows and the numpy <-> torch conversions around them.

**Decision (exactness).** From 6 rows on, torch's CPU matmul (MKL's sgemm) computes every output
as one chain of fused multiply-adds over the inner index in increasing order, from zero, and then
adds the bias (layers) or nothing (the basis products); that is why a row's result does not depend
on the rows beside it. :func:`_forward` computes each product the same way (``llvm.fma.f32``, one
chain per output, inner index in order), and everything else (the float32 casts, the two
standardisations, ReLU, the clip) is elementwise and exactly rounded in IEEE float32 either way,
written with the same separate roundings. Measured: 0 of 4,000 random queries (50,000 rows, 1-39
per call, straight, smooth and chained starts) differ in any bit. The chain is the BLAS kernel's
choice, not a guarantee, so every :class:`PaddedQuery` first compares itself with the torch call
(:func:`self_check`) and answers through torch if one bit differs (another CPU or BLAS). Rows of
1-5 that torch computes unpadded take another path in MKL; they never reach this route.
"""

from __future__ import annotations

import numpy as np
import torch
from llvmlite import ir
from numba import njit, types
from numba.extending import intrinsic

from octobench.control.nnes import NNESController

#: Queries are padded to at least this many rows: torch's CPU matmul rounds rows of 1-5
#: differently from rows of a larger batch (2e-7), which would make an episode's outcome depend
#: on which other episodes share its batch. From 6 rows on a row's result is independent of the
#: batch (``tests/control/test_primitives.py`` checks it).
MIN_QUERY_ROWS = 8
#: Larger queries go to torch, which is faster from about 30 rows on (the same bits either way).
COMPILED_MAX_ROWS = 32
#: Rows of random queries :func:`self_check` compares with the torch call.
SELF_CHECK_ROWS = 64


def row_stable(fn, *arrays: np.ndarray) -> np.ndarray:
    """``fn(*tensors)`` on float32 copies of ``arrays`` (same first axis), zero-padded to
    :data:`MIN_QUERY_ROWS` rows, as float64 numpy without the padding."""
    n = len(arrays[0])
    pad = max(0, MIN_QUERY_ROWS - n)
    tensors = [torch.from_numpy(np.concatenate([np.asarray(x, dtype=np.float32),
                                                np.zeros((pad, *x.shape[1:]), np.float32)]))
               for x in arrays]
    with torch.no_grad():
        return fn(*tensors).numpy()[:n].astype(np.float64)


class PaddedQuery:
    """``query(targets_L0, alpha0)``: (n, 2) targets in L0 and (n, 3, P) current activations ->
    (n, 3, P) float64 activations, bit for bit ``row_stable(controller.solve_torch, ...)``.

    Holds float32 copies of the controller's weights, taken when it is built."""

    def __init__(self, controller: NNESController) -> None:
        self.controller = controller
        decoder = controller._decoder
        components = decoder.components.numpy()
        self._basis = (decoder.point_mean.numpy(), decoder.point_std.numpy(),
                       np.ascontiguousarray(components.T), components,
                       decoder.coeff_mean.numpy(), decoder.coeff_std.numpy())
        layers = [m for m in controller.network.net if isinstance(m, torch.nn.Linear)]
        self._weights = tuple(np.ascontiguousarray(m.weight.detach().numpy().T) for m in layers)
        self._biases = tuple(m.bias.detach().numpy().copy() for m in layers)
        self._shape = (3, controller.basis.n_points)
        #: Whether the compiled route reproduces the torch call here (else torch answers).
        self.compiled = self_check(self)

    def __call__(self, targets_L0: np.ndarray, alpha0: np.ndarray) -> np.ndarray:
        if not self.compiled or len(targets_L0) > COMPILED_MAX_ROWS:
            return row_stable(self.controller.solve_torch, targets_L0, alpha0)
        return self.compiled_call(targets_L0, alpha0)

    def compiled_call(self, targets_L0: np.ndarray, alpha0: np.ndarray) -> np.ndarray:
        """The compiled route itself, without the fallback."""
        q = np.ascontiguousarray(targets_L0, dtype=np.float64)
        a = np.ascontiguousarray(alpha0, dtype=np.float64)
        out = np.empty((len(q), *self._shape))
        _forward(q, a, *self._basis, self._weights, self._biases, out)
        return out


def self_check(query: PaddedQuery, seed: int = 0) -> bool:
    """Whether the compiled route equals the padded torch call in every bit on
    :data:`SELF_CHECK_ROWS` rows of random queries (1 to 12 rows a call, straight and random
    starts)."""
    rng = np.random.default_rng(seed)
    done = 0
    while done < SELF_CHECK_ROWS:
        n = int(rng.integers(1, 13))
        targets = rng.uniform(-1.0, 1.3, (n, 2))
        alpha0 = rng.uniform(0.0, 1.0, (n, *query._shape)) * (rng.random((n, 1, 1)) < 0.7)
        want = row_stable(query.controller.solve_torch, targets, alpha0)
        if not np.array_equal(query.compiled_call(targets, alpha0).view(np.int64),
                              want.view(np.int64)):
            return False
        done += n
    return True


@intrinsic
def fma32(typingctx, a, b, c):
    """a b + c in float32, rounded once (``llvm.fma.f32``)."""
    f32 = types.float32
    if not (a == f32 and b == f32 and c == f32):
        return None

    def codegen(context, builder, signature, args):
        float_type = ir.FloatType()
        fn = builder.module.declare_intrinsic(
            "llvm.fma", [float_type], ir.FunctionType(float_type, [float_type] * 3))
        return builder.call(fn, args)

    return f32(f32, f32, f32), codegen


@njit(cache=True)
def _chain(x, matrix, out):
    """out[j] = sum_i x[i] matrix[i, j] as one fused multiply-add chain per j, i in order."""
    out[:] = 0.0
    for i in range(matrix.shape[0]):
        xi = x[i]
        for j in range(matrix.shape[1]):
            out[j] = fma32(matrix[i, j], xi, out[j])


@njit(cache=True)
def _forward(targets, alpha0, point_mean, point_std, components_t, components, coeff_mean,
             coeff_std, weights_t, biases, out):
    """solve_torch row by row: encode, 35 -> 128 -> 128 -> 128 -> 33 with ReLU, decode, clip.
    ``components_t`` (P, K) and ``weights_t`` (in, out) are the transposed matrices."""
    n_points = point_mean.shape[0]
    n_coeff = coeff_mean.shape[0]
    zero, one = np.float32(0.0), np.float32(1.0)
    z = np.empty(n_points, dtype=np.float32)
    coeff = np.empty(n_coeff, dtype=np.float32)
    alpha = np.empty(n_points, dtype=np.float32)
    width = 0
    for w in weights_t:
        width = max(width, w.shape[1])
    h = np.empty((2, width), dtype=np.float32)
    for r in range(targets.shape[0]):
        x = h[0, : 2 + 3 * n_coeff]
        x[0] = np.float32(targets[r, 0])
        x[1] = np.float32(targets[r, 1])
        for m in range(3):  # encode: per point, project, per coefficient
            for p in range(n_points):
                z[p] = (np.float32(alpha0[r, m, p]) - point_mean[p]) / point_std[p]
            _chain(z, components_t, coeff)
            for k in range(n_coeff):
                x[2 + m * n_coeff + k] = (coeff[k] - coeff_mean[k]) / coeff_std[k]
        for i in range(len(weights_t)):  # the network: x W^T, then the bias; ReLU between
            w = weights_t[i]
            y = h[(i + 1) % 2, : w.shape[1]]
            _chain(x, w, y)
            for j in range(y.shape[0]):
                y[j] = y[j] + biases[i][j]
                if i < len(weights_t) - 1 and y[j] < zero:
                    y[j] = zero
            x = y
        for m in range(3):  # decode: per coefficient, project back, per point, clip
            for k in range(n_coeff):
                scaled = x[m * n_coeff + k] * coeff_std[k]
                coeff[k] = scaled + coeff_mean[k]
            _chain(coeff, components, alpha)
            for p in range(n_points):
                scaled = alpha[p] * point_std[p]
                value = scaled + point_mean[p]
                if value < zero:
                    value = zero
                elif value > one:
                    value = one
                out[r, m, p] = value
