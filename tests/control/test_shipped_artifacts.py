"""The shipped controller artifacts: they load, reproduce from their seeds, and meet the figures."""

import numpy as np
import pytest
import torch

from octobench.control.artifacts import (
    CURRENT_NNES,
    SHIPPED_NNES,
    build_basis,
    data_path,
    default_controller,
    spread_targets,
)
from octobench.control.basis import ActivationBasis
from octobench.control.es import energy_shaping_batch
from octobench.control.nnes import train_nnes
from octobench.control.workspace import default_workspace
from octobench.sim import ArmConfig, static_map
from octobench.tasks import ForagingConfig
from tests.commands import parsed

ARM = ArmConfig()


def test_the_shipped_basis_rebuilds_from_its_seed():
    shipped = ActivationBasis.load(data_path("basis.npz"))
    rebuilt, _ = build_basis(default_workspace(), ARM, seed=0)
    np.testing.assert_allclose(rebuilt.components, shipped.components, atol=1e-10)
    np.testing.assert_allclose(rebuilt.coeff_std, shipped.coeff_std, rtol=1e-10)
    metadata = ActivationBasis.read_metadata(data_path("basis.npz"))
    assert parsed(metadata["command"]) == parsed("octobench control basis --build-seed 0")


def test_the_basis_reproduces_fresh_es_profiles():
    basis = ActivationBasis.load(data_path("basis.npz"))
    targets = spread_targets(default_workspace(), 12, seed=5)  # not the build's targets
    es = energy_shaping_batch(ARM, targets * ARM.length, np.zeros((3, ARM.n_voronoi)))
    rebuilt = basis.decode(basis.encode(es.alpha))
    # Stated bound: RMS 0.01 per point, max 0.1 (the build's own profiles: 0.0039 and 0.074).
    assert np.sqrt(np.mean((rebuilt - es.alpha) ** 2)) < 0.01
    assert np.abs(rebuilt - es.alpha).max() < 0.1


@pytest.mark.parametrize("weights", sorted(SHIPPED_NNES))
@pytest.mark.parametrize("start", ["straight", "bent"])
def test_the_shipped_nnes_reaches_targets_in_w(start, weights):
    controller = default_controller(ARM, weights)
    assert controller.mirrored == SHIPPED_NNES[weights].mirrored
    targets = default_workspace().sample_uniform(np.random.default_rng(11), 200)
    alpha0 = np.zeros((200, 3, ARM.n_voronoi))
    if start == "bent":
        alpha0[:, 0] = 0.25
    alpha = controller.solve(targets, alpha0)
    error = np.linalg.norm(static_map(ARM, alpha).tip / ARM.length - targets, axis=1)
    assert np.median(error) < 0.01 and np.percentile(error, 90) < 0.03, (
        np.median(error), np.percentile(error, 90))


@pytest.mark.slow
@pytest.mark.parametrize("weights", sorted(SHIPPED_NNES))
def test_the_shipped_nnes_retrains_bit_for_bit_from_its_seed(weights):
    """`octobench control train-nnes --build-seed 0 --weights NAME` (nnes-v0: about 5 minutes on
    2 cores; nnes-v1: see docs/model.md 3.4)."""
    shipped = default_controller(ARM, weights)
    retrained, _ = train_nnes(shipped.basis, default_workspace().sample_uniform,
                              SHIPPED_NNES[weights], ARM, progress=False)
    for a, b in zip(shipped.network.parameters(), retrained.network.parameters(), strict=True):
        assert torch.equal(a, b)


def test_the_envs_default_weights_are_the_current_shipped_ones():
    # ForagingConfig names them without importing the controller (torch stays out of import)
    assert ForagingConfig().nnes_weights == CURRENT_NNES and CURRENT_NNES in SHIPPED_NNES
