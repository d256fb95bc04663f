"""The problems of the NN-ES evaluation (:mod:`octobench.validation.controller`, docs/model.md
3.4): fixed targets in W, each from a straight and a bent start; the metrics of an activation on
them (tip error, activation energy, similarity D to a reference shape); and the dynamic execution
of activations in the Cosserat simulator.
"""

from __future__ import annotations

import numpy as np

from octobench.control.cost import activation_energy, activation_energy_weights
from octobench.sim import LM1, ArmBatch, ArmConfig, rod_parameters, static_map

#: Uniform LM1 activation of the bent start (LM2 = TM = 0): the arm curls upward.
BENT_LM1 = 0.25
#: A reach counts when the tip comes this close to the target (L0, docs/model.md 4.1).
CAPTURE_RADIUS_L0 = 0.05
#: Dynamic execution: simulated time (s) and sampling interval of the tip (s).
DYNAMIC_DURATION_S = 8.0
DYNAMIC_CHUNK_S = 0.01

STARTS = ("straight", "bent")


def start_activations(n_points: int) -> dict[str, np.ndarray]:
    """The two starts, (3, n_points) each: ``straight`` (zero) and ``bent`` (LM1 = BENT_LM1)."""
    bent = np.zeros((3, n_points))
    bent[LM1] = BENT_LM1
    return {"straight": np.zeros((3, n_points)), "bent": bent}


def similarity_D(centreline_a_L0: np.ndarray, centreline_b_L0: np.ndarray,
                 s_L0: np.ndarray) -> np.ndarray:
    """D = 1 / (1 + integral_0^1 |x_a(s) - x_b(s)| ds) for centrelines (..., 2, K) in L0 sampled
    at arc lengths ``s_L0`` (K,) in L0 (trapezoidal rule). Returns shape (...)."""
    gap = np.linalg.norm(np.asarray(centreline_a_L0) - np.asarray(centreline_b_L0), axis=-2)
    ds = np.diff(np.asarray(s_L0, dtype=np.float64))
    integral = (0.5 * (gap[..., 1:] + gap[..., :-1]) * ds).sum(axis=-1)
    return 1.0 / (1.0 + integral)



class Problems:
    """The 2 n problems (straight then bent) and the arm quantities shared by every method."""

    def __init__(self, arm: ArmConfig, targets_L0: np.ndarray) -> None:
        self.arm = arm
        self.params = rod_parameters(arm)
        self.length = arm.length
        self.weights = activation_energy_weights(self.params)
        self.s_L0 = np.concatenate([[0.0], np.cumsum(self.params.rest_length)]) / self.length
        self.starts = start_activations(arm.n_voronoi)
        n = targets_L0.shape[0]
        self.n = n
        self.targets_L0 = np.concatenate([targets_L0, targets_L0])
        self.alpha0 = np.concatenate([np.broadcast_to(self.starts[s], (n, 3, arm.n_voronoi))
                                      for s in STARTS])
        self.start = np.repeat(np.array(STARTS), n)
        self.target = np.tile(np.arange(n), 2)

    def shapes_L0(self, alpha: np.ndarray) -> np.ndarray:
        """(B, 2, N+1) static centrelines in L0."""
        return static_map(self.params, alpha).centreline / self.length

    def scores(self, alpha: np.ndarray, reference_L0: np.ndarray | None) -> dict[str, np.ndarray]:
        """Per-problem tip error (L0), activation energy and similarity D to ``reference_L0``."""
        x = self.shapes_L0(alpha)
        out = {"tip_error_L0": np.linalg.norm(x[:, :, -1] - self.targets_L0, axis=1),
               "energy": activation_energy(alpha, self.alpha0, self.weights)}
        if reference_L0 is not None:
            out["similarity_D"] = similarity_D(x, reference_L0, self.s_L0)
        return out


def dynamic_capture(arm: ArmConfig, targets_L0: np.ndarray, alpha: np.ndarray,
                    alpha0: np.ndarray | None = None, duration_s: float = DYNAMIC_DURATION_S,
                    chunk_s: float = DYNAMIC_CHUNK_S) -> dict[str, np.ndarray]:
    """Execute activations (B, 3, P) in the dynamic simulator, one batch of B arms at rest (in the
    static equilibrium of ``alpha0`` (3, P) if given, else straight), sampling the tip every
    ``chunk_s``. Returns per-arm ``min_distance_L0``, ``final_distance_L0`` to the targets and
    ``final_tip_L0`` (B, 2)."""
    b = targets_L0.shape[0]
    arms = ArmBatch(arm, n_arms=b)
    if alpha0 is not None and np.any(alpha0):
        arms.set_activations(alpha0, ramp_time=0.0)
        arms.set_static_equilibrium()
    arms.set_activations(alpha)
    closest = np.full(b, np.inf)
    distance = closest
    for _ in range(max(1, round(duration_s / chunk_s))):
        arms.advance(chunk_s)
        distance = np.linalg.norm(arms.tip_positions / arm.length - targets_L0, axis=1)
        closest = np.minimum(closest, distance)
    return {"min_distance_L0": closest, "final_distance_L0": distance,
            "final_tip_L0": arms.tip_positions / arm.length}
