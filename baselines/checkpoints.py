"""Where octobench's trained baselines ship their checkpoints: ``CHECKPOINTS``, the root every
trained :class:`~octobench.bench.baselines.BaselineSpec` of :mod:`baselines.registry` names.

Below it, bench's layout (``BaselineSpec.checkpoint_path``):
``<policy>/<env name>/seed_<s>.pt`` (env name = the id without ``octobench/``), beside
``seed_<s>.json`` (the training statistics and the exact command that rebuilds it) and
``seed_<s>.curves.csv`` (the learning curves read from the TensorBoard log).
"""

from __future__ import annotations

import importlib.resources
from pathlib import Path

CHECKPOINTS = Path(str(importlib.resources.files("baselines") / "checkpoints"))
