"""octobench: a multi-agent RL benchmark on the hierarchical foraging CyberOctopus.

``import octobench`` registers every env id in octobench's registry and in PettingZoo's
(``pettingzoo.make("parallel", "octobench/forage-2arm-v0")`` works after it) and imports no torch
or numba: ``octobench.make(id, **overrides)`` builds a registered PettingZoo env and
``octobench.make_batch(id, num_envs)`` its batched core, both loading the simulator on first use.
``octobench.evaluate(policy, id)`` scores a policy the way the benchmark does.
``octobench.make_torchrl(id, num_envs, device=...)`` is the batched core as a torchrl env
(:mod:`octobench.integrations.torchrl`; it loads torchrl on first use).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from octobench.envs.registry import REGISTRY, make, make_batch

if TYPE_CHECKING:
    import pandas as pd

__version__ = "0.1.0"

__all__ = ["REGISTRY", "evaluate", "make", "make_batch", "make_torchrl"]

#: Public names of an integration, loaded on first access: attribute -> module that defines it.
#: Resolved through ``importlib`` so that the top-level package, which the CLI imports, has no
#: import of an integration (pyproject.toml: the benchmark, the studies and the CLI never import
#: one).
_LAZY = {"make_torchrl": "octobench.integrations.torchrl"}


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'octobench' has no attribute {name!r}")


def evaluate(policy: Any, env_id: str, episodes: int = 100, *, name: str | None = None,
             checkpoint: str | None = None, seed: int = 0, batch_size: int = 100) -> pd.DataFrame:
    """The benchmark's long-format records (columns env_id, policy, train_seed, episode_seed,
    metric, value) of ``policy`` on ``env_id``, episode seeds 0..episodes-1, in batches of 100:
    what ``octobench bench`` and ``octobench eval`` record for it.

    ``policy`` is an object with ``act`` (batched ``(B, I, obs) -> (B, I)``, or per agent
    ``{agent: obs} -> {agent: action}``; README "Put your algorithm on the board"), a registered
    baseline's name, or an import path ``module:factory``. ``name``: the policy column for an
    object (default its class name); ``checkpoint`` and ``seed``: for names and import paths, as
    ``octobench eval`` takes them. Loads the simulator (and torch) on first use.
    """
    from octobench.bench.core.metrics import long_format
    from octobench.bench.core.runner import evaluate_policy

    return long_format(evaluate_policy(policy, env_id, episodes, name=name, checkpoint=checkpoint,
                                       seed=seed, batch_size=batch_size))
