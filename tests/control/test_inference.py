"""`NNESQuery`: NN-ES answers defined by the fixed-order kernel (docs/model.md 3.4, docs/protocol.md
"Same numbers everywhere"): equal to a slow exact reference of that definition, independent of the
rows beside a query and of the thread count, and the function the torch network computes."""

from fractions import Fraction

import numpy as np
import pytest
import torch

from octobench.control import default_controller, default_workspace
from octobench.control.inference import CoefficientDecoder, NNESQuery
from octobench.control.nnes import MIRRORED_MUSCLES
from octobench.fixed_order import BLOCK_ROWS, PARALLEL_MIN_ROWS
from octobench.sim.profiles import smooth_random_activations


@pytest.fixture(scope="module")
def controller():
    return default_controller()


@pytest.fixture(scope="module")
def query(controller):
    return NNESQuery(controller)


def _bits(a: np.ndarray) -> np.ndarray:
    return a.view(np.int64)


def _problems(rng, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Targets in W; starts straight, random smooth, or outside W's usual range (uniform)."""
    targets = default_workspace().sample_uniform(rng, n)
    alpha0 = smooth_random_activations(rng, n, 99)
    kind = rng.integers(0, 3, n)
    alpha0[kind == 0] = 0.0
    alpha0[kind == 2] = rng.uniform(0.0, 1.0, (int((kind == 2).sum()), 3, 99))
    return targets, alpha0


# ---- the definition, computed exactly in Python ------------------------------------------------
def _round32(x: Fraction) -> np.float32:
    """``x`` rounded once to the nearest float32 (ties to even), from the exact rational."""
    if x == 0:
        return np.float32(0.0)
    sign, x = (-1, -x) if x < 0 else (1, x)
    e = x.numerator.bit_length() - x.denominator.bit_length()
    while Fraction(2) ** e > x:
        e -= 1
    while Fraction(2) ** (e + 1) <= x:
        e += 1
    e = max(e, -126)                                    # subnormals keep the last exponent
    scaled = x / Fraction(2) ** (e - 23)                # 24 significant bits
    q, r = divmod(scaled.numerator, scaled.denominator)
    if 2 * r > scaled.denominator or (2 * r == scaled.denominator and q % 2):
        q += 1
    return np.float32(sign * q * 2.0 ** (e - 23))


def _chain(x: np.ndarray, matrix: np.ndarray) -> np.ndarray:
    """One exactly rounded FMA chain per output, inner index in order, from zero."""
    out = []
    for j in range(matrix.shape[1]):
        acc = np.float32(0.0)
        for i in range(matrix.shape[0]):
            acc = _round32(Fraction(float(matrix[i, j])) * Fraction(float(x[i])) + Fraction(float(acc)))
        out.append(acc)
    return np.array(out, np.float32)


def _reference(controller, target: np.ndarray, alpha0: np.ndarray) -> np.ndarray:
    """One query by the definition: float32 elementwise steps, exact FMA chains."""
    f32 = np.float32
    below = controller.mirrored and f32(target[1]) < 0      # the mirrored query (nnes.py)
    if below:
        target, alpha0 = np.array([target[0], -target[1]]), alpha0[list(MIRRORED_MUSCLES)]
    d = controller._decoder
    mean, std = d.point_mean.numpy(), d.point_std.numpy()
    comps, cmean, cstd = d.components.numpy(), d.coeff_mean.numpy(), d.coeff_std.numpy()
    x = [f32(target[0]), f32(target[1])]
    for m in range(3):
        z = (alpha0[m].astype(f32) - mean) / std
        x.extend((_chain(z, comps.T) - cmean) / cstd)
    x = np.array(x, f32)
    layers = [m for m in controller.network.net if isinstance(m, torch.nn.Linear)]
    for k, layer in enumerate(layers):
        x = _chain(x, layer.weight.detach().numpy().T) + layer.bias.detach().numpy()
        if k < len(layers) - 1:
            x = np.maximum(x, f32(0.0))
    out = []
    for m in range(3):
        c = x[m * 11:(m + 1) * 11] * cstd + cmean
        out.append(np.clip(_chain(c, comps) * std + mean, f32(0.0), f32(1.0)))
    out = np.array(out).astype(np.float64)
    return out[list(MIRRORED_MUSCLES)] if below else out


def test_a_query_equals_its_definition_computed_exactly(controller, query):
    rng = np.random.default_rng(11)
    targets, alpha0 = _problems(rng, 4)
    targets[:2, 1] = np.abs(targets[:2, 1])
    targets[2:, 1] = -np.abs(targets[2:, 1])                 # two above the arm, two below
    got = query(targets, alpha0)
    for k in range(4):
        np.testing.assert_array_equal(_bits(got[k]), _bits(_reference(controller, targets[k], alpha0[k])))


def test_the_shipped_weights_answer_a_mirrored_query_with_the_mirrored_answer(controller, query):
    """Swapping LM1 and LM2 mirrors the static map exactly, so the controller's answer to (x, -y)
    from the mirrored start is the mirrored answer to (x, y), bit for bit, on every path."""
    assert controller.mirrored
    rng = np.random.default_rng(2)
    targets, alpha0 = _problems(rng, 2 * PARALLEL_MIN_ROWS + 3)
    targets = targets[targets[:, 1] != 0]
    mirrored_targets, mirrored_alpha0 = targets * [1.0, -1.0], alpha0[:, list(MIRRORED_MUSCLES)]
    for solve in (query, controller.solve):
        answer, mirrored = solve(targets, alpha0), solve(mirrored_targets, mirrored_alpha0)
        np.testing.assert_array_equal(_bits(mirrored), _bits(answer[:, list(MIRRORED_MUSCLES)]))


# ---- independent of the rows beside it and of the threads --------------------------------------
def test_a_row_is_the_same_bits_alone_and_in_any_batch(query):
    rng = np.random.default_rng(0)
    n = 3 * PARALLEL_MIN_ROWS + 5                       # serial and threaded, partial blocks
    targets, alpha0 = _problems(rng, n)
    batch = query(targets, alpha0)
    assert batch.shape == (n, 3, 99) and batch.dtype == np.float64
    for size in (1, 2, 5, BLOCK_ROWS - 1, BLOCK_ROWS + 1, PARALLEL_MIN_ROWS - 1, PARALLEL_MIN_ROWS):
        for start in (0, 7):
            part = query(targets[start:start + size], alpha0[start:start + size])
            np.testing.assert_array_equal(_bits(part), _bits(batch[start:start + size]))


def test_the_thread_count_changes_no_bit(query):
    import numba

    rng = np.random.default_rng(5)
    targets, alpha0 = _problems(rng, 300)
    before = numba.get_num_threads()
    try:
        answers = []
        for n in sorted({1, numba.config.NUMBA_NUM_THREADS}):
            numba.set_num_threads(n)
            answers.append(query(targets, alpha0))
    finally:
        numba.set_num_threads(before)
    for other in answers[1:]:
        np.testing.assert_array_equal(_bits(other), _bits(answers[0]))


def test_chained_queries_stay_batch_independent(query):
    """Reach after reach, each query from the previous answer (the greedy sequence's pattern)."""
    rng = np.random.default_rng(7)
    alpha = np.zeros((16, 3, 99))
    for _ in range(6):
        targets = default_workspace().sample_uniform(rng, 16)
        answer = query(targets, alpha)
        for k in range(16):  # one at a time too, as a lone arm asks
            np.testing.assert_array_equal(_bits(query(targets[k:k + 1], alpha[k:k + 1])),
                                          _bits(answer[k:k + 1]))
        alpha = answer


# ---- the function the network computes ---------------------------------------------------------
def test_the_kernel_computes_what_the_torch_network_computes(controller, query):
    rng = np.random.default_rng(3)
    targets, alpha0 = _problems(rng, 200)
    with torch.no_grad():
        want = controller.solve_torch(torch.from_numpy(targets.astype(np.float32)),
                                      torch.from_numpy(alpha0.astype(np.float32))).numpy()
    np.testing.assert_allclose(query(targets, alpha0), want, rtol=0, atol=2e-5)


def test_the_decoder_is_nnes_decode(controller):
    rng = np.random.default_rng(4)
    coefficients = rng.normal(0.0, 1.0, (40, 33)).astype(np.float32)
    decoder = CoefficientDecoder(controller.basis)
    got = decoder(coefficients)
    with torch.no_grad():
        want = controller._decoder.decode(torch.from_numpy(coefficients)).numpy()
    np.testing.assert_allclose(got, want, rtol=0, atol=2e-6)
    np.testing.assert_array_equal(_bits(decoder(coefficients[5:6])), _bits(got[5:6]))
    with pytest.raises(ValueError, match=r"coefficients of shape \(40, 32\): expected \(n, 33\)"):
        decoder(coefficients[:, :32])


def test_no_query_rows_gives_an_empty_answer(query):
    assert query(np.zeros((0, 2)), np.zeros((0, 3, 99))).shape == (0, 3, 99)
