"""`ArmConfig`: every physical constant of one octopus arm (docs/model.md 1.1-1.2), frozen and validated.

Units are SI (m, s, kg, N, Pa). Derived quantities (shear modulus, radii, ...) are properties, never
stored defaults, so overriding a field keeps everything consistent. Array-valued per-element and
per-node quantities are assembled once by :func:`octobench.sim.rod.rod_parameters`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields, replace

import numpy as np

from octobench.sim.constants import DEFAULT_DT

#: The authors' internal damping: rate 0.1 (r / r_base)^2 1/s. It leaves the arm ringing for many
#: seconds; use ``ArmConfig(**AUTHORS_DAMPING)`` to reproduce it.
AUTHORS_DAMPING = {"damping_rate": 0.1, "damping_radius_exponent": 2.0}


@dataclass(frozen=True, slots=True, kw_only=True)
class ArmConfig:
    """Geometry, material, muscles, damping and numerics of a tapered planar Cosserat arm.

    The defaults are docs/model.md 1.1-1.2 (read from the authors' code). Damping deviates on purpose:
    the authors' rate, 0.1 (r/r_base)^2 1/s, leaves the arm ringing for many seconds, so the
    default is a uniform 10 1/s (``damping_radius_exponent = 0``). Over 25 reaches from rest (5
    fixed and 20 random smooth profiles, reached through the default 0.1 s activation ramp) the
    arm comes within 1% L0 of the static map in 1.15 s (median; 2.9 s at most) and within 0.1% L0
    in 1.6 s (median; 4.65 s at most): ``octobench validate sim`` prints these figures. At 3-6 1/s
    the fully curled arm under full LM1 (a follower load) flutters until the strain bounds trip
    within 3-5 s, at any dt; at 8 1/s it holds, with less margin. A rate growing towards the tip
    (negative exponent) settles slower. The static map does not depend on damping.
    """

    length: float = 0.2
    """Rest length L0 (m)."""
    n_elements: int = 100
    """Number of elements N (N + 1 nodes, N - 1 interior Voronoi points)."""
    base_radius: float = 0.012
    """Radius at the base node (m); radii taper linearly over the nodes."""
    tip_radius: float = 0.001
    """Radius at the tip node (m)."""
    density: float = 700.0
    """Tissue density rho (kg/m^3)."""
    youngs_modulus: float = 1.0e4
    """Young's modulus E (Pa)."""
    poisson_ratio: float = 0.5
    """Poisson ratio; the shear modulus is E / (2 (1 + nu)) = E / 3 by default."""
    shear_correction: float = 27.0 / 28.0
    """Shear coefficient alpha_c of the shear stiffness alpha_c G A (PyElastica's value)."""
    lm_max_force: float = 0.5
    """Maximum longitudinal muscle force sigma A at the base (N); scales as (r / r_base)^2."""
    tm_max_force: float = 1.0
    """Maximum transverse muscle force sigma A at the base (N); scales as (r / r_base)^2."""
    muscle_offset_ratio: float = 2.0 / 3.0
    """Offset phi of the longitudinal muscles from the centreline, as a fraction of the radius."""
    activation_ramp_time: float = 0.1
    """Commanded activations are reached linearly over this time (s), a stand-in for muscle
    activation dynamics; 0 applies steps. Without it, steps between random activation profiles
    whip the thin tip past the model's strain limits at any dt (64 arms x 10 random transitions:
    steps and 0.05 s ramps diverge, 0.1 s ramps do not)."""
    damping_rate: float = 10.0
    """Internal linear damping rate zeta (1/s) at the base radius: v and omega decay as exp(-zeta t)."""
    damping_radius_exponent: float = 0.0
    """The damping rate scales as (r / r_base)^exponent (0: uniform; the authors used 2)."""
    drag: bool = False
    """Quadratic sea-water drag on the elements (off by default)."""
    water_density: float = 1022.0
    """Density of sea water (kg/m^3) for the drag."""
    drag_normal: float = 0.41
    """Normal drag coefficient (on the projected area 2 r l)."""
    drag_tangential: float = 0.033
    """Tangential drag coefficient (on the lateral area 2 pi r l)."""
    dt: float = DEFAULT_DT
    """Integration time step (s); see :mod:`octobench.sim.constants` for how it was chosen."""
    contact_frequency: float = 2000.0
    """Penalty contact with obstacles (docs/model.md 6): a node that overlaps an obstacle by delta is pushed
    out along the surface normal by k delta - c v_n with k = m omega_c^2 (m its mass), so every
    node in contact rings at omega_c (rad/s) whatever its radius; omega_c dt must stay below 1
    (explicit stability; ``ArmBatch.set_obstacles`` refuses otherwise). 2000 rad/s at dt = 2e-4 s
    is 0.4; the penetration it leaves is measured in ``tests/sim/test_contact.py``."""
    contact_damping_ratio: float = 0.7
    """Damping of the contact spring as a fraction of critical, c = 2 zeta m omega_c; the damper
    never pulls the node towards the obstacle."""

    def __post_init__(self) -> None:
        positive = (
            "length", "base_radius", "tip_radius", "density", "youngs_modulus",
            "shear_correction", "dt", "water_density",
        )
        for name in positive:
            value = getattr(self, name)
            _require(name, value, _is_finite(value) and value > 0, "a finite number > 0")
        non_negative = (
            "lm_max_force", "tm_max_force", "damping_rate", "drag_normal", "drag_tangential",
            "activation_ramp_time", "contact_frequency", "contact_damping_ratio",
        )
        for name in non_negative:
            value = getattr(self, name)
            _require(name, value, _is_finite(value) and value >= 0, "a finite number >= 0")
        _require("n_elements", self.n_elements,
                 isinstance(self.n_elements, int) and not isinstance(self.n_elements, bool)
                 and 3 <= self.n_elements <= 10_000, "an integer in [3, 10000]")
        _require("damping_radius_exponent", self.damping_radius_exponent,
                 _is_finite(self.damping_radius_exponent)
                 and -4 <= self.damping_radius_exponent <= 4, "a number in [-4, 4]")
        _require("poisson_ratio", self.poisson_ratio,
                 _is_finite(self.poisson_ratio) and -1 < self.poisson_ratio <= 0.5,
                 "a number in (-1, 0.5]")
        _require("muscle_offset_ratio", self.muscle_offset_ratio,
                 _is_finite(self.muscle_offset_ratio) and 0 <= self.muscle_offset_ratio <= 1,
                 "a number in [0, 1]")
        _require("tip_radius", self.tip_radius, self.tip_radius <= self.base_radius,
                 f"at most base_radius = {self.base_radius}")
        _require("drag", self.drag, isinstance(self.drag, bool), "True or False")
        # A net compressive muscle force of E A or more would collapse an element (e <= 0 in the
        # static map e = 1 / (1 + f / (E A))); the muscles must stay weaker than the tissue.
        strength = (2 * self.lm_max_force + self.tm_max_force) / (
            self.youngs_modulus * math.pi * self.base_radius**2)
        _require("lm_max_force", self.lm_max_force, strength < 0.9,
                 "small enough that (2 lm_max_force + tm_max_force) / (E pi r_base^2) < 0.9")

    # ---- derived scalars ----------------------------------------------------------------------
    @property
    def shear_modulus(self) -> float:
        """G = E / (2 (1 + nu)) (Pa)."""
        return self.youngs_modulus / (2.0 * (1.0 + self.poisson_ratio))

    @property
    def n_nodes(self) -> int:
        return self.n_elements + 1

    @property
    def n_voronoi(self) -> int:
        """Interior points where activations and curvatures live (N - 1)."""
        return self.n_elements - 1

    @property
    def element_rest_length(self) -> float:
        return self.length / self.n_elements

    # ---- derived arrays -----------------------------------------------------------------------
    @property
    def node_radii(self) -> np.ndarray:
        """(N + 1,) radii at the nodes (m): linear taper from base to tip."""
        return np.linspace(self.base_radius, self.tip_radius, self.n_nodes)

    @property
    def element_radii(self) -> np.ndarray:
        """(N,) element radii (m): mean of the element's two nodes."""
        r = self.node_radii
        return 0.5 * (r[1:] + r[:-1])

    def replace(self, **changes: object) -> ArmConfig:
        """A copy with some fields changed (validated); unknown names raise ``TypeError``."""
        known = {f.name for f in fields(self)}
        unknown = sorted(set(changes) - known)
        if unknown:
            raise TypeError(f"ArmConfig has no field(s) {unknown}; fields are {sorted(known)}")
        return replace(self, **changes)


def _require(name: str, value: object, ok: bool, allowed: str) -> None:
    if not ok:
        raise ValueError(f"ArmConfig.{name} = {value!r} is invalid: expected {allowed}")


def _is_finite(value: object) -> bool:
    return (isinstance(value, (int, float)) and not isinstance(value, bool)
            and math.isfinite(value))
