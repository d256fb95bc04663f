"""The activation basis: PCA properties, encode/decode, persistence."""

import numpy as np
import pytest
import torch

from octobench.control.basis import ActivationBasis, fit_basis
from octobench.sim.profiles import smooth_random_activations


@pytest.fixture(scope="module")
def profiles():
    return smooth_random_activations(np.random.default_rng(0), 200, 99)


def test_components_are_orthonormal_and_ordered(profiles):
    basis = fit_basis(profiles.reshape(-1, 99))
    np.testing.assert_allclose(basis.components @ basis.components.T, np.eye(11), atol=1e-12)
    assert np.all(np.diff(basis.explained_variance_ratio) <= 1e-15)


def test_decode_encode_reproduces_the_profiles_it_was_fitted_on(profiles):
    basis = fit_basis(profiles.reshape(-1, 99))
    rebuilt = basis.decode(basis.encode(profiles))
    # Smooth 3-mode profiles (clipped to [0, 1], so with kinks) are nearly 11-dimensional.
    assert np.sqrt(np.mean((rebuilt - profiles) ** 2)) < 5e-3
    assert np.abs(rebuilt - profiles).max() < 0.05


def test_torch_decoder_matches_numpy(profiles):
    basis = fit_basis(profiles.reshape(-1, 99))
    coefficients = basis.encode(profiles[:10])
    torch_decoder = basis.torch_decoder(torch.float64)
    np.testing.assert_allclose(torch_decoder.decode(torch.from_numpy(coefficients)).numpy(),
                               basis.decode(coefficients), atol=1e-12)
    np.testing.assert_allclose(torch_decoder.encode(torch.from_numpy(profiles[:10])).numpy(),
                               coefficients, atol=1e-10)


def test_fit_is_deterministic(profiles):
    a = fit_basis(profiles.reshape(-1, 99))
    b = fit_basis(profiles.reshape(-1, 99).copy())
    np.testing.assert_array_equal(a.components, b.components)


def test_save_load_round_trip_and_corrupt_file(tmp_path, profiles):
    basis = fit_basis(profiles.reshape(-1, 99))
    basis.save(tmp_path / "b.npz", command="test")
    loaded = ActivationBasis.load(tmp_path / "b.npz")
    np.testing.assert_array_equal(loaded.components, basis.components)
    assert ActivationBasis.read_metadata(tmp_path / "b.npz") == {"command": "test"}
    (tmp_path / "bad.npz").write_bytes(b"not a zip file")
    with pytest.raises(ValueError, match=r"bad.npz is not a valid activation-basis file"):
        ActivationBasis.load(tmp_path / "bad.npz")


def test_bad_shapes_are_named(profiles):
    basis = fit_basis(profiles.reshape(-1, 99))
    with pytest.raises(ValueError, match=r"alpha has shape \(3, 50\)"):
        basis.encode(np.zeros((3, 50)))
    with pytest.raises(ValueError, match=r"coefficients have shape \(5,\)"):
        basis.decode(np.zeros(5))
