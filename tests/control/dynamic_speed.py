"""A measurement helper (not a test): batched dynamic env steps per second (issue 16, item 4).

``batched_dynamic_env_steps_per_s`` runs ``octobench/forage-4arm-dynamic-v0`` as one
:class:`~octobench.envs.ForagingBatch` of ``num_envs`` episodes under random actions with
auto-reset, numba on ``threads`` threads and torch on one (the NN-ES queries stay on one thread,
as in every env). Run ``python tests/control/dynamic_speed.py`` for the figure.
"""

from __future__ import annotations

import contextlib
import time
from collections.abc import Iterator

import numba
import numpy as np
import torch

import octobench.envs

DYNAMIC_ENV_ID = "octobench/forage-4arm-dynamic-v0"


@contextlib.contextmanager
def threads(numba_threads: int) -> Iterator[None]:
    """numba on ``numba_threads`` threads (at most the machine's), torch on one."""
    saved = torch.get_num_threads(), numba.get_num_threads()
    torch.set_num_threads(1)
    numba.set_num_threads(min(numba_threads, numba.config.NUMBA_NUM_THREADS))
    try:
        yield
    finally:
        torch.set_num_threads(saved[0])
        numba.set_num_threads(saved[1])


def batched_dynamic_env_steps_per_s(num_envs: int = 64, steps: int = 20, n_threads: int = 2,
                                    seed: int = 0, env_id: str = DYNAMIC_ENV_ID) -> dict:
    """Env steps (and agent steps) per second of a dynamic batch under random actions, after one
    warm-up step; finished rows are reset as a trainer would."""
    with threads(n_threads):
        batch = octobench.envs.make_batch(env_id, num_envs)
        batch.reset(seeds=[seed + k for k in range(num_envs)])
        rng = np.random.default_rng(seed)
        batch.step(rng.integers(0, 2, (num_envs, batch.n_arms)))  # warm-up (compilation)
        start = time.perf_counter()
        for _ in range(steps):
            out = batch.step(rng.integers(0, 2, (num_envs, batch.n_arms)))
            done = np.flatnonzero(out.terminated | out.truncated)
            if done.size:
                batch.reset(indices=done)
            batch.observations()
        elapsed = time.perf_counter() - start
    return {"batched_dynamic_env_steps_per_s": num_envs * steps / elapsed,
            "batched_dynamic_agent_steps_per_s": num_envs * batch.n_arms * steps / elapsed,
            "num_envs": num_envs, "steps": steps, "threads": n_threads}


if __name__ == "__main__":
    print(batched_dynamic_env_steps_per_s())
