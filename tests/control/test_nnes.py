"""NN-ES: network, deterministic training, inference API, checkpoints."""

import numpy as np
import pytest
import torch

from octobench.control.basis import fit_basis
from octobench.control.nnes import (
    NNESController,
    NNESNetwork,
    NNESTrainConfig,
    train_nnes,
)
from octobench.sim import ArmConfig, static_map
from octobench.sim.profiles import smooth_random_activations

ARM = ArmConfig()


@pytest.fixture(scope="module")
def basis():
    return fit_basis(smooth_random_activations(np.random.default_rng(0), 200, 99).reshape(-1, 99))


@pytest.fixture(scope="module")
def target_pool():
    return static_map(ARM, smooth_random_activations(np.random.default_rng(1), 4000, 99)).tip / ARM.length


def _sampler(pool):
    return lambda rng, n: pool[rng.integers(0, len(pool), n)]


def test_network_shape_and_size():
    net = NNESNetwork()
    assert sum(p.numel() for p in net.parameters()) == 35 * 128 + 128 + 2 * (128 * 128 + 128) + 128 * 33 + 33
    assert net(torch.zeros(4, 2), torch.zeros(4, 33)).shape == (4, 33)


def test_training_is_deterministic_from_the_seed_and_learns(basis, target_pool):
    config = NNESTrainConfig(steps=120, batch_size=64, seed=3)
    a, history_a = train_nnes(basis, _sampler(target_pool), config, ARM, progress=False)
    b, _ = train_nnes(basis, _sampler(target_pool), config, ARM, progress=False)
    for pa, pb in zip(a.network.parameters(), b.network.parameters(), strict=True):
        assert torch.equal(pa, pb)
    tip_error = history_a["median_tip_error_L0"]
    assert tip_error[-1] < 0.5 * tip_error[0], tip_error


def test_solve_accepts_one_query_or_a_batch(basis, target_pool):
    controller = NNESController(NNESNetwork(), basis, ARM)
    one = controller.solve(np.array([0.6, 0.3]), np.zeros((3, 99)))
    many = controller.solve(np.tile([0.6, 0.3], (5, 1)), np.zeros((5, 3, 99)))
    assert one.shape == (3, 99) and many.shape == (5, 3, 99)
    np.testing.assert_allclose(many[0], one, atol=1e-6)
    assert one.min() >= 0.0 and one.max() <= 1.0
    with pytest.raises(ValueError, match="must be finite"):
        controller.solve(np.array([np.nan, 0.3]), np.zeros((3, 99)))
    with pytest.raises(ValueError, match=r"must be \(B, 2\) and \(B, 3, 99\)"):
        controller.solve(np.zeros((2, 2)), np.zeros((3, 3, 99)))


def test_checkpoint_round_trip_and_clear_errors(tmp_path, basis):
    controller = NNESController(NNESNetwork(), basis, ARM)
    path = tmp_path / "nnes.pt"
    controller.save(path, NNESTrainConfig(), {"note": "test"})
    loaded = NNESController.load(path, ARM)
    q, a0 = np.array([[0.5, 0.2]]), np.zeros((1, 3, 99))
    np.testing.assert_array_equal(loaded.solve(q, a0), controller.solve(q, a0))
    with pytest.raises(ValueError, match="was trained for an arm with config hash"):
        NNESController.load(path, ArmConfig(youngs_modulus=2e4))
    (tmp_path / "corrupt.pt").write_bytes(path.read_bytes()[:100])
    with pytest.raises(ValueError, match="corrupt.pt is corrupt or not a readable NN-ES checkpoint"):
        NNESController.load(tmp_path / "corrupt.pt", ARM)
    payload = torch.load(path, weights_only=True)
    payload["format_version"] = 99
    torch.save(payload, tmp_path / "future.pt")
    with pytest.raises(ValueError, match="has NN-ES checkpoint format 99"):
        NNESController.load(tmp_path / "future.pt", ARM)


def test_loading_leaves_torchs_global_generator_alone(tmp_path, basis):
    """An env loads its controller once per process: if that drew from torch's generator, the
    first training seeded before building its env would differ from every later one."""
    path = tmp_path / "nnes.pt"
    NNESController(NNESNetwork(), basis, ARM).save(path, NNESTrainConfig(), {})
    torch.manual_seed(0)
    before = torch.random.get_rng_state()
    NNESController.load(path, ARM)
    assert torch.equal(torch.random.get_rng_state(), before)


def test_a_mirrored_network_sees_only_targets_above_the_arm(basis):
    torch.manual_seed(0)
    controller = NNESController(NNESNetwork(), basis, ARM, mirrored=True)
    seen = []
    controller.network.register_forward_hook(lambda module, inputs, output: seen.append(inputs[0]))
    rng = np.random.default_rng(0)
    targets = rng.uniform(-1.0, 1.0, (64, 2))
    alpha0 = smooth_random_activations(rng, 64, 99)
    answer = controller.solve(targets, alpha0)
    assert (seen[0][:, 1] >= 0).all() and (targets[:, 1] < 0).any()
    swap = [1, 0, 2]
    mirrored = controller.solve(targets * [1.0, -1.0], alpha0[:, swap])
    np.testing.assert_array_equal(mirrored, answer[:, swap])
    unmirrored = NNESController(controller.network, basis, ARM)
    assert not np.array_equal(unmirrored.solve(targets * [1.0, -1.0], alpha0[:, swap]), mirrored)


def test_a_format_1_checkpoint_loads_unmirrored(tmp_path, basis):
    controller = NNESController(NNESNetwork(), basis, ARM, mirrored=True)
    controller.save(tmp_path / "nnes.pt", NNESTrainConfig(), {})
    assert NNESController.load(tmp_path / "nnes.pt", ARM).mirrored
    payload = torch.load(tmp_path / "nnes.pt", weights_only=True)
    payload["format_version"] = 1
    del payload["mirrored"]
    torch.save(payload, tmp_path / "v1.pt")
    assert not NNESController.load(tmp_path / "v1.pt", ARM).mirrored


def test_bad_training_config_names_the_field():
    with pytest.raises(ValueError, match=r"NNESTrainConfig.loss = 'l2' is invalid"):
        NNESTrainConfig(loss="l2")
    with pytest.raises(ValueError, match=r"NNESTrainConfig.steps = 0"):
        NNESTrainConfig(steps=0)
    with pytest.raises(ValueError, match="straight_fraction"):
        NNESTrainConfig(straight_fraction=0.8, chained_fraction=0.5)
