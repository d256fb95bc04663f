"""octobench's own baselines, registered into bench's baseline registry
(:mod:`octobench.bench.baselines`) through the entry point ``baselines`` of the group
``octobench.baselines`` (pyproject.toml), which names :func:`baseline_specs`.

Adding a baseline: a module in ``baselines/`` with its policy class and a ``BaselineSpec``, and
that spec in :func:`baseline_specs` (README "Put your algorithm on the board").
"""

from __future__ import annotations

from functools import partial
from pathlib import Path

import octobench.envs
from baselines import benchmarl_policy, ppo
from baselines.checkpoints import CHECKPOINTS
from baselines.greedy import GreedyPolicy
from baselines.q_policy import MAX_ARMS as Q_MAX_ARMS
from baselines.q_policy import QPolicy
from baselines.random_policy import RandomConfig, RandomPolicy
from octobench.bench.baselines import BaselineSpec
from octobench.envs import OBSTACLES_STATIC_V1, OBSTACLES_STATIC_V2, EnvInfo


def _hierarchical(info: EnvInfo) -> bool:
    return info.control == "hierarchical"


#: The obstacle-trained PPO track (docs/model.md 6): each name trains its PPO kind on the
#: obstacles in static physics and is evaluated there and on the ids of the same obstacles in
#: dynamic physics (id -> its training id: the v1 obstacles' and the v2's).
OBSTACLE_TRACK = {"ppo-central-obstacles": "ppo-central", "ppo-decentral-obstacles": "ppo-decentral"}
OBSTACLE_TRACK_TRAINED_ON = {
    **dict.fromkeys(("octobench/forage-4arm-obstacles-v1", "octobench/forage-4arm-obstacles-reflex-v1",
                     OBSTACLES_STATIC_V1), OBSTACLES_STATIC_V1),
    **dict.fromkeys(("octobench/forage-4arm-obstacles-v2", "octobench/forage-4arm-obstacles-reflex-v2",
                     OBSTACLES_STATIC_V2), OBSTACLES_STATIC_V2)}


def _ppo_policy(info: EnvInfo, checkpoint: Path | None, seed: int,
                trained_on: dict[str, str] | None = None) -> ppo.PPOPolicy:
    if checkpoint is None:
        raise ValueError(f"a trained policy needs a checkpoint for {info.env_id}")
    env_id = (trained_on or {}).get(info.env_id) or octobench.envs.spec(info.env_id).checkpoint_env
    return ppo.PPOPolicy(checkpoint, env_id, seed=seed)


def _ppo(name: str, description: str) -> BaselineSpec:
    return BaselineSpec(name=name, description=description, supports=partial(ppo.supports, name),
                        build=_ppo_policy, checkpoints=CHECKPOINTS,
                        train=partial(ppo.train_baseline, name))


def _ppo_with_obstacles(name: str, description: str) -> BaselineSpec:
    trained_on = {i: t for i, t in OBSTACLE_TRACK_TRAINED_ON.items() if i != t}
    return BaselineSpec(name=name, description=description,
                        supports=lambda info: info.env_id in OBSTACLE_TRACK_TRAINED_ON,
                        build=partial(_ppo_policy, trained_on=trained_on), checkpoints=CHECKPOINTS,
                        train=partial(ppo.train_baseline, OBSTACLE_TRACK[name]),
                        trained_on=trained_on)


def _benchmarl(algorithm: str, description: str) -> BaselineSpec:
    """A BenchMARL algorithm's actor, trained by ``octobench train``/``sweep`` or by ``python -m
    octobench.integrations.benchmarl --algorithm ALGORITHM --task ID --ship``; it trains on any
    hierarchical id and acts on those with shipped checkpoints."""
    name = f"benchmarl-{algorithm}"
    return BaselineSpec(name=name, description=description,
                        supports=partial(benchmarl_policy.supports, name, CHECKPOINTS),
                        build=benchmarl_policy.build, checkpoints=CHECKPOINTS,
                        train=partial(benchmarl_policy.train, algorithm), trains_on=_hierarchical)


def baseline_specs() -> tuple[BaselineSpec, ...]:
    """The baselines of docs/protocol.md 7, in the order the benchmark runs them."""
    return (
        BaselineSpec(name="random", description="each arm reaches or crawls with probability 1/2",
                     supports=lambda info: True,
                     build=lambda info, ckpt, seed: RandomPolicy(info, RandomConfig(seed=seed))),
        BaselineSpec(name="greedy",
                     description="reach when food is within reach, else crawl (one crawler with > 2 arms)",
                     supports=_hierarchical, build=lambda info, ckpt, seed: GreedyPolicy(info)),
        BaselineSpec(name="q-policy",
                     description="analytic solution of the simplified dynamic program (<= 2 arms)",
                     supports=lambda info: _hierarchical(info) and info.config.n_arms <= Q_MAX_ARMS,
                     build=lambda info, ckpt, seed: QPolicy(info)),
        _ppo("ppo-central", "rsl-rl PPO, joint observation -> joint action"),
        _ppo("ppo-decentral", "rsl-rl PPO, one shared per-arm policy, critic on state()"),
        _ppo("e2e", "rsl-rl PPO, observation -> muscle-activation coefficients + crawl"),
        _ppo_with_obstacles("ppo-central-obstacles", "ppo-central trained among the v1 obstacles "
                            "(static physics), for the v1 obstacle ids"),
        _ppo_with_obstacles("ppo-decentral-obstacles", "ppo-decentral trained among the v1 "
                            "obstacles (static physics), for the v1 obstacle ids"),
        _benchmarl("mappo", "BenchMARL MAPPO (shared actor, critic on state()), sampled"),
        _benchmarl("ippo", "BenchMARL IPPO (shared actor, per-arm critic), sampled"),
        _benchmarl("qmix", "BenchMARL QMIX (shared Q-network, mixer on state()), greedy on Q"),
    )
