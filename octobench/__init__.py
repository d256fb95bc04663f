"""octobench: a multi-agent RL benchmark on the hierarchical foraging CyberOctopus.

``octobench.make(id, **overrides)`` builds a registered PettingZoo env and
``octobench.make_batch(id, num_envs)`` its batched core; both load lazily, so importing
``octobench.sim`` alone stays free of torch and PettingZoo.
"""

__version__ = "0.1.0"

_LAZY = {"make", "make_batch", "envs", "REGISTRY"}


def __getattr__(name: str):
    if name in _LAZY:
        import octobench.envs as envs

        return envs if name == "envs" else getattr(envs, name)
    raise AttributeError(f"module 'octobench' has no attribute {name!r}")
