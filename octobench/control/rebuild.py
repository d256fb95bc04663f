"""Rebuild the controller's shipped artifacts (``octobench control workspace|basis|train-nnes``),
each deterministically from its seed, and return what the command prints."""

from __future__ import annotations

import dataclasses
import time
from pathlib import Path

from octobench.sim import ArmConfig


def _out(out: Path | None, name: str) -> Path:
    from octobench.control.artifacts import data_path

    return Path(out) if out else data_path(name)


def rebuild_workspace(arm: ArmConfig, seed: int = 0, out: Path | None = None,
                      samples: int | None = None, plot: str | None = None) -> dict:
    """``octobench control workspace``: rebuild W from ``seed`` into ``out`` (default: the
    shipped file); ``plot``: a PNG of W and V."""
    from octobench.control import workspace as ws

    start = time.perf_counter()
    n_samples = samples or ws.DEFAULT_N_SAMPLES
    workspace = ws.build_workspace(arm, seed=seed, n_samples=n_samples)
    out = _out(out, "workspace.npz")
    workspace.save(out)
    result = {"file": str(out), "seed": seed, "n_samples": n_samples,
              "cell_L0": workspace.cell, "extent_L0": list(workspace.extent),
              "area_L0^2": workspace.area, "build_s": time.perf_counter() - start}
    if plot:
        import matplotlib

        matplotlib.use("Agg")
        fig = ws.plot_workspace(workspace)
        fig.savefig(plot, dpi=120)
        result["plot"] = plot
    return result


def rebuild_basis(arm: ArmConfig, seed: int = 0, out: Path | None = None) -> dict:
    """``octobench control basis``: rebuild the activation basis from ES solutions."""
    from octobench.control.artifacts import build_basis
    from octobench.control.workspace import default_workspace

    start = time.perf_counter()
    basis, summary = build_basis(default_workspace(), arm, seed=seed)
    out = _out(out, "basis.npz")
    basis.save(out, command=f"octobench control basis --build-seed {seed}", **summary)
    return {"file": str(out), "seed": seed, **summary, "build_s": time.perf_counter() - start}


def retrain_nnes(arm: ArmConfig, seed: int = 0, out: Path | None = None,
                 steps: int | None = None, weights: str | None = None) -> dict:
    """``octobench control train-nnes``: retrain the shipped NN-ES weights named ``weights``
    (default the current ones) with their training config, deterministic from ``seed``."""
    from octobench.control.artifacts import CURRENT_NNES, SHIPPED_NNES, data_path, nnes_file
    from octobench.control.basis import ActivationBasis
    from octobench.control.nnes import train_nnes
    from octobench.control.workspace import default_workspace

    weights = weights or CURRENT_NNES
    name = nnes_file(weights)
    config = dataclasses.replace(SHIPPED_NNES[weights], seed=seed)
    if steps:
        config = dataclasses.replace(config, steps=steps)
    workspace = default_workspace()
    basis = ActivationBasis.load(data_path("basis.npz"))
    start = time.perf_counter()
    controller, history = train_nnes(basis, workspace.sample_uniform, config, arm)
    wall = time.perf_counter() - start
    metrics = {"wall_s": wall, "final_loss": history["loss"][-1],
               "final_median_tip_error_L0": history["median_tip_error_L0"][-1],
               "command": f"octobench control train-nnes --build-seed {seed}"
                          + (f" --weights {weights}" if weights != CURRENT_NNES else "")
                          + (f" --steps {steps}" if steps else "")}
    out = _out(out, name)
    controller.save(out, config, {**metrics, "history": history})
    return {"file": str(out), **metrics, "train_config": dataclasses.asdict(config)}
