"""octobench.envs: the foraging envs (PettingZoo ParallelEnv, batched core) and their registry.

>>> import octobench
>>> env = octobench.make("octobench/forage-2arm-v0")
>>> sorted(octobench.envs.REGISTRY)[:2]
['octobench/forage-1arm-dynamic-v0', 'octobench/forage-1arm-e2e-v0']
"""

from octobench.envs.core import ForagingBatch
from octobench.envs.e2e import EndToEndBatch
from octobench.envs.parallel import OctopusParallelEnv
from octobench.envs.registry import REGISTRY, EnvSpec, make, make_batch, register, spec

__all__ = [
    "REGISTRY", "EndToEndBatch", "EnvSpec", "ForagingBatch", "OctopusParallelEnv", "make",
    "make_batch", "register", "spec",
]
