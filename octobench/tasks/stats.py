"""The episode statistics, declared once (docs/protocol.md 8): :data:`STATS`.

Each :class:`Stat` says what it counts, its Python type, whose arrays keep it, the envs it
applies to and the revision of the episode records it appeared in. Everything else is derived
from the declaration: the rows of ``ForagingTask.episode`` and the step kernel's slots
(:data:`EPISODE_STATS`, :func:`slot`), the batch's own counts, the ``episode_*`` running totals
of the PettingZoo infos, the rsl-rl ``extras["log"]`` keys, and the metric inputs of the
benchmark (:mod:`octobench.bench.core.metrics` declares the metrics over them).

**Decision: the declaration is append-only.** A stat's slot is its position among the task's
stats, frozen into the compiled step kernel (numba caches it by the kernel's own source file),
so a new stat goes after the ones before it and no slot ever moves.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

#: What a stat or a metric may be restricted to: envs with obstacles, envs whose hierarchical
#: arms move in the simulator (``physics="dynamic"``; the obstacle ids among them).
CONDITIONS = ("obstacles", "dynamic")
#: Who keeps a stat: the foraging task (a row of ``ForagingTask._stats``; the step kernel
#: accumulates the ones it sees) or the env batch (:mod:`octobench.envs.core`, a per-episode
#: count in ``ForagingTask.extra_stats``, the sum over arms of a ``StepOutput`` field).
KEEPERS = ("task", "batch")
#: Scopes: a team total of the episode, or each arm's own (``episode_arm_return``).
SCOPES = ("episode", "arm")
#: The revision of the episode records now: a stat or metric of a later revision than the
#: first is optional in the records (older ones, the committed runs among them, lack it).
FIRST_REVISION = 1


@dataclass(frozen=True)
class Stat:
    """One per-episode statistic (a running total over the episode's steps)."""

    name: str
    """snake_case; the info key is ``episode_<name>``, the rsl-rl key ``Episode/<log name>``."""
    kind: type
    """``int`` or ``float``: the Python type of its info value."""
    description: str
    keeper: str = "task"
    """One of :data:`KEEPERS`."""
    applies: tuple[str, ...] = ()
    """The :data:`CONDITIONS` an env must meet to have it (all of them); () every env."""
    since: int = FIRST_REVISION
    """The revision of the episode records it appeared in (optional after the first)."""
    summed_from: str = ""
    """A batch-kept stat: the ``StepOutput`` field ((B,) or (B, I) per step) whose sum over
    a row's arms it adds up."""
    scope: str = "episode"
    """One of :data:`SCOPES`."""
    log_name: str = ""
    """The rsl-rl key's name, if not ``name``."""

    def __post_init__(self) -> None:
        if self.kind not in (int, float):
            raise ValueError(f"Stat {self.name!r}: kind {self.kind!r} is not int or float")
        for value, allowed, what in ((self.keeper, KEEPERS, "keeper"), (self.scope, SCOPES, "scope")):
            if value not in allowed:
                raise ValueError(f"Stat {self.name!r}: {what} {value!r} is not one of {allowed}")
        unknown = sorted(set(self.applies) - set(CONDITIONS))
        if unknown:
            raise ValueError(f"Stat {self.name!r}: conditions {unknown} are not in {CONDITIONS}")
        if (self.keeper == "batch") != bool(self.summed_from):
            raise ValueError(f"Stat {self.name!r}: a batch-kept stat, and only one, names the "
                             "StepOutput field it sums (summed_from)")

    @property
    def info_key(self) -> str:
        return f"episode_{self.name}"

    @property
    def log_key(self) -> str:
        return f"Episode/{self.log_name or self.name}"

    @property
    def optional(self) -> bool:
        """Records of an earlier revision lack it, so a record may hold it or not."""
        return self.since > FIRST_REVISION

    def applies_to(self, met: Iterable[str]) -> bool:
        """Whether an env that meets the conditions ``met`` (:func:`conditions`) has it."""
        return set(self.applies) <= set(met)


STATS: tuple[Stat, ...] = (
    Stat("return", float, "undiscounted sum of the team rewards", log_name="team_return"),
    Stat("food_collected", int, "food items collected"),
    Stat("muscle_energy", float, "muscle energy spent, E_r and E_c (paper eqs. Ereach, Ecrawl)"),
    Stat("crawl_steps", int, "decision steps in which some arm crawled"),
    Stat("steps", int, "decision steps"),
    Stat("obstacle_encounters", int, "motor steps in which an arm touched an obstacle",
         applies=("obstacles",)),
    Stat("encounters_overcome", int, "of those, the ones that still captured their target",
         applies=("obstacles",)),
    Stat("diverged_reaches", int, "reaches whose simulation diverged, failing them",
         applies=("dynamic",), since=2),
    Stat("stuck_reaches", int, "distinct stuck reaches (octobench.envs.core, docs/model.md 6)",
         keeper="batch", applies=("obstacles",), since=3, summed_from="stuck"),
    Stat("stuck_final_shape", int, "of those, the final-shape blocked ones", keeper="batch",
         applies=("obstacles",), since=3, summed_from="stuck_final_shape"),
    Stat("arm_return", float, "undiscounted sum of each arm's own rewards (docs/protocol.md 5.4)",
         scope="arm"),
)


def conditions(n_obstacles: int, physics: str, control: str = "hierarchical") -> tuple[str, ...]:
    """The :data:`CONDITIONS` an env meets: obstacles when it has any, dynamic when its
    hierarchical arms move in the simulator."""
    met = ("obstacles",) if n_obstacles else ()
    return met + (("dynamic",) if physics == "dynamic" and control == "hierarchical" else ())


def episode_stats(met: Iterable[str] | None = None, keeper: str | None = None
                  ) -> tuple[Stat, ...]:
    """The team totals (scope ``episode``) in declared order, of those kept by ``keeper``
    and applying to an env that meets ``met`` (None: any)."""
    met = None if met is None else tuple(met)
    return tuple(s for s in STATS if s.scope == "episode"
                 and (keeper is None or s.keeper == keeper)
                 and (met is None or s.applies_to(met)))


def stat(name: str) -> Stat:
    """The declared stat ``name``; KeyError naming them all."""
    for s in STATS:
        if s.name == name:
            return s
    raise KeyError(f"no episode stat {name!r}; declared: {[s.name for s in STATS]}")


def task_stat_names() -> tuple[str, ...]:
    """The rows of ``ForagingTask.episode``, in slot order."""
    return tuple(s.name for s in episode_stats(keeper="task"))


def slot(name: str) -> int:
    """The row of task stat ``name`` in ``ForagingTask._stats`` (the step kernel's slot)."""
    return task_stat_names().index(name)


#: Per-episode accumulators kept in ``ForagingTask.episode``, in slot order.
EPISODE_STATS: tuple[str, ...] = task_stat_names()

#: The step kernel's slots (rows of ``stats``), by name: module-level integers, which numba
#: freezes into :func:`octobench.tasks.kernels.step` when it compiles it.
RETURN_SLOT = slot("return")
FOOD_SLOT = slot("food_collected")
ENERGY_SLOT = slot("muscle_energy")
CRAWL_SLOT = slot("crawl_steps")
STEPS_SLOT = slot("steps")
ENCOUNTERS_SLOT = slot("obstacle_encounters")
OVERCOME_SLOT = slot("encounters_overcome")
