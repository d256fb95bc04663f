"""`octobench control ...`: rebuild the controller's shipped artifacts and evaluate NN-ES."""

from __future__ import annotations

import argparse
import dataclasses
import time
from pathlib import Path

from octobench.sim import ArmConfig


def run(action: str, args: argparse.Namespace, arm: ArmConfig) -> dict:
    """Dispatch one ``octobench control`` action; returns what it prints."""
    return {"workspace": _workspace, "basis": _basis, "train-nnes": _train_nnes,
            "eval": _eval}[action](args, arm)


def _out(args: argparse.Namespace, name: str) -> Path:
    from octobench.control.artifacts import data_path

    return Path(args.out) if args.out else data_path(name)


def _workspace(args: argparse.Namespace, arm: ArmConfig) -> dict:
    from octobench.control import workspace as ws

    start = time.perf_counter()
    n_samples = args.samples or ws.DEFAULT_N_SAMPLES
    workspace = ws.build_workspace(arm, seed=args.seed, n_samples=n_samples)
    out = _out(args, "workspace.npz")
    workspace.save(out)
    result = {"file": str(out), "seed": args.seed, "n_samples": n_samples,
              "cell_L0": workspace.cell, "extent_L0": list(workspace.extent),
              "area_L0^2": workspace.area, "build_s": time.perf_counter() - start}
    if args.plot:
        import matplotlib

        matplotlib.use("Agg")
        fig = ws.plot_workspace(workspace)
        fig.savefig(args.plot, dpi=120)
        result["plot"] = args.plot
    return result


def _basis(args: argparse.Namespace, arm: ArmConfig) -> dict:
    from octobench.control.artifacts import build_basis
    from octobench.control.workspace import default_workspace

    start = time.perf_counter()
    basis, summary = build_basis(default_workspace(), arm, seed=args.seed)
    out = _out(args, "basis.npz")
    basis.save(out, command=f"octobench control basis --seed {args.seed}", **summary)
    return {"file": str(out), "seed": args.seed, **summary, "build_s": time.perf_counter() - start}


def _train_nnes(args: argparse.Namespace, arm: ArmConfig) -> dict:
    from octobench.control.artifacts import data_path
    from octobench.control.basis import ActivationBasis
    from octobench.control.nnes import NNESTrainConfig, train_nnes
    from octobench.control.workspace import default_workspace

    config = NNESTrainConfig(seed=args.seed)
    if args.steps:
        config = dataclasses.replace(config, steps=args.steps)
    workspace = default_workspace()
    basis = ActivationBasis.load(data_path("basis.npz"))
    start = time.perf_counter()
    controller, history = train_nnes(basis, workspace.sample_uniform, config, arm)
    wall = time.perf_counter() - start
    metrics = {"wall_s": wall, "final_loss": history["loss"][-1],
               "final_median_tip_error_L0": history["median_tip_error_L0"][-1],
               "command": f"octobench control train-nnes --seed {args.seed}"
                          + (f" --steps {args.steps}" if args.steps else "")}
    out = _out(args, "nnes.pt")
    controller.save(out, config, {**metrics, "history": history})
    return {"file": str(out), **metrics, "train_config": dataclasses.asdict(config)}


def _eval(args: argparse.Namespace, arm: ArmConfig) -> dict:
    from octobench.validation.controller import evaluate_nnes

    return evaluate_nnes(arm, n_targets=args.targets, seed=args.seed,
                         plots=Path(args.plots) if args.plots else None)
