"""`OctopusParallelEnv`: the foraging CyberOctopus as a PettingZoo ParallelEnv, one agent per arm.

It is a view of a :class:`~octobench.envs.core.ForagingBatch` of one episode: the dynamics live
only in the batch (a test checks a batch of one against this env bit for bit).
"""

from __future__ import annotations

import copy

import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv

from octobench.control.primitives import ReachContact
from octobench.envs.core import ForagingBatch
from octobench.envs.e2e import EndToEndBatch
from octobench.tasks import STATS, ForagingConfig, StepOutput, conditions, episode_stats, forage_1arm

RENDER_MODES = ("rgb_array", "human")
CONTROLS = ("hierarchical", "end-to-end")
#: ``ForagingTask.episode`` stat -> Python type of its running total ``episode_<stat>`` in the
#: infos, from the declaration (:data:`octobench.tasks.STATS`): every env's, the obstacle
#: envs', and the dynamic-physics envs' (obstacle envs are dynamic). The infos of an env hold
#: the stats that apply to it (:func:`~octobench.tasks.conditions`).
SUMMARY_TYPES: dict[str, type] = {s.name: s.kind for s in STATS
                                  if s.scope == "episode" and not s.applies}
OBSTACLE_SUMMARY_TYPES: dict[str, type] = {s.name: s.kind for s in STATS
                                           if s.applies == ("obstacles",)}
DYNAMIC_SUMMARY_TYPES: dict[str, type] = {s.name: s.kind for s in STATS
                                          if s.applies == ("dynamic",)}
#: ``infos[agent]["contact_s"]`` when the arm touched nothing this step (a real contact point is
#: in [0, 1] L0). Not NaN: NaN != NaN, so PettingZoo's ``parallel_seed_test`` and every ``==``
#: determinism check would call two identical runs different.
NO_CONTACT_S = -1.0
#: The per-arm contact keys of obstacle envs' infos, in their order.
CONTACT_KEYS = ("contact", "contact_s", "contact_force", "reflex", "encounters", "overcome",
                "stuck", "stuck_final_shape")
#: Action types :meth:`OctopusParallelEnv.step` checks without the space (0 or 1 is then valid).
_PLAIN_INTS = (int, np.int64, np.int32)


class OctopusParallelEnv(ParallelEnv):
    """## Description
    A CyberOctopus forages for food scattered in 3D (Shih et al., "Hierarchical control and
    learning of a foraging CyberOctopus"). Each active arm is an agent ``arm_i`` that lives in the
    vertical plane through the head along its direction d_i. At every step each arm chooses a
    behavioural primitive: *reach all* (collect, one by one and in greedy order, the food inside
    its workspace W, moved by the pretrained NN-ES controller) or *crawl* (move the head by one
    grid step Delta_r = 0.2806 L0 along d_i). Reaches happen first, then the head moves by the sum
    of the crawls (docs/protocol.md 5.3). Physics ``static`` judges a reach by the static tip; ``dynamic``
    runs every motion in the Cosserat-rod simulator (docs/protocol.md 5.6).

    ## Action Space
    ``Discrete(2)`` per arm: 0 = reach all, 1 = crawl. End-to-end ids: ``Box(34,)`` per arm, 33
    standardised activation-basis coefficients in [-4, 4] and a crawl score in [-1, 1] (> 0
    crawls); see :mod:`octobench.envs.e2e`.

    ## Observation Space
    ``Box(2F + I + 3,)`` float32 per arm (F observed items, I arms):

    | index | observation | range |
    |---|---|---|
    | 0 .. 2F-1 | (distance L0, elevation / pi) of the F closest uncollected items in V | [0, 3.46], [-1, 1] |
    | 2F | wall flag: the arm's crawl alone would leave the arena | {0, 1} |
    | 2F+1 .. 2F+I | previous action of every arm | {0, 1} |
    | 2F+I+1, +2 | (forward, lateral) L0 of the nearest uncollected item anywhere | arena diameter |

    Food slots are sorted by distance and (0, 0) when missing; the frame is the arm's own (x
    along d_i, y up), relative to its base.

    ``state()`` concatenates the arms' observations (the global state for centralised critics).

    ## Rewards
    Team reward per step (paper eq. multi_arm_reward): sum over arms of -E_c (crawl, 1) or
    -E_r + gamma x collected (reach all; gamma = 5), minus Phi = 1 when all arms reached and none
    collected, or a crawl was cancelled by the arena or cancelled out by an opposite crawl. Each
    agent gets its own term minus Phi / I, so the agents' rewards sum to the team reward
    (``infos[agent]["team_reward"]``).

    ## Starting State
    The head at the scenario's start, every arm straight, food drawn from the reset seed
    (docs/protocol.md 5.2; every item is reachable from some grid position).

    ## Episode End
    Termination: all food collected. Truncation: ``max_cycles`` steps (180). All arms end
    together; ``agents`` is then empty.

    ## Info
    ``infos[agent]`` is flat: the same keys with the same Python types (int, float, bool; never
    None, never nested) from ``reset()`` and from every ``step()`` (docs/environments.md "Info keys" has the
    table). Per step: ``collected``, ``energy`` (this arm's), ``team_reward``, ``phi``,
    ``cancelled``; obstacle envs add ``contact``, ``contact_s`` (L0 from the base, or
    :data:`NO_CONTACT_S` = -1.0 when the arm touched nothing), ``contact_force``, ``reflex``,
    ``encounters``, ``overcome``, ``stuck`` (distinct stuck reaches met for the first time in the
    episode this step: a target whose motor step touched an obstacle and missed, once per arm,
    head position and item; see :mod:`octobench.envs.core`) and ``stuck_final_shape`` (of those,
    the ones whose commanded activation's static shape overlaps an obstacle); dynamic-physics
    envs (the obstacle envs too) add ``diverged`` (the arm's simulation diverged this step, which
    failed its reach; see :meth:`~octobench.control.primitives.Reacher.dynamic`). Running
    totals of the episode so far (0 at reset, the episode's statistics on its last step; every
    declared stat that applies to the env, :data:`octobench.tasks.STATS`): ``episode_return``
    (team), ``episode_arm_return`` (this arm's own rewards summed),
    ``episode_food_collected``, ``episode_muscle_energy``, ``episode_crawl_steps``,
    ``episode_steps``, in obstacle envs ``episode_obstacle_encounters``,
    ``episode_encounters_overcome``, ``episode_stuck_reaches`` and ``episode_stuck_final_shape``,
    and in dynamic-physics envs ``episode_diverged_reaches``.

    With ``episode_dict=True``, on the step that ends the episode only,
    ``infos[agent]["episode"] = {"r": float, "l": int}``, Gymnasium's RecordEpisodeStatistics
    convention: the agent's own return (= ``episode_arm_return``, the sum of the rewards a
    per-agent learner sees; the arms' r sum to ``episode_return``) and the length in steps.
    Gymnasium's wall-clock ``t`` is left out, and "no contact" is -1.0 rather than NaN, so that two
    runs of a seed return equal infos: PettingZoo's ``parallel_seed_test`` compares them with
    ``==``.

    *Why the nested key is off by default.* torchrl's ``PettingZooWrapper``
    builds its info spec from ``reset()``'s infos and converts every step value with
    ``torch.tensor``: a key that reset lacks, or a dict, crashes its rollout at the first episode
    end ("Could not infer dtype of dict"; ``check_env_specs`` still passes). stable-baselines3
    through SuperSuit's ``pettingzoo_env_to_vec_env_v1`` needs no key of ours: SB3's
    ``VecMonitor`` over the vector env sums the rewards it sees (``rollout/ep_rew_mean``,
    ``ep_len_mean``; docs/libraries.md). So the default, flat infos only, is what every client
    accepts; ``episode_dict=True`` adds the dict for code that reads Gymnasium's key (SB3 through
    SuperSuit without ``VecMonitor``: SuperSuit merges the next reset's infos over the last
    step's, so on its last step the flat keys read the new episode's zeros and only ``episode``,
    absent at reset, survives).

    ## Arguments
    ``octobench.make(id, **overrides)``: any :class:`~octobench.tasks.ForagingConfig` field
    (``n_food``, ``gamma``, ``physics``, ...), ``max_cycles`` (= ``max_steps``) and
    ``render_mode`` (``"rgb_array"`` or ``"human"``). ``episode_dict`` (constructor argument
    and attribute, default False): add the nested ``episode`` dict on the last step (see Info).
    torchrl wraps the env as it is::

        env = torchrl.envs.PettingZooWrapper(octobench.make(id), categorical_actions=True,
                                             return_state=True)

    >>> import octobench
    >>> env = octobench.make("octobench/forage-4arm-v1")
    >>> obs, infos = env.reset(seed=0)
    >>> obs, rewards, terminations, truncations, infos = env.step({a: 0 for a in env.agents})

    ## Version History
    - v0: initial release (octobench 0.1). Later, without a version bump (dynamics, rewards,
      observations and actions unchanged): flat infos at reset too, ``contact_s`` -1.0 instead
      of None without contact, running ``episode_*`` totals, and ``episode`` as Gymnasium's
      {r, l} (it held octobench's episode statistics, now the ``episode_*`` keys); then
      ``episode`` only with ``episode_dict=True`` (the default became False, the flat infos
      every client accepts), and the ``observation_spaces`` and ``action_spaces`` dicts.
    - Each id's own changes: ``octobench.envs.spec(id).history``.
    """

    metadata = {"name": "octobench_forage_v0", "render_modes": list(RENDER_MODES),
                "render_fps": 4, "is_parallelizable": True}

    def __init__(self, config: ForagingConfig | None = None, control: str = "hierarchical",
                 render_mode: str | None = None, episode_dict: bool = False) -> None:
        if not isinstance(episode_dict, (bool, np.bool_)):
            raise TypeError(f"episode_dict must be a bool, got {episode_dict!r}")
        if control not in CONTROLS:
            raise ValueError(f"control = {control!r} is invalid: expected one of {CONTROLS}")
        if render_mode is not None and render_mode not in RENDER_MODES:
            raise ValueError(f"render_mode = {render_mode!r} is invalid: expected None or one "
                             f"of {RENDER_MODES}")
        self.config = config if config is not None else forage_1arm()
        #: Dynamic physics under the hierarchical control: the infos carry ``diverged``.
        self._dynamic = self.config.physics == "dynamic" and control == "hierarchical"
        batch_class = EndToEndBatch if control == "end-to-end" else ForagingBatch
        self.batch = batch_class(self.config, 1)
        self.control = control
        self.render_mode = render_mode
        #: Add Gymnasium's nested ``infos[agent]["episode"]`` on the last step (class docstring,
        #: "Info"); settable. Never for torchrl, which crashes on it.
        self.episode_dict = bool(episode_dict)
        self.possible_agents = [f"arm_{i}" for i in range(self.config.n_arms)]
        self.agents: list[str] = []
        self.state_space = self.batch.state_space
        #: Every agent's own observation and action space (copies of the batch's templates), as
        #: PettingZoo's own envs carry them: ``observation_space(agent)`` and
        #: ``action_space(agent)`` return these objects.
        self.observation_spaces: dict[str, spaces.Space] = {
            a: copy.deepcopy(self.batch.observation_space) for a in self.possible_agents}
        self.action_spaces: dict[str, spaces.Space] = {
            a: copy.deepcopy(self.batch.action_space) for a in self.possible_agents}
        met = conditions(self.config.n_obstacles, self.config.physics, control)
        # every env's first, then the obstacle envs', then the dynamic ones' (the key order)
        totals = sorted(episode_stats(met), key=lambda s: ("dynamic" in s.applies, bool(s.applies)))
        #: (info key, ``ForagingTask.episode`` stat, Python type) of the running totals.
        self._totals = tuple((s.info_key, s.name, s.kind) for s in totals)
        self._renderer = None

    # ---- spaces (one object per agent, PettingZoo convention) --------------------------------
    def observation_space(self, agent: str) -> spaces.Space:
        self._index(agent)
        return self.observation_spaces[agent]

    def action_space(self, agent: str) -> spaces.Space:
        self._index(agent)
        return self.action_spaces[agent]

    def _index(self, agent: str) -> int:
        if agent not in self.possible_agents:
            raise KeyError(f"agent {agent!r} is not one of {self.possible_agents}")
        return self.possible_agents.index(agent)

    @property
    def max_cycles(self) -> int:
        """Truncation horizon (``ForagingConfig.max_steps``); settable, as PettingZoo tools do."""
        return self.config.max_steps

    @max_cycles.setter
    def max_cycles(self, value: int) -> None:
        import dataclasses

        self.config = dataclasses.replace(self.config, max_steps=value)
        self.batch.config = self.batch.task.config = self.config

    # ---- episode -----------------------------------------------------------------------------
    def reset(self, seed: int | None = None, options: dict | None = None
              ) -> tuple[dict[str, np.ndarray], dict[str, dict]]:
        if seed is not None and (isinstance(seed, (bool, np.bool_))
                                 or not (isinstance(seed, (int, np.integer)) and seed >= 0)):
            raise ValueError(f"seed = {seed!r} is invalid: expected None or an integer >= 0")
        self.batch.reset(seeds=[None if seed is None else int(seed)])
        if seed is not None:
            for i, agent in enumerate(self.possible_agents):
                self.action_space(agent).seed(int(seed) + i)
                self.observation_space(agent).seed(int(seed) + i)
        self.agents = self.possible_agents[:]
        obs = self.batch.observations()[0]
        infos = self._infos(None)
        if self.render_mode == "human":
            self.render()
        return {agent: obs[i] for i, agent in enumerate(self.agents)}, infos

    def _infos(self, out: StepOutput | None) -> dict[str, dict[str, int | float | bool]]:
        """Every agent's flat info (class docstring, "Info"); ``out`` None: at reset, when
        nothing has happened yet. Only Python int, float and bool, the same keys and types at
        reset and at every step."""
        n = self.config.n_arms
        if out is None:
            collected, energy = np.zeros((1, n), np.int64), np.zeros((1, n))
            team, phi, cancelled = np.zeros(1), np.zeros(1, bool), np.zeros(1, bool)
            contact, ep = ReachContact.empty((1, n)), self.batch.episode_stats()
            diverged = np.zeros((1, n), bool)
            stuck = stuck_final = np.zeros((1, n), np.int64)
        else:
            collected, energy, team = out.collected, out.energy, out.team_reward
            phi, cancelled, contact, ep = out.phi, out.cancelled, out.contact, out.episode
            diverged, stuck, stuck_final = out.diverged, out.stuck, out.stuck_final_shape
        step = {"team_reward": float(team[0]), "phi": bool(phi[0]), "cancelled": bool(cancelled[0])}
        totals = {key: kind(ep[stat][0]) for key, stat, kind in self._totals}
        per_arm = [collected[0].tolist(), energy[0].tolist(), ep["arm_return"][0].tolist()]
        if self.config.n_obstacles:
            per_arm += [(contact.encounters[0] > 0).tolist(),
                        [_contact_s(s) for s in contact.contact_s[0].tolist()],
                        contact.force[0].astype(np.float64).tolist(),
                        contact.reflex[0].astype(bool).tolist(),
                        contact.encounters[0].astype(np.int64).tolist(),
                        contact.overcome[0].astype(np.int64).tolist(),
                        stuck[0].astype(np.int64).tolist(), stuck_final[0].astype(np.int64).tolist()]
        if self._dynamic:
            per_arm.append(diverged[0].astype(bool).tolist())
        template: dict[str, int | float | bool] = {"collected": 0, "energy": 0.0, **step}
        if self.config.n_obstacles:
            template.update(dict.fromkeys(CONTACT_KEYS))
        if self._dynamic:
            template["diverged"] = False
        template.update(totals)
        template["episode_arm_return"] = 0.0
        infos = {}
        for agent, values in zip(self.possible_agents, zip(*per_arm, strict=True), strict=True):
            info = template.copy()  # the key order of the template, the values of this arm
            info["collected"], info["energy"], info["episode_arm_return"] = values[:3]
            if self.config.n_obstacles:
                info.update(zip(CONTACT_KEYS, values[3:3 + len(CONTACT_KEYS)], strict=True))
            if self._dynamic:
                info["diverged"] = values[-1]
            infos[agent] = info
        return infos

    @staticmethod
    def _episode_dicts(infos: dict[str, dict]) -> None:
        """Gymnasium's RecordEpisodeStatistics summary, on the step that ends the episode: the
        agent's own return ``r`` and the length ``l`` in steps (no wall-clock ``t``: class
        docstring, "Info")."""
        for info in infos.values():
            info["episode"] = {"r": info["episode_arm_return"], "l": info["episode_steps"]}

    def step(self, actions: dict[str, object]):
        agents = self.agents
        stacked = self._fast_actions(actions)
        out = self.batch.step(self._checked_actions(actions)) if stacked is None else \
            self.batch.step_checked(stacked)
        obs = self.batch.observations()[0]
        done_t, done_f = bool(out.terminated[0]), bool(out.truncated[0])
        infos = self._infos(out)
        if (done_t or done_f) and self.episode_dict:
            self._episode_dicts(infos)
        result = (dict(zip(agents, obs, strict=True)),
                  dict(zip(agents, out.rewards[0].tolist(), strict=True)),
                  dict.fromkeys(agents, done_t), dict.fromkeys(agents, done_f), infos)
        if done_t or done_f:
            self.agents = []
        if self.render_mode == "human":
            self.render()
        return result

    def _fast_actions(self, actions: object) -> np.ndarray | None:
        """(1, I) int64 actions when they are plainly valid: a dict naming every live agent once,
        each a Python or NumPy int 0 or 1 (hierarchical control). None otherwise, and
        :meth:`_checked_actions` decides (and words the error)."""
        agents = self.agents
        if (self.control != "hierarchical" or type(actions) is not dict or not agents
                or len(actions) != len(agents)):
            return None
        values = []
        for agent in agents:
            value = actions.get(agent)
            if type(value) not in _PLAIN_INTS or not 0 <= value <= 1:
                return None
            values.append(value)
        return np.array([values], dtype=np.int64)

    def _checked_actions(self, actions: object) -> np.ndarray:
        """The actions as a (1, I, ...) array, or the error that names what is wrong."""
        if not self.agents:
            raise RuntimeError("step() called with no live agents: the episode ended; call reset()")
        if not isinstance(actions, dict):
            raise TypeError(f"actions must be a dict mapping agent names to actions, got "
                            f"{type(actions).__name__}")
        unknown = sorted(set(actions) - set(self.agents), key=str)
        missing = [a for a in self.agents if a not in actions]
        if unknown or missing:
            raise ValueError(f"actions must name every live agent exactly: unknown {unknown}, "
                             f"missing {missing}; live agents are {self.agents}")
        for agent in self.agents:
            value = actions[agent]
            space = self.action_space(agent)
            if not _in_space(space, value):
                raise ValueError(f"action {_short(value)} for agent {agent!r} is not in its "
                                 f"action space {_describe(space)}")
        stacked = np.stack([np.asarray(actions[a]) for a in self.agents])[None]
        if isinstance(self.action_space(self.agents[0]), spaces.Discrete):
            stacked = stacked.astype(np.int64)
        return stacked

    def state(self) -> np.ndarray:
        return self.batch.state()[0]

    # ---- rendering ---------------------------------------------------------------------------
    def render(self) -> np.ndarray | None:
        if self.render_mode is None:
            return None
        from octobench.envs.render import Renderer

        if self._renderer is None:
            self._renderer = Renderer(self.batch, human=self.render_mode == "human")
        frame = self._renderer.draw(0)
        return frame if self.render_mode == "rgb_array" else None

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None


def _contact_s(s: float) -> float:
    return NO_CONTACT_S if np.isnan(s) else float(s)


def _short(value: object) -> str:
    text = repr(value)
    return text if len(text) <= 80 else text[:77] + "..."


def _describe(space: spaces.Space) -> str:
    if isinstance(space, spaces.Discrete):
        return f"{space} (0 = reach all, 1 = crawl)"
    return (f"Box{space.shape} {space.dtype} (finite floats within [{float(space.low.min()):g}, "
            f"{float(space.high.max()):g}] per component; see env.action_space(agent).low/high)")


def _in_space(space: spaces.Space, value: object) -> bool:
    """Membership that also rejects what ``space.contains`` would coerce (bools, wrong dtypes,
    NaN, wrong shapes)."""
    if isinstance(space, spaces.Discrete):
        if isinstance(value, np.ndarray) and value.shape == () and np.issubdtype(value.dtype, np.integer):
            value = value[()]  # a 0-d integer array, as gymnasium accepts
        return (isinstance(value, (int, np.integer)) and not isinstance(value, (bool, np.bool_))
                and space.contains(value))
    arr = np.asarray(value)
    return (arr.shape == space.shape and np.issubdtype(arr.dtype, np.floating)
            and bool(np.all(np.isfinite(arr))) and space.contains(arr.astype(space.dtype)))
