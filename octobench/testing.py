"""Checks to run in the test suite of a policy or an env on octobench, as ``pettingzoo.test`` does
for PettingZoo's API (docs/submit.md, "Test your policy"):

- :func:`check_policy`: the policy has what the benchmark's runner calls (``act``, and a valid
  ``act_form`` and ``supports`` where it has them) and returns actions of the env's action space:
  shape, dtype and range, for batches of several sizes;
- :func:`check_seed`: evaluated twice on the same episode seeds, it gives the same records;
- :func:`check_batch_independence`: its records of a batch of B episodes are those of B batches of
  one, as a batch-independent policy's must be (docs/protocol.md 8, docs/environments.md "Batch
  independence");
- :func:`check_env_seed`: a registered env reset with the same seed and stepped with the same
  actions returns the same observations, rewards, infos and states, over whole episodes (PettingZoo's
  ``parallel_seed_test`` compares one step);

and what they are built on: :func:`first_difference` and :func:`assert_same_records` (episode
records bit for bit, wall time aside), :func:`env_rollout`, :func:`assert_same_rollouts` and
:func:`random_actions`.

A ``policy`` is what ``octobench.evaluate`` takes: an object with ``act`` (either form of
docs/submit.md), a registered baseline's name or an import path ``module:factory``; here also a
callable without arguments that returns a fresh policy, which the checks that evaluate twice call
each time (the benchmark builds a policy afresh for every unit, so a policy that seeds its own
generator when built repeats from its seed). Each check raises :class:`CheckError`, an
AssertionError (pytest shows its message), naming the policy or env and what is wrong.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np
from gymnasium import spaces

from octobench.bench.core.metrics import KEY_COLUMNS
from octobench.bench.core.outside import OutsidePolicy, resolve
from octobench.bench.core.runner import eval_unit, evaluate_policy
from octobench.envs import EnvInfo, make, make_batch

__all__ = ["CheckError", "assert_same_records", "assert_same_rollouts", "check_batch_independence",
           "check_env_seed", "check_policy", "check_seed", "env_rollout", "first_difference",
           "random_actions"]

#: Record fields that are measurements of the machine, not of the episode.
UNCHECKED = ("wall_time_s",)


class CheckError(AssertionError):
    """A check of this module failed; the message names the policy or env and what is wrong."""


# ---- records ---------------------------------------------------------------------------------

def _bits(value: Any) -> Any:
    """A record value compared bit for bit (NaN equal to NaN; 3 equal to 3.0)."""
    return np.float64(value).tobytes() if isinstance(value, (int, float)) else value


def first_difference(a: Sequence[dict], b: Sequence[dict]) -> str | None:
    """The first difference between two lists of episode records (fields of :data:`UNCHECKED`
    aside, values bit for bit), in words; None when they are the same."""
    if len(a) != len(b):
        return f"{len(a)} records against {len(b)}"
    key = lambda r: tuple(r[k] for k in KEY_COLUMNS)  # noqa: E731
    for x, y in zip(sorted(a, key=key), sorted(b, key=key), strict=True):
        where = f"episode seed {x['episode_seed']} of {x['policy']} on {x['env_id']}"
        if key(x) != key(y):
            return f"{where} against episode seed {y['episode_seed']} of {y['policy']} on {y['env_id']}"
        fields = sorted((set(x) | set(y)) - set(UNCHECKED))
        for name in fields:
            if name not in x or name not in y:
                return f"{where}: {name} is in one record only"
            if _bits(x[name]) != _bits(y[name]):
                return f"{where}: {name} {x[name]!r} != {y[name]!r}"
    return None


def assert_same_records(a: Sequence[dict], b: Sequence[dict], what: str = "the records") -> None:
    """CheckError naming the first difference unless ``a`` and ``b`` are the same records."""
    difference = first_difference(a, b)
    if difference is not None:
        raise CheckError(f"{what} differ: {difference}")


# ---- policies ----------------------------------------------------------------------------------

def _fresh(policy: Any) -> Any:
    """The policy itself (an object with ``act``, a name or an import path), or, for a callable
    without ``act``, a fresh one from it."""
    if isinstance(policy, str) or _is_policy(policy):
        return policy
    if callable(policy):
        return policy()
    raise CheckError(f"policy {policy!r} is not an object with act, a callable that returns one, a "
                     f"registered baseline's name or an import path module:factory")


def _is_policy(policy: Any) -> bool:
    """An object with ``act`` (a class with ``act`` is a factory of them)."""
    return hasattr(policy, "act") and not isinstance(policy, type)


def _name(policy: Any) -> str:
    if isinstance(policy, str):
        return policy
    if _is_policy(policy):
        return type(policy).__name__
    return getattr(policy, "__qualname__", type(policy).__name__)


def _failure(name: str, env_id: str, exc: Exception) -> CheckError:
    """The error of the runner or the registry about ``name`` on ``env_id``, as a CheckError."""
    text = str(exc.args[0]) if isinstance(exc, KeyError) and exc.args else str(exc)
    if not text.startswith("policy "):
        text = f"policy {name!r}: {text}"
    return CheckError(text if env_id in text else f"{text} (on {env_id})")


def _records(policy: Any, env_id: str, episodes: int, batch_size: int) -> list[dict]:
    policy = _fresh(policy)
    try:
        return evaluate_policy(policy, env_id, episodes, batch_size=batch_size,
                               name=None if isinstance(policy, str) else _name(policy))
    except (ValueError, KeyError, FileNotFoundError) as exc:
        raise _failure(_name(policy), env_id, exc) from exc


def _batched(policy: Any, env_id: str) -> Any:
    """The batched policy the runner acts with on ``env_id``."""
    policy = _fresh(policy)
    info = EnvInfo.of(env_id)
    if isinstance(policy, str):
        unit = eval_unit(policy, env_id)
        return resolve(policy).build(info, unit.checkpoint, 0)
    supports = getattr(policy, "supports", None)
    if supports is not None:
        if not callable(supports):
            raise ValueError(f"its supports attribute is a {type(supports).__name__}, not a "
                             f"callable supports(info: EnvInfo) -> bool")
        answer = supports(info)
        if not isinstance(answer, (bool, np.bool_)):
            raise ValueError(f"supports(info) returned {answer!r}; expected True or False")
        if not answer:
            raise ValueError("its supports(info) is false: the benchmark does not run it there")
    return OutsidePolicy(policy, info, _name(policy))


def check_policy(policy: Any, env_id: str, *, batch_sizes: Sequence[int] = (1, 3), steps: int = 8,
                 seed: int = 0) -> None:
    """The policy protocol on ``env_id``: for each batch size, a fresh policy acts for ``steps``
    steps on episodes seeded ``seed``, ``seed + 1``, ...; what it is given and returns must be
    what the runner gives and takes (an ``act``; a valid ``act_form`` and ``supports`` where it
    has them; actions of shape (B, I), integers 0 or 1 on the hierarchical ids, (B, I, 34) floats
    within the action space on the end-to-end id). CheckError naming the batch, the step and what
    is wrong."""
    name = _name(policy)
    for size in batch_sizes:
        where = f"policy {name!r} on {env_id}, a batch of {size}"
        try:
            batched = _batched(policy, env_id)
        except (ValueError, KeyError, FileNotFoundError) as exc:
            raise _failure(name, env_id, exc) from exc
        batch = make_batch(env_id, size)
        batch.reset(seeds=list(range(seed, seed + size)))
        for step in range(steps):
            try:
                actions = batch.check_actions(np.asarray(batched.act(batch.observations())))
            except ValueError as exc:
                raise CheckError(f"{where}, step {step}: {exc}") from exc
            out = batch.step(actions)
            done = np.flatnonzero(out.terminated | out.truncated)
            if done.size:  # a new episode in each finished row, as trainers do
                batch.reset(indices=done, seeds=[seed + size * (step + 1) + int(k) for k in done])


def check_seed(policy: Any, env_id: str, episodes: int = 4, *, batch_size: int = 100) -> list[dict]:
    """Evaluated twice on episode seeds 0..episodes-1 (in batches of ``batch_size``), the policy
    gives the same records, wall time aside; returns them. CheckError naming the first
    difference."""
    first = _records(policy, env_id, episodes, batch_size)
    second = _records(policy, env_id, episodes, batch_size)
    difference = first_difference(first, second)
    if difference is not None:
        hint = "" if not _is_policy(policy) else \
            " (the same object was evaluated twice: pass a callable that builds a fresh policy)"
        raise CheckError(f"policy {_name(policy)!r} on {env_id}: two evaluations on the same "
                         f"episode seeds differ{hint}: {difference}. A policy's records repeat for "
                         f"the same seeds when its own generator is seeded when it is built")
    return first


def check_batch_independence(policy: Any, env_id: str, episodes: int = 4) -> list[dict]:
    """The policy's records of episode seeds 0..episodes-1 in one batch equal those of one batch
    per episode; returns them. CheckError naming the first difference: the policy is not batch
    independent (its action for an episode depends on the other episodes of its batch, or it
    samples from one generator shared by the batch), so its records hold only at the batch size
    they were made with (the benchmark's 100, docs/protocol.md 8)."""
    together = _records(policy, env_id, episodes, episodes)
    alone = _records(policy, env_id, episodes, 1)
    difference = first_difference(together, alone)
    if difference is not None:
        raise CheckError(f"policy {_name(policy)!r} on {env_id}: a batch of {episodes} "
                         f"episodes and {episodes} batches of one differ: {difference}. A "
                         f"batch-independent policy acts on each episode from its own "
                         f"observations (and its own generator) only")
    return together


# ---- envs --------------------------------------------------------------------------------------

def random_actions(env: Any, rng: np.random.Generator) -> dict:
    """A valid action for every live agent of a PettingZoo env, drawn from ``rng`` (not from the
    spaces' own generators): 0 or 1 on Discrete spaces, uniform within a Box."""
    actions = {}
    for agent in env.agents:
        space = env.action_space(agent)
        if isinstance(space, spaces.Discrete):
            actions[agent] = int(rng.integers(space.n))
        else:
            actions[agent] = rng.uniform(space.low, space.high).astype(np.float32)
    return actions


def _stack(env: Any, obs: dict) -> np.ndarray:
    return np.stack([obs[a] for a in env.possible_agents])


def env_rollout(env_id: str, seed: int, steps: int = 250, *, policy_seed: int = 123,
                max_cycles: int = 250, **overrides: Any) -> list:
    """Everything the PettingZoo env ``octobench.make(env_id, max_cycles=..., **overrides)``
    returns over ``steps`` steps of :func:`random_actions` from ``default_rng(policy_seed)``, as a
    flat list: the stacked observations, infos and ``state()`` of each reset, then per step the
    stacked observations, rewards, terminations, truncations, infos and ``state()``. A finished
    episode is followed by a reset with the next seed."""
    env = make(env_id, max_cycles=max_cycles, **overrides)
    rng = np.random.default_rng(policy_seed)
    obs, infos = env.reset(seed=seed)
    record: list = [_stack(env, obs), infos, env.state()]
    episode = 0
    for _ in range(steps):
        if not env.agents:
            episode += 1
            obs, infos = env.reset(seed=seed + episode)
            record += [_stack(env, obs), infos, env.state()]
        obs, rewards, terminations, truncations, infos = env.step(random_actions(env, rng))
        record += [_stack(env, obs), rewards, terminations, truncations, infos, env.state()]
    return record


def assert_same_rollouts(a: list, b: list, what: str = "the rollouts") -> None:
    """CheckError naming the first differing item unless two lists of what envs return (arrays bit
    for bit, with their dtypes; other values equal, NaN equal to NaN) are the same."""
    difference = _rollout_difference(a, b)
    if difference is not None:
        raise CheckError(f"{what} differ at {difference}")


def _rollout_difference(a: list, b: list) -> str | None:
    if len(a) != len(b):
        return f"{len(a)} items against {len(b)}"
    for k, (x, y) in enumerate(zip(a, b, strict=True)):
        if isinstance(x, np.ndarray):
            if not (isinstance(y, np.ndarray) and x.dtype == y.dtype and np.array_equal(x, y)):
                return f"item {k}: {x!r} != {y!r}"
        elif x != y and not _both_nan(x, y):
            return f"item {k}: {x!r} != {y!r}"
    return None


def _both_nan(x: Any, y: Any) -> bool:
    return isinstance(x, float) and isinstance(y, float) and math.isnan(x) and math.isnan(y)


def check_env_seed(env_id: str, seed: int = 0, steps: int = 250, **overrides: Any) -> list:
    """Two :func:`env_rollout` runs from ``seed`` are the same, bit for bit, and the next seed
    starts elsewhere (another first observation or state); returns the first run. CheckError
    naming the first differing item."""
    first = env_rollout(env_id, seed, steps, **overrides)
    assert_same_rollouts(first, env_rollout(env_id, seed, steps, **overrides),
                         f"env {env_id} from seed {seed}: two runs of the same actions")
    other = env_rollout(env_id, seed + 1, 0, **overrides)
    if np.array_equal(first[0], other[0]) and np.array_equal(first[2], other[2]):
        raise CheckError(f"env {env_id}: seeds {seed} and {seed + 1} give the same first "
                         f"observations and state (is the seed used?)")
    return first
