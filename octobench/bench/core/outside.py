"""Outside policies on the baseline protocol: ``module:factory`` import paths and policy objects
(README "Put your algorithm on the board").

``octobench eval --policy module:factory --env ID [--checkpoint FILE]`` imports ``module`` (from ``sys.path``,
then the working directory: a module beside you is found without installing it), takes its
attribute ``factory`` (dotted names reach into classes) and calls it with the checkpoint path, or
with no argument when none is given; what it returns must have ``act``. A ``supports(info: EnvInfo) ->
bool`` attribute on the factory (a staticmethod of a policy class, say) restricts the env ids it
is run on; without one it is run on every id asked for.

Which form ``act`` takes (:func:`act_form`):

1. the object's ``act_form`` attribute, ``"batched"`` or ``"dict"``, when it has one;
2. else the annotation of ``act``'s first parameter: a ``dict`` or ``Mapping`` means the
   per-agent form ``act({agent: obs}) -> {agent: action}``;
3. else batched, ``act((B, I, obs)) -> (B, I)`` (end-to-end: ``(B, I, 34)``).

A per-agent policy is called once per episode and step, the episodes of a batch in turn, so it
must not keep state from one call to the next (a stateful policy takes the batched form, where
row b is always episode b). Wrong shapes, wrong agents and values outside the action space raise
``ValueError`` naming the policy, what it returned and what is allowed.
"""

from __future__ import annotations

import importlib
import inspect
import os
import sys
import typing
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import numpy as np

from octobench.bench.core.baselines import BaselineSpec, baseline, registered
from octobench.envs import EnvInfo

FORMS = ("batched", "dict")
_MAPPING_NAMES = ("dict", "Dict", "Mapping", "MutableMapping")


def load_factory(path: str) -> Callable[..., Any]:
    """The callable named by ``module:attribute``; ValueError naming what is wrong."""
    module_name, sep, attribute = path.partition(":")
    if not sep or not module_name or not attribute:
        raise ValueError(f"policy {path!r} is not an import path module:factory (e.g. "
                         f"my_package.policies:make_policy)")
    if os.getcwd() not in sys.path and "" not in sys.path:
        sys.path.append(os.getcwd())   # last: never shadows an installed package
    try:
        module = importlib.import_module(module_name)
    except ModuleNotFoundError as exc:
        if exc.name is not None and module_name.startswith(exc.name):
            raise ValueError(f"policy {path!r}: no module named {exc.name!r} (neither on sys.path "
                             f"nor in the working directory {os.getcwd()}; install its package or "
                             f"add its directory to PYTHONPATH)") from exc
        raise ValueError(f"policy {path!r}: importing {module_name} failed: {exc}") from exc
    obj: Any = module
    for part in attribute.split("."):
        if not hasattr(obj, part):
            names = sorted(n for n in dir(obj) if not n.startswith(("_", "test_"))
                           and callable(getattr(obj, n)) and not inspect.ismodule(getattr(obj, n)))
            shown = ", ".join(names[:20]) + (", ..." if len(names) > 20 else "")
            raise ValueError(f"policy {path!r}: {getattr(obj, '__name__', module_name)} has no "
                             f"attribute {part!r} (its callables: {shown or 'none'})")
        obj = getattr(obj, part)
    if not callable(obj):
        raise ValueError(f"policy {path!r}: {attribute} is a {type(obj).__name__}, not a callable "
                         f"that returns a policy (an object with act)")
    return obj


def build_outside(factory: Callable[..., Any], path: str, checkpoint: Path | None) -> Any:
    """``factory(checkpoint)``, or ``factory()`` without one; the result must have ``act``."""
    try:
        policy = factory() if checkpoint is None else factory(checkpoint)
    except TypeError as exc:
        call = "with no argument" if checkpoint is None else f"with the checkpoint {str(checkpoint)!r}"
        raise ValueError(f"policy {path!r}: calling it {call} failed: {exc} (the factory is called "
                         f"with the checkpoint path when --checkpoint is given, else with none)"
                         ) from exc
    check_policy(policy, path)
    return policy


def check_policy(policy: Any, name: str) -> None:
    if not callable(getattr(policy, "act", None)):
        raise ValueError(f"policy {name!r}: the {type(policy).__name__!r} object has no act method; "
                         f"a policy has act(observations): batched (B, I, obs) -> (B, I) actions, "
                         f"or per agent {{agent: obs}} -> {{agent: action}}")


def outside_spec(path: str) -> BaselineSpec:
    """The policy at ``module:factory`` as an untrained baseline named by its path."""
    factory = load_factory(path)
    supports = getattr(factory, "supports", None)
    return BaselineSpec(
        name=path, description=f"outside policy {path}",
        supports=supports if callable(supports) else (lambda info: True),
        build=lambda info, checkpoint, seed: OutsidePolicy(build_outside(factory, path, checkpoint),
                                                           info, path))


def act_form(policy: Any) -> str:
    """``"batched"`` or ``"dict"``: the form of ``policy.act`` (module docstring)."""
    declared = getattr(policy, "act_form", None)
    if declared is not None:
        if declared not in FORMS:
            raise ValueError(f"act_form = {declared!r} of {type(policy).__name__} is invalid: "
                             f"expected one of {list(FORMS)}")
        return declared
    try:
        params = [p for p in inspect.signature(policy.act).parameters.values()
                  if p.kind in (p.POSITIONAL_ONLY, p.POSITIONAL_OR_KEYWORD)]
    except (TypeError, ValueError):
        return "batched"
    if not params:
        return "batched"
    try:
        annotation = typing.get_type_hints(policy.act).get(params[0].name, params[0].annotation)
    except Exception:  # unresolvable string annotations: read the text
        annotation = params[0].annotation
    return "dict" if _is_mapping(annotation) else "batched"


def _is_mapping(annotation: Any) -> bool:
    if isinstance(annotation, str):
        return annotation.split("[", 1)[0].strip().rsplit(".", 1)[-1] in _MAPPING_NAMES
    origin = typing.get_origin(annotation) or annotation
    return isinstance(origin, type) and issubclass(origin, Mapping)


def _short(value: object) -> str:
    text = repr(value)
    return text if len(text) <= 120 else text[:117] + "..."


class OutsidePolicy:
    """The batched protocol over a user's policy of either form, with errors that name it."""

    def __init__(self, policy: Any, info: EnvInfo, name: str) -> None:
        check_policy(policy, name)
        self.policy, self.info, self.name = policy, info, name
        self.form = act_form(policy)
        self._called = False

    def expected_shape(self, episodes: int) -> tuple[int, ...]:
        arms = (episodes, self.info.config.n_arms)
        return arms if self.info.control == "hierarchical" else (*arms, self.info.action_space.shape[0])

    def _allowed(self) -> str:
        if self.info.control == "hierarchical":
            return "one integer per arm, 0 (reach all) or 1 (crawl)"
        return (f"one float array of shape {self.info.action_space.shape} per arm (activation "
                f"coefficients + crawl score, within info.action_space)")

    def act(self, observations: np.ndarray) -> np.ndarray:
        if self.form == "dict":
            rows = [self._act_episode(row) for row in observations]
            try:
                actions = np.asarray(rows)
            except ValueError as exc:
                raise ValueError(f"policy {self.name!r} (per-agent form) returned actions that do "
                                 f"not stack into one array ({exc}): {self._allowed()}") from exc
        else:
            try:
                actions = np.asarray(self.policy.act(observations))
            except (AttributeError, TypeError, KeyError, IndexError) as exc:
                if self._called:
                    raise
                raise ValueError(
                    f"policy {self.name!r}: act raised {type(exc).__name__}: {exc} when called with "
                    f"a batch of observations of shape {np.shape(observations)} (episodes, arms, "
                    f"observation). A policy that takes one dict {{agent: observation}} per episode "
                    f"says so: annotate act's parameter as dict[str, np.ndarray] or set "
                    f"act_form = 'dict'") from exc
        self._called = True
        expected = self.expected_shape(len(observations))
        if actions.shape != expected:
            raise ValueError(f"policy {self.name!r} returned actions of shape {actions.shape} for "
                             f"observations of shape {np.shape(observations)}; expected {expected} "
                             f"on {self.info.env_id}: {self._allowed()}")
        return actions

    def _act_episode(self, observations: np.ndarray) -> list:
        agents = self.info.agents
        out = self.policy.act({a: observations[i] for i, a in enumerate(agents)})
        if not isinstance(out, Mapping) or set(out) != set(agents):
            raise ValueError(f"policy {self.name!r} (per-agent form) returned {_short(out)}; "
                             f"expected a dict with one action for each agent {agents}: "
                             f"{self._allowed()}")
        return [out[a] for a in agents]


def resolve(policy: str) -> BaselineSpec:
    """A registered baseline's spec, or, for an import path ``module:factory``, the spec of that
    outside policy (:func:`outside_spec`)."""
    if isinstance(policy, str) and ":" in policy:
        return outside_spec(policy)
    if isinstance(policy, str) and policy not in registered() and "." in policy:
        raise KeyError(f"policy {policy!r} is neither a registered baseline ({sorted(registered())}) "
                       f"nor an import path module:factory (it has no ':')")
    return baseline(policy)
