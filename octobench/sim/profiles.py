"""Smooth random activation profiles, for validation studies, tests and controller training."""

from __future__ import annotations

import numpy as np


def smooth_random_activations(rng: np.random.Generator, n_arms: int, n_points: int,
                              n_modes: int = 3) -> np.ndarray:
    """(n_arms, 3, n_points) activations in [0, 1]: per muscle a random offset plus ``n_modes``
    cosine modes along the arm, clipped to [0, 1] and scaled by a random amplitude in [0, 1]."""
    s = np.linspace(0.0, 1.0, n_points)
    k = np.arange(1, n_modes + 1)
    coeff = rng.uniform(-0.5, 0.5, size=(n_arms, 3, n_modes)) / k
    phase = rng.uniform(0.0, 2 * np.pi, size=(n_arms, 3, n_modes))
    offset = rng.uniform(0.0, 1.0, size=(n_arms, 3, 1))
    modes = np.cos(np.pi * k[None, None, :, None] * s + phase[..., None])
    profile = offset + np.einsum("bmk,bmks->bms", coeff, modes)
    amplitude = rng.uniform(0.0, 1.0, size=(n_arms, 3, 1))
    return np.clip(profile, 0.0, 1.0) * amplitude
