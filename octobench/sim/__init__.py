"""octobench.sim: a batched planar Cosserat-rod simulator of tapered muscular octopus arms.

The bottom layer of octobench (numpy + numba only; imports nothing else of octobench):
:class:`ArmConfig` (docs/model.md 1.1-1.2), :class:`ArmBatch` (dynamics, docs/model.md 1.3) and
:func:`static_map` (equilibrium, docs/model.md 1.4).
"""

from octobench.sim.batch import ArmBatch
from octobench.sim.bundles import RodState
from octobench.sim.config import AUTHORS_DAMPING, ArmConfig
from octobench.sim.constants import DEFAULT_DT, REFERENCE_DT, STABILITY_LIMIT_DT
from octobench.sim.contact import CIRCLE, NO_SECTION, RECTANGLE
from octobench.sim.errors import SimulationDivergedError
from octobench.sim.muscles import LM1, LM2, TM
from octobench.sim.rod import RodParameters, rod_parameters
from octobench.sim.statics import StaticShape, static_map

__all__ = [
    "AUTHORS_DAMPING", "CIRCLE", "DEFAULT_DT", "LM1", "LM2", "NO_SECTION", "RECTANGLE",
    "REFERENCE_DT", "STABILITY_LIMIT_DT", "TM",
    "ArmBatch", "ArmConfig", "RodParameters", "RodState", "SimulationDivergedError",
    "StaticShape", "rod_parameters", "static_map",
]
