"""``octobench render``: one episode of a registered env as an animated GIF (or MP4 with ffmpeg).

The env renders itself (``render_mode="rgb_array"``, :class:`~octobench.envs.render.Renderer`):
one frame after ``reset`` and one after every step, so a file holds ``steps + 1`` frames. The
policy is any that ``octobench eval`` takes, resolved as it resolves them
(:func:`~octobench.bench.core.runner.eval_unit`): a registered baseline (a trained one from its
shipped checkpoint of ``train_seed``, or from ``checkpoint``) or an outside policy's import path
``module:factory`` (:mod:`octobench.bench.core.outside`). It is built with the episode seed as its
own seed (the random policy's generator, a PPO actor's sampling); ``random`` on the end-to-end id
is ``action_space.sample()`` of each arm, seeded by ``reset``. The file is written atomically: to a
temporary file in the same directory, then renamed.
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

FFMPEG_HINT = ("writing .mp4 needs ffmpeg, which matplotlib cannot find on this machine: install "
               "ffmpeg (e.g. apt-get install ffmpeg, conda install ffmpeg) or write a .gif instead")

Policy = Callable[[dict[str, np.ndarray], list[str]], dict[str, object]]


def render_episode(env_id: str, policy: str, episode_seed: int, out: Path,
                   max_steps: int | None = None, fps: int = 4, progress: bool = True,
                   train_seed: int = 0, checkpoint: Path | None = None) -> dict:
    """Run one episode of ``env_id`` with ``policy`` from ``reset(seed=episode_seed)`` and write
    its frames to ``out`` (``.gif``, or ``.mp4`` when ffmpeg is available).

    Args:
        env_id: a registered id (``octobench envs`` lists them).
        policy: a registered baseline or ``module:factory`` (module docstring).
        episode_seed: the reset seed (food layout) and the policy's own seed.
        out: the file to write; its suffix picks the format.
        max_steps: stop after this many steps (default: the episode's end).
        fps: frames per second of the animation.
        progress: show a tqdm bar over the steps.
        train_seed: a trained baseline's shipped checkpoint (what ``checkpoint`` counts as).
        checkpoint: the checkpoint to act from instead (an outside policy's factory is given it).

    Returns:
        A summary: ``episode_seed``, ``train_seed`` (-1: untrained), ``frames``, ``steps``,
        ``food_collected``, ``food_total``, ``return`` (team), ``terminated``, ``ms_first_frame``
        (building the figure included), ``ms_per_frame`` (mean rendering time of the later
        frames) and ``path``.

    Raises:
        ValueError: a policy that does not support ``env_id`` (greedy on an end-to-end id) or an
            outside policy that fails to load, a bad suffix, ``.mp4`` without ffmpeg, or an
            invalid ``episode_seed``/``max_steps``/``fps``.
        KeyError: ``env_id`` or ``policy`` is not registered.
        FileNotFoundError: a trained baseline without a shipped checkpoint of ``train_seed``.
    """
    out = Path(out)
    _check_arguments(out, episode_seed, max_steps, fps)
    env = octobench.envs.make(env_id, render_mode="rgb_array")
    try:
        act, trained_seed = _policy(env_id, env, policy, episode_seed, train_seed, checkpoint)
        observations, _ = env.reset(seed=episode_seed)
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
    return {"env_id": env_id, "policy": policy, "episode_seed": episode_seed,
            "train_seed": trained_seed, "frames": len(frames), "steps": steps,
            "food_collected": int(food), "food_total": total, "return": float(team_return),
            "terminated": bool(terminated), "ms_first_frame": 1e3 * first_s,
            "ms_per_frame": 1e3 * render_s / steps if steps else float("nan"), "path": str(out)}


def _check_arguments(out: Path, seed: int, max_steps: int | None, fps: int) -> None:
    """Fail before the episode runs."""
    if out.suffix.lower() not in SUFFIXES:
        raise ValueError(f"output file {str(out)!r} has suffix {out.suffix!r}: expected one of "
                         f"{SUFFIXES}")
    if out.suffix.lower() == ".mp4" and not _ffmpeg_available():
        raise ValueError(FFMPEG_HINT)
    if not (isinstance(seed, (int, np.integer)) and not isinstance(seed, bool) and seed >= 0):
        raise ValueError(f"episode_seed = {seed!r} is invalid: expected an integer >= 0")
    if max_steps is not None and not (isinstance(max_steps, int) and max_steps >= 0):
        raise ValueError(f"max_steps = {max_steps!r} is invalid: expected None or an integer >= 0")
    if not (isinstance(fps, (int, float)) and 0 < fps <= 100):
        raise ValueError(f"fps = {fps!r} is invalid: expected a number in (0, 100]")


def _ffmpeg_available() -> bool:
    from matplotlib.animation import FFMpegWriter

    return bool(FFMpegWriter.isAvailable())


def _policy(env_id: str, env: octobench.envs.OctopusParallelEnv, name: str, episode_seed: int,
            train_seed: int, checkpoint: Path | None) -> tuple[Policy, int]:
    """``(observations, agents) -> actions`` of the policy ``name`` for ``env``, resolved as
    ``octobench eval`` resolves it, and the training seed it acts from (-1: untrained)."""
    from octobench.bench.core.outside import resolve
    from octobench.bench.core.runner import eval_unit
    from octobench.envs import EnvInfo

    space = env.action_space(env.possible_agents[0])
    if not isinstance(space, spaces.Discrete) and name in ("random", "greedy"):
        if name == "greedy":
            raise ValueError(f"policy 'greedy' is not defined for {env_id!r}: its actions are "
                             f"Box{space.shape} muscle-activation coefficients (end-to-end control), "
                             f"not reach all / crawl; use policy 'random'")
        return (lambda obs, agents: {a: env.action_space(a).sample() for a in agents}), -1
    unit = eval_unit(name, env_id, checkpoint, train_seed)
    policy = resolve(name).build(EnvInfo.of(env_id), unit.checkpoint, int(episode_seed))

    def act(observations: dict[str, np.ndarray], agents: list[str]) -> dict[str, object]:
        actions = np.asarray(policy.act(np.stack([observations[a] for a in agents])[None]))[0]
        if isinstance(space, spaces.Discrete):
            return {a: int(actions[i]) for i, a in enumerate(agents)}
        return {a: actions[i].astype(space.dtype) for i, a in enumerate(agents)}

    return act, unit.train_seed
