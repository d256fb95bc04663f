"""``octobench speed env``: throughput of the foraging envs beside two peers timed in the same run
(mpe2's ``simple_spread_v4`` through the same PettingZoo loop, VMAS's ``balance`` batched), so
the ratios survive a loaded machine: the PettingZoo env, the batch and its scaling in B, one
dynamic reach, one NN-ES query, a batched dynamic env and whole dynamic episodes (the targets:
docs/performance.md). One thread (torch and numba) except the batched dynamic env (numba 2).

``octobench speed bench``: the default benchmark (``octobench bench``) on the local executor and
on a private Ray cluster, one after the other in this process, and whether their records agree;
with the model of the full leaderboard sweep's wall time on more cores.
"""

from __future__ import annotations

import heapq
import json
import math
import resource
import tempfile
import time
from pathlib import Path

import numpy as np
import torch

import octobench.envs
from octobench.bench.core.baselines import act_on_dict, baseline, registered
from octobench.bench.core.executors import RayExecutor, one_thread, threads
from octobench.bench.core.results import EpisodeStore
from octobench.bench.core.runner import EPISODE_SEED_BASE, BenchConfig, evaluate, run_bench, units
from octobench.control.primitives import Reacher
from octobench.envs import EnvInfo
from octobench.envs.core import shipped_controller, shipped_workspace
from octobench.sim import ArmConfig

SPEED_ENV_ID = "octobench/forage-4arm-v1"
DYNAMIC_ENV_ID = "octobench/forage-4arm-dynamic-v1"
OBSTACLE_ENV_ID = "octobench/forage-4arm-obstacles-v2"
REFLEX_ENV_ID = "octobench/forage-4arm-obstacles-reflex-v2"


def batched_static(env_id: str, num_envs: int, steps: int, seed: int = 0) -> dict:
    """Random actions on a batch with auto-reset, observations computed every step."""
    batch = octobench.envs.make_batch(env_id, num_envs)
    batch.reset(seeds=[seed + k for k in range(num_envs)])
    rng = np.random.default_rng(seed)
    batch.step(rng.integers(0, 2, (num_envs, batch.n_arms)))  # warm-up
    start = time.perf_counter()
    for _ in range(steps):
        out = batch.step(rng.integers(0, 2, (num_envs, batch.n_arms)))
        done = np.flatnonzero(out.terminated | out.truncated)
        if done.size:
            batch.reset(indices=done)
        batch.observations()
    elapsed = time.perf_counter() - start
    return {"agent_steps_per_s": num_envs * batch.n_arms * steps / elapsed,
            "env_steps_per_s": num_envs * steps / elapsed}


def pettingzoo_static(env_id: str, steps: int, seed: int = 0) -> float:
    """Environment steps per second of the PettingZoo env under random actions."""
    return pettingzoo_loop(octobench.envs.make(env_id), steps, seed)


def pettingzoo_loop(env, steps: int, seed: int = 0) -> float:
    """Steps per second of a PettingZoo parallel env with Discrete actions under uniform random
    actions, resetting when every agent is done: the loop a CleanRL-style trainer runs."""
    env.reset(seed=seed)
    n_actions = {a: int(env.action_space(a).n) for a in env.possible_agents}
    rng = np.random.default_rng(seed)
    start = time.perf_counter()
    for _ in range(steps):
        if not env.agents:
            env.reset()
        env.step({a: int(rng.integers(0, n_actions[a])) for a in env.agents})
    return steps / (time.perf_counter() - start)


def mpe2_spread(steps: int, seed: int = 0) -> float:
    """The peer PettingZoo env: mpe2's ``simple_spread_v4`` with N = 4, through
    :func:`pettingzoo_loop` (env steps per second)."""
    from mpe2 import simple_spread_v4

    return pettingzoo_loop(simple_spread_v4.parallel_env(N=4), steps, seed)


def vmas_balance(num_envs: int, steps: int, seed: int = 0) -> float:
    """The peer batched simulator: VMAS's ``balance`` with 4 agents on the CPU, ``num_envs``
    vectorised episodes under uniform random actions, no resets (agent-steps per second)."""
    import vmas

    env = vmas.make_env("balance", num_envs=num_envs, device="cpu", continuous_actions=True,
                        n_agents=4, seed=seed)
    env.reset()
    generator = torch.Generator().manual_seed(seed)

    def actions() -> list[torch.Tensor]:
        return [torch.rand(num_envs, 2, generator=generator) * 2 - 1 for _ in env.agents]

    env.step(actions())  # warm-up
    start = time.perf_counter()
    for _ in range(steps):
        env.step(actions())
    return num_envs * len(env.agents) * steps / (time.perf_counter() - start)


#: Batch sizes of ``batched_scaling`` (throughput must not fall as B grows).
SCALING_SIZES = (1, 16, 256, 1024, 4096)


def batched_scaling(sizes: tuple[int, ...] = SCALING_SIZES, agent_steps: int = 400_000) -> dict:
    """Agent-steps per second of the 4-arm batch at each B, and the process's peak resident
    memory after the largest.

    Every B runs a whole number of episode lengths (``max_steps``), at least ``agent_steps``
    agent-steps: the early steps of an episode reach more and cost more than the late ones, so a
    B timed over fewer steps than an episode would be timed on a costlier mix of steps."""
    length = octobench.envs.spec(SPEED_ENV_ID).config().max_steps
    rates = {str(b): batched_static(SPEED_ENV_ID, b, length * math.ceil(agent_steps / (4 * b * length)))
             ["agent_steps_per_s"] for b in sizes}
    return {"agent_steps_per_s": rates,
            "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}


def batched_dynamic(num_envs: int = 64, steps: int | None = None, n_threads: int = 2,
                    seed: int = 0, env_id: str = DYNAMIC_ENV_ID) -> float:
    """Env steps per second of a dynamic 4-arm batch (:func:`batched_static`'s loop), numba on
    ``n_threads`` threads (the arms of a motor step advance in one call across the batch), torch
    on one. ``steps`` None: one episode length (``max_steps``), the mix of steps a trainer sees;
    the first steps of an episode, with the most food in reach, cost about 1.7 times the
    average (``speed_env`` reports the first 20 apart)."""
    steps = steps or octobench.envs.spec(env_id).config().max_steps
    with threads(n_threads):
        return batched_static(env_id, num_envs, steps, seed)["env_steps_per_s"]


def torch_query(controller, targets: np.ndarray, alpha0: np.ndarray) -> np.ndarray:
    """The NN-ES query through torch's matmul (float32, unpadded): the route the fixed-order
    kernel replaced, timed beside it."""
    with torch.no_grad():
        return controller.solve_torch(torch.from_numpy(np.asarray(targets, np.float32)),
                                      torch.from_numpy(np.asarray(alpha0, np.float32))
                                      ).numpy().astype(np.float64)


def nnes_single_query(blocks: int = 9, calls: int = 2000, seed: int = 0) -> dict:
    """Microseconds per single NN-ES query (median over ``blocks`` blocks of ``calls``): the
    reach primitive's kernel (``control/inference.py``) and, interleaved so both see the same
    load, torch's matmul route (:func:`torch_query`)."""
    query = Reacher(shipped_controller(ArmConfig())).query
    rng = np.random.default_rng(seed)
    targets = rng.uniform([0.2, -0.5], [1.0, 0.5], (1, 2))
    alpha0 = rng.uniform(0.0, 0.3, (1, 3, query.controller.basis.n_points))
    routes = {"nnes_single_query_us": lambda: query(targets, alpha0),
              "nnes_single_query_us_torch": lambda: torch_query(query.controller, targets, alpha0)}
    times: dict[str, list[float]] = {key: [] for key in routes}
    for _ in range(blocks):
        for key, route in routes.items():
            start = time.perf_counter()
            for _ in range(calls):
                route()
            times[key].append(1e6 * (time.perf_counter() - start) / calls)
    return {key: float(np.median(value)) for key, value in times.items()}


#: Rows per call at which :func:`nnes_rows` times the kernel and torch.
NNES_ROWS = (1, 8, 64, 1024, 4096)


def nnes_rows(sizes: tuple[int, ...] = NNES_ROWS, rows_per_size: int = 40_000, blocks: int = 5,
              seed: int = 0) -> dict:
    """NN-ES rows per second at each call size: the kernel and torch's matmul route
    (:func:`torch_query`) interleaved, median over ``blocks``, on the threads the caller set;
    ``kernel_over_torch`` is their ratio."""
    query = Reacher(shipped_controller(ArmConfig())).query
    rng = np.random.default_rng(seed)
    kernel, reference = {}, {}
    for n in sizes:
        targets = rng.uniform([0.2, -0.5], [1.0, 0.5], (n, 2))
        alpha0 = rng.uniform(0.0, 0.3, (n, 3, query.controller.basis.n_points))
        calls = max(1, rows_per_size // n)
        routes = {"kernel": lambda q=targets, a=alpha0: query(q, a),
                  "torch": lambda q=targets, a=alpha0: torch_query(query.controller, q, a)}
        times: dict[str, list[float]] = {key: [] for key in routes}
        for route in routes.values():
            route()  # warm-up
        for _ in range(blocks):
            for key, route in routes.items():
                start = time.perf_counter()
                for _ in range(calls):
                    route()
                times[key].append((time.perf_counter() - start) / (calls * n))
        kernel[str(n)] = 1.0 / float(np.median(times["kernel"]))
        reference[str(n)] = 1.0 / float(np.median(times["torch"]))
    return {"rows_per_s": kernel, "torch_rows_per_s": reference,
            "kernel_over_torch": {n: kernel[n] / reference[n] for n in kernel}}


def dynamic_reaches(n_targets: int, seed: int = 0) -> dict:
    """One reach from a straight arm at rest to each of ``n_targets`` targets uniform in W,
    run in the simulator one at a time (docs/protocol.md 5.6)."""
    arm = ArmConfig()
    reacher = Reacher(shipped_controller(arm), arm)
    targets = shipped_workspace(arm).sample_uniform(np.random.default_rng(seed), n_targets)
    config = octobench.envs.spec(DYNAMIC_ENV_ID).config()
    reacher.dynamic(targets[:1, None], np.ones((1, 1), bool), config.capture_radius,
                    config.dynamic_budget_s, config.settle_speed)  # warm-up
    wall, sim, captured = [], [], []
    for q in targets:
        start = time.perf_counter()
        out = reacher.dynamic(q[None, None], np.ones((1, 1), bool), config.capture_radius,
                              config.dynamic_budget_s, config.settle_speed)
        wall.append(time.perf_counter() - start)
        sim.append(float(out.sim_time[0]))
        captured.append(bool(out.captured[0, 0]))
    return {"dynamic_reach_ms": 1e3 * float(np.median(wall)),
            "dynamic_reach_ms_max": 1e3 * float(np.max(wall)),
            "dynamic_reach_sim_s": float(np.median(sim)),
            "dynamic_reach_capture_rate": float(np.mean(captured))}


def dynamic_episode(seed: int = 0, env_id: str = DYNAMIC_ENV_ID, name: str = "dynamic") -> dict:
    """A whole 4-arm dynamic episode of ``env_id`` with the greedy baseline."""
    env = octobench.envs.make(env_id)
    policy = baseline("greedy").build(EnvInfo.of(env_id), None, 0)
    obs, _ = env.reset(seed=seed)
    start, steps, food = time.perf_counter(), 0, 0
    while env.agents:
        agents = env.agents
        obs, _, _, _, infos = env.step(act_on_dict(policy, obs, agents))
        steps += 1
        food += sum(infos[a]["collected"] for a in agents)
    return {f"{name}_episode_s": time.perf_counter() - start, f"{name}_episode_steps": steps,
            f"{name}_episode_food": food}


def speed_env(num_envs: int = 256, steps: int = 200, quick: bool = False) -> dict:
    """The figures of ``octobench speed env``."""
    if quick:
        num_envs, steps = 16, 10
    pz_steps = 20 if quick else 4000
    with one_thread():
        batched = batched_static(SPEED_ENV_ID, num_envs, steps)
        batched_1arm = batched_static("octobench/forage-1arm-v1", num_envs, steps)
        pz = pettingzoo_static(SPEED_ENV_ID, pz_steps)
        mpe2 = mpe2_spread(pz_steps)
        vmas = {b: vmas_balance(b, 10 if quick else 50) for b in (256, 4096)}
        scaling = batched_scaling((1, 16) if quick else SCALING_SIZES,
                                  10_000 if quick else 400_000)
        reaches = dynamic_reaches(3 if quick else 20)
        nnes = nnes_single_query(3 if quick else 9, 200 if quick else 2000)
        rows = nnes_rows(NNES_ROWS[:3] if quick else NNES_ROWS, 2_000 if quick else 40_000,
                         2 if quick else 5)
        episode = {} if quick else {
            **dynamic_episode(),
            **dynamic_episode(env_id=REFLEX_ENV_ID, name="obstacle_reflex"),
            **dynamic_episode(env_id=OBSTACLE_ENV_ID, name="obstacle")}
    n_arms = 4
    return {
        "env_id": SPEED_ENV_ID,
        "batch_size": num_envs,
        "batched_static_agent_steps_per_s": batched["agent_steps_per_s"],
        "batched_static_env_steps_per_s": batched["env_steps_per_s"],
        "batched_static_agent_steps_per_s_1arm": batched_1arm["agent_steps_per_s"],
        "pettingzoo_static_steps_per_s": pz,
        "pettingzoo_static_agent_steps_per_s": pz * n_arms,
        "batched_over_pettingzoo": batched["env_steps_per_s"] / pz,
        "mpe2_simple_spread_steps_per_s": mpe2,
        "pettingzoo_vs_mpe2": pz / mpe2,
        "vmas_balance_agent_steps_per_s_b256": vmas[256],
        "vmas_balance_agent_steps_per_s_b4096": vmas[4096],
        "batched_vs_vmas_b256": (scaling["agent_steps_per_s"]["256"] / vmas[256]
                                 if "256" in scaling["agent_steps_per_s"] else None),
        "batched_scaling": scaling,
        "batched_4096_over_256": (scaling["agent_steps_per_s"]["4096"] /
                                  scaling["agent_steps_per_s"]["256"]
                                  if "4096" in scaling["agent_steps_per_s"] else None),
        **reaches,
        **nnes,
        "nnes_rows": rows,
        "batched_dynamic_env_steps_per_s": batched_dynamic(8 if quick else 64, 2 if quick else None),
        "batched_dynamic_env_steps_per_s_first_20": None if quick else batched_dynamic(64, 20),
        "batched_dynamic_threads": "torch 1, numba 2",
        **episode,
        "threads": "torch 1, numba 1",
    }


def speed_bench(episodes: int = 100, num_cpus: int = 2, cores: tuple[int, ...] = (1, 8, 64)) -> dict:
    """The default benchmark (every registered baseline and shipped checkpoint on the static ids,
    ``episodes`` each) on the local executor, then on a private Ray cluster of ``num_cpus`` CPUs.

    Both sides are timed warm: this process and every Ray worker first run :func:`warm_up` (the
    imports, the registry, the shipped artifacts, numba's cached kernels), whose cost is reported
    apart: ``local_warm_up_s``, and ``ray_start_s`` (starting the cluster and warming its workers,
    in parallel). ``speedup`` = ``local_s`` / ``ray_s``; ``speedup_cold`` counts the warm-ups too,
    as one command run from a cold start pays them. ``identical``: every record equal apart from
    wall time. ``sweep_model_s``: the expected wall time of the full leaderboard sweep (train every
    shipped checkpoint again, then evaluate every unit) on each of ``cores``: :func:`sweep_model`."""
    config = BenchConfig(episodes=episodes)
    with tempfile.TemporaryDirectory() as tmp:
        local_warm_up_s = warm_up()
        start = time.perf_counter()
        local, manifest, _ = run_bench(config, Path(tmp) / "local", progress=False)
        local_s = time.perf_counter() - start
        start = time.perf_counter()
        executor = RayExecutor(num_cpus=num_cpus)
        for _, outcome in executor.map(warm_up, range(num_cpus), lambda _: ()):
            if not outcome.ok:
                raise RuntimeError(f"warming a Ray worker failed: {outcome.error}")
        ray_start_s = time.perf_counter() - start
        try:
            start = time.perf_counter()
            remote, _, _ = run_bench(config, Path(tmp) / "ray", progress=False, executor=executor)
            ray_s = time.perf_counter() - start
        finally:
            executor.close()
        identical = _without_wall_time(local) == _without_wall_time(remote)
    unit_s = _unit_seconds(local)
    overhead_s = max(0.0, ray_s * num_cpus - sum(unit_s)) / len(unit_s)
    return {"units": len(manifest["units"]), "episodes": episodes, "local_s": local_s,
            "ray_s": ray_s, "ray_cpus": num_cpus, "speedup": local_s / ray_s,
            "identical": identical, "local_warm_up_s": local_warm_up_s, "ray_start_s": ray_start_s,
            "speedup_cold": (local_warm_up_s + local_s) / (ray_start_s + ray_s),
            "ray_overhead_per_unit_s": overhead_s,
            "sweep_model_s": {str(n): sweep_model(_training_seconds(), unit_s, n, overhead_s)
                              for n in cores}}


def warm_up() -> float:
    """Seconds to evaluate one episode of every unit of the default benchmark: what a fresh
    process loads before its first unit runs at full speed (run in each Ray worker too)."""
    start = time.perf_counter()
    for unit in units(BenchConfig(episodes=1))[0]:
        evaluate(unit, [EPISODE_SEED_BASE], 1)
    return time.perf_counter() - start


def sweep_model(train_s: list[float], unit_s: list[float], cores: int, overhead_s: float) -> float:
    """Wall time of trainings ``train_s``, then evaluation units ``unit_s``, each a task that
    also pays ``overhead_s``, on ``cores`` workers: each phase scheduled longest task first on
    the worker free first (as Ray starts the longest units first, ``runner.unit_cost``)."""
    return sum(_makespan([t + overhead_s for t in tasks], cores) for tasks in (train_s, unit_s))


def _makespan(tasks: list[float], cores: int) -> float:
    free = [0.0] * cores
    for task in sorted(tasks, reverse=True):
        heapq.heappush(free, heapq.heappop(free) + task)
    return max(free) if tasks else 0.0


def _training_seconds() -> list[float]:
    """The measured wall time of every shipped checkpoint's training (its ``seed_<s>.json``)."""
    return [json.loads(path.read_text())["wall_s"]
            for spec in registered().values() if spec.trains
            for path in sorted((Path(spec.checkpoints) / spec.name).glob("*/seed_*.json"))]


def _unit_seconds(store: EpisodeStore) -> list[float]:
    """Each unit's evaluation time in a run (its records' wall times add up to it)."""
    totals: dict[tuple, float] = {}
    for record in store.records():
        key = (record["env_id"], record["policy"], record["train_seed"])
        totals[key] = totals.get(key, 0.0) + record["wall_time_s"]
    return list(totals.values())


def _without_wall_time(store: EpisodeStore) -> str:
    """A run's records as JSON, wall time dropped (NaN equals NaN there)."""
    return json.dumps([{k: v for k, v in r.items() if k != "wall_time_s"} for r in store.records()])
