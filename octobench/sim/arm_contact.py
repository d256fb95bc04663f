"""`ArmContact`: the obstacles, the sensory reflex and the contact read-outs of an
:class:`~octobench.sim.ArmBatch` (docs/model.md 6), mixed into it; the arrays are the batch's
bundles (:class:`~octobench.sim.bundles.ContactArrays`, :class:`~octobench.sim.bundles.ReflexSettings`)."""

from __future__ import annotations

import numbers

import numpy as np

from octobench.sim.bundles import ReflexSettings
from octobench.sim.contact import CIRCLE, CONTACT_STATS, NO_SECTION, RECTANGLE
from octobench.sim.stepper import contact_force_field
from octobench.sim.validation import check_duration, check_finite, check_indices


class ArmContact:
    """The contact half of :class:`~octobench.sim.ArmBatch`'s interface (it holds ``config``,
    ``params``, ``n_arms``, ``_n``, ``_state``, ``_contact`` and ``_reflex``)."""

    def set_obstacles(self, sections: np.ndarray, indices: object = None) -> None:
        """Hold obstacle sections (K, 5), or (B, K, 5) one set per selected arm, in each arm's
        plane coordinates (m); rows ``[kind, p0..p3]`` as in :mod:`octobench.sim.contact`
        (circle: centre x, y, radius; rectangle: x_min, x_max, y_min, y_max; kind 0: none).
        Arms not selected keep theirs (padded with empty rows when K grows)."""
        cfg = self.config
        if cfg.contact_frequency * cfg.dt >= 1.0:
            raise ValueError(f"ArmConfig.contact_frequency = {cfg.contact_frequency} is invalid with "
                             f"dt = {cfg.dt} s: expected contact_frequency * dt < 1, or the "
                             f"contact spring is unstable")
        idx = check_indices(indices, self.n_arms)
        rows = np.asarray(sections, dtype=np.float64)
        if rows.ndim == 2:
            rows = np.broadcast_to(rows, (idx.size, *rows.shape))
        if rows.ndim != 3 or rows.shape[0] != idx.size or rows.shape[2] != 5:
            raise ValueError(f"sections have shape {np.shape(sections)}; expected (K, 5) or "
                             f"({idx.size}, K, 5)")
        check_finite(rows, "sections", rows.shape)
        _check_sections(rows)
        k = rows.shape[1]
        held = self._contact.obstacles
        if k > held.shape[1]:
            grown = np.zeros((self.n_arms, k, 5))
            grown[:, : held.shape[1]] = held
            self._contact = self._contact._replace(obstacles=grown)
        self._contact.obstacles[idx] = 0.0
        self._contact.obstacles[idx, :k] = rows

    def set_reflex(self, enabled: bool, increase: float = 0.5, muscle_time: float = 0.5,
                   indices: object = None) -> None:
        """Switch the sensory reflex (docs/model.md 6) of the selected arms; ``increase`` in [0, 1] is
        the extra activation of the contact-side longitudinal muscle and ``muscle_time`` (s) how
        long the muscles take for a full swing when the reflex switches (one value each for the
        batch)."""
        if not isinstance(enabled, (bool, np.bool_)):
            raise ValueError(f"enabled = {enabled!r} is invalid: expected True or False")
        if not (isinstance(increase, numbers.Real) and not isinstance(increase, (bool, np.bool_))
                and 0.0 <= increase <= 1.0):
            raise ValueError(f"increase = {increase!r} is invalid: expected a number in [0, 1]")
        check_duration(muscle_time, "muscle_time")
        idx = check_indices(indices, self.n_arms)
        self._contact.reflex_on[idx] = enabled
        self._reflex = ReflexSettings(increase=float(increase), muscle_time=float(muscle_time))

    def reset_contact_stats(self, indices: object = None) -> None:
        """Clear the contact statistics of the selected arms (see :attr:`contact_stats`)."""
        idx = check_indices(indices, self.n_arms)
        self._contact.stats[idx] = 0.0
        self._contact.stats[idx, CONTACT_STATS.index("first_contact_node")] = self._n + 1

    # ---- read-out (copies) --------------------------------------------------------------------
    @property
    def obstacles(self) -> np.ndarray:
        """(B, K, 5) the obstacle sections each arm feels (m)."""
        return self._contact.obstacles.copy()

    @property
    def contact_stats(self) -> dict[str, np.ndarray]:
        """Per arm (B,), since :meth:`reset_contact_stats`: steps in contact, steps with the
        reflex firing, the deepest overlap (m) and largest total contact force (N) seen, and the
        most proximal node that touched (``n_elements + 1`` when none did)."""
        return {name: self._contact.stats[:, k].copy() for k, name in enumerate(CONTACT_STATS)}

    def contact_forces(self) -> np.ndarray:
        """(B, 2, N+1) the contact force on every node in the present state (N)."""
        out = np.zeros((self.n_arms, 2, self._n + 1))
        contact_force_field(self.params, self._state, self._contact.obstacles, out)
        return out


def _check_sections(rows: np.ndarray) -> None:
    kind = rows[..., 0]
    if not np.isin(kind, (NO_SECTION, CIRCLE, RECTANGLE)).all():
        raise ValueError(f"sections have kinds {sorted(set(kind.ravel().tolist()))}; expected "
                         f"{NO_SECTION} (none), {CIRCLE} (circle) or {RECTANGLE} (rectangle)")
    if (rows[kind == CIRCLE][:, 3] <= 0).any():
        raise ValueError("sections: a circle has a radius <= 0; expected a radius > 0 m")
    rect = rows[kind == RECTANGLE]
    if ((rect[:, 2] <= rect[:, 1]) | (rect[:, 4] <= rect[:, 3])).any():
        raise ValueError("sections: a rectangle has x_max <= x_min or y_max <= y_min")
