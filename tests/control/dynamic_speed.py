"""Measurement helpers (not tests) for two figures of ``octobench speed env`` (issue 16).

``nnes_single_query_us`` times one NN-ES query as the reach primitive asks it (B = 1, the padded
torch call's bits) on one thread. ``batched_dynamic_env_steps_per_s`` runs
``octobench/forage-4arm-dynamic-v0`` as one :class:`~octobench.envs.ForagingBatch` of
``num_envs`` episodes under random actions with auto-reset, numba on ``n_threads`` threads and
torch on one (the NN-ES queries stay on one thread, as in every env). Run
``python tests/control/dynamic_speed.py`` for both figures.

On a machine with more runnable threads than cores, OpenMP's default spin-waiting makes two numba
threads slower than one; ``OMP_WAIT_POLICY=PASSIVE`` in the environment (read when torch loads
libgomp, so set it before the process starts) avoids that.
"""

from __future__ import annotations

import contextlib
import time
from collections.abc import Iterator

import numba
import numpy as np
import torch

import octobench.envs
from octobench.control import default_controller
from octobench.control.primitives import Reacher, row_stable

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


def nnes_single_query_us(blocks: int = 9, calls: int = 2000, seed: int = 0) -> dict:
    """Median over ``blocks`` blocks of ``calls`` single queries (microseconds per query) through
    the reach primitive's query, and the same for the padded torch call it reproduces."""
    with threads(1):
        query = Reacher(default_controller()).query
        rng = np.random.default_rng(seed)
        targets = rng.uniform([0.2, -0.5], [1.0, 0.5], (1, 2))
        alpha0 = rng.uniform(0.0, 0.3, (1, 3, query._shape[1]))
        routes = {"nnes_single_query_us": lambda: query(targets, alpha0),
                  "nnes_single_query_us_torch": lambda: row_stable(
                      query.controller.solve_torch, targets, alpha0)}
        times: dict[str, list[float]] = {key: [] for key in routes}
        for _ in range(blocks):  # interleaved, so both see the same load
            for key, call in routes.items():
                start = time.perf_counter()
                for _ in range(calls):
                    call()
                times[key].append(1e6 * (time.perf_counter() - start) / calls)
    return {key: float(np.median(value)) for key, value in times.items()}


if __name__ == "__main__":
    print(nnes_single_query_us())
    print(batched_dynamic_env_steps_per_s())
