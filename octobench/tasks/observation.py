"""The per-arm observation vector of docs/protocol.md 5.5 and how to read it back.

Layout for F observed items and I arms (length 2 F + 1 + I + 2, float32):

- ``food``: F pairs (distance, elevation / pi) of the closest uncollected items in the arm's plane
  inside its attention space V and not hidden behind an obstacle, relative to the arm's base, sorted
  by distance; (0, 0) if missing.
- ``wall``: 1 when the arm's crawl alone would leave the arena or end in an obstacle's footprint.
- ``previous_actions``: the previous action of every arm (0 reach all, 1 crawl; 0 at the start).
- ``nearest``: (forward, lateral) in the arm's frame (L0) of the nearest uncollected item anywhere
  but at the head's own grid point ((0, 0) when none is left), so an arm with nothing in view can
  still steer.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class ObservationLayout:
    """Slices of the per-arm observation for ``observed_food`` (F) items and ``n_arms`` (I)."""

    observed_food: int
    n_arms: int

    @property
    def food(self) -> slice:
        return slice(0, 2 * self.observed_food)

    @property
    def wall(self) -> int:
        return 2 * self.observed_food

    @property
    def previous_actions(self) -> slice:
        return slice(self.wall + 1, self.wall + 1 + self.n_arms)

    @property
    def nearest(self) -> slice:
        return slice(self.previous_actions.stop, self.previous_actions.stop + 2)

    @property
    def size(self) -> int:
        return self.nearest.stop

    def food_positions(self, obs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(forward, height) (..., F, 2) in L0 of the observed items and a (..., F) mask of the
        slots that hold an item, from observations (..., size)."""
        pairs = np.asarray(obs, dtype=np.float64)[..., self.food].reshape(
            *np.shape(obs)[:-1], self.observed_food, 2)
        distance, angle = pairs[..., 0], pairs[..., 1] * np.pi
        xy = np.stack([distance * np.cos(angle), distance * np.sin(angle)], axis=-1)
        return xy, distance > 0
