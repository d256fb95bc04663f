"""The activation basis of docs/model.md 3.3: K = 11 principal components of energy-shaping solutions.

Each muscle's 99-point profile alpha(s) is represented by K coefficients on one orthonormal basis
shared by all three muscles (the paper's {e_k(s)}). Built by PCA: pool the 3 x M ES profiles,
standardise per point, keep the first K components. The network works in *standardised
coefficient space*; decoding is: de-standardise the coefficients, project onto the basis,
de-standardise per point, clip to [0, 1] (the paper's max(min(alpha, 0), 1)).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from octobench.fixed_order import matmul64

#: Number of basis functions (docs/model.md 3.3).
N_COMPONENTS = 11
#: Floor of the per-point standard deviation (points where every profile agrees).
MIN_POINT_STD = 1e-6


@dataclass(frozen=True, eq=False)
class ActivationBasis:
    """Orthonormal PCA basis over the N-1 interior points, with its two standardisations."""

    components: np.ndarray
    """(K, P) orthonormal rows e_k over the P = N-1 points (standardised-profile space)."""
    point_mean: np.ndarray
    """(P,) per-point mean of the pooled profiles."""
    point_std: np.ndarray
    """(P,) per-point standard deviation of the pooled profiles."""
    coeff_mean: np.ndarray
    """(K,) mean of the pooled profiles' coefficients."""
    coeff_std: np.ndarray
    """(K,) standard deviation of the pooled profiles' coefficients."""
    explained_variance_ratio: np.ndarray
    """(K,) fraction of the standardised variance each component explains."""

    @property
    def n_components(self) -> int:
        return self.components.shape[0]

    @property
    def n_points(self) -> int:
        return self.components.shape[1]

    # ---- numpy (products in fixed order: the end-to-end env's observations are made of these) --
    def encode(self, alpha: np.ndarray) -> np.ndarray:
        """Activations (..., 3, P) -> standardised coefficients (..., 3 K)."""
        alpha = np.asarray(alpha, dtype=np.float64)
        if alpha.shape[-2:] != (3, self.n_points):
            raise ValueError(f"alpha has shape {alpha.shape}; expected (..., 3, {self.n_points})")
        z = (alpha - self.point_mean) / self.point_std
        coeff = matmul64(z, self.components.T)
        return ((coeff - self.coeff_mean) / self.coeff_std).reshape(*alpha.shape[:-2], -1)

    def decode(self, coefficients: np.ndarray, clip: bool = True) -> np.ndarray:
        """Standardised coefficients (..., 3 K) -> activations (..., 3, P) in [0, 1]."""
        c = np.asarray(coefficients, dtype=np.float64)
        if c.shape[-1] != 3 * self.n_components:
            raise ValueError(f"coefficients have shape {c.shape}; expected (..., {3 * self.n_components})")
        c = c.reshape(*c.shape[:-1], 3, self.n_components) * self.coeff_std + self.coeff_mean
        alpha = matmul64(c, self.components) * self.point_std + self.point_mean
        return np.clip(alpha, 0.0, 1.0) if clip else alpha

    # ---- torch (differentiable; used in NN-ES training and inference) ----------------------------
    def torch_decoder(self, dtype: torch.dtype = torch.float32) -> TorchDecoder:
        return TorchDecoder(self, dtype)

    # ---- persistence ----------------------------------------------------------------------------
    def save(self, path: Path, **metadata: object) -> None:
        """Write a small .npz (arrays plus string metadata such as the build command)."""
        np.savez(path, components=self.components, point_mean=self.point_mean,
                 point_std=self.point_std, coeff_mean=self.coeff_mean, coeff_std=self.coeff_std,
                 explained_variance_ratio=self.explained_variance_ratio,
                 **{f"meta_{k}": np.asarray(str(v)) for k, v in metadata.items()})

    @classmethod
    def load(cls, path: Path) -> ActivationBasis:
        try:
            with np.load(path) as data:
                fields = {k: data[k] for k in ("components", "point_mean", "point_std",
                                                "coeff_mean", "coeff_std",
                                                "explained_variance_ratio")}
        except (OSError, ValueError, KeyError) as exc:
            raise ValueError(f"{path} is not a valid activation-basis file: {exc}") from exc
        basis = cls(**fields)
        k, p = basis.components.shape
        gram = basis.components @ basis.components.T
        if not np.allclose(gram, np.eye(k), atol=1e-8) or basis.point_mean.shape != (p,):
            raise ValueError(f"{path} is not a valid activation-basis file: components are not "
                             f"orthonormal or shapes disagree")
        return basis

    @staticmethod
    def read_metadata(path: Path) -> dict[str, str]:
        """The string metadata saved with :meth:`save` (e.g. the rebuild command)."""
        with np.load(path) as data:
            return {k[5:]: str(data[k]) for k in data.files if k.startswith("meta_")}


class TorchDecoder:
    """:meth:`ActivationBasis.decode` in torch (clip included, so its gradient is the paper's)."""

    def __init__(self, basis: ActivationBasis, dtype: torch.dtype) -> None:
        def t(a):
            return torch.as_tensor(a, dtype=dtype)
        self.n_components = basis.n_components
        self.components = t(basis.components)
        self.point_mean, self.point_std = t(basis.point_mean), t(basis.point_std)
        self.coeff_mean, self.coeff_std = t(basis.coeff_mean), t(basis.coeff_std)

    def decode(self, coefficients: torch.Tensor) -> torch.Tensor:
        c = coefficients.reshape(*coefficients.shape[:-1], 3, self.n_components)
        c = c * self.coeff_std + self.coeff_mean
        return torch.clamp((c @ self.components) * self.point_std + self.point_mean, 0.0, 1.0)

    def encode(self, alpha: torch.Tensor) -> torch.Tensor:
        coeff = ((alpha - self.point_mean) / self.point_std) @ self.components.T
        return ((coeff - self.coeff_mean) / self.coeff_std).flatten(-2)


def fit_basis(profiles: np.ndarray, n_components: int = N_COMPONENTS) -> ActivationBasis:
    """PCA of pooled profiles (M, P) (docs/model.md 3.3): standardise per point, keep the leading
    ``n_components`` principal directions (SVD; signs fixed so each component's largest entry is
    positive, making the result deterministic)."""
    profiles = np.asarray(profiles, dtype=np.float64)
    if profiles.ndim != 2 or profiles.shape[0] < n_components:
        raise ValueError(f"profiles has shape {profiles.shape}; expected (M >= {n_components}, P)")
    mean = profiles.mean(axis=0)
    std = np.maximum(profiles.std(axis=0), MIN_POINT_STD)
    z = (profiles - mean) / std
    _, singular, vt = np.linalg.svd(z, full_matrices=False)
    comps = vt[:n_components]
    signs = np.sign(comps[np.arange(n_components), np.abs(comps).argmax(axis=1)])
    comps = comps * signs[:, None]
    coeff = z @ comps.T
    variance = singular**2
    return ActivationBasis(
        components=comps, point_mean=mean, point_std=std, coeff_mean=coeff.mean(axis=0),
        coeff_std=np.maximum(coeff.std(axis=0), MIN_POINT_STD),
        explained_variance_ratio=variance[:n_components] / variance.sum())
