"""``octobench control workspace|basis|train-nnes|eval``: the arm-level controller's shipped
artifacts and its evaluation against iterative ES."""

from __future__ import annotations

import argparse
from pathlib import Path

from octobench.cli.common import add_seed, add_set, arm_config, print_result


def _out(args: argparse.Namespace) -> Path | None:
    return Path(args.out) if args.out else None


def _workspace(args: argparse.Namespace) -> None:
    from octobench.control.rebuild import rebuild_workspace

    print_result(rebuild_workspace(arm_config(args.set), args.build_seed, _out(args), args.samples,
                                   args.plot), args.json)


def _basis(args: argparse.Namespace) -> None:
    from octobench.control.rebuild import rebuild_basis

    print_result(rebuild_basis(arm_config(args.set), args.build_seed, _out(args)), args.json)


def _train_nnes(args: argparse.Namespace) -> None:
    from octobench.control.rebuild import retrain_nnes

    print_result(retrain_nnes(arm_config(args.set), args.build_seed, _out(args), args.steps,
                              args.weights), args.json)


def _eval(args: argparse.Namespace) -> None:
    from octobench.validation.controller import evaluate_nnes

    print_result(evaluate_nnes(arm_config(args.set), n_targets=args.targets, seed=args.sample_seed,
                               plots=Path(args.plots) if args.plots else None,
                               weights=args.weights), args.json)


HANDLERS = {"workspace": _workspace, "basis": _basis, "train-nnes": _train_nnes, "eval": _eval}


def add_parsers(commands: argparse._SubParsersAction) -> None:
    sub = commands.add_parser("control", help="the arm-level controller: artifacts and evaluation")
    actions = sub.add_subparsers(dest="action", required=True)
    for name, help_text in (
        ("workspace", "rebuild the workspace W (octobench/data/workspace.npz)"),
        ("basis", "rebuild the activation basis (octobench/data/basis.npz)"),
        ("train-nnes", "retrain NN-ES (octobench/data/nnes-v1.pt)"),
        ("eval", "evaluate NN-ES against ES and L-BFGS-B"),
    ):
        act = actions.add_parser(name, help=help_text)
        if name == "eval":
            add_seed(act, "sample", note=" (the evaluation targets)")
        else:
            add_seed(act, "build")
        act.add_argument("--json", action="store_true", help="print one JSON object")
        add_set(act, "override an ArmConfig field")
        if name in ("workspace", "basis", "train-nnes"):
            act.add_argument("--out", default=None, help="file to write (default: the shipped one)")
        if name == "workspace":
            act.add_argument("--samples", type=int, default=None, help="activation samples")
            act.add_argument("--plot", default=None, help="PNG of W and V to write")
        if name == "train-nnes":
            act.add_argument("--steps", type=int, default=None, help="Adam steps (default: config)")
        if name in ("train-nnes", "eval"):
            act.add_argument("--weights", default=None, metavar="NAME",
                             help="the shipped NN-ES weights: nnes-v1 (default, the current ids') "
                                  "or nnes-v0 (the v0 ids')")
        if name == "eval":
            act.add_argument("--targets", type=int, default=100, help="evaluation targets")
            act.add_argument("--plots", default=None, help="directory for the paper-style figures")
        act.set_defaults(handler=HANDLERS[name])
