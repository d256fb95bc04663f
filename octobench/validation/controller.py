"""Evaluation of NN-ES against iterative ES and L-BFGS-B (docs/model.md 3.4; the paper's arm-level figure).

``octobench control eval [--json] [--plots DIR]`` calls :func:`evaluate_nnes`, which runs the
methods on the problems (:mod:`~octobench.validation.controller_problems`: targets, starts, the
metrics, the dynamic execution; :mod:`~octobench.validation.controller_timing`: the methods' runs
and wall times) and summarises them here.

**Problems.** ``n_targets`` fixed random targets q uniform in the workspace W
(``workspace.sample_uniform(np.random.default_rng(seed), n_targets)``, L0, arm frame), each solved
from two starts: a straight arm (alpha0 = 0) and a bent arm (:data:`BENT_LM1`: LM1 = 0.25 along the
whole arm, LM2 = TM = 0), so 2 n problems. Every method minimises the same J
(:mod:`octobench.control.cost`) from the same alpha0.

**Metrics** (all from the static map of the returned activation, positions in L0):

- tip error |q - x_tip| / L0; activation energy, the first term of J,
  sum_m integral (alpha_m - alpha0_m)^2 ds / L0 (``energy``);
- similarity to the reference ES solution (ES at the largest cap, 10,000 iterations by default),
  D = 1 / (1 + integral_0^1 |x_NN(s) - x_ES(s)| ds) with positions x and arc length s (material,
  rest coordinate) both in L0, the integral by the trapezoidal rule over the N + 1 nodes
  (:func:`similarity_D`); D in (0, 1], 1 for identical shapes (paper: mean 0.89);
- capture: the static tip within :data:`CAPTURE_RADIUS_L0` of q; dynamic capture: the NN-ES
  activations executed in the Cosserat simulator (:class:`~octobench.sim.ArmBatch`, all targets in
  one batch, ``set_activations`` with the default ramp, then ``advance`` in chunks of
  :data:`DYNAMIC_CHUNK_S` for :data:`DYNAMIC_DURATION_S`) bring the tip within the radius of q at
  some sampled time. The bent start first puts the arm at rest in the bent equilibrium. Also
  reported: the median gap between the final dynamic tip and the static tip (how far the arm is
  from settling after :data:`DYNAMIC_DURATION_S`; NN-ES's often saturated, strongly curled
  activations settle slowly: for a 5,000-step controller the median gap was 1e-2 L0 at 4 s and
  1e-4 L0 at 8 s, hence the 8 s budget; for the shipped controller 1.7e-5 L0 at 8 s).

**Timing** (wall time of warmed-up compiled calls only; every compiled function is called once on a
tiny problem first; batched calls use the torch and numba thread counts they find, reported in the
result under ``protocol``; single calls run on one thread):

- NN-ES single: ``controller.solve`` on one (target, alpha0) pair, numpy in and out, with one torch
  thread (like a single ES call, which runs on one core; with more, torch's idle threads spin and a
  loaded machine slows the tiny query up to 50x); the best of :data:`NNES_SINGLE_REPEATS` blocks of
  :data:`NNES_SINGLE_CALLS` calls (per-block means are the box-plot samples).
- NN-ES batched: one ``solve`` on :data:`NNES_BATCH` queries (targets from ``default_rng(seed + 1)``,
  straight start), torch threads as set, best of :data:`NNES_BATCH_REPEATS`, per query; also with
  one torch thread (``nnes_us_per_query_batched_one_thread``: on a loaded machine torch's thread
  pool can be many times slower than one thread, which this exposes).
- ES batched: ``energy_shaping_batch`` (numba ``prange`` over problems) on all 2 n problems once
  per cap; wall time / 2 n. These runs also give ES's accuracy figures.
- ES single: ``energy_shaping`` one call per problem on a subset of :data:`N_SINGLE_TIMING`
  problems (the first half of the targets from each start), per cap; mean per call.
- L-BFGS-B: ``es.lbfgsb`` one call per problem on all 2 n problems; mean per call.

``speedup_vs_es`` = ES batched at the reference cap per problem / NN-ES batched per query (both
compiled and batched); ``speedup_vs_es_single`` the same with single calls; ``speedup_vs_lbfgsb``
= L-BFGS-B per solve / NN-ES single query. With the defaults the command takes about 1.5-2 minutes
on 2 cores, most of it ES at 10,000 iterations and L-BFGS-B.
"""

from __future__ import annotations

import math
import time
from pathlib import Path

import numba
import numpy as np
import pandas as pd
import torch

from octobench.control.cost import activation_energy
from octobench.control.nnes import NNESController
from octobench.control.workspace import Workspace, default_workspace
from octobench.sim import ArmConfig
from octobench.validation.controller_problems import (
    BENT_LM1,
    CAPTURE_RADIUS_L0,
    DYNAMIC_CHUNK_S,
    DYNAMIC_DURATION_S,
    STARTS,
    Problems,
    dynamic_capture,
    similarity_D,
    start_activations,
)
from octobench.validation.controller_timing import (
    N_SINGLE_TIMING,
    NNES_BATCH,
    run_es,
    run_lbfgsb,
    time_nnes,
    warm_up,
)

#: The evaluation and its parts, importable from here (the problems and the timing live beside it).
__all__ = ["BENT_LM1", "CAPTURE_RADIUS_L0", "ES_CAPS", "dynamic_capture", "es_label", "evaluate_nnes",
           "similarity_D", "start_activations"]

#: ES iteration caps (the paper sweeps 100, 1,000, 10,000); the largest is the reference.
ES_CAPS = (100, 1_000, 10_000)
#: Spacing of the energy-cost map grid over W (L0), and arm shapes drawn.
MAP_STEP_L0 = 0.02
N_SHAPES = 4

NNES = "NN-ES"
LBFGSB = "L-BFGS-B"


def es_label(cap: int) -> str:
    """``ES@100``, ``ES@1k``, ``ES@10k``."""
    return f"ES@{cap // 1000}k" if cap >= 1000 and cap % 1000 == 0 else f"ES@{cap}"


def _energy_map(controller: NNESController, workspace: Workspace, starts: dict[str, np.ndarray],
                weights: np.ndarray) -> pd.DataFrame:
    """NN-ES activation energy on a grid of points inside W, from each start (long format)."""
    x0, x1, y0, y1 = workspace.extent
    xs = np.round(np.arange(math.floor(x0 / MAP_STEP_L0), math.ceil(x1 / MAP_STEP_L0) + 1)
                  * MAP_STEP_L0, 9)
    ys = np.round(np.arange(math.floor(y0 / MAP_STEP_L0), math.ceil(y1 / MAP_STEP_L0) + 1)
                  * MAP_STEP_L0, 9)
    grid = np.stack(np.meshgrid(xs, ys, indexing="ij"), axis=-1).reshape(-1, 2)
    grid = grid[workspace.contains(grid)]
    frames = []
    for name, a0 in starts.items():
        batch_a0 = np.broadcast_to(a0, (grid.shape[0], *a0.shape))
        alpha = controller.solve(grid, np.ascontiguousarray(batch_a0))
        frames.append(pd.DataFrame({"start": name, "x_L0": grid[:, 0], "y_L0": grid[:, 1],
                                    "energy": activation_energy(alpha, a0, weights)}))
    return pd.concat(frames, ignore_index=True)


def _outline(workspace: Workspace) -> pd.DataFrame:
    return pd.concat([pd.DataFrame({"line": k, "x_L0": line[:, 0], "y_L0": line[:, 1]})
                      for k, line in enumerate(workspace.boundary())], ignore_index=True)


def _shapes(ev: Problems, alphas: dict[str, np.ndarray],
            similarity: np.ndarray) -> tuple[pd.DataFrame, pd.DataFrame]:
    """Centrelines of each method in ``alphas`` for N_SHAPES straight-start targets chosen at
    spread quantiles of the distance from the base, and those targets."""
    dist = np.linalg.norm(ev.targets_L0[: ev.n], axis=1)
    order = np.argsort(dist)
    picks = sorted({int(order[round(f * (ev.n - 1))])
                    for f in np.linspace(0.15, 0.95, min(N_SHAPES, ev.n))})
    rows = []
    for method, alpha in alphas.items():
        x = ev.shapes_L0(alpha[picks])
        for k, i in enumerate(picks):
            rows.append(pd.DataFrame({"target": i, "method": method, "s_L0": ev.s_L0,
                                      "x_L0": x[k, 0], "y_L0": x[k, 1]}))
    targets = pd.DataFrame({"target": picks, "start": STARTS[0], "x_L0": ev.targets_L0[picks, 0],
                            "y_L0": ev.targets_L0[picks, 1], "similarity_D": similarity[picks]})
    return pd.concat(rows, ignore_index=True), targets


def _write_plots(plots: Path, ev: Problems, controller: NNESController, workspace: Workspace,
                 alphas: dict[str, np.ndarray], similarity: np.ndarray,
                 metrics: pd.DataFrame) -> dict[str, str]:
    import matplotlib

    matplotlib.use("Agg")
    from octobench.validation import controller_plots as figures

    plots.mkdir(parents=True, exist_ok=True)
    outline = _outline(workspace)
    shapes, shape_targets = _shapes(ev, alphas, similarity)
    made = {
        "energy_map": figures.energy_map_figure(
            _energy_map(controller, workspace, ev.starts, ev.weights), outline),
        "arm_shapes": figures.arm_shapes_figure(shapes, shape_targets, outline),
        "method_boxplots": figures.method_boxplots_figure(metrics),
    }
    out = {}
    for name, fig in made.items():
        path = plots / f"nnes_{name}.png"
        fig.savefig(path, dpi=130)
        out[name] = str(path)
    return out


def evaluate_nnes(arm: ArmConfig, n_targets: int = 100, seed: int = 0, plots: Path | None = None,
                  controller: NNESController | None = None, *, workspace: Workspace | None = None,
                  es_caps: tuple[int, ...] = ES_CAPS,
                  dynamic_duration_s: float = DYNAMIC_DURATION_S,
                  weights: str | None = None) -> dict:
    """NN-ES against iterative ES and L-BFGS-B (module docstring: problems, metrics, timing).

    Args:
        arm: the arm; ``controller`` must have been trained for it.
        n_targets: targets uniform in W, each solved from the straight and the bent start.
        seed: seed of the targets.
        plots: directory for the paper-style PNGs (energy-cost maps, arm shapes, box plots).
        controller: default the shipped weights named ``weights``.
        workspace: default the shipped W.
        es_caps: ES iteration caps; the largest is the reference of D, energy and speed-ups.
        dynamic_duration_s: simulated time of the dynamic execution (s).
        weights: the shipped NN-ES weights to load when no ``controller`` is given (default the
            current ones, ``octobench.control.artifacts.CURRENT_NNES``).

    Returns a JSON-able dict: headline figures at the top level (tip errors over both starts,
    ``mean_similarity_D``, ``nnes_energy_over_es``, timings and speed-ups, ``dynamic_capture_rate``
    from the straight start), ``per_start`` (the same figures per start), ``per_half_plane`` (the
    same figures for the targets above, y >= 0, and below the arm, both starts; dynamic capture
    from the straight start), ``methods`` (tip error,
    energy, D per method) and the protocol constants.
    """
    if not (isinstance(n_targets, int) and n_targets >= 1):
        raise ValueError(f"n_targets = {n_targets!r}; expected an integer >= 1")
    if not es_caps or any(not isinstance(c, int) or c < 1 for c in es_caps):
        raise ValueError(f"es_caps = {es_caps!r}; expected positive integers")
    begin = time.perf_counter()
    workspace = workspace or default_workspace()
    if controller is None:
        from octobench.control.artifacts import CURRENT_NNES, default_controller

        controller = default_controller(arm, weights or CURRENT_NNES)
    caps = tuple(sorted(es_caps))
    reference = caps[-1]
    ev = Problems(arm, workspace.sample_uniform(np.random.default_rng(seed), n_targets))
    warm_up(ev, controller)

    alphas = {NNES: controller.solve(ev.targets_L0, ev.alpha0)}
    es = run_es(ev, caps)
    for cap in caps:
        alphas[es_label(cap)] = es[cap]["result"].alpha
    alphas[LBFGSB], lbfgsb_s = run_lbfgsb(ev)
    nnes_time = time_nnes(ev, controller, seed, workspace)
    reference_x = ev.shapes_L0(alphas[es_label(reference)])
    scores = {m: ev.scores(a, reference_x) for m, a in alphas.items()}

    dynamic = {s: dynamic_capture(arm, ev.targets_L0[ev.start == s], alphas[NNES][ev.start == s],
                                  ev.starts[s], dynamic_duration_s) for s in STARTS}

    ref_label = es_label(reference)
    nn, ref = scores[NNES], scores[ref_label]

    static_tips = ev.shapes_L0(alphas[NNES])[:, :, -1]

    def start_summary(mask: np.ndarray, dyn: dict | None) -> dict:
        out = {"median_tip_error_L0": float(np.median(nn["tip_error_L0"][mask])),
               "p90_tip_error_L0": float(np.quantile(nn["tip_error_L0"][mask], 0.9)),
               "mean_similarity_D": float(nn["similarity_D"][mask].mean()),
               "nnes_energy_over_es": float(np.median(nn["energy"][mask])
                                            / np.median(ref["energy"][mask])),
               "static_capture_rate": float((nn["tip_error_L0"][mask] < CAPTURE_RADIUS_L0).mean())}
        if dyn is not None:
            out["dynamic_capture_rate"] = float((dyn["min_distance_L0"] < CAPTURE_RADIUS_L0).mean())
            out["dynamic_median_final_distance_L0"] = float(np.median(dyn["final_distance_L0"]))
            gap = np.linalg.norm(dyn["final_tip_L0"] - static_tips[mask], axis=1)
            out["dynamic_median_final_gap_to_static_L0"] = float(np.median(gap))
        return out

    everything = np.ones(2 * ev.n, dtype=bool)
    overall = start_summary(everything, None)
    per_start = {s: start_summary(ev.start == s, dynamic[s]) for s in STARTS}
    straight_below = ev.targets_L0[ev.start == "straight", 1] < 0
    per_half_plane = {}
    for half, below in (("y>=0", False), ("y<0", True)):
        out = start_summary((ev.targets_L0[:, 1] < 0) == below, None)
        reached = dynamic["straight"]["min_distance_L0"][straight_below == below] < CAPTURE_RADIUS_L0
        per_half_plane[half] = {**out, "n_problems": int(((ev.targets_L0[:, 1] < 0) == below).sum()),
                                "dynamic_capture_rate": float(reached.mean()) if reached.size else None}
    methods = {}
    for m, sc in scores.items():
        methods[m] = {"median_tip_error_L0": float(np.median(sc["tip_error_L0"])),
                      "p90_tip_error_L0": float(np.quantile(sc["tip_error_L0"], 0.9)),
                      "median_energy": float(np.median(sc["energy"])),
                      "mean_similarity_D": float(sc["similarity_D"].mean())}
    for cap in caps:
        r = es[cap]["result"]
        methods[es_label(cap)]["median_iterations"] = float(np.median(r.iterations))
        methods[es_label(cap)]["converged_fraction"] = float(np.mean(r.converged))

    es_single_ms = {str(c): 1e3 * float(es[c]["single_s"].mean()) for c in caps}
    es_batched_ms = {str(c): 1e3 * es[c]["batched_s"] for c in caps}
    lbfgsb_ms = 1e3 * float(lbfgsb_s.mean())
    nn_single_us = 1e6 * nnes_time["single_s"]
    nn_batched_us = 1e6 * nnes_time["batched_s"]
    result = {
        "n_targets": n_targets, "seed": seed, "n_problems": 2 * ev.n,
        "starts": {"straight": "alpha0 = 0", "bent": f"LM1 = {BENT_LM1} uniform, LM2 = TM = 0"},
        "es_reference_iterations": reference,
        "median_tip_error_L0": overall["median_tip_error_L0"],
        "p90_tip_error_L0": overall["p90_tip_error_L0"],
        "mean_similarity_D": overall["mean_similarity_D"],
        "nnes_energy_over_es": overall["nnes_energy_over_es"],
        "static_capture_rate": overall["static_capture_rate"],
        "dynamic_capture_rate": per_start["straight"]["dynamic_capture_rate"],
        "dynamic_median_final_distance_L0": per_start["straight"]["dynamic_median_final_distance_L0"],
        "dynamic_median_final_gap_to_static_L0":
            per_start["straight"]["dynamic_median_final_gap_to_static_L0"],
        "nnes_us_per_query_single": nn_single_us,
        "nnes_us_per_query_batched": nn_batched_us,
        "nnes_us_per_query_batched_one_thread": 1e6 * nnes_time["batched_one_thread_s"],
        "es_ms_per_solution": es_single_ms,
        "es_batched_ms_per_solution": es_batched_ms,
        "lbfgsb_ms_per_solution": lbfgsb_ms,
        "speedup_vs_es": es_batched_ms[str(reference)] * 1e3 / nn_batched_us,
        "speedup_vs_es_single": es_single_ms[str(reference)] * 1e3 / nn_single_us,
        "speedup_vs_lbfgsb": lbfgsb_ms * 1e3 / nn_single_us,
        "per_start": per_start,
        "per_half_plane": per_half_plane,
        "methods": methods,
        "protocol": {
            "capture_radius_L0": CAPTURE_RADIUS_L0, "dynamic_duration_s": dynamic_duration_s,
            "dynamic_chunk_s": DYNAMIC_CHUNK_S, "nnes_batch": NNES_BATCH,
            "es_single_timing_problems": int(2 * max(1, min(N_SINGLE_TIMING // 2, ev.n))),
            "torch_threads": torch.get_num_threads(), "numba_threads": numba.get_num_threads()},
    }
    if plots is not None:
        result["plots"] = _write_plots(Path(plots), ev, controller, workspace,
                                       {NNES: alphas[NNES], ref_label: alphas[ref_label]},
                                       nn["similarity_D"],
                                       _metrics_frame(ev, scores, es, lbfgsb_s, nnes_time, ref_label))
    result["wall_s"] = time.perf_counter() - begin
    return result


def _metrics_frame(ev: Problems, scores: dict[str, dict[str, np.ndarray]], es: dict[int, dict],
                   lbfgsb_s: np.ndarray, nnes_time: dict, ref_label: str) -> pd.DataFrame:
    """Long table (method, metric, value) of the box plots: per-problem tip error, energy and D
    (the reference ES is left out of D), and per-solution single-call wall time in ms."""
    rows = []
    for m, sc in scores.items():
        for metric, values in sc.items():
            if metric == "similarity_D" and m == ref_label:
                continue
            rows.append(pd.DataFrame({"method": m, "metric": metric, "value": values}))
    times = {NNES: nnes_time["single_samples_s"], LBFGSB: lbfgsb_s}
    times.update({es_label(c): v["single_s"] for c, v in es.items()})
    for m, values in times.items():
        rows.append(pd.DataFrame({"method": m, "metric": "ms_per_solution", "value": 1e3 * values}))
    return pd.concat(rows, ignore_index=True)
