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
    # sum_k c_k cos(k pi s + phi_k) = (c cos phi) . cos(k pi s) - (c sin phi) . sin(k pi s)
    ks = np.pi * k[:, None] * s[None, :]
    profile = offset + (coeff * np.cos(phase)) @ np.cos(ks) - (coeff * np.sin(phase)) @ np.sin(ks)
    amplitude = rng.uniform(0.0, 1.0, size=(n_arms, 3, 1))
    return np.clip(profile, 0.0, 1.0) * amplitude
