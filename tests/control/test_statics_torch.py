"""The torch static map is the numba static map, differentiable."""

import numpy as np
import torch

from octobench.control.statics_torch import TorchStaticMap
from octobench.sim import ArmConfig, static_map
from octobench.sim.profiles import smooth_random_activations


def test_torch_and_numba_static_maps_agree_in_float64():
    config = ArmConfig()
    alpha = smooth_random_activations(np.random.default_rng(5), 64, config.n_voronoi)
    alpha[:4] = np.random.default_rng(6).uniform(0, 1, size=(4, 3, config.n_voronoi))  # rough too
    ours, theta = TorchStaticMap(config).shape(torch.from_numpy(alpha))
    reference = static_map(config, alpha)
    assert np.abs(ours.numpy() - reference.centreline).max() / config.length < 1e-9
    np.testing.assert_allclose(theta.numpy(), reference.theta, atol=1e-12)


def test_autograd_matches_finite_differences():
    config = ArmConfig(n_elements=12)  # small, so gradcheck's finite differences are quick
    statics = TorchStaticMap(config)
    alpha = torch.from_numpy(
        smooth_random_activations(np.random.default_rng(7), 2, config.n_voronoi) * 0.8 + 0.1)
    alpha.requires_grad_(True)
    assert torch.autograd.gradcheck(lambda a: statics.tip(a), (alpha,), eps=1e-6, atol=1e-8)


def test_float32_map_stays_close_to_float64():
    config = ArmConfig()
    alpha = smooth_random_activations(np.random.default_rng(8), 32, config.n_voronoi)
    tip64 = TorchStaticMap(config).tip(torch.from_numpy(alpha))
    tip32 = TorchStaticMap(config, dtype=torch.float32).tip(torch.from_numpy(alpha).float())
    assert (tip32.double() - tip64).abs().max() / config.length < 1e-5
