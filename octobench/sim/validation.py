"""Input checks shared by the simulator's Python API: errors name the argument, the offending
value and what is allowed, and are raised before any state changes."""

from __future__ import annotations

import math

import numpy as np


def as_batch(value: object, name: str, single_ndim: int) -> np.ndarray:
    """float64 array with a leading batch axis: a single item (``single_ndim`` dims) gets B = 1."""
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise TypeError(f"{name} must be a numeric array, got {type(value).__name__}") from exc
    if arr.ndim == single_ndim:
        arr = arr[None]
    if arr.ndim != single_ndim + 1:
        raise ValueError(
            f"{name} has shape {arr.shape}; expected {single_ndim} dims for one arm or "
            f"{single_ndim + 1} with a leading batch axis")
    return arr


def check_activations(alpha: np.ndarray, n_points: int, n_arms: int | None = None) -> np.ndarray:
    """Validate activations of shape (B, 3, n_points): finite and within [0, 1]."""
    expected = (n_arms if n_arms is not None else alpha.shape[0], 3, n_points)
    if alpha.shape != expected:
        raise ValueError(
            f"activations has shape {alpha.shape}; expected {expected} "
            f"(arms, muscles LM1/LM2/TM, interior points)")
    if not np.all(np.isfinite(alpha)):
        bad = tuple(int(i) for i in np.argwhere(~np.isfinite(alpha))[0])
        raise ValueError(f"activations{list(bad)} = {alpha[bad]}; activations must be finite")
    if alpha.min() < 0.0 or alpha.max() > 1.0:
        bad = tuple(int(i) for i in np.argwhere((alpha < 0.0) | (alpha > 1.0))[0])
        raise ValueError(f"activations{list(bad)} = {float(alpha[bad])} is outside the allowed range [0, 1]")
    return np.ascontiguousarray(alpha)


def check_finite(value: np.ndarray, name: str, shape: tuple[int, ...]) -> np.ndarray:
    """Validate a finite float array of exactly ``shape``."""
    if value.shape != shape:
        raise ValueError(f"{name} has shape {value.shape}; expected {shape}")
    if not np.all(np.isfinite(value)):
        bad = tuple(int(i) for i in np.argwhere(~np.isfinite(value))[0])
        raise ValueError(f"{name}{list(bad)} = {value[bad]}; {name} must be finite")
    return np.ascontiguousarray(value)


def check_indices(indices: object, n_arms: int, name: str = "indices") -> np.ndarray:
    """Arm indices as an int64 array; ``None`` means every arm."""
    if indices is None:
        return np.arange(n_arms)
    idx = np.atleast_1d(np.asarray(indices))
    if idx.dtype == bool:
        if idx.shape != (n_arms,):
            raise ValueError(f"{name} mask has shape {idx.shape}; expected ({n_arms},)")
        return np.flatnonzero(idx)
    if not np.issubdtype(idx.dtype, np.integer):
        raise TypeError(f"{name} must be integers or a boolean mask, got dtype {idx.dtype}")
    if idx.size and (idx.min() < 0 or idx.max() >= n_arms):
        raise IndexError(f"{name} = {idx.tolist()} out of range: the batch has arms 0..{n_arms - 1}")
    return idx.astype(np.int64)


def check_duration(value: object, name: str) -> None:
    """A duration (s): a finite number >= 0."""
    if not (isinstance(value, (int, float, np.floating)) and not isinstance(value, bool)
            and math.isfinite(value) and value >= 0):
        raise ValueError(f"{name} = {value!r} is invalid: expected a finite number >= 0 s")
