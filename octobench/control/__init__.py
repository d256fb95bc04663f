"""octobench.control: the arm-level controller (docs/model.md 2-3).

The differentiable static map in torch, the energy-shaping cost, the workspace and attention
space, iterative energy shaping (ES) and L-BFGS-B, the activation basis and the pretrained
neural-network energy-shaping controller (NN-ES). torch is imported here and above, never in sim.

>>> import numpy as np
>>> from octobench.control import default_controller
>>> nnes = default_controller()
>>> alpha = nnes.solve(np.array([0.6, 0.4]), np.zeros((3, 99)))   # target in L0, from straight
"""

from octobench.control.artifacts import default_controller
from octobench.control.basis import ActivationBasis
from octobench.control.es import energy_shaping, energy_shaping_batch, lbfgsb
from octobench.control.nnes import NNESController, NNESTrainConfig, train_nnes
from octobench.control.statics_torch import TorchStaticMap
from octobench.control.workspace import Workspace, default_workspace

__all__ = [
    "ActivationBasis", "NNESController", "NNESTrainConfig", "TorchStaticMap", "Workspace",
    "default_controller", "default_workspace", "energy_shaping", "energy_shaping_batch",
    "lbfgsb", "train_nnes",
]
