"""The one registry of env ids, mirrored into PettingZoo's.

``import octobench`` fills both registries (Gymnasium's convention), so
``pettingzoo.make("parallel", "octobench/forage-2arm-v0")`` works after it. This module imports
no torch and no numba: PettingZoo gets the string entry point ``octobench.envs.registry:make``,
and the scenarios and env classes load when an env is first made.

Bump an id's version on any change to dynamics, reward, observation, action or termination, and
say what changed in its :attr:`EnvSpec.history` (its docs page's Version History); the leaderboard
file name follows the id.
"""

from __future__ import annotations

import dataclasses
import difflib
import importlib
import warnings
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import pettingzoo

if TYPE_CHECKING:
    from octobench.envs.core import ForagingBatch
    from octobench.envs.parallel import OctopusParallelEnv
    from octobench.tasks import ForagingConfig

#: The release whose ids ``octobench bench`` and ``octobench check`` run by default and the
#: figures show; the ids of earlier releases are legacy (:attr:`EnvSpec.superseded_by`). The
#: ids of a later release are registered while its boards are built.
CURRENT_RELEASE = "v1"
#: What the v0 ids keep of the first release: the first NN-ES weights (docs/model.md 3.4).
V0: dict[str, object] = {"nnes_weights": "nnes-v0"}
#: The v2 obstacle ids' changes to the v0 scenario (docs/model.md 6, "The v1 obstacle ids"):
#: spheres across the arms' reaches for food, footprints that do not block crawls, and the
#: reflex as the paper draws it (the contact-side muscle at its maximum, docs/obstacles-and-reflex.md).
OBSTACLES_V2: dict[str, object] = {
    "obstacle_layout": "in_the_way", "footprints_block_crawls": False,
    "obstacle_shapes": ("sphere",), "obstacle_size": (0.025, 0.05), "obstacle_clearance": 0.05,
    "n_obstacles": 16, "reflex_increase": 1.0, "reflex_muscle_time": 0.7}
#: The v1 obstacle ids: v2's obstacles placed with NumPy's arctangent, and the v0 NN-ES.
OBSTACLES_V1: dict[str, object] = {**OBSTACLES_V2, **V0, "obstacle_angles": "numpy"}
#: :attr:`EnvSpec.history` of the v1 obstacle ids and of ids added after the first release.
OBSTACLES_V1_HISTORY = ("v1: obstacles in the arms' way that do not block crawls, the reflex at the "
                        "contact-side muscle's maximum ([The v1 obstacle ids]"
                        "(obstacles-and-reflex.md#the-v1-obstacle-ids-solids-in-the-arms-way)).")
ADDED_AT_V0 = "Added at v0 after the first release (octobench 0.1)."
#: :attr:`EnvSpec.history` of the ids of the v1 release.
NNES_V1_HISTORY = ("v1: the reaches query NN-ES nnes-v1, mirrored and trained on log J: about "
                   "ES's energy per reach (docs/model.md 3.4, [NN-ES](model.md#34-nn-es)).")
OBSTACLES_V2_HISTORY = (OBSTACLES_V1_HISTORY + " v2: NN-ES nnes-v1 (docs/model.md 3.4), and the "
                        "obstacles placed with the fixed-order arctangent, the same bits on every "
                        "CPU (docs/protocol.md, \"Same numbers everywhere\").")
#: The training id of the obstacle-trained PPO track (docs/model.md 6): the obstacles in static
#: physics, v1 (legacy) and v2.
OBSTACLES_STATIC_V1 = "octobench/forage-4arm-obstacles-static-v1"
OBSTACLES_STATIC_V2 = "octobench/forage-4arm-obstacles-static-v2"
#: Keyword arguments of ``make`` that are not ForagingConfig fields (``episode_dict``: see the
#: env docstring's "Info"; default False, flat infos every client takes).
ENV_ARGUMENTS = ("render_mode", "max_cycles", "episode_dict")


@dataclass(frozen=True)
class EnvSpec:
    """A registered id: its scenario and what the benchmark, the baselines and the figures
    derive from it (a new id is its scenario in :mod:`octobench.tasks.scenarios` and its spec
    here)."""

    id: str
    scenario: str
    """A key of :data:`octobench.tasks.SCENARIOS` (checked by :func:`register`; this module
    loads no scenario at import)."""
    control: str = "hierarchical"
    """``"hierarchical"`` (reach all / crawl) or ``"end-to-end"``."""
    config_overrides: dict = field(default_factory=dict)
    description: str = ""
    policies_from: str = ""
    """The id whose trained checkpoints are evaluated here (same observation and action
    spaces): the static ids for their dynamic and obstacle variants, which are for evaluation
    (docs/model.md 6: PPO is trained without obstacles). Empty: the id itself."""
    benchmarked: bool = False
    """Among the ids ``octobench bench`` and ``octobench check`` run by default
    (:func:`benchmarked_ids`): the static ones (a dynamic 4-arm episode takes seconds)."""
    tuned_like: str = ""
    """The id whose tuned PPO settings it trains with (``baselines.ppo_settings``, on top of
    its own, if it has any); empty: its own (docs/experiments.md, "PPO settings per
    scenario")."""
    figure_labels: tuple[str, str] = ()
    """(panel, condition) of the obstacle experiment's box plot (docs/model.md 6, the paper's
    Fig. 4arm-demo b), panel "" for every panel; () not in it."""
    history: str = ""
    """What this id's version changed, or when it was added after the first release: a line of
    its docs page's Version History, under the env class's (markdown)."""
    superseded_by: str = ""
    """Non-empty: a legacy id, the id that replaces it. A legacy id stays registered so that its
    committed records reproduce; ``octobench envs`` marks it and ``make`` warns once a process
    when one is built."""

    @property
    def checkpoint_env(self) -> str:
        return self.policies_from or self.id

    def config(self, **overrides: object) -> ForagingConfig:
        scenarios = importlib.import_module("octobench.tasks").SCENARIOS
        if self.scenario not in scenarios:
            raise KeyError(f"{self.id}: scenario {self.scenario!r} is not one of {sorted(scenarios)}")
        return scenarios[self.scenario](**{**self.config_overrides, **overrides})


REGISTRY: dict[str, EnvSpec] = {}


def register(spec: EnvSpec) -> None:
    """Add an id (duplicates and unknown scenarios raise) and mirror it into
    ``pettingzoo.parallel_registry``."""
    scenarios = importlib.import_module("octobench.tasks").SCENARIOS
    if spec.scenario not in scenarios:
        raise ValueError(f"EnvSpec.scenario = {spec.scenario!r} of {spec.id!r} is not a scenario; "
                         f"expected one of {sorted(scenarios)} (octobench.tasks.scenarios)")
    _add(spec)


def _add(spec: EnvSpec) -> None:
    """:func:`register` without the scenario check, for the built-in ids (importing the scenarios
    loads the compiled task; every built-in id is made by the tests)."""
    if spec.id in REGISTRY:
        raise ValueError(f"env id {spec.id!r} is already registered")
    REGISTRY[spec.id] = spec
    pettingzoo.register("parallel", spec.id, entry_point=f"{__name__}:make",
                        kwargs={"env_id": spec.id})


def benchmarked_ids() -> tuple[str, ...]:
    """The ids of :attr:`EnvSpec.benchmarked`, in registration order."""
    return tuple(env_id for env_id, env_spec in REGISTRY.items() if env_spec.benchmarked)


def figure_labels() -> dict[str, tuple[str, str]]:
    """Id -> (panel, condition) of the ids in the obstacle experiment's box plot
    (:attr:`EnvSpec.figure_labels`), in registration order (left to right)."""
    return {env_id: s.figure_labels for env_id, s in REGISTRY.items() if s.figure_labels}


def spec(env_id: str) -> EnvSpec:
    """The spec of a registered id. Ids are written with their namespace everywhere
    (``octobench/forage-2arm-v0``, Gymnasium's ``namespace/name-vN``): the records and boards
    key on it. KeyError naming the nearest registered id and all of them."""
    if env_id not in REGISTRY:
        named = env_id if "/" in env_id else f"octobench/{env_id}"
        versions = [i for i in REGISTRY if i.rpartition("-v")[0] == named.rpartition("-v")[0]]
        nearest = (([named] if named in REGISTRY else [])
                   or [i for i in versions if not REGISTRY[i].superseded_by][-1:]
                   or difflib.get_close_matches(named, REGISTRY, n=1, cutoff=0.6))
        hint = f"; did you mean {nearest[0]!r}?" if nearest else "."
        raise KeyError(f"env id {env_id!r} is not registered{hint} Registered ids: {sorted(REGISTRY)}")
    return REGISTRY[env_id]


def _split(env_id: str, overrides: dict[str, object]) -> tuple[ForagingConfig, dict[str, object]]:
    from octobench.tasks import ForagingConfig

    fields = ForagingConfig.field_names()
    unknown = sorted(k for k in overrides if k not in fields and k not in ENV_ARGUMENTS)
    if unknown:
        raise TypeError(f"make({env_id!r}) got unknown overrides {unknown}; allowed are the "
                        f"ForagingConfig fields {sorted(fields)} and {list(ENV_ARGUMENTS)}")
    env_args = {k: overrides[k] for k in ENV_ARGUMENTS if k in overrides}
    _warn_if_legacy(env_id)
    config = spec(env_id).config(**{k: v for k, v in overrides.items() if k in fields})
    if env_args.get("max_cycles") is not None:
        config = dataclasses.replace(config, max_steps=env_args["max_cycles"])
    return config, env_args


_WARNED_LEGACY: set[str] = set()


class LegacyIdWarning(FutureWarning):
    """``make`` of a legacy id (:attr:`EnvSpec.superseded_by`), once a process per id."""


def _warn_if_legacy(env_id: str) -> None:
    replacement = spec(env_id).superseded_by
    if replacement and env_id not in _WARNED_LEGACY:
        _WARNED_LEGACY.add(env_id)
        warnings.warn(f"{env_id} is a legacy id, kept so that its committed records reproduce; "
                      f"the current id is {replacement}", LegacyIdWarning, stacklevel=4)


def make(env_id: str, **overrides: object) -> OctopusParallelEnv:
    """The PettingZoo env of a registered id; ``overrides`` are ForagingConfig fields,
    ``max_cycles``, ``render_mode`` and ``episode_dict``. Unknown names raise ``TypeError``
    naming them."""
    from octobench.envs.parallel import OctopusParallelEnv

    config, env_args = _split(env_id, overrides)
    return OctopusParallelEnv(config, control=spec(env_id).control,
                              render_mode=env_args.get("render_mode"),
                              episode_dict=env_args.get("episode_dict", False))


def make_batch(env_id: str, num_envs: int, **overrides: object) -> ForagingBatch:
    """The batched core of a registered id with ``num_envs`` episodes (for trainers)."""
    config, env_args = _split(env_id, overrides)
    if env_args.get("render_mode") is not None:
        raise TypeError("make_batch does not render; use make(...) for a rendered env")
    if "episode_dict" in env_args:
        raise TypeError("make_batch has no infos, so no episode_dict; it belongs to make(...)")
    from octobench.envs.core import ForagingBatch
    from octobench.envs.e2e import EndToEndBatch

    batch_class = EndToEndBatch if spec(env_id).control == "end-to-end" else ForagingBatch
    return batch_class(config, num_envs)


def _register_defaults() -> None:
    """The ids of the v0 release (the first NN-ES; v1's obstacles placed with NumPy's
    arctangent), then those of the v1 release, then the end-to-end id, which queries no NN-ES."""
    for version in ("v0", "v1"):
        _register_release(version)
    _add(EnvSpec("octobench/forage-1arm-e2e-v0", "1arm", control="end-to-end", benchmarked=True,
                 description="1 arm, end-to-end: muscle-activation coefficients + crawl "
                             "(docs/protocol.md 7)"))


def _register_release(version: str) -> None:
    """The hierarchical ids of one release: ``"v0"`` (its obstacle ids are v0 and v1) or
    ``"v1"`` (its obstacle ids are v2); benchmarked and in the figures if it is
    :data:`CURRENT_RELEASE`, legacy if it came before."""
    first = version == "v0"
    current, legacy = version == CURRENT_RELEASE, version < CURRENT_RELEASE
    overrides = V0 if first else {}
    history = "" if first else NNES_V1_HISTORY

    def successor(env_id: str) -> str:
        if not legacy:
            return ""
        if "obstacles" in env_id:
            return env_id.rsplit("-v", 1)[0].replace("-obstacles-v", "-obstacles-") + "-v2"
        return env_id.removesuffix("-v0") + "-v1"

    def add(env_id: str, scenario: str, **fields: object) -> None:
        _add(EnvSpec(env_id, scenario, superseded_by=successor(env_id), **fields))

    ids = {arms: f"octobench/forage-{arms}-{version}" for arms in ("1arm", "2arm", "4arm", "8arm")}
    for arms, env_id in ids.items():
        add(env_id, arms, config_overrides=dict(overrides), benchmarked=current,
            tuned_like=ids["4arm"] if arms == "8arm" else "",
            figure_labels=("", "no obstacles (static)") if arms == "4arm" and current else (),
            history=history or (ADDED_AT_V0 if arms == "8arm" else ""),
            description=f"{arms[0]} arm(s), static physics (docs/protocol.md 5.2)")
    add(f"octobench/forage-2arm-sparse-{version}", "2arm-sparse", config_overrides=dict(overrides),
        benchmarked=current, tuned_like=ids["2arm"], history=history or ADDED_AT_V0,
        description="2 arms, 20 items in the hexagon scaled by 2, static physics "
                    "(docs/experiments.md, \"A tier with headroom\")")
    for arms in ("1arm", "2arm", "4arm"):
        add(f"octobench/forage-{arms}-dynamic-{version}", arms,
            config_overrides={**overrides, "physics": "dynamic"}, policies_from=ids[arms],
            figure_labels=("", "no obstacles") if arms == "4arm" and current else (), history=history,
            description=f"{arms[0]} arm(s), every motion in the simulator (docs/protocol.md 5.6)")
    if first:
        v0 = "v0: uniform, crawls blocked"
        add("octobench/forage-4arm-obstacles-v0", "4arm-obstacles", config_overrides=dict(V0),
            policies_from=ids["4arm"], figure_labels=(v0, "obstacles, no reflex") if current else (),
            description="4 arms among obstacles, dynamic physics, no reflex (docs/model.md 6)")
        add("octobench/forage-4arm-obstacles-reflex-v0", "4arm-obstacles",
            config_overrides={**V0, "reflex": True}, policies_from=ids["4arm"],
            figure_labels=(v0, "obstacles + reflex") if current else (),
            description="4 arms among obstacles, dynamic physics, sensory reflex (docs/model.md 6)")
    obstacles, obstacles_history = ((OBSTACLES_V1, OBSTACLES_V1_HISTORY) if first
                                    else (OBSTACLES_V2, OBSTACLES_V2_HISTORY))
    layout = "v1" if first else "v2"
    for suffix, reflex in (("", False), ("-reflex", True)):
        add(f"octobench/forage-4arm-obstacles{suffix}-{layout}", "4arm-obstacles",
            config_overrides={**obstacles, "reflex": reflex}, policies_from=ids["4arm"],
            figure_labels=((f"{layout}: in the arms' way",
                            "obstacles + reflex" if reflex else "obstacles, no reflex")
                           if current else ()),
            history=obstacles_history,
            description="4 arms, obstacles in the arms' way that do not block crawls, dynamic "
                        f"physics, {'sensory reflex' if reflex else 'no reflex'} (docs/model.md 6)")
    add(OBSTACLES_STATIC_V1 if first else OBSTACLES_STATIC_V2, "4arm-obstacles",
        config_overrides={**obstacles, "physics": "static"}, tuned_like=ids["4arm"],
        history=obstacles_history,
        description="the obstacles in static physics, for training: they hide food, and a target "
                    "whose static shape overlaps one is missed (docs/model.md 6)")


_register_defaults()
