"""NN-ES evaluation (docs/model.md 3.4): the similarity metric, and one small end-to-end run of
``evaluate_nnes`` with a quick controller trained here (every key present, values finite and in
range, the figures written)."""

import json
import math

import numpy as np
import pytest

from octobench.control.artifacts import spread_targets
from octobench.control.basis import fit_basis
from octobench.control.es import energy_shaping_batch
from octobench.control.nnes import NNESTrainConfig, train_nnes
from octobench.control.workspace import default_workspace
from octobench.sim import ArmConfig, rod_parameters, static_map
from octobench.sim.profiles import smooth_random_activations
from octobench.validation.controller import evaluate_nnes, similarity_D

ARM = ArmConfig()
S_L0 = np.linspace(0.0, 1.0, ARM.n_nodes)


def test_similarity_of_identical_shapes_is_one():
    alpha = smooth_random_activations(np.random.default_rng(0), 5, ARM.n_voronoi)
    x = static_map(ARM, alpha).centreline / ARM.length
    np.testing.assert_allclose(similarity_D(x, x, S_L0), 1.0)


@pytest.mark.parametrize("d", [0.0, 0.01, 0.3, 2.0])
def test_similarity_of_a_shape_shifted_by_d_is_one_over_one_plus_d(d):
    alpha = smooth_random_activations(np.random.default_rng(1), 3, ARM.n_voronoi)
    x = static_map(ARM, alpha).centreline / ARM.length
    direction = np.array([0.6, -0.8])[None, :, None]
    np.testing.assert_allclose(similarity_D(x, x + d * direction, S_L0), 1.0 / (1.0 + d),
                               rtol=1e-12)
    # non-uniform sampling of s integrates the same constant gap
    s = np.sort(np.random.default_rng(2).random(ARM.n_nodes))
    s[0], s[-1] = 0.0, 1.0
    assert similarity_D(x[0], x[0] + d * direction[0], s) == pytest.approx(1.0 / (1.0 + d))


@pytest.fixture(scope="module")
def quick_controller():
    """A basis from cheap ES solutions and NN-ES trained for 200 small steps (not the shipped one)."""
    workspace = default_workspace()
    targets = spread_targets(workspace, 24, seed=0, candidates=2000)
    es = energy_shaping_batch(rod_parameters(ARM), targets * ARM.length,
                              np.zeros((3, ARM.n_voronoi)), max_iterations=300)
    basis = fit_basis(es.alpha.reshape(-1, ARM.n_voronoi))
    controller, _ = train_nnes(basis, workspace.sample_uniform,
                               NNESTrainConfig(steps=150, batch_size=64, learning_rate=3e-3),
                               ARM, progress=False)
    return controller


@pytest.fixture(scope="module")
def evaluation(quick_controller, tmp_path_factory):
    plots = tmp_path_factory.mktemp("nnes_plots")
    result = evaluate_nnes(ARM, n_targets=8, seed=3, plots=plots, controller=quick_controller,
                           es_caps=(10, 100, 1000), dynamic_duration_s=0.5)
    return result, plots


HEADLINE = ["median_tip_error_L0", "p90_tip_error_L0", "mean_similarity_D", "nnes_energy_over_es",
            "static_capture_rate", "dynamic_capture_rate", "dynamic_median_final_distance_L0",
            "dynamic_median_final_gap_to_static_L0",
            "nnes_us_per_query_single", "nnes_us_per_query_batched",
            "nnes_us_per_query_batched_one_thread", "lbfgsb_ms_per_solution",
            "speedup_vs_es", "speedup_vs_es_single", "speedup_vs_lbfgsb"]
METHODS = ["NN-ES", "ES@10", "ES@100", "ES@1k", "L-BFGS-B"]


def test_every_figure_is_present_finite_and_in_range(evaluation):
    result, _ = evaluation
    assert json.loads(json.dumps(result)) == result  # JSON-able as is
    for key in HEADLINE:
        assert math.isfinite(result[key]) and result[key] >= 0, key
    assert result["n_problems"] == 16 and result["es_reference_iterations"] == 1000
    assert 0 < result["mean_similarity_D"] <= 1
    assert result["median_tip_error_L0"] <= result["p90_tip_error_L0"]
    for key in ("static_capture_rate", "dynamic_capture_rate"):
        assert 0 <= result[key] <= 1
    for key in ("speedup_vs_es", "speedup_vs_es_single", "speedup_vs_lbfgsb", "nnes_energy_over_es",
                "nnes_us_per_query_single", "nnes_us_per_query_batched", "lbfgsb_ms_per_solution"):
        assert result[key] > 0, key
    for key in ("es_ms_per_solution", "es_batched_ms_per_solution"):
        assert set(result[key]) == {"10", "100", "1000"}
        assert all(v > 0 and math.isfinite(v) for v in result[key].values())
    for start in ("straight", "bent"):
        per = result["per_start"][start]
        assert 0 < per["mean_similarity_D"] <= 1
        assert 0 <= per["dynamic_capture_rate"] <= 1 and 0 <= per["static_capture_rate"] <= 1
        assert all(math.isfinite(v) and v >= 0 for v in per.values())
    halves = result["per_half_plane"]
    assert set(halves) == {"y>=0", "y<0"}
    assert sum(h["n_problems"] for h in halves.values()) == result["n_problems"]
    for half in halves.values():
        assert 0 < half["mean_similarity_D"] <= 1 and 0 <= half["static_capture_rate"] <= 1
        assert half["dynamic_capture_rate"] is None or 0 <= half["dynamic_capture_rate"] <= 1
    assert list(result["methods"]) == METHODS
    for name, method in result["methods"].items():
        assert all(math.isfinite(v) and v >= 0 for v in method.values()), name
        assert 0 < method["mean_similarity_D"] <= 1
    assert result["methods"]["ES@1k"]["mean_similarity_D"] == 1.0  # the reference itself
    # more ES iterations reach closer; L-BFGS-B solves the same problem
    es_err = [result["methods"][m]["median_tip_error_L0"] for m in ("ES@10", "ES@100", "ES@1k")]
    assert es_err[0] > es_err[1] > es_err[2]
    assert result["methods"]["L-BFGS-B"]["median_tip_error_L0"] < 0.01


def test_headline_figures_are_the_nnes_method_figures(evaluation):
    result, _ = evaluation
    nn = result["methods"]["NN-ES"]
    assert result["median_tip_error_L0"] == nn["median_tip_error_L0"]
    assert result["mean_similarity_D"] == nn["mean_similarity_D"]
    assert result["dynamic_capture_rate"] == result["per_start"]["straight"]["dynamic_capture_rate"]
    assert result["speedup_vs_es"] == pytest.approx(
        1e3 * result["es_batched_ms_per_solution"]["1000"] / result["nnes_us_per_query_batched"])


def test_plots_are_written_as_pngs(evaluation):
    result, plots = evaluation
    assert set(result["plots"]) == {"energy_map", "arm_shapes", "method_boxplots"}
    for path in result["plots"].values():
        with open(path, "rb") as f:
            assert f.read(8) == b"\x89PNG\r\n\x1a\n"
        assert str(plots) in path


def test_cli_eval_prints_the_evaluation_as_json(quick_controller, monkeypatch, capsys):
    from octobench import cli
    from octobench.validation import controller as evaluate

    real = evaluate.evaluate_nnes

    weights_asked = []

    def small(arm, n_targets, seed, plots, weights):  # the CLI's call, quick controller and budget
        weights_asked.append(weights)
        return real(arm, n_targets=n_targets, seed=seed, plots=plots, controller=quick_controller,
                    es_caps=(10, 100), dynamic_duration_s=0.2)

    monkeypatch.setattr(evaluate, "evaluate_nnes", small)
    cli.main(["control", "eval", "--json", "--targets", "2", "--sample-seed", "1",
              "--weights", "nnes-v0"])
    assert weights_asked == ["nnes-v0"]
    result = json.loads(capsys.readouterr().out)
    assert result["n_targets"] == 2 and result["seed"] == 1 and "plots" not in result
    assert 0 < result["mean_similarity_D"] <= 1
