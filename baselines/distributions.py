"""A categorical action distribution for rsl-rl-lib, through its ``Distribution`` extension point
(rsl-rl ships only Gaussian and Beta distributions; API-NOTES "rsl-rl-lib").

``output_dim`` independent heads (one per arm, or one for a per-arm row), each choosing among
``n_categories`` options; samples are the chosen indices as floats, shape (..., heads), which is
what the octobench VecEnv adapter expects (0 = reach all, 1 = crawl). The MLP outputs logits of
shape (..., n_categories, heads).
"""

from __future__ import annotations

import torch
from rsl_rl.modules.distribution import Distribution
from torch import nn
from torch.distributions import Categorical


class CategoricalDistribution(Distribution):
    """Independent categorical heads; log-probabilities and entropies summed over heads."""

    def __init__(self, output_dim: int, n_categories: int = 2) -> None:
        super().__init__(output_dim)
        self.n_categories = n_categories
        self._distribution: Categorical | None = None
        Categorical.set_default_validate_args(False)

    @staticmethod
    def _logits(mlp_output: torch.Tensor) -> torch.Tensor:
        return mlp_output.transpose(-1, -2)  # (..., heads, categories)

    def update(self, mlp_output: torch.Tensor) -> None:
        self._distribution = Categorical(logits=self._logits(mlp_output))

    def sample(self) -> torch.Tensor:
        return self._distribution.sample().to(torch.float32)

    def deterministic_output(self, mlp_output: torch.Tensor) -> torch.Tensor:
        return self._logits(mlp_output).argmax(dim=-1).to(torch.float32)

    def as_deterministic_output_module(self) -> nn.Module:
        return _ArgmaxOutput()

    @property
    def input_dim(self) -> list[int]:
        return [self.n_categories, self.output_dim]

    @property
    def mean(self) -> torch.Tensor:
        """Probability of the last category (crawl) per head."""
        return self._distribution.probs[..., -1]

    @property
    def std(self) -> torch.Tensor:
        p = self.mean
        return torch.sqrt(p * (1.0 - p))

    @property
    def entropy(self) -> torch.Tensor:
        return self._distribution.entropy().sum(dim=-1)

    @property
    def params(self) -> tuple[torch.Tensor, ...]:
        return (self._distribution.logits,)

    def log_prob(self, outputs: torch.Tensor) -> torch.Tensor:
        return self._distribution.log_prob(outputs.long()).sum(dim=-1)

    def kl_divergence(self, old_params: tuple[torch.Tensor, ...], new_params: tuple[torch.Tensor, ...]
                      ) -> torch.Tensor:
        old, new = Categorical(logits=old_params[0]), Categorical(logits=new_params[0])
        return torch.distributions.kl_divergence(old, new).sum(dim=-1)

    def init_mlp_weights(self, mlp: nn.Module) -> None:
        """Small last layer, so every head starts near 50/50."""
        last = [m for m in mlp.modules() if isinstance(m, nn.Linear)][-1]
        nn.init.orthogonal_(last.weight, gain=0.01)
        nn.init.zeros_(last.bias)


class _ArgmaxOutput(nn.Module):
    def forward(self, mlp_output: torch.Tensor) -> torch.Tensor:
        return mlp_output.transpose(-1, -2).argmax(dim=-1).to(torch.float32)
