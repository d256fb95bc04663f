"""Iterative ES and L-BFGS-B (docs/model.md 3.2): the adjoint gradient against torch autograd, the
descent, the termination rule, the bounds, and the batched form against the single one."""

import numpy as np
import pytest
import torch

from octobench.control.cost import activation_energy_weights, cost_torch
from octobench.control.es import (
    ES_STEP,
    cost_and_gradient,
    energy_shaping,
    energy_shaping_batch,
    lbfgsb,
)
from octobench.control.statics_torch import TorchStaticMap
from octobench.sim import ArmConfig, rod_parameters, static_map
from octobench.sim.profiles import smooth_random_activations

PARAMS = rod_parameters(ArmConfig())
N_POINTS = PARAMS.rest_length.shape[0] - 1
L0 = float(PARAMS.rest_length.sum())


def _reachable(seed: int, n: int) -> np.ndarray:
    """(n, 2) targets in m: static-map tips of random smooth activations."""
    rng = np.random.default_rng(seed)
    return static_map(PARAMS, smooth_random_activations(rng, n, N_POINTS)).tip


def _torch_cost_and_gradient(target, alpha, alpha0):
    smap = TorchStaticMap(PARAMS, dtype=torch.float64)
    a = torch.tensor(alpha[None], requires_grad=True)
    cost = cost_torch(a, torch.tensor(alpha0[None]), smap.tip(a), torch.tensor(target[None]),
                      torch.tensor(activation_energy_weights(PARAMS)), smap.length)
    cost.sum().backward()
    return float(cost.detach()[0]), a.grad[0].numpy()


def _triples(n: int = 10):
    rng = np.random.default_rng(11)
    for i in range(n):
        alpha, alpha0 = smooth_random_activations(rng, 2, N_POINTS)
        if i % 3 == 1:  # activations at and near the bounds
            alpha = np.where(rng.random(alpha.shape) < 0.5, 1.0 - 1e-9 * rng.random(alpha.shape),
                             1e-9 * rng.random(alpha.shape))
            alpha[:, ::7] = 0.0
            alpha[:, 3::7] = 1.0
        if i % 3 == 2:
            alpha0 = np.zeros_like(alpha0)
        target = rng.uniform(-0.6, 1.3, 2) * L0
        yield target, alpha, alpha0


@pytest.mark.parametrize(("target", "alpha", "alpha0"), list(_triples()))
def test_adjoint_gradient_and_cost_match_torch_autograd(target, alpha, alpha0):
    cost, grad = cost_and_gradient(PARAMS, target, alpha, alpha0)
    cost_ref, grad_ref = _torch_cost_and_gradient(target, alpha, alpha0)
    assert cost == pytest.approx(cost_ref, rel=1e-12)
    assert np.abs(grad - grad_ref).max() <= 1e-8 * np.abs(grad_ref).max()
    np.testing.assert_allclose(grad, grad_ref, rtol=1e-7, atol=1e-10 * np.abs(grad_ref).max())


def test_es_is_the_projected_gradient_iteration_and_descends():
    target = _reachable(1, 1)[0]
    alpha0 = smooth_random_activations(np.random.default_rng(2), 1, N_POINTS)[0]
    alpha = alpha0.copy()
    costs = []
    for _ in range(300):
        cost, grad = cost_and_gradient(PARAMS, target, alpha, alpha0)
        costs.append(cost)
        alpha = np.clip(alpha - ES_STEP * grad, 0.0, 1.0)
    assert np.all(np.diff(costs) <= 1e-12 * np.abs(costs[1:]))
    result = energy_shaping(PARAMS, target, alpha0, max_iterations=300, tol=0.0)
    np.testing.assert_array_equal(result.alpha, alpha)
    assert result.iterations == 300 and not result.converged


def test_es_reaches_reachable_targets_within_one_percent_and_j_falls_over_the_sweep():
    targets = _reachable(3, 6)
    alpha0 = np.zeros((3, N_POINTS))
    for target in targets:
        sweep = [energy_shaping(PARAMS, target, alpha0, max_iterations=n) for n in (0, 100, 1000, 10_000)]
        costs = [r.cost for r in sweep]
        assert all(later <= earlier for earlier, later in zip(costs, costs[1:], strict=False)), costs
        final = sweep[-1]
        assert final.tip_error_L0 < 0.01
        assert final.alpha.min() >= 0.0 and final.alpha.max() <= 1.0
        tip = static_map(PARAMS, final.alpha).tip[0]
        assert np.linalg.norm(tip - target) / L0 == pytest.approx(final.tip_error_L0, rel=1e-9)


def test_lbfgsb_is_no_worse_than_es_and_respects_the_bounds():
    # From a straight arm, scipy alone stops early on these three (J 10-140% above ES@10k): the
    # restarts must recover; the fourth starts bent.
    targets = _reachable(2024, 50)[[0, 1, 21, 5]]
    bent = smooth_random_activations(np.random.default_rng(4), 1, N_POINTS)[0]
    starts = [np.zeros((3, N_POINTS))] * 3 + [bent]
    for target, alpha0 in zip(targets, starts, strict=True):
        es = energy_shaping(PARAMS, target, alpha0, max_iterations=10_000)
        lb = lbfgsb(PARAMS, target, alpha0)
        assert lb.converged and lb.cost <= es.cost * (1 + 1e-9)
        assert lb.alpha.min() >= 0.0 and lb.alpha.max() <= 1.0
        cost, _ = cost_and_gradient(PARAMS, target, lb.alpha, alpha0)
        assert cost == pytest.approx(lb.cost, rel=1e-12)


def test_es_stops_once_the_tip_is_within_tol():
    target = _reachable(6, 1)[0]
    alpha0 = np.zeros((3, N_POINTS))
    result = energy_shaping(PARAMS, target, alpha0, max_iterations=10_000, tol=1e-2)
    assert result.converged and 0 < result.iterations < 10_000
    assert result.tip_error_L0 < 1e-2
    before = energy_shaping(PARAMS, target, alpha0, max_iterations=result.iterations - 1, tol=1e-2)
    assert not before.converged and before.tip_error_L0 >= 1e-2
    again = energy_shaping(PARAMS, target, alpha0, max_iterations=result.iterations, tol=1e-2)
    np.testing.assert_array_equal(again.alpha, result.alpha)


def test_batched_es_equals_the_single_call_bit_for_bit():
    targets = np.concatenate([_reachable(7, 5), [[0.5 * L0, 1.2 * L0]]])  # the last is out of reach
    alpha0 = smooth_random_activations(np.random.default_rng(8), len(targets), N_POINTS)
    alpha0[0] = 0.0
    batch = energy_shaping_batch(PARAMS, targets, alpha0, max_iterations=2000, tol=2e-4)
    for b, target in enumerate(targets):
        single = energy_shaping(PARAMS, target, alpha0[b], max_iterations=2000, tol=2e-4)
        np.testing.assert_array_equal(batch.alpha[b], single.alpha)
        assert batch.cost[b] == single.cost and batch.tip_error_L0[b] == single.tip_error_L0
        assert batch.iterations[b] == single.iterations and batch.converged[b] == single.converged
    shared = energy_shaping_batch(PARAMS, targets[:2], np.zeros((3, N_POINTS)), max_iterations=50)
    np.testing.assert_array_equal(shared.alpha[0], energy_shaping(
        PARAMS, targets[0], np.zeros((3, N_POINTS)), max_iterations=50).alpha)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"alpha0": np.full((3, 99), 1.5)}, r"alpha0\[0, 0\] = 1.5 is outside the allowed range"),
        ({"alpha0": np.zeros((3, 98))}, r"alpha0 has shape \(3, 98\); expected \(3, 99\)"),
        ({"target": [np.nan, 0.0]}, r"target\[0\] = nan"),
        ({"max_iterations": -1}, r"max_iterations = -1"),
        ({"step": 0.0}, r"step = 0.0"),
    ],
)
def test_bad_inputs_name_the_argument(kwargs, match):
    args = {"target": [0.1, 0.0], "alpha0": np.zeros((3, 99))} | kwargs
    with pytest.raises(ValueError, match=match):
        energy_shaping(PARAMS, **args)
