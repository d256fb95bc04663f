"""NN-ES (docs/model.md 3.4, paper eq. loss_function): a network mapping (target, current activation) to
the energy-shaping activation, trained unsupervised through the differentiable static map.

Input: [q_x / L0, q_y / L0, 33 standardised basis coefficients of alpha0] (35); three hidden
layers of 128 ReLU; output: 33 standardised coefficients of alpha, decoded by the activation basis
(with the paper's clip to [0, 1]). Loss: the cost J of :mod:`octobench.control.cost` on the decoded
activation, or its logarithm (``NNESTrainConfig.loss``). Targets are in the arm's frame in arm
lengths L0 (x forward, y up).

Mirror symmetry (docs/model.md 3.4): swapping the two longitudinal muscles LM1 and LM2 negates
the static map's y and theta exactly. A *mirrored* controller answers a target below the arm
(y < 0) with the mirrored query, (x, -y) from alpha0 with LM1 and LM2 swapped, and swaps the
answer back, so its network only ever sees y >= 0.
"""

from __future__ import annotations

import io
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import torch
from torch import nn
from tqdm import tqdm

from octobench.control.basis import ActivationBasis
from octobench.control.cost import activation_energy_weights, cost_torch
from octobench.control.statics_torch import TorchStaticMap
from octobench.control.workspace import config_hash
from octobench.files import atomic_write_bytes, load_versioned
from octobench.sim import ArmConfig, rod_parameters
from octobench.sim.profiles import smooth_random_activations

#: Bump when the checkpoint layout changes; loading another version raises. Format 2 added
#: ``mirrored``; format 1 files (the v0 weights) load as not mirrored.
FORMAT_VERSION = 2
READABLE_FORMATS = (1, 2)
#: The muscle rows of an activation with LM1 and LM2 swapped (rows: LM1, LM2, TM).
MIRRORED_MUSCLES = (1, 0, 2)
#: The losses ``NNESTrainConfig.loss`` names: the mean of J, or the mean of log(J + LOG_COST_FLOOR).
LOSSES = ("cost", "log_cost")
LOG_COST_FLOOR = 1e-3


class NNESNetwork(nn.Module):
    """35 -> 128 -> 128 -> 128 -> 33 with ReLU (about 42k parameters)."""

    def __init__(self, n_coefficients: int = 33, hidden: int = 128, depth: int = 3) -> None:
        super().__init__()
        layers: list[nn.Module] = []
        width = 2 + n_coefficients
        for _ in range(depth):
            layers += [nn.Linear(width, hidden), nn.ReLU()]
            width = hidden
        layers.append(nn.Linear(width, n_coefficients))
        self.net = nn.Sequential(*layers)

    def forward(self, target_L0: torch.Tensor, alpha0_coefficients: torch.Tensor) -> torch.Tensor:
        return self.net(torch.cat([target_L0, alpha0_coefficients], dim=-1))


@dataclass(frozen=True, slots=True, kw_only=True)
class NNESTrainConfig:
    """Hyper-parameters of NN-ES training (``octobench control train-nnes``)."""

    seed: int = 0
    """Seeds torch (network initialisation) and numpy (targets and initial activations)."""
    mirrored: bool = True
    """Train (and answer) targets below the arm by the mirrored query (module docstring)."""
    loss: str = "log_cost"
    """``"cost"``: the mean of J over the batch; ``"log_cost"``: the mean of log(J + 1e-3), so
    that each problem weighs by its relative excess over its own optimum, not by the size of its
    J (log is monotone: each problem's optimum is J's)."""
    steps: int = 40000
    """Adam steps."""
    batch_size: int = 512
    """(target, alpha0) pairs per step."""
    learning_rate: float = 1e-3
    """Initial Adam learning rate; cosine-decayed to ``final_learning_rate``."""
    final_learning_rate: float = 1e-5
    """Learning rate at the last step."""
    straight_fraction: float = 0.25
    """Share of the batch starting from a straight arm (alpha0 = 0)."""
    chained_fraction: float = 0.35
    """Share starting from earlier network outputs (reach after reach); the rest starts from
    random smooth activations."""
    hidden: int = 128
    """Width of the hidden layers."""
    depth: int = 3
    """Number of hidden layers."""

    def __post_init__(self) -> None:
        for name in ("steps", "batch_size", "hidden", "depth"):
            value = getattr(self, name)
            if not isinstance(value, int) or value < 1:
                raise ValueError(f"NNESTrainConfig.{name} = {value!r} is invalid: expected an integer >= 1")
        for name in ("learning_rate", "final_learning_rate"):
            if not getattr(self, name) > 0:
                raise ValueError(f"NNESTrainConfig.{name} = {getattr(self, name)!r} is invalid: expected > 0")
        if self.loss not in LOSSES:
            raise ValueError(f"NNESTrainConfig.loss = {self.loss!r} is invalid: expected one of {LOSSES}")
        if not (0 <= self.straight_fraction and 0 <= self.chained_fraction
                and self.straight_fraction + self.chained_fraction <= 1):
            raise ValueError("NNESTrainConfig.straight_fraction + chained_fraction must lie in [0, 1], got "
                             f"{self.straight_fraction} + {self.chained_fraction}")


class NNESController:
    """The trained controller: ``solve(targets, current_activations)`` for one query or a batch."""

    def __init__(self, network: NNESNetwork, basis: ActivationBasis, arm: ArmConfig,
                 mirrored: bool = False) -> None:
        self.network = network.eval()
        self.basis = basis
        self.arm = arm
        self.mirrored = mirrored
        self._decoder = basis.torch_decoder(torch.float32)

    @torch.no_grad()
    def solve_torch(self, targets_L0: torch.Tensor, alpha0: torch.Tensor) -> torch.Tensor:
        """Batched float32 torch path: (B, 2), (B, 3, P) -> (B, 3, P), no autograd."""
        return self.answer(targets_L0, alpha0)

    def answer(self, targets_L0: torch.Tensor, alpha0: torch.Tensor) -> torch.Tensor:
        """The answer with autograd (training's forward pass), mirrored if the controller is."""
        if not self.mirrored:
            return self._decoder.decode(self.network(targets_L0, self._decoder.encode(alpha0)))
        below = targets_L0[:, 1] < 0
        flip = torch.tensor([1.0, -1.0], dtype=targets_L0.dtype)
        targets_L0 = torch.where(below[:, None], targets_L0 * flip, targets_L0)
        alpha0 = torch.where(below[:, None, None], alpha0[:, MIRRORED_MUSCLES], alpha0)
        alpha = self._decoder.decode(self.network(targets_L0, self._decoder.encode(alpha0)))
        return torch.where(below[:, None, None], alpha[:, MIRRORED_MUSCLES], alpha)

    def solve(self, targets_L0: np.ndarray, alpha0: np.ndarray) -> np.ndarray:
        """Activations that reach ``targets_L0`` ((2,) or (B, 2), arm frame, L0) from the current
        activations ``alpha0`` ((3, P) or (B, 3, P)); float64 numpy in [0, 1]."""
        q = np.asarray(targets_L0, dtype=np.float32)
        a = np.asarray(alpha0, dtype=np.float32)
        single = q.ndim == 1
        q, a = np.atleast_2d(q), (a[None] if a.ndim == 2 else a)
        if q.shape[-1] != 2 or a.shape[1:] != (3, self.basis.n_points) or q.shape[0] != a.shape[0]:
            raise ValueError(f"targets_L0 {q.shape} and alpha0 {a.shape} must be (B, 2) and "
                             f"(B, 3, {self.basis.n_points}) with the same B")
        if not (np.all(np.isfinite(q)) and np.all(np.isfinite(a))):
            raise ValueError("targets_L0 and alpha0 must be finite")
        out = self.solve_torch(torch.from_numpy(q), torch.from_numpy(a)).numpy().astype(np.float64)
        return out[0] if single else out

    # ---- checkpoints ----------------------------------------------------------------------------
    def save(self, path: Path, train_config: NNESTrainConfig, metrics: dict) -> None:
        """Atomic write of network, basis, arm-config hash, training config and metrics."""
        payload = {
            "format_version": FORMAT_VERSION,
            "config_hash": config_hash(self.arm),
            "mirrored": self.mirrored,
            "network": self.network.state_dict(),
            "network_shape": {"hidden": train_config.hidden, "depth": train_config.depth},
            "basis": {k: torch.as_tensor(getattr(self.basis, k)) for k in (
                "components", "point_mean", "point_std", "coeff_mean", "coeff_std",
                "explained_variance_ratio")},
            "train_config": asdict(train_config),
            "metrics": metrics,
        }
        buffer = io.BytesIO()
        torch.save(payload, buffer)
        atomic_write_bytes(path, buffer.getvalue())

    @classmethod
    def load(cls, path: Path, arm: ArmConfig | None = None) -> NNESController:
        """Load a checkpoint; a corrupt file, another format version or a checkpoint trained for
        an arm with other static-map fields (workspace.STATIC_FIELDS) raises ``ValueError``
        naming the file and the mismatch."""
        arm = arm or ArmConfig()
        payload = load_versioned(path, lambda p: torch.load(p, map_location="cpu", weights_only=True),
                                 what="NN-ES checkpoint", version=READABLE_FORMATS)
        if payload["config_hash"] != config_hash(arm):
            raise ValueError(f"{path} was trained for an arm with config hash "
                             f"{payload['config_hash'][:12]}, not {config_hash(arm)[:12]} (the "
                             f"ArmConfig given); retrain with `octobench control train-nnes`")
        basis = ActivationBasis(**{k: v.numpy() for k, v in payload["basis"].items()})
        # the layers' random initialisation, overwritten at once, must not draw from torch's
        # global generator: loading the env's controller (once per process) would shift the
        # random numbers of whatever a caller seeded before building an env
        with torch.random.fork_rng(devices=[]):
            network = NNESNetwork(3 * basis.n_components, **payload["network_shape"])
        network.load_state_dict(payload["network"])
        return cls(network, basis, arm, mirrored=bool(payload.get("mirrored", False)))


def train_nnes(basis: ActivationBasis, sample_targets, config: NNESTrainConfig | None = None,
               arm: ArmConfig | None = None, progress: bool = True) -> tuple[NNESController, dict]:
    """Train NN-ES by minimising J(decode(net(q, alpha0))) through the torch static map.

    ``sample_targets(rng, n) -> (n, 2)`` draws targets uniform in the workspace (L0). Returns the
    controller and a history of the loss and the median tip error (L0) per 100 steps. Runs torch on
    one thread, so the weights depend only on the seed."""
    config = config or NNESTrainConfig()
    arm = arm or ArmConfig()
    threads = torch.get_num_threads()
    torch.set_num_threads(1)  # deterministic on any machine, and no thread thrashing under load
    try:
        return _train(basis, sample_targets, config, arm, progress)
    finally:
        torch.set_num_threads(threads)


def _train(basis: ActivationBasis, sample_targets, config: NNESTrainConfig, arm: ArmConfig,
           progress: bool) -> tuple[NNESController, dict]:
    torch.manual_seed(config.seed)
    rng = np.random.default_rng(config.seed)
    params = rod_parameters(arm)
    statics = TorchStaticMap(params, dtype=torch.float32)
    weights = torch.as_tensor(activation_energy_weights(params), dtype=torch.float32)
    network = NNESNetwork(3 * basis.n_components, config.hidden, config.depth)
    controller = NNESController(network, basis, arm, mirrored=config.mirrored)
    optimiser = torch.optim.Adam(network.parameters(), lr=config.learning_rate)
    schedule = torch.optim.lr_scheduler.CosineAnnealingLR(
        optimiser, T_max=config.steps, eta_min=config.final_learning_rate)
    n_points = basis.n_points
    b = config.batch_size
    n_straight = int(round(config.straight_fraction * b))
    n_chained = int(round(config.chained_fraction * b))
    pool = torch.zeros((b, 3, n_points))  # earlier outputs, for chained reaches
    history: dict[str, list[float]] = {"step": [], "loss": [], "median_tip_error_L0": []}
    bar = tqdm(range(config.steps), desc="train NN-ES", disable=None if progress else True, mininterval=1.0)
    for step in bar:
        targets = torch.as_tensor(sample_targets(rng, b), dtype=torch.float32)
        alpha0 = torch.as_tensor(smooth_random_activations(rng, b, n_points), dtype=torch.float32)
        alpha0[:n_straight] = 0.0
        if step > 0 and n_chained:
            chosen = torch.as_tensor(rng.choice(b, size=n_chained, replace=False))
            alpha0[n_straight:n_straight + n_chained] = pool[chosen]
        alpha = controller.answer(targets, alpha0)
        tip = statics.tip(alpha) / statics.length
        cost = cost_torch(alpha, alpha0, tip, targets, weights, 1.0)
        loss = (cost if config.loss == "cost" else torch.log(cost + LOG_COST_FLOOR)).mean()
        optimiser.zero_grad(set_to_none=True)
        loss.backward()
        optimiser.step()
        schedule.step()
        pool = alpha.detach()
        if step % 100 == 0 or step == config.steps - 1:
            err = float((tip.detach() - targets).norm(dim=1).median())
            history["step"].append(step)
            history["loss"].append(float(loss.detach()))
            history["median_tip_error_L0"].append(err)
            bar.set_postfix(loss=f"{history['loss'][-1]:.4f}", median_tip_err_L0=f"{err:.4f}")
    return controller, history
