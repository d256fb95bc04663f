"""`octobench speed sim`, `octobench validate sim` and `octobench demo sim`.

Speed is measured side by side in one process (octobench and PyElastica on the same arm) and
reported as ratios; nothing here asserts a wall-clock threshold.
"""

from __future__ import annotations

import os
import platform
import time
from pathlib import Path

import numba
import numpy as np

from octobench.sim import DEFAULT_DT, REFERENCE_DT, ArmBatch, ArmConfig, static_map
from octobench.sim.constants import DT_CONVERGENCE_TOL_L0, STABILITY_LIMIT_DT
from octobench.sim.profiles import smooth_random_activations
from octobench.validation.sim_studies import (
    convergence_activations,
    dt_convergence_error,
    settle_error,
    settle_times,
    stability_limit,
    step_test_activations,
)

PYELASTICA_HINT = "pyelastica is not installed: pip install pyelastica==1.0.0 (or make test sets it up)"


def _elastica():
    """The PyElastica reference module, or None when pyelastica is not installed."""
    try:
        from octobench.validation import elastica_reference
    except ImportError:
        return None
    return elastica_reference


def _best_wall(run, repeats: int = 3) -> float:
    best = float("inf")
    for _ in range(repeats):
        start = time.perf_counter()
        run()
        best = min(best, time.perf_counter() - start)
    return best


def _octobench_rate(config: ArmConfig, n_arms: int, n_steps: int) -> float:
    """Element-steps per second of ArmBatch advancing ``n_arms`` arms by ``n_steps`` steps."""
    arms = ArmBatch(config, n_arms=n_arms)
    arms.set_activations(convergence_activations(config.n_voronoi))
    arms.advance(config.dt)  # compile / warm up
    wall = _best_wall(lambda: arms.advance(n_steps * config.dt))
    return n_arms * config.n_elements * n_steps / wall


def speed_sim(config: ArmConfig | None = None) -> dict:
    """Throughput figures of the simulator (one core unless stated) and the PyElastica ratio."""
    config = config or ArmConfig()
    threads = numba.get_num_threads()
    numba.set_num_threads(1)
    try:
        same_dt = config.replace(dt=REFERENCE_DT)
        ours = _octobench_rate(same_dt, 1, 20_000)
        arms = ArmBatch(config, n_arms=1)
        arms.set_activations(convergence_activations(config.n_voronoi))
        arms.advance(config.dt)
        simulated = 5.0
        realtime = simulated / _best_wall(lambda: arms.advance(simulated))
        scaling = {}
        for b in (1, 16, 256):
            steps = max(200, 200_000 // b)
            numba.set_num_threads(1)
            one_core = _octobench_rate(config, b, steps)
            numba.set_num_threads(threads)
            all_cores = _octobench_rate(config, b, steps)
            scaling[str(b)] = {"element_steps_per_s_1_core": one_core,
                               f"element_steps_per_s_{threads}_threads": all_cores}
    finally:
        numba.set_num_threads(threads)
    out = {
        "n_elements": config.n_elements,
        "octobench_element_steps_per_s": ours,
        "octobench_default_dt": config.dt,
        "realtime_factor_default_dt": realtime,
        "batch_scaling": scaling,
    }
    ref = _elastica()
    if ref is None:
        out["pyelastica"] = PYELASTICA_HINT
    else:
        steps_per_s = ref.elastica_steps_per_second(same_dt, dt=REFERENCE_DT, n_steps=3000)
        out["pyelastica_element_steps_per_s"] = steps_per_s * config.n_elements
        out["ratio_same_dt"] = ours / out["pyelastica_element_steps_per_s"]
    out["machine"] = {"cpu_count": os.cpu_count(), "numba_threads": threads,
                      "numba": numba.__version__, "python": platform.python_version()}
    return out


def validate_sim(config: ArmConfig | None = None, seed: int = 0) -> dict:
    """The simulator's validation figures: settling onto the static map, dt convergence,
    PyElastica agreement and the measured stability limit."""
    config = config or ArmConfig()
    profiles = smooth_random_activations(np.random.default_rng(seed), 20, config.n_voronoi)
    settle = settle_error(config, profiles, duration=10.0)
    steps = np.concatenate([step_test_activations(config.n_voronoi), profiles])
    t_1pct = settle_times(config, steps, 1e-2)
    t_01pct = settle_times(config, steps, 1e-3)
    out = {
        "settle_vs_static_max_err_L0": float(settle.max()),
        "settle_vs_static_median_err_L0": float(np.median(settle)),
        "settle_profiles": int(profiles.shape[0]),
        "settle_duration_s": 10.0,
        "settle_time_1pct_L0_s": {"median": float(np.median(t_1pct)), "max": float(t_1pct.max())},
        "settle_time_0.1pct_L0_s": {"median": float(np.median(t_01pct)),
                                    "max": float(t_01pct.max())},
        "dt_convergence_err_L0": dt_convergence_error(config),
        "dt_convergence_tol_L0": DT_CONVERGENCE_TOL_L0,
        "default_dt": DEFAULT_DT,
        "reference_dt": REFERENCE_DT,
        "measured_stability_limit_dt": stability_limit(config),
        "documented_stability_limit_dt": STABILITY_LIMIT_DT,
    }
    ref = _elastica()
    if ref is None:
        out["pyelastica"] = PYELASTICA_HINT
    else:
        out.update(pyelastica_agreement(config, ref))
    return out


def pyelastica_agreement(config: ArmConfig, ref) -> dict:
    """Settled shapes of PyElastica vs octobench under a tip force and under muscle loads."""
    alpha = convergence_activations(config.n_voronoi)
    cases = {"tip_force": (None, np.array([0.0, -2.0e-3])), "muscles": (alpha, None)}
    tip_err, node_err = {}, {}
    for name, (activations, force) in cases.items():
        arms = ArmBatch(config, n_arms=1)
        if activations is not None:
            arms.set_activations(activations)
        if force is not None:
            arms.set_tip_force(force)
        arms.advance(6.0)
        theirs = ref.settle_elastica(config, activations=activations, tip_force=force,
                                     duration=6.0)
        ours = arms.centrelines[0]
        tip_err[name] = float(np.linalg.norm(theirs[:, -1] - ours[:, -1]) / config.length)
        node_err[name] = float(np.abs(theirs - ours).max() / config.length)
    return {"pyelastica_tip_err_L0": max(tip_err.values()),
            "pyelastica_max_node_err_L0": max(node_err.values()),
            "pyelastica_cases": {k: {"tip_err_L0": tip_err[k], "max_node_err_L0": node_err[k]}
                                 for k in cases}}


def demo_activations(n_points: int) -> np.ndarray:
    """The demo reach: uniform LM1 at 15 % and TM at 30 % (tip near (0.70, 0.56) L0)."""
    alpha = np.zeros((3, n_points))
    alpha[0] = 0.15
    alpha[2] = 0.3
    return alpha


def demo_sim(out: Path, config: ArmConfig | None = None, duration: float = 3.0,
             snapshots: int = 13) -> dict:
    """Simulate one arm reaching under a bending activation; save its centreline over time."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    config = config or ArmConfig()
    alpha = demo_activations(config.n_voronoi)
    arms = ArmBatch(config, n_arms=1)
    arms.set_activations(alpha)
    times, shapes = [0.0], [arms.centrelines[0]]
    for _ in range(snapshots - 1):
        arms.advance(duration / (snapshots - 1))
        times.append(float(arms.time[0]))
        shapes.append(arms.centrelines[0])
    static = static_map(arms.params, alpha).centreline[0]
    L = config.length
    fig, ax = plt.subplots(figsize=(6.4, 4.8), layout="constrained")
    cmap = plt.get_cmap("viridis")
    for t, c in zip(times, shapes, strict=True):
        ax.plot(c[0] / L, c[1] / L, color=cmap(t / duration), lw=1.5)
    ax.plot(static[0] / L, static[1] / L, "k--", lw=1.0, label="static map (docs/model.md 1.4)")
    sm = plt.cm.ScalarMappable(cmap=cmap, norm=plt.Normalize(0, duration))
    fig.colorbar(sm, ax=ax, label="time (s)", shrink=0.8)
    ax.set(xlabel="x / L0", ylabel="y / L0", aspect="equal",
           title="octobench.sim: one arm reaching (LM1 0.15, TM 0.3, from rest)")
    ax.legend(loc="lower right")
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=120)
    plt.close(fig)
    return {"times_s": times, "tips_L0": [(c[:, -1] / L).tolist() for c in shapes],
            "final_err_vs_static_L0": float(np.abs(shapes[-1] - static).max() / L),
            "png": str(out)}
