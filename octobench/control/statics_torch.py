"""The static map of docs/model.md 1.4 in torch: batched and differentiable, the twin of
:mod:`octobench.sim.statics` (same :class:`~octobench.sim.rod.RodParameters`, same equations):

    e = 1 / (1 + f / (E A)),   kappa = m e_v^(5/2) / B,
    theta_{k+1} = theta_k + kappa_k l0_v,   x_{j+1} = x_j + e_j l0_j (cos theta_j, sin theta_j).

Used for NN-ES training and as the autograd check of the ES adjoint gradient.
"""

from __future__ import annotations

import torch

from octobench.sim import ArmConfig, RodParameters, rod_parameters


class TorchStaticMap:
    """Batched static map: activations (B, 3, N-1) in [0, 1] -> equilibrium shape (float64 by
    default; float32 is fine for training). Positions in m, arm base at the origin along +x."""

    def __init__(self, arm: ArmConfig | RodParameters | None = None,
                 dtype: torch.dtype = torch.float64, device: str | torch.device = "cpu") -> None:
        p = arm if isinstance(arm, RodParameters) else rod_parameters(arm or ArmConfig())
        def t(a):
            return torch.as_tensor(a, dtype=dtype, device=device)
        self.dtype, self.device = dtype, device
        self.rest_length = t(p.rest_length)
        self.rest_voronoi_length = t(p.rest_voronoi_length)
        self.axial_stiffness = t(p.axial_stiffness)
        self.bend_stiffness = t(p.bend_stiffness)
        self.lm_force = t(p.lm_force)
        self.tm_force = t(p.tm_force)
        self.lm_couple = t(p.lm_couple)
        self.length = float(p.rest_length.sum())

    def strains(self, alpha: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Element dilatations e (B, N) and Voronoi curvatures kappa (B, N-1) (1/m)."""
        pad = torch.nn.functional.pad(alpha, (1, 1))  # zero activation beyond the end points
        element = 0.5 * (pad[..., :-1] + pad[..., 1:])  # (B, 3, N): mean of neighbouring points
        tension = (element[:, 0] + element[:, 1]) * self.lm_force - element[:, 2] * self.tm_force
        e = 1.0 / (1.0 + tension / self.axial_stiffness)
        ev = (e[:, :-1] * self.rest_length[:-1] + e[:, 1:] * self.rest_length[1:]) / (
            2.0 * self.rest_voronoi_length)
        couple = self.lm_couple * (alpha[:, 0] - alpha[:, 1])
        kappa = couple * ev * ev * torch.sqrt(ev) / self.bend_stiffness
        return e, kappa

    def shape(self, alpha: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Centrelines (B, 2, N+1) in m and element angles theta (B, N)."""
        e, kappa = self.strains(alpha)
        zero = torch.zeros_like(e[:, :1])
        theta = torch.cat([zero, torch.cumsum(kappa * self.rest_voronoi_length, dim=1)], dim=1)
        step = e * self.rest_length
        x = torch.cat([zero, torch.cumsum(step * torch.cos(theta), dim=1)], dim=1)
        y = torch.cat([zero, torch.cumsum(step * torch.sin(theta), dim=1)], dim=1)
        return torch.stack([x, y], dim=1), theta

    def tip(self, alpha: torch.Tensor) -> torch.Tensor:
        """Tip positions (B, 2) in m."""
        return self.shape(alpha)[0][:, :, -1]
