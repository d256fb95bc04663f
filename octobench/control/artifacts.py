"""The controller's shipped artifacts and the deterministic commands that rebuild them.

| file (``octobench/data/``) | rebuilt by |
|---|---|
| ``workspace.npz`` | ``octobench control workspace --build-seed 0`` |
| ``basis.npz``     | ``octobench control basis --build-seed 0`` (needs the workspace) |
| ``nnes-v1.pt``    | ``octobench control train-nnes --build-seed 0`` (needs workspace and basis) |
| ``nnes-v0.pt``    | ``octobench control train-nnes --build-seed 0 --weights nnes-v0`` (the v0 ids') |
"""

from __future__ import annotations

import importlib.resources
from pathlib import Path

import numpy as np

from octobench.control.basis import N_COMPONENTS, ActivationBasis, fit_basis
from octobench.control.es import ES_MAX_ITERATIONS, energy_shaping_batch
from octobench.control.nnes import NNESController, NNESTrainConfig
from octobench.control.workspace import Workspace
from octobench.sim import ArmConfig, rod_parameters

#: The shipped NN-ES weights by name, each with the training that rebuilds it from seed 0
#: (docs/model.md 3.4): ``nnes-v0`` unmirrored, trained on the mean of J, behind the v0 ids;
#: ``nnes-v1`` mirrored, trained on the mean of log J, behind every later id.
SHIPPED_NNES = {"nnes-v0": NNESTrainConfig(mirrored=False, loss="cost"),
                "nnes-v1": NNESTrainConfig()}
#: The weights of the current ids and of ``default_controller()``.
CURRENT_NNES = "nnes-v1"

#: Targets of the basis build (docs/model.md 3.3: "about 70 targets spread uniformly over W").
BASIS_TARGETS = 72


def data_path(name: str) -> Path:
    """Path of a shipped data file inside the installed package."""
    return Path(str(importlib.resources.files("octobench") / "data" / name))


def spread_targets(workspace: Workspace, n: int, seed: int, candidates: int = 20_000) -> np.ndarray:
    """``n`` points spread evenly over W (L0): farthest-point selection among uniform samples,
    starting from the sample nearest the centroid. Deterministic from ``seed``."""
    pool = workspace.sample_uniform(np.random.default_rng(seed), candidates)
    chosen = [int(np.argmin(np.linalg.norm(pool - pool.mean(axis=0), axis=1)))]
    distance = np.linalg.norm(pool - pool[chosen[0]], axis=1)
    for _ in range(n - 1):
        chosen.append(int(np.argmax(distance)))
        distance = np.minimum(distance, np.linalg.norm(pool - pool[chosen[-1]], axis=1))
    return pool[chosen]


def build_basis(workspace: Workspace, arm: ArmConfig | None = None, seed: int = 0,
                n_targets: int = BASIS_TARGETS, max_iterations: int = ES_MAX_ITERATIONS,
                n_components: int = N_COMPONENTS) -> tuple[ActivationBasis, dict]:
    """docs/model.md 3.3: ES from a straight arm for ``n_targets`` targets spread over W, the 3 x n profiles
    pooled, PCA. Returns the basis and a summary of the ES solutions it was fitted to."""
    arm = arm or ArmConfig()
    params = rod_parameters(arm)
    targets = spread_targets(workspace, n_targets, seed)
    straight = np.zeros((3, arm.n_voronoi))
    result = energy_shaping_batch(params, targets * arm.length, straight, max_iterations)
    profiles = result.alpha.reshape(-1, arm.n_voronoi)
    basis = fit_basis(profiles, n_components)
    reconstructed = basis.decode(basis.encode(result.alpha))
    summary = {
        "targets": int(n_targets), "es_max_iterations": int(max_iterations),
        "es_median_tip_error_L0": float(np.median(result.tip_error_L0)),
        "explained_variance": float(basis.explained_variance_ratio.sum()),
        "reconstruction_max_abs_error": float(np.abs(reconstructed - result.alpha).max()),
        "reconstruction_rms_error": float(np.sqrt(np.mean((reconstructed - result.alpha) ** 2))),
    }
    return basis, summary


def nnes_file(weights: str) -> str:
    """The data file of the shipped NN-ES weights named ``weights`` (a key of
    :data:`SHIPPED_NNES`); ValueError naming the argument and the names shipped."""
    if weights not in SHIPPED_NNES:
        raise ValueError(f"nnes_weights = {weights!r} is not shipped; expected one of "
                         f"{sorted(SHIPPED_NNES)}")
    return f"{weights}.pt"


def default_controller(arm: ArmConfig | None = None, weights: str = CURRENT_NNES) -> NNESController:
    """The shipped, pretrained NN-ES controller (``octobench/data/<weights>.pt``)."""
    return NNESController.load(data_path(nnes_file(weights)), arm)
