"""The workspace W and the attention space V (docs/model.md 2): coverage of static tips, geometry, symmetry,
uniform sampling and the shipped file (rebuilt bit for bit, guarded by the config hash)."""

import dataclasses
import io

import numpy as np
import pytest

from octobench.control.tip_sampling import sample_activations
from octobench.control.workspace import (
    STATIC_FIELDS,
    Workspace,
    WorkspaceFileError,
    build_workspace,
    config_hash,
    default_workspace,
    plot_workspace,
)
from octobench.sim import LM1, LM2, ArmConfig, static_map
from octobench.sim.profiles import smooth_random_activations

CONFIG = ArmConfig()


@pytest.fixture(scope="module")
def ws() -> Workspace:
    return default_workspace()


def fresh_tips(n: int, seed: int) -> np.ndarray:
    """Static tips (L0) of activations the build never saw: smooth, i.i.d. per point, and the
    build's own families from another stream, each also mirrored (LM1 <-> LM2)."""
    rng = np.random.default_rng(seed)
    alpha = np.concatenate([
        smooth_random_activations(rng, n, CONFIG.n_voronoi, n_modes=5),
        rng.random((n, 3, CONFIG.n_voronoi)) ** rng.uniform(0.2, 5.0, (n, 3, 1)),
        sample_activations(CONFIG, n, rng),
    ])
    mirrored = alpha[:, [LM2, LM1, 2]]
    return static_map(CONFIG, np.concatenate([alpha, mirrored])).tip / CONFIG.length


def test_the_shipped_file_is_rebuilt_exactly_from_its_parameters(ws):
    rebuilt = build_workspace(CONFIG, seed=ws.seed, n_samples=ws.n_samples, cell=ws.cell,
                              closing=ws.closing)
    np.testing.assert_array_equal(rebuilt.grid, ws.grid)
    np.testing.assert_array_equal(rebuilt.origin_index, ws.origin_index)
    assert rebuilt.cell == ws.cell and rebuilt.config_hash == ws.config_hash == config_hash(CONFIG)


def test_static_tips_of_fresh_random_activations_lie_in_the_workspace(ws):
    tips = fresh_tips(3000, seed=12345)
    assert ws.contains(tips).mean() >= 0.99


def test_reference_tips_lie_inside_and_points_clearly_outside_do_not(ws):
    # full TM extends the arm to 1.2806 L0, the straight arm ends at 1 L0 (docs/model.md 1.4)
    inside = np.array([[1.2806, 0.0], [1.0, 0.0], [0.8206, 0.0], [0.5, 0.5], [0.0, 1.0]])
    outside = np.array([[2.0, 0.0], [-1.0, 0.0], [0.5, 1.5], [0.5, -1.5], [1.35, 0.0], [-0.8, 0.0],
                        [np.nan, 0.0], [np.inf, 0.0]])
    assert ws.contains(inside).all()
    assert not ws.contains(outside).any()
    x_min, x_max, y_min, y_max = ws.extent
    assert 1.28 <= x_max <= 1.30 and -0.8 < x_min < -0.6 and y_min == -y_max and 1.0 < y_max < 1.3


def test_contains_is_vectorised_over_leading_axes(ws):
    points = np.random.default_rng(0).uniform(-1.5, 1.5, (4, 5, 2))
    result = ws.contains(points)
    assert result.shape == (4, 5) and result.dtype == bool
    np.testing.assert_array_equal(result.ravel(), ws.contains(points.reshape(-1, 2)))
    assert ws.contains([1.0, 0.0]).shape == ()
    with pytest.raises(ValueError, match=r"\(\.\.\., 2\)"):
        ws.contains(np.zeros((3, 3)))


def test_the_workspace_is_symmetric_in_y(ws):
    np.testing.assert_array_equal(ws.grid, ws.grid[:, ::-1])
    points = np.random.default_rng(1).uniform(-1.5, 1.5, (100_000, 2))
    np.testing.assert_array_equal(ws.contains(points), ws.contains(points * [1.0, -1.0]))


def test_attention_space_is_exactly_the_workspace_scaled_by_two(ws):
    v = ws.attention()
    points = np.random.default_rng(2).uniform(-3.0, 3.0, (100_000, 2))
    np.testing.assert_array_equal(v.contains(points), ws.contains(points / 2.0))
    assert v.extent == tuple(2.0 * e for e in ws.extent)
    assert v.area == pytest.approx(4.0 * ws.area)
    # V contains W (W is star-shaped about the base)
    centres = (np.argwhere(ws.grid) + ws.origin_index + 0.5) * ws.cell
    assert v.contains(centres).all()


def test_sample_uniform_draws_points_uniformly_over_the_workspace(ws):
    points = ws.sample_uniform(np.random.default_rng(3), 200_000)
    assert points.shape == (200_000, 2) and ws.contains(points).all()
    centres = (np.argwhere(ws.grid) + ws.origin_index + 0.5) * ws.cell
    np.testing.assert_allclose(points.mean(axis=0), centres.mean(axis=0), atol=5e-3)
    x_min, x_max, y_min, y_max = ws.extent
    np.testing.assert_allclose([points[:, 0].min(), points[:, 0].max(), points[:, 1].min(),
                                points[:, 1].max()], [x_min, x_max, y_min, y_max], atol=0.03)
    # the same generator state gives the same targets
    np.testing.assert_array_equal(ws.sample_uniform(np.random.default_rng(4), 10),
                                  ws.sample_uniform(np.random.default_rng(4), 10))
    v = ws.attention()
    assert v.contains(v.sample_uniform(np.random.default_rng(5), 10_000)).all()


def test_save_and_load_round_trip_in_a_small_file(ws, tmp_path):
    path = tmp_path / "w.npz"
    ws.save(path)
    assert path.stat().st_size < 50_000
    loaded = Workspace.load(path, CONFIG)
    np.testing.assert_array_equal(loaded.grid, ws.grid)
    assert (loaded.cell, loaded.seed, loaded.n_samples) == (ws.cell, ws.seed, ws.n_samples)
    with pytest.raises(ValueError, match="not a scaled copy"):
        ws.attention().save(tmp_path / "v.npz")


def test_loading_for_another_arm_names_both_config_hashes(ws, tmp_path):
    path = tmp_path / "w.npz"
    ws.save(path)
    other = CONFIG.replace(length=0.3)
    with pytest.raises(WorkspaceFileError) as err:
        Workspace.load(path, other)
    message = str(err.value)
    assert config_hash(CONFIG)[:12] in message and config_hash(other)[:12] in message
    assert str(path) in message and "rebuild" in message
    # fields the static map does not read keep the workspace valid
    Workspace.load(path, CONFIG.replace(damping_rate=3.0, drag=True, dt=CONFIG.dt / 2))


@pytest.mark.parametrize("content", [b"not a zip file", "truncated", "wrong keys"])
def test_a_corrupt_file_raises_an_error_naming_it(ws, tmp_path, content):
    path = tmp_path / "bad.npz"
    if content == "truncated":
        buffer = io.BytesIO()
        ws.save(buffer)
        path.write_bytes(buffer.getvalue()[: len(buffer.getvalue()) // 2])
    elif content == "wrong keys":
        np.savez(path, grid=np.ones(3))
    else:
        path.write_bytes(content)
    with pytest.raises(WorkspaceFileError, match="corrupt") as err:
        Workspace.load(path)
    assert str(path) in str(err.value)


def _perturbed(config: ArmConfig, name: str) -> ArmConfig | None:
    value = getattr(config, name)
    if isinstance(value, bool):
        candidates = [not value]
    elif isinstance(value, int):
        candidates = [value + 1]
    else:
        candidates = [value * 1.5, value * 0.5, value + 0.1]
    for candidate in candidates:
        if candidate == value:
            continue
        try:
            return config.replace(**{name: candidate})
        except ValueError:
            continue
    return None


def test_the_config_hash_covers_every_field_the_static_map_reads():
    alpha = smooth_random_activations(np.random.default_rng(6), 8, CONFIG.n_voronoi)
    tips = static_map(CONFIG, alpha).tip
    for field in dataclasses.fields(ArmConfig):
        changed = _perturbed(CONFIG, field.name)
        assert changed is not None, field.name
        if field.name in STATIC_FIELDS:
            assert config_hash(changed) != config_hash(CONFIG), field.name
        else:
            assert config_hash(changed) == config_hash(CONFIG), field.name
            np.testing.assert_array_equal(static_map(changed, alpha).tip, tips, err_msg=field.name)


def test_plot_workspace_draws_both_outlines_and_the_arm(ws):
    fig = plot_workspace(ws, samples=np.zeros((3, 2)))
    labels = fig.axes[0].get_legend_handles_labels()[1]
    assert {"workspace W", "attention space V (2 W)", "arm at rest"} <= set(labels)
    fig.savefig(io.BytesIO(), format="png")
    outline = ws.boundary()
    assert len(outline) >= 1 and all(line.shape[1] == 2 for line in outline)
