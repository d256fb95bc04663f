"""The PPO baselines' settings (docs/protocol.md 7): :class:`PPOConfig`, the policies and the
tuned settings per id (what :mod:`baselines.ppo` trains with)."""

from __future__ import annotations

from dataclasses import dataclass

import octobench.envs
from octobench.bench.baselines import EQUAL_BUDGET_IDS
from octobench.envs import EnvInfo

POLICIES = {"ppo-central": "joint", "ppo-decentral": "per_arm", "e2e": "joint"}
#: The control each policy acts with: the ids it supports (``EnvSpec.control``).
CONTROL = {"ppo-central": "hierarchical", "ppo-decentral": "hierarchical", "e2e": "end-to-end"}


#: Per (policy, id name) settings that differ from the :class:`PPOConfig` defaults, for the ids
#: they were tuned on, named without their version (``octobench/forage-4arm``): every version of
#: an id trains with them until they are retuned. An id trains with those of its
#: ``EnvSpec.tuned_like`` id, then its own (:func:`settings_for`, which :meth:`PPOConfig.for_env`
#: applies: what ``octobench train`` uses). How each was chosen, with the settings tried and
#: their measurements: docs/experiments.md, "PPO settings per scenario".
SCENARIO_SETTINGS: dict[tuple[str, str], dict[str, float | bool]] = {
    ("ppo-central", "octobench/forage-1arm"): {"shared_trunk": False},
    ("ppo-central", "octobench/forage-4arm"): {"learning_rate": 1e-3, "entropy_coef": 0.01,
                                               "shared_trunk": False},
    ("ppo-central", "octobench/forage-2arm"): {"learning_rate": 1e-3, "entropy_coef": 0.01,
                                               "shared_trunk": False},
    ("ppo-decentral", "octobench/forage-2arm"): {"learning_rate": 1e-3, "entropy_coef": 0.01},
    ("ppo-decentral", "octobench/forage-4arm"): {"learning_rate": 1e-3, "entropy_coef": 0.01,
                                                 "team_reward": True},
    # the sparse tier (tuned like 2 arms) trains ppo-decentral on the team reward too, which its
    # own share trains to idle (docs/experiments.md, "A tier with headroom")
    ("ppo-decentral", "octobench/forage-2arm-sparse"): {"team_reward": True},
}


#: What the equal tuning protocol (docs/protocol.md 7.2) chose on forage-4arm-v1 (4 runs per
#: trained baseline: the learning rate {3e-4, 1e-3} x entropy 0.001/0.01 for ppo-central, x
#: own/team reward for ppo-decentral; the best mean validation net energy;
#: results/sweep-v1-tuning-ppo-*), for every id of the campaign, over :data:`SCENARIO_SETTINGS`
#: (exact ids: the other versions keep theirs).
TUNED: dict[tuple[str, str], dict[str, float | bool]] = {
    **{("ppo-central", env_id): {"learning_rate": 1e-3, "entropy_coef": 0.01}
       for env_id in EQUAL_BUDGET_IDS},
    **{("ppo-decentral", env_id): {"learning_rate": 3e-4, "team_reward": True}
       for env_id in EQUAL_BUDGET_IDS},
}


def id_name(env_id: str) -> str:
    """``octobench/forage-4arm-v1`` -> ``octobench/forage-4arm``: an id without its version."""
    name, _, version = env_id.rpartition("-v")
    return name if name and version.isdigit() else env_id


def settings_for(policy: str, env_id: str) -> dict[str, float | bool]:
    """The settings ``policy`` trains with on ``env_id``: those of its ``tuned_like`` id (the
    obstacle-trained track and 8 arms train with their kind's 4-arm settings, the sparse 2-arm
    tier with its 2-arm ones), then its own, then the equal tuning protocol's (:data:`TUNED`)."""
    like = octobench.envs.spec(env_id).tuned_like
    return {**(SCENARIO_SETTINGS.get((policy, id_name(like)), {}) if like else {}),
            **SCENARIO_SETTINGS.get((policy, id_name(env_id)), {}),
            **TUNED.get((policy, env_id), {})}


@dataclass(frozen=True)
class PPOConfig:
    """One PPO training run; the defaults are the paper's network with rsl-rl's PPO defaults."""

    policy: str = "ppo-central"
    """``ppo-central``, ``ppo-decentral`` or ``e2e``."""
    env_id: str = "octobench/forage-1arm-v0"
    iterations: int = 500
    """PPO iterations (rollout + update)."""
    num_envs: int = 64
    """Parallel episodes."""
    num_steps_per_env: int = 32
    """Rollout length per iteration."""
    actor_hidden: tuple[int, ...] = (32, 32, 16)
    critic_hidden: tuple[int, ...] = (32, 32, 16)
    shared_trunk: bool = True
    """Critic shares the actor's first two layers (the paper); only with ``ppo-central``."""
    learning_rate: float = 3e-4
    """Adam learning rate (rsl-rl adapts it to the KL target); 1e-3 learnt worse on 1 arm."""
    entropy_coef: float = 0.001
    """rsl-rl's default 0.01 kept the 1-arm policy near 50/50 where reaching and crawling cost
    the same (an empty reach pays Phi = 1 = E_c)."""
    value_loss_coef: float = 1.0
    """Weight of the value loss (rsl-rl's default 1.0)."""
    gamma: float = 0.99
    lam: float = 0.95
    num_learning_epochs: int = 5
    num_mini_batches: int = 4
    obs_normalization: bool = False
    """Running mean/std normalisation of the actor's and critic's inputs (rsl-rl's)."""
    team_reward: bool = False
    """``ppo-decentral``: train every arm's row on the team reward instead of its own share
    (:class:`~octobench.envs.vec_env.RslRlVecEnv` ``reward="team"``)."""
    init_std: float = 1.0
    """Initial action std of the Gaussian (e2e only)."""
    seed: int = 0

    def __post_init__(self) -> None:
        """Checks the fields alone (builds no env); whether ``policy`` can act in ``env_id`` is
        checked where training starts (:func:`check_supported`)."""
        if self.policy not in POLICIES:
            raise ValueError(f"PPOConfig.policy = {self.policy!r} is invalid: expected one of "
                             f"{sorted(POLICIES)}")
        for name in ("iterations", "num_envs", "num_steps_per_env"):
            if not (isinstance(getattr(self, name), int) and getattr(self, name) >= 1):
                raise ValueError(f"PPOConfig.{name} = {getattr(self, name)!r} is invalid: "
                                 f"expected an integer >= 1")

    @classmethod
    def for_env(cls, policy: str, env_id: str, **overrides: object) -> PPOConfig:
        """The config ``octobench train`` uses: the defaults, then :func:`settings_for`
        (``policy``, ``env_id``), then ``overrides``."""
        settings = settings_for(policy, env_id)
        return cls(policy=policy, env_id=env_id, **{**settings, **overrides})

    @property
    def rows(self) -> str:
        return POLICIES[self.policy]

    @property
    def discrete(self) -> bool:
        return self.policy != "e2e"


def supports(policy: str, info: EnvInfo) -> bool:
    """Whether ``policy`` can act in the env ``info`` describes (the registry's predicate)."""
    return info.control == CONTROL[policy]


def check_supported(config: PPOConfig) -> None:
    """ValueError unless ``config.policy`` can act in ``config.env_id`` (KeyError naming the
    registered ids for an unknown id); builds no env."""
    control = octobench.envs.spec(config.env_id).control
    if control != CONTROL[config.policy]:
        raise ValueError(f"PPOConfig: {config.policy} does not support {config.env_id} "
                         f"({config.policy} acts on {CONTROL[config.policy]} ids, "
                         f"{config.env_id} is {control})")
