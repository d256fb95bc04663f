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
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import pettingzoo

if TYPE_CHECKING:
    from octobench.envs.core import ForagingBatch
    from octobench.envs.parallel import OctopusParallelEnv
    from octobench.tasks import ForagingConfig

#: The v1 obstacle ids' changes to the v0 scenario (docs/model.md 6, "The v1 obstacle ids"):
#: spheres across the arms' reaches for food, footprints that do not block crawls, and the
#: reflex as the paper draws it (the contact-side muscle at its maximum, docs/obstacles-and-reflex.md).
OBSTACLES_V1: dict[str, object] = {
    "obstacle_layout": "in_the_way", "footprints_block_crawls": False,
    "obstacle_shapes": ("sphere",), "obstacle_size": (0.025, 0.05), "obstacle_clearance": 0.05,
    "n_obstacles": 16, "reflex_increase": 1.0, "reflex_muscle_time": 0.7}
#: :attr:`EnvSpec.history` of the v1 obstacle ids and of ids added after the first release.
OBSTACLES_V1_HISTORY = ("v1: obstacles in the arms' way that do not block crawls, the reflex at the "
                        "contact-side muscle's maximum ([The v1 obstacle ids]"
                        "(obstacles-and-reflex.md#the-v1-obstacle-ids-solids-in-the-arms-way)).")
ADDED_AT_V0 = "Added at v0 after the first release (octobench 0.1)."
#: The training id of the obstacle-trained PPO track (docs/model.md 6): v1's obstacles in
#: static physics.
OBSTACLES_STATIC_V1 = "octobench/forage-4arm-obstacles-static-v1"
#: Keyword arguments of ``make`` that are not ForagingConfig fields (``episode_dict``: see the
#: env docstring's "Info"; False for torchrl and BenchMARL).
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
        nearest = difflib.get_close_matches(named, REGISTRY, n=1, cutoff=0.6)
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
    config = spec(env_id).config(**{k: v for k, v in overrides.items() if k in fields})
    if env_args.get("max_cycles") is not None:
        config = dataclasses.replace(config, max_steps=env_args["max_cycles"])
    return config, env_args


def make(env_id: str, **overrides: object) -> OctopusParallelEnv:
    """The PettingZoo env of a registered id; ``overrides`` are ForagingConfig fields,
    ``max_cycles``, ``render_mode`` and ``episode_dict``. Unknown names raise ``TypeError``
    naming them."""
    from octobench.envs.parallel import OctopusParallelEnv

    config, env_args = _split(env_id, overrides)
    return OctopusParallelEnv(config, control=spec(env_id).control,
                              render_mode=env_args.get("render_mode"),
                              episode_dict=env_args.get("episode_dict", True))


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
    for arms in ("1arm", "2arm", "4arm", "8arm"):
        _add(EnvSpec(f"octobench/forage-{arms}-v0", arms, benchmarked=True,
                         tuned_like="octobench/forage-4arm-v0" if arms == "8arm" else "",
                         figure_labels=("", "no obstacles (static)") if arms == "4arm" else (),
                         history=ADDED_AT_V0 if arms == "8arm" else "",
                         description=f"{arms[0]} arm(s), static physics (docs/protocol.md 5.2)"))
    _add(EnvSpec("octobench/forage-2arm-sparse-v0", "2arm-sparse", benchmarked=True,
                     tuned_like="octobench/forage-2arm-v0", history=ADDED_AT_V0,
                     description="2 arms, 20 items in the hexagon scaled by 2, static "
                                 "physics (docs/experiments.md, \"A tier with headroom\")"))
    for arms in ("1arm", "2arm", "4arm"):
        _add(EnvSpec(f"octobench/forage-{arms}-dynamic-v0", arms,
                         config_overrides={"physics": "dynamic"},
                         policies_from=f"octobench/forage-{arms}-v0",
                         figure_labels=("", "no obstacles") if arms == "4arm" else (),
                         description=f"{arms[0]} arm(s), every motion in the simulator "
                                     "(docs/protocol.md 5.6)"))
    v0 = "v0: uniform, crawls blocked"
    _add(EnvSpec("octobench/forage-4arm-obstacles-v0", "4arm-obstacles",
                     policies_from="octobench/forage-4arm-v0",
                     figure_labels=(v0, "obstacles, no reflex"),
                     description="4 arms among obstacles, dynamic physics, no reflex (docs/model.md 6)"))
    _add(EnvSpec("octobench/forage-4arm-obstacles-reflex-v0", "4arm-obstacles",
                     config_overrides={"reflex": True}, policies_from="octobench/forage-4arm-v0",
                     figure_labels=(v0, "obstacles + reflex"),
                     description="4 arms among obstacles, dynamic physics, sensory reflex (docs/model.md 6)"))
    for suffix, reflex in (("", False), ("-reflex", True)):
        _add(EnvSpec(f"octobench/forage-4arm-obstacles{suffix}-v1", "4arm-obstacles",
                         config_overrides={**OBSTACLES_V1, "reflex": reflex},
                         policies_from="octobench/forage-4arm-v0",
                         figure_labels=("v1: in the arms' way",
                                        "obstacles + reflex" if reflex else "obstacles, no reflex"),
                         history=OBSTACLES_V1_HISTORY,
                         description="4 arms, obstacles in the arms' way that do not block crawls, "
                                     f"dynamic physics, {'sensory reflex' if reflex else 'no reflex'}"
                                     " (docs/model.md 6)"))
    _add(EnvSpec(OBSTACLES_STATIC_V1, "4arm-obstacles",
                     config_overrides={**OBSTACLES_V1, "physics": "static"},
                     tuned_like="octobench/forage-4arm-v0", history=OBSTACLES_V1_HISTORY,
                     description="the v1 obstacles in static physics, for training: they hide "
                                 "food, and a target whose static shape overlaps one is missed "
                                 "(docs/model.md 6)"))
    _add(EnvSpec("octobench/forage-1arm-e2e-v0", "1arm", control="end-to-end", benchmarked=True,
                     description="1 arm, end-to-end: muscle-activation coefficients + crawl "
                                 "(docs/protocol.md 7)"))


_register_defaults()
