"""The methods of the NN-ES evaluation run on its problems and timed
(:mod:`octobench.validation.controller`, whose docstring gives the timing protocol): iterative ES
at each iteration cap, L-BFGS-B, and NN-ES single and batched; every timed kernel is warmed up
first.
"""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np
import torch

from octobench.control.es import energy_shaping, energy_shaping_batch, lbfgsb
from octobench.control.nnes import NNESController
from octobench.control.workspace import Workspace
from octobench.sim import ArmBatch, static_map
from octobench.validation.controller_problems import Problems

#: Problems timed with single ES calls (half from each start).
N_SINGLE_TIMING = 20
#: NN-ES single-query timing: blocks x calls per block; batched: batch size and repeats.
NNES_SINGLE_REPEATS = 20
NNES_SINGLE_CALLS = 50
NNES_BATCH = 1_000
NNES_BATCH_REPEATS = 10


def best_block(fn: Callable[[], object], repeats: int) -> tuple[float, list[float]]:
    """(best, all) wall times in s of ``repeats`` calls of ``fn``."""
    walls = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        walls.append(time.perf_counter() - start)
    return min(walls), walls


def warm_up(ev: Problems, controller: NNESController) -> None:
    """Load or compile every kernel that is timed (numba caches, torch kernels)."""
    q = ev.targets_L0[:2] * ev.length
    a0 = ev.alpha0[:2]
    energy_shaping(ev.params, q[0], a0[0], 5)
    energy_shaping_batch(ev.params, q, a0, 5)
    lbfgsb(ev.params, q[0], a0[0], max_iterations=5)
    static_map(ev.params, a0)
    for _ in range(20):
        controller.solve(ev.targets_L0[0], ev.alpha0[0])
    controller.solve(ev.targets_L0, ev.alpha0)
    ArmBatch(ev.arm, n_arms=1).advance(2 * ev.arm.dt)


def run_es(ev: Problems, caps: tuple[int, ...]) -> dict[int, dict]:
    """ES on all problems per cap (batched, timed), and single calls on the timing subset."""
    q = ev.targets_L0 * ev.length
    half = max(1, min(N_SINGLE_TIMING // 2, ev.n))
    subset = np.concatenate([np.arange(half), ev.n + np.arange(half)])
    out = {}
    for cap in caps:
        start = time.perf_counter()
        result = energy_shaping_batch(ev.params, q, ev.alpha0, cap)
        batched_s = (time.perf_counter() - start) / q.shape[0]
        single = []
        for i in subset:
            start = time.perf_counter()
            energy_shaping(ev.params, q[i], ev.alpha0[i], cap)
            single.append(time.perf_counter() - start)
        out[cap] = {"result": result, "batched_s": batched_s, "single_s": np.array(single)}
    return out


def run_lbfgsb(ev: Problems) -> tuple[np.ndarray, np.ndarray]:
    """L-BFGS-B on every problem: activations (2n, 3, P) and per-call wall times (s)."""
    q = ev.targets_L0 * ev.length
    alpha = np.empty_like(ev.alpha0)
    walls = np.empty(q.shape[0])
    for i in range(q.shape[0]):
        start = time.perf_counter()
        alpha[i] = lbfgsb(ev.params, q[i], ev.alpha0[i]).alpha
        walls[i] = time.perf_counter() - start
    return alpha, walls


def time_nnes(ev: Problems, controller: NNESController, seed: int,
               workspace: Workspace) -> dict:
    """NN-ES single-query and batched per-query wall times (s)."""
    q, a0 = ev.targets_L0, ev.alpha0

    def block() -> None:
        for k in range(NNES_SINGLE_CALLS):
            i = k % q.shape[0]
            controller.solve(q[i], a0[i])

    threads = torch.get_num_threads()
    torch.set_num_threads(1)  # one query, one thread: as single ES calls (and no idle spinning)
    try:
        block()
        best, walls = best_block(block, NNES_SINGLE_REPEATS)
    finally:
        torch.set_num_threads(threads)
    batch_q = workspace.sample_uniform(np.random.default_rng(seed + 1), NNES_BATCH)
    batch_a0 = np.zeros((NNES_BATCH, 3, ev.arm.n_voronoi))
    controller.solve(batch_q, batch_a0)
    best_batch, _ = best_block(lambda: controller.solve(batch_q, batch_a0), NNES_BATCH_REPEATS)
    torch.set_num_threads(1)
    try:
        best_batch_one, _ = best_block(lambda: controller.solve(batch_q, batch_a0),
                                        NNES_BATCH_REPEATS)
    finally:
        torch.set_num_threads(threads)
    return {"single_s": best / NNES_SINGLE_CALLS,
            "single_samples_s": np.array(walls) / NNES_SINGLE_CALLS,
            "batched_s": best_batch / NNES_BATCH, "batched_one_thread_s": best_batch_one / NNES_BATCH}
