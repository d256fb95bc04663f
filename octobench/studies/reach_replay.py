"""``octobench reflex replay``: the paper's reflex experiment, open loop (docs/model.md 6).

The *reach all* batches of the shipped 4-arm PPO (:data:`POLICY`, training seed 0, on
:data:`RECORD_ENV`, obstacle-free, episode seeds 0..N-1) are recorded as the batch passes them to
the reacher (``ForagingTask.reach_candidates``: targets in each arm's frame), then replayed by
:func:`octobench.validation.reflex_replay.replay`: one cylinder per reach, dynamic physics of
:data:`PHYSICS_ENV`, without the obstacle, with it, and with it and the reflex. This module is a
study because it needs the baseline registry (validation may not import bench).

Every fraction comes with a 95% percentile bootstrap interval over its targets
(:func:`octobench.bench.report.stats.stratified_bootstrap_ci` of the mean of 0/1 indicators,
seed 0).
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np

import octobench.envs
from octobench.bench.core.baselines import baseline
from octobench.bench.report.stats import mean, stratified_bootstrap_ci
from octobench.envs import EnvInfo
from octobench.files import atomic_write_text
from octobench.tasks import REACH
from octobench.validation import reflex_replay as rr

#: The policy whose episodes are replayed (its shipped checkpoint of training seed 0).
POLICY = "ppo-decentral"
#: The env its episodes are recorded on (obstacle-free, the id it was trained on).
RECORD_ENV = "octobench/forage-4arm-v1"
#: The id whose dynamic-physics settings (capture radius, budget, settle speed, reflex) the
#: replay uses by default: the v2 reflex, the contact-side muscle at its maximum (docs/model.md 6).
PHYSICS_ENV = "octobench/forage-4arm-obstacles-reflex-v2"
DEFAULT_OUT = Path("results/reflex-replay")


def record_reaches(episodes: int, policy: str = POLICY, env_id: str = RECORD_ENV,
                   train_seed: int = 0) -> rr.Reaches:
    """Every *reach all* with a target in W of ``policy`` in episodes of seeds 0..episodes-1."""
    spec = baseline(policy)
    info = EnvInfo.of(env_id)
    checkpoint = spec.checkpoint_path(spec.checkpoint_env(env_id), train_seed)
    agent = spec.build(info, checkpoint if spec.trains else None, train_seed)
    batch = octobench.envs.make_batch(env_id, episodes)
    batch.reset(seeds=list(range(episodes)))
    done = np.zeros(episodes, dtype=bool)
    found: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []
    while not done.all():
        actions = np.asarray(agent.act(batch.observations())).astype(np.int64)
        actions[done] = 0
        candidates = batch.task.reach_candidates((actions == REACH) & ~done[:, None])
        keep = candidates.valid.any(axis=1)
        if keep.any():
            found.append((candidates.targets[keep], candidates.valid[keep], candidates.env[keep]))
        out = batch.step(actions)
        done |= out.terminated | out.truncated
    m = max((valid.shape[1] for _, valid, _ in found), default=1)
    targets = np.concatenate([np.pad(t, ((0, 0), (0, m - t.shape[1]), (0, 0))) for t, _, _ in found])
    valid = np.concatenate([np.pad(v, ((0, 0), (0, m - v.shape[1]))) for _, v, _ in found])
    episode = np.concatenate([e for _, _, e in found]).astype(np.int64)
    return rr.Reaches(targets, valid, episode)


def physics(env_id: str = PHYSICS_ENV) -> rr.Physics:
    cfg = octobench.envs.spec(env_id).config()
    return rr.Physics(cfg.capture_radius, cfg.dynamic_budget_s, cfg.settle_speed,
                      cfg.reflex_increase, cfg.reflex_muscle_time)


def _ci(indicators: np.ndarray) -> dict[str, float | int]:
    """Mean of 0/1 indicators with its 95% bootstrap interval (NaN for none)."""
    x = np.asarray(indicators, dtype=np.float64).reshape(-1)
    if x.size == 0:
        return {"value": float("nan"), "low": float("nan"), "high": float("nan"), "n": 0}
    ci = stratified_bootstrap_ci(x, statistic=mean, n_boot=2000, seed=0)
    return {"value": round(ci.estimate, 4), "low": round(ci.low, 4), "high": round(ci.high, 4),
            "n": int(x.size)}


def reflex_replay(episodes: int = 20, radius_range: tuple[float, float] = rr.RADIUS_RANGE,
                  seed: int = 0, out: Path | None = DEFAULT_OUT, policy: str = POLICY,
                  max_reaches: int | None = None, physics_env: str = PHYSICS_ENV,
                  clear_rest: bool = True) -> dict[str, object]:
    """Record, replay and summarise; write the figures and ``summary.json`` (the returned
    summary) into ``out`` (None: none).
    ``max_reaches`` keeps the first reaches only (tests); ``physics_env`` is the id whose
    dynamic-physics and reflex settings are used; ``clear_rest`` False keeps the cylinders
    drawn across the resting arm (the authors' draw as is)."""
    start = time.perf_counter()
    reaches = record_reaches(episodes, policy)
    if max_reaches is not None:
        reaches = rr.Reaches(*(a[:max_reaches] for a in reaches))
    recorded = time.perf_counter() - start
    batch = octobench.envs.make_batch(physics_env, 1)
    reacher, settings = batch.reacher, physics(physics_env)
    result = rr.replay(reacher, reaches, settings, seed, radius_range, clear_rest=clear_rest)
    recorded_reaches = len(reaches.valid)
    reaches = rr.Reaches(*(a[result.kept] for a in reaches))
    valid, cap = reaches.valid, result.captured
    lost, stuck = result.lost, result.stuck
    path_only = stuck & ~result.final_blocked
    final = stuck & result.final_blocked
    summary: dict[str, object] = {
        "policy": f"{policy} (training seed 0, {RECORD_ENV}, episode seeds 0-{episodes - 1})",
        "physics": physics_env,
        "reflex_increase": settings.reflex_increase,
        "reflex_muscle_time_s": settings.reflex_time,
        "episodes": episodes,
        "radius_range": [float(radius_range[0]), float(radius_range[1])],
        "obstacle_seed": seed,
        "clear_of_resting_arm": clear_rest,
        "reaches": int(len(valid)),
        "reaches_left_out_too_low": recorded_reaches - int(len(valid)),
        "targets": int(valid.sum()),
        "capture_no_obstacle": _ci(cap[0][valid]),
        "capture_no_reflex": _ci(cap[1][valid]),
        "capture_reflex": _ci(cap[2][valid]),
        "lost_targets": int(lost.sum()),
        "recovered_fraction": _ci(cap[2][lost]),
        "stuck_targets": int(stuck.sum()),
        "stuck_path_only": int(path_only.sum()),
        "stuck_final_shape": int(final.sum()),
        "stuck_path_only_overcome": _ci(cap[2][path_only]),
        "stuck_final_shape_overcome": _ci(cap[2][final]),
        "obstacle_on_rest_arm": int(result.on_rest.sum()),
        "touched_no_reflex": int(result.touched[0].sum()),
        "touched_reflex": int(result.touched[1].sum()),
        "diverged": {c: int(d.sum()) for c, d in zip(rr.CONDITIONS, result.diverged, strict=True)},
        "record_wall_s": round(recorded, 1),
        "wall_s": 0.0,
    }
    if out is not None:
        summary["figures"] = _figures(Path(out), reacher, reaches, result, settings)
    summary["wall_s"] = round(time.perf_counter() - start, 1)
    if out is not None:  # the figures' numbers beside them
        atomic_write_text(Path(out) / "summary.json", json.dumps(summary, indent=1) + "\n")
    return summary


def _figures(out: Path, reacher, reaches: rr.Reaches, result: rr.Replay,
             settings: rr.Physics) -> list[str]:
    out.mkdir(parents=True, exist_ok=True)
    episodes = np.unique(reaches.episode)
    per_episode = np.full((3, len(episodes)), np.nan)
    for k, e in enumerate(episodes):
        rows = reaches.episode == e
        v = reaches.valid[rows]
        per_episode[:, k] = result.captured[:, rows][:, v].mean(axis=1)
    written = []
    path = out / "capture.png"
    rr.capture_box_figure(per_episode).savefig(path)
    written.append(str(path))
    step, _ = rr.greedy_sequence(reacher, reaches.targets, reaches.valid)
    pick = rr.demo_reach(result, reaches, step)
    if pick is not None:
        r, i = pick
        figure = rr.demo_strip(reacher, reaches.targets[r, i], result.activations[r, i],
                               result.sections[r, 0], settings)
        path = out / "reflex-demo-strip.png"
        figure.savefig(path)
        written.append(str(path))
    return written
