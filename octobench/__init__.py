"""octobench: a multi-agent RL benchmark on the hierarchical foraging CyberOctopus.

``import octobench`` registers every env id in octobench's registry and in PettingZoo's
(``pettingzoo.make("parallel", "octobench/forage-2arm-v0")`` works after it) and imports no torch
or numba: ``octobench.make(id, **overrides)`` builds a registered PettingZoo env and
``octobench.make_batch(id, num_envs)`` its batched core, both loading the simulator on first use.
"""

from octobench.envs.registry import REGISTRY, make, make_batch

__version__ = "0.1.0"

__all__ = ["REGISTRY", "make", "make_batch"]
