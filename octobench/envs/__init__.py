"""octobench.envs: the foraging envs (PettingZoo ParallelEnv, batched core) and their registry.

Only the registry loads with the package (no torch, no numba); the env classes load on first
use, so ``import octobench`` stays cheap and still registers every id.

>>> import octobench
>>> env = octobench.make("octobench/forage-2arm-v1")
>>> sorted(octobench.envs.REGISTRY)[:2]
['octobench/forage-1arm-dynamic-v0', 'octobench/forage-1arm-dynamic-v1']
"""

from octobench.envs.registry import (
    OBSTACLES_STATIC_V1,
    OBSTACLES_STATIC_V2,
    REGISTRY,
    EnvSpec,
    LegacyIdWarning,
    benchmarked_ids,
    figure_labels,
    make,
    make_batch,
    register,
    spec,
)

#: Public names loaded on first access: attribute -> module that defines it.
_LAZY = {"ForagingBatch": "octobench.envs.core", "EndToEndBatch": "octobench.envs.e2e",
         "OctopusParallelEnv": "octobench.envs.parallel", "EnvInfo": "octobench.envs.info",
         "RslRlVecEnv": "octobench.envs.vec_env"}

__all__ = [
    "OBSTACLES_STATIC_V1", "OBSTACLES_STATIC_V2", "REGISTRY", "EndToEndBatch", "EnvInfo", "EnvSpec",
    "ForagingBatch", "LegacyIdWarning", "OctopusParallelEnv", "RslRlVecEnv", "benchmarked_ids",
    "figure_labels", "make", "make_batch", "register", "spec",
]


def __getattr__(name: str):
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'octobench.envs' has no attribute {name!r}")
