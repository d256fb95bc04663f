"""The fixed-order kernels (docs/protocol.md "Same numbers everywhere"): the actors' evaluator
computes what torch computes, row by row independent of the batch; the float64 exponentials are
accurate; the samplers draw what they claim."""

import math

import numpy as np
import pytest
import torch

from octobench.fixed_order import (
    PARALLEL_MIN_ROWS,
    FixedOrderMLP,
    exp64,
    expm1_64,
    matmul64,
    sample_categorical,
    standard_normal,
)


@pytest.mark.parametrize("activation", ["ReLU", "Tanh", "ELU"])
def test_the_mlp_computes_what_torch_computes_and_rows_do_not_see_each_other(activation):
    torch.manual_seed(0)
    act = getattr(torch.nn, activation)
    net = torch.nn.Sequential(torch.nn.Linear(14, 32), act(), torch.nn.Linear(32, 16), act(),
                              torch.nn.Linear(16, 4))
    mlp = FixedOrderMLP.from_torch(net)
    x = np.random.default_rng(1).normal(0, 2, (3 * PARALLEL_MIN_ROWS + 3, 14)).astype(np.float32)
    got = mlp(x)
    with torch.no_grad():
        want = net(torch.from_numpy(x)).numpy()
    assert got.dtype == np.float32 and got.shape == want.shape
    np.testing.assert_allclose(got, want, rtol=0, atol=2e-6)
    for start, size in ((0, 1), (5, 9), (17, PARALLEL_MIN_ROWS)):
        np.testing.assert_array_equal(mlp(x[start:start + size]).view(np.int32),
                                      got[start:start + size].view(np.int32))


def test_the_mlp_refuses_what_it_cannot_evaluate():
    with pytest.raises(ValueError, match="layer Sigmoid is not supported"):
        FixedOrderMLP.from_torch([torch.nn.Linear(3, 2), torch.nn.Sigmoid()])
    with pytest.raises(ValueError, match=r"ELU\(alpha=0.5\) is not supported"):
        FixedOrderMLP.from_torch([torch.nn.Linear(3, 2), torch.nn.ELU(alpha=0.5)])
    mlp = FixedOrderMLP.from_torch([torch.nn.Linear(3, 2)])
    with pytest.raises(ValueError, match=r"input of shape \(4, 5\): expected \(rows, 3\)"):
        mlp(np.zeros((4, 5), np.float32))


def test_exp_and_expm1_are_accurate_to_the_last_bits():
    rng = np.random.default_rng(2)
    for x in np.concatenate([rng.uniform(-700, 700, 2000), rng.uniform(-1, 1, 2000),
                             [0.0, 1e-12, -1e-300, 0.34, -0.34, 709.0]]):
        assert exp64(x) == pytest.approx(math.exp(x), rel=4e-16, abs=0)
        assert expm1_64(x) == pytest.approx(math.expm1(x), rel=1e-15, abs=1e-300)
    assert exp64(-800.0) == 0.0 and exp64(800.0) == math.inf and math.isnan(exp64(math.nan))


def test_the_categorical_sampler_inverts_the_softmax_cdf():
    p = np.array([[0.0, 0.0]], np.float32)
    assert sample_categorical(p, np.array([0.49])).tolist() == [0]
    assert sample_categorical(p, np.array([0.51])).tolist() == [1]
    three = np.log(np.array([[0.2, 0.3, 0.5]], np.float32))
    assert [int(sample_categorical(three, np.array([u]))[0]) for u in (0.1, 0.3, 0.6)] == [0, 1, 2]
    u = np.random.default_rng(3).random(200_000)
    draws = sample_categorical(np.repeat(three, len(u), axis=0), u)
    assert np.bincount(draws) / len(u) == pytest.approx([0.2, 0.3, 0.5], abs=0.005)


def test_standard_normal_has_the_normal_moments_and_repeats_from_a_seed():
    x = standard_normal(np.random.default_rng(4), (400_000,))
    assert abs(x.mean()) < 0.005 and x.std() == pytest.approx(1.0, abs=0.005)
    assert (x**4).mean() == pytest.approx(3.0, abs=0.05)
    assert np.mean(np.abs(x) < 1.0) == pytest.approx(0.6827, abs=0.003)
    again = standard_normal(np.random.default_rng(4), (400, 1000))
    np.testing.assert_array_equal(again.reshape(-1), x)


def test_matmul64_is_one_chain_per_output_in_order():
    rng = np.random.default_rng(5)
    x, m = rng.normal(size=(7, 11)), rng.normal(size=(11, 3))
    want = np.zeros((7, 3))
    for i in range(11):  # an in-order chain; FMA and separate roundings differ by an ulp at most
        want = want + x[:, i:i + 1] * m[i]
    np.testing.assert_allclose(matmul64(x, m), want, rtol=1e-14, atol=1e-14)
    np.testing.assert_array_equal(matmul64(x[2:3], m), matmul64(x, m)[2:3])
