"""``octobench render``: one episode of a registered env as an animated GIF (or MP4 with ffmpeg).

The env renders itself (``render_mode="rgb_array"``, :class:`~octobench.envs.render.Renderer`):
one frame after ``reset`` and one after every step, so a file holds ``steps + 1`` frames. The
policy is one of the registered baselines (:mod:`octobench.bench.core.baselines`): ``random`` (its
generator seeded with ``seed``; for the end-to-end id, ``action_space.sample()`` of each arm,
seeded by ``reset``) or ``greedy`` (hierarchical ids only). The file is
written atomically: to a temporary file in the same directory, then renamed.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
from gymnasium import spaces
from tqdm import tqdm

import octobench.envs
from octobench.animation import SUFFIXES, write_frames

POLICIES = ("random", "greedy")
FFMPEG_HINT = ("writing .mp4 needs ffmpeg, which matplotlib cannot find on this machine: install "
               "ffmpeg (e.g. apt-get install ffmpeg, conda install ffmpeg) or write a .gif instead")

Policy = Callable[[dict[str, np.ndarray], list[str]], dict[str, object]]


def render_episode(env_id: str, policy: str, seed: int, out: Path, max_steps: int | None = None,
                   fps: int = 4, progress: bool = True) -> dict:
    """Run one episode of ``env_id`` with ``policy`` from ``reset(seed=seed)`` and write its
    frames to ``out`` (``.gif``, or ``.mp4`` when ffmpeg is available).

    Args:
        env_id: a registered id (``octobench envs`` lists them).
        policy: ``"random"`` or ``"greedy"``.
        seed: the reset seed (food layout) and the random policy's seed.
        out: the file to write; its suffix picks the format.
        max_steps: stop after this many steps (default: the episode's end).
        fps: frames per second of the animation.
        progress: show a tqdm bar over the steps.

    Returns:
        A summary: ``frames``, ``steps``, ``food_collected``, ``food_total``, ``return`` (team),
        ``terminated``, ``ms_first_frame`` (building the figure included), ``ms_per_frame`` (mean
        rendering time of the later frames) and ``path``.

    Raises:
        ValueError: an unknown policy or suffix, greedy on an end-to-end id, ``.mp4`` without
            ffmpeg, or an invalid ``seed``/``max_steps``/``fps``.
        KeyError: ``env_id`` is not registered.
    """
    out = Path(out)
    _check_arguments(policy, out, seed, max_steps, fps)
    env = octobench.envs.make(env_id, render_mode="rgb_array")
    try:
        act = _policy(env_id, env, policy, seed)
        observations, _ = env.reset(seed=seed)
        limit = env.max_cycles if max_steps is None else min(max_steps, env.max_cycles)
        start = time.perf_counter()
        frames = [env.render()]  # builds the figure
        first_s, render_s = time.perf_counter() - start, 0.0
        steps, food, team_return, terminated = 0, 0, 0.0, False
        with tqdm(total=limit, desc=f"render {env_id}", unit="step", disable=None if progress else True,
                  leave=False) as bar:
            while env.agents and steps < limit:
                observations, rewards, terms, _, infos = env.step(act(observations, env.agents))
                steps += 1
                team_return += sum(rewards.values())
                food += sum(info["collected"] for info in infos.values())
                terminated = any(terms.values())
                start = time.perf_counter()
                frames.append(env.render())
                render_s += time.perf_counter() - start
                bar.update(1)
                bar.set_postfix(food=food)
        total = int(env.config.n_food)
    finally:
        env.close()
    write_frames(out, frames, fps)
    return {"env_id": env_id, "policy": policy, "seed": seed, "frames": len(frames), "steps": steps,
            "food_collected": int(food), "food_total": total, "return": float(team_return),
            "terminated": bool(terminated), "ms_first_frame": 1e3 * first_s,
            "ms_per_frame": 1e3 * render_s / steps if steps else float("nan"), "path": str(out)}


def _check_arguments(policy: str, out: Path, seed: int, max_steps: int | None, fps: int) -> None:
    """Fail before the episode runs."""
    if policy not in POLICIES:
        raise ValueError(f"policy = {policy!r} is unknown: expected one of {POLICIES}")
    if out.suffix.lower() not in SUFFIXES:
        raise ValueError(f"output file {str(out)!r} has suffix {out.suffix!r}: expected one of "
                         f"{SUFFIXES}")
    if out.suffix.lower() == ".mp4" and not _ffmpeg_available():
        raise ValueError(FFMPEG_HINT)
    if not (isinstance(seed, (int, np.integer)) and not isinstance(seed, bool) and seed >= 0):
        raise ValueError(f"seed = {seed!r} is invalid: expected an integer >= 0")
    if max_steps is not None and not (isinstance(max_steps, int) and max_steps >= 0):
        raise ValueError(f"max_steps = {max_steps!r} is invalid: expected None or an integer >= 0")
    if not (isinstance(fps, (int, float)) and 0 < fps <= 100):
        raise ValueError(f"fps = {fps!r} is invalid: expected a number in (0, 100]")


def _ffmpeg_available() -> bool:
    from matplotlib.animation import FFMpegWriter

    return bool(FFMpegWriter.isAvailable())


def _policy(env_id: str, env: octobench.envs.OctopusParallelEnv, name: str, seed: int) -> Policy:
    """``(observations, agents) -> actions`` of the named baseline for ``env``."""
    from octobench.bench.core.baselines import act_on_dict, baseline
    from octobench.envs import EnvInfo

    agent = env.possible_agents[0]
    discrete = isinstance(env.action_space(agent), spaces.Discrete)
    if not discrete:
        if name == "greedy":
            shape = env.action_space(agent).shape
            raise ValueError(f"policy 'greedy' is not defined for {env_id!r}: its actions are "
                             f"Box{shape} muscle-activation coefficients (end-to-end control), "
                             f"not reach all / crawl; use policy 'random'")
        return lambda obs, agents: {a: env.action_space(a).sample() for a in agents}
    policy = baseline(name).build(EnvInfo.of(env_id), None, int(seed))   # greedy or random
    return lambda obs, agents: act_on_dict(policy, obs, agents)
