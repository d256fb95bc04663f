"""Fixed-order float kernels: the definition of every network output that goes into a record.

A matrix product here is one fused multiply-add chain per output, over the inner index in
increasing order, from zero (``llvm.fma``: rounded once, on any CPU; emulated where the CPU has no
FMA); a bias is added after the chain. Everything else is elementwise IEEE arithmetic with one
rounding per operation, and the transcendental functions (:func:`exp64`, :func:`expm1_64`) are
fixed polynomials of basic operations, so no BLAS, libm, compiler flag or SIMD width can change a
bit. SIMD lanes and threads run over independent outputs and rows, never inside a chain, so the
result of a row does not depend on how many rows share the call (docs/protocol.md, "Same numbers
everywhere").

Used by NN-ES inference (:mod:`octobench.control.inference`), the end-to-end env's basis codec
and :class:`FixedOrderMLP`, the evaluator of the shipped PPO and BenchMARL actors.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from llvmlite import ir
from numba import njit, prange, types
from numba.extending import intrinsic

#: Rows a kernel processes together: each weight row is read once per block.
BLOCK_ROWS = 16
#: From this many rows on, blocks run on numba's threads (below, the thread pool costs more).
PARALLEL_MIN_ROWS = 64
#: Activations :class:`FixedOrderMLP` knows (the ``torch.nn`` class names of the shipped actors).
ACTIVATIONS = {"identity": 0, "ReLU": 1, "Tanh": 2, "ELU": 3}


def _fma_intrinsic(numba_type, ir_type):
    @intrinsic
    def fma(typingctx, a, b, c):
        if not (a == numba_type and b == numba_type and c == numba_type):
            return None

        def codegen(context, builder, signature, args):
            fn = builder.module.declare_intrinsic(
                "llvm.fma", [ir_type], ir.FunctionType(ir_type, [ir_type] * 3))
            return builder.call(fn, args)

        return numba_type(numba_type, numba_type, numba_type), codegen

    return fma


#: ``fma32(a, b, c)``: a b + c in float32, rounded once.
fma32 = _fma_intrinsic(types.float32, ir.FloatType())
#: ``fma64(a, b, c)``: a b + c in float64, rounded once.
fma64 = _fma_intrinsic(types.float64, ir.DoubleType())


# ---- products --------------------------------------------------------------------------------
@njit(cache=True)
def chain_block(x, matrix, out, rows):
    """out[r, j] = sum_i x[r, i] matrix[i, j] for r < rows and j < matrix.shape[1]: one float32
    FMA chain per (r, j), i in order. ``x`` and ``out`` are C-contiguous 2-D scratch at least as
    wide as the matrix, so the loop over j runs in SIMD lanes."""
    for r in range(rows):
        for j in range(matrix.shape[1]):
            out[r, j] = np.float32(0.0)
    for i in range(matrix.shape[0]):
        for r in range(rows):
            xi = x[r, i]
            for j in range(matrix.shape[1]):
                out[r, j] = fma32(matrix[i, j], xi, out[r, j])


@njit(cache=True)
def chain64(x, matrix, out):
    """out[r, j] = sum_i x[r, i] matrix[i, j]: one float64 FMA chain per (r, j), i in order."""
    for r in range(x.shape[0]):
        for j in range(matrix.shape[1]):
            acc = 0.0
            for i in range(matrix.shape[0]):
                acc = fma64(matrix[i, j], x[r, i], acc)
            out[r, j] = acc


def matmul64(x: np.ndarray, matrix: np.ndarray) -> np.ndarray:
    """``x @ matrix`` in float64 with :func:`chain64` (any leading axes of ``x``)."""
    x = np.asarray(x, dtype=np.float64)
    rows = np.ascontiguousarray(x.reshape(-1, x.shape[-1]))
    out = np.empty((len(rows), matrix.shape[1]))
    chain64(rows, np.ascontiguousarray(matrix, dtype=np.float64), out)
    return out.reshape(*x.shape[:-1], matrix.shape[1])


# ---- transcendentals (float64, basic operations only) ----------------------------------------
_LN2_HI = 6.93147180369123816490e-01   # fdlibm's split of ln 2: n * _LN2_HI is exact
_LN2_LO = 1.90821492927058770002e-10
_INV_LN2 = 1.44269504088896338700e00


#: 1 / k! for k = 0..17, the Taylor coefficients of :func:`_expm1_small`.
_INV_FACT = np.array([1.0 / math.factorial(k) for k in range(18)])


@njit(cache=True)
def _expm1_small(r):
    """e^r - 1 for |r| <= ln2 / 2 (Taylor to r^17, Horner; relative error < 1e-16)."""
    p = _INV_FACT[17]
    for k in range(16, 0, -1):
        p = p * r + _INV_FACT[k]
    return p * r


@njit(cache=True)
def exp64(x):
    """e^x in float64 from basic operations: x = n ln2 + r, e^x = 2^n (1 + expm1(r))."""
    if x != x:
        return x
    if x > 709.0:
        return np.inf
    if x < -745.0:
        return 0.0
    n = math.floor(x * _INV_LN2 + 0.5)
    r = (x - n * _LN2_HI) - n * _LN2_LO
    return math.ldexp(1.0 + _expm1_small(r), int(n))


@njit(cache=True)
def expm1_64(x):
    """e^x - 1 in float64 (accurate near 0)."""
    if -0.34 <= x <= 0.34:
        return _expm1_small(x)
    return exp64(x) - 1.0


@njit(cache=True)
def _activate(value, kind):
    """One activation of :data:`ACTIVATIONS`, in float64 from a float32 input, rounded to
    float32 (ReLU and identity are exact)."""
    if kind == 1:
        return value if value > 0.0 else np.float32(0.0)
    if kind == 2:
        v = float(value)
        if v > 20.0:
            return np.float32(1.0)
        if v < -20.0:
            return np.float32(-1.0)
        e = expm1_64(2.0 * v)
        return np.float32(e / (e + 2.0))
    if kind == 3:
        return value if value > 0.0 else np.float32(expm1_64(float(value)))
    return value


# ---- a multilayer perceptron -----------------------------------------------------------------
@njit(cache=True)
def _mlp_block(x, start, rows, weights_t, biases, kinds, out, h0, h1):
    """Rows ``start..start+rows`` (at most :data:`BLOCK_ROWS`) through every layer; ``h0`` and
    ``h1`` are (BLOCK_ROWS, width) C-contiguous scratch."""
    for r in range(rows):
        for i in range(weights_t[0].shape[0]):
            h0[r, i] = x[start + r, i]
    src, dst = h0, h1
    for layer in range(len(weights_t)):
        w = weights_t[layer]
        chain_block(src, w, dst, rows)
        b = biases[layer]
        kind = kinds[layer]
        for r in range(rows):
            for j in range(w.shape[1]):
                dst[r, j] = _activate(dst[r, j] + b[j], kind)
        src, dst = dst, src
    for r in range(rows):
        for j in range(out.shape[1]):
            out[start + r, j] = src[r, j]


@njit(cache=True)
def _mlp_serial(x, weights_t, biases, kinds, width, out):
    h0 = np.empty((BLOCK_ROWS, width), dtype=np.float32)
    h1 = np.empty((BLOCK_ROWS, width), dtype=np.float32)
    for start in range(0, x.shape[0], BLOCK_ROWS):
        _mlp_block(x, start, min(BLOCK_ROWS, x.shape[0] - start), weights_t, biases, kinds, out,
                   h0, h1)


@njit(cache=True, parallel=True)
def _mlp_parallel(x, weights_t, biases, kinds, width, out):
    n_blocks = (x.shape[0] + BLOCK_ROWS - 1) // BLOCK_ROWS
    for block in prange(n_blocks):
        h0 = np.empty((BLOCK_ROWS, width), dtype=np.float32)
        h1 = np.empty((BLOCK_ROWS, width), dtype=np.float32)
        start = block * BLOCK_ROWS
        _mlp_block(x, start, min(BLOCK_ROWS, x.shape[0] - start), weights_t, biases, kinds, out,
                   h0, h1)


class FixedOrderMLP:
    """A stack of Linear layers with an activation after each, evaluated with the fixed-order
    kernels: ``mlp(x)`` maps float32 (n, in) to float32 (n, out), each row independent of the
    others and the same bits on any CPU.

    ``weights`` are (out, in) as ``torch.nn.Linear`` stores them; ``activations[k]`` follows layer
    k (a :data:`ACTIVATIONS` name; the last is usually ``"identity"``)."""

    def __init__(self, weights: Sequence[np.ndarray], biases: Sequence[np.ndarray],
                 activations: Sequence[str]) -> None:
        if not (len(weights) == len(biases) == len(activations)) or not weights:
            raise ValueError(f"{len(weights)} weights, {len(biases)} biases and "
                             f"{len(activations)} activations: expected the same number, >= 1")
        unknown = [a for a in activations if a not in ACTIVATIONS]
        if unknown:
            raise ValueError(f"activations {unknown} are not supported: expected one of "
                             f"{sorted(ACTIVATIONS)}")
        self.weights_t = tuple(np.ascontiguousarray(np.asarray(w, np.float32).T) for w in weights)
        self.biases = tuple(np.ascontiguousarray(b, np.float32) for b in biases)
        for k, (w, b) in enumerate(zip(self.weights_t, self.biases, strict=True)):
            if b.shape != (w.shape[1],) or (k and w.shape[0] != self.weights_t[k - 1].shape[1]):
                raise ValueError(f"layer {k}: weight {w.T.shape} and bias {b.shape} do not chain")
        self.kinds = np.array([ACTIVATIONS[a] for a in activations], np.int64)
        self.width = max(max(w.shape) for w in self.weights_t)
        self.n_in, self.n_out = self.weights_t[0].shape[0], self.weights_t[-1].shape[1]

    @classmethod
    def from_torch(cls, layers) -> FixedOrderMLP:
        """From a ``torch.nn.Sequential`` (or any iterable of modules) of Linear layers and the
        activations of :data:`ACTIVATIONS` (an ELU needs alpha = 1)."""
        weights, biases, activations = [], [], []
        for module in layers:
            name = type(module).__name__
            if name == "Linear":
                weights.append(module.weight.detach().cpu().numpy())
                biases.append(module.bias.detach().cpu().numpy())
                activations.append("identity")
            elif name in ACTIVATIONS and weights and activations[-1] == "identity":
                if name == "ELU" and getattr(module, "alpha", 1.0) != 1.0:
                    raise ValueError(f"ELU(alpha={module.alpha}) is not supported: expected alpha 1")
                activations[-1] = name
            else:
                raise ValueError(f"layer {name} is not supported: expected Linear layers, each "
                                 f"followed by at most one of {sorted(set(ACTIVATIONS) - {'identity'})}")
        return cls(weights, biases, activations)

    def __call__(self, x: np.ndarray) -> np.ndarray:
        x = np.ascontiguousarray(x, dtype=np.float32)
        if x.ndim != 2 or x.shape[1] != self.n_in:
            raise ValueError(f"input of shape {x.shape}: expected (rows, {self.n_in})")
        out = np.empty((len(x), self.n_out), np.float32)
        run = _mlp_parallel if len(x) >= PARALLEL_MIN_ROWS else _mlp_serial
        run(x, self.weights_t, self.biases, self.kinds, self.width, out)
        return out


# ---- sampling --------------------------------------------------------------------------------
@njit(cache=True)
def _categorical(logits, u, out):
    weights = np.empty(logits.shape[1])
    for r in range(logits.shape[0]):
        top = -np.inf
        for k in range(logits.shape[1]):
            top = max(top, float(logits[r, k]))
        total = 0.0
        for k in range(logits.shape[1]):
            weights[k] = exp64(float(logits[r, k]) - top)
            total += weights[k]
        cdf, choice = 0.0, 0
        for k in range(logits.shape[1] - 1):
            cdf += weights[k] / total
            if u[r] > cdf:
                choice = k + 1
        out[r] = choice


def sample_categorical(logits: np.ndarray, uniforms: np.ndarray) -> np.ndarray:
    """Inverse-CDF samples of softmax(``logits``) over the last axis, one per ``uniforms`` entry
    (in [0, 1), same leading shape), in float64 from :func:`exp64`: int64."""
    logits = np.asarray(logits, np.float32)
    flat = np.ascontiguousarray(logits.reshape(-1, logits.shape[-1]))
    u = np.ascontiguousarray(np.asarray(uniforms, np.float64).reshape(-1))
    if len(u) != len(flat):
        raise ValueError(f"{len(u)} uniforms for {len(flat)} rows of logits")
    out = np.empty(len(flat), np.int64)
    _categorical(flat, u, out)
    return out.reshape(logits.shape[:-1])


#: sqrt(8 / e): the ratio-of-uniforms box of the standard normal (Kinderman and Monahan).
_ROU_SCALE = 1.7155277699214135


@njit(cache=True)
def _ratio_of_uniforms(u, out, filled):
    """Accept pairs (u1, u2) of ``u`` while ``out`` has room: x = sqrt(8/e) (u2 - 1/2) / u1 is a
    standard normal sample where u1 <= exp(-x^2 / 4). Returns the new fill count."""
    for k in range(0, u.shape[0] - 1, 2):
        if filled == out.shape[0]:
            break
        u1, u2 = u[k], u[k + 1]
        if u1 == 0.0:
            continue
        x = _ROU_SCALE * (u2 - 0.5) / u1
        if u1 <= exp64(-0.25 * (x * x)):
            out[filled] = x
            filled += 1
    return filled


def standard_normal(rng: np.random.Generator, shape: tuple[int, ...]) -> np.ndarray:
    """Standard normal float64 samples of ``shape`` from ``rng``'s uniforms by the ratio of
    uniforms with :func:`exp64`: the same numbers on any CPU (numpy's and torch's normal
    samplers call vectorised or C-library logarithms that differ across CPUs)."""
    out = np.empty(int(np.prod(shape)))
    filled = 0
    while filled < len(out):
        filled = _ratio_of_uniforms(rng.random(2 * (len(out) - filled) + 16), out, filled)
    return out.reshape(shape)


# ---- arctangent (float64, basic operations only; fdlibm's reduction and polynomial) ----------
_ATAN_HI = np.array([4.63647609000806093515e-01, 7.85398163397448278999e-01,
                     9.82793723247329054082e-01, 1.57079632679489655800e00])
_ATAN_LO = np.array([2.26987774529616870924e-17, 3.06161699786838301793e-17,
                     1.39033110312309984516e-17, 6.12323399573676603587e-17])
_ATAN_T = np.array([3.33333333333329318027e-01, -1.99999999998764832476e-01,
                    1.42857142725034663711e-01, -1.11111104054623557880e-01,
                    9.09088713343650656196e-02, -7.69187620504482999495e-02,
                    6.66107313738753120669e-02, -5.83357013379057348645e-02,
                    4.97687799461593236017e-02, -3.65315727442169155270e-02,
                    1.62858201153657823623e-02])
_PI = 3.14159265358979311600e00
_PI_LO = 1.22464679914735317720e-16


@njit(cache=True)
def atan64(x):
    """arctan(x) in float64 from basic operations (error < 1 ulp)."""
    if x != x:
        return x
    sign = -1.0 if x < 0.0 else 1.0
    a = abs(x)
    if a > 2.0**66:
        return sign * (_ATAN_HI[3] + _ATAN_LO[3])
    k = -1
    if a >= 0.4375:
        if a < 1.1875:
            if a < 0.6875:
                k, a = 0, (2.0 * a - 1.0) / (2.0 + a)
            else:
                k, a = 1, (a - 1.0) / (a + 1.0)
        elif a < 2.4375:
            k, a = 2, (a - 1.5) / (1.0 + 1.5 * a)
        else:
            k, a = 3, -1.0 / a
    z = a * a
    w = z * z
    t = _ATAN_T
    s1 = z * (t[0] + w * (t[2] + w * (t[4] + w * (t[6] + w * (t[8] + w * t[10])))))
    s2 = w * (t[1] + w * (t[3] + w * (t[5] + w * (t[7] + w * t[9]))))
    if k < 0:
        return sign * (a - a * (s1 + s2))
    return sign * (_ATAN_HI[k] - ((a * (s1 + s2) - _ATAN_LO[k]) - a))


@njit(cache=True)
def atan2_64(y, x):
    """arctan2(y, x) in float64 from basic operations (quadrants as C's atan2; finite inputs)."""
    if x != x or y != y:
        return x + y
    if y == 0.0:
        if x > 0.0 or (x == 0.0 and math.copysign(1.0, x) > 0.0):
            return y
        return math.copysign(_PI, y)
    if x == 0.0:
        return math.copysign(0.5 * _PI, y)
    z = atan64(abs(y / x))
    if x > 0.0:
        return math.copysign(z, y)
    return math.copysign(_PI - (z - _PI_LO), y)


@njit(cache=True)
def atan2_array(y, x, out):
    """out = :func:`atan2_64` elementwise over flat arrays."""
    for k in range(out.shape[0]):
        out[k] = atan2_64(y[k], x[k])


def arctan2(y: np.ndarray, x: np.ndarray) -> np.ndarray:
    """``np.arctan2`` by :func:`atan2_64`: NumPy's own differs between CPUs with and without
    AVX-512 in the last bit of some results."""
    y, x = np.broadcast_arrays(np.asarray(y, np.float64), np.asarray(x, np.float64))
    out = np.empty(y.shape)
    atan2_array(np.ascontiguousarray(y).reshape(-1), np.ascontiguousarray(x).reshape(-1),
                out.reshape(-1))
    return out
