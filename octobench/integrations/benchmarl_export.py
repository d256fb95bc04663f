"""What a BenchMARL run leaves behind (:mod:`octobench.integrations.benchmarl`): the trained actor
as a plain-torch checkpoint (:func:`export_policy`, read by ``baselines/benchmarl_policy.py``
without BenchMARL), the learning curves in octobench's long format (:func:`curves_csv`), and the
copy of both into the baseline ``benchmarl-<algorithm>``'s checkpoints (:func:`ship`).
"""

from __future__ import annotations

import io
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from octobench.files import atomic_write_bytes, atomic_write_text

#: The exported checkpoint (:func:`export_policy`), read by ``baselines/benchmarl_policy.py``.
CHECKPOINT_KIND, FORMAT_VERSION = "octobench-benchmarl", 1
#: BenchMARL's output key of each algorithm's actor network: logits, or per-action Q-values.
OUTPUTS = {"mappo": "logits", "ippo": "logits", "qmix": "action_value"}


#: BenchMARL's CSV scalars also written under octobench's curve names (commands.summary.binned_curves).
CURVE_ALIASES = {"collection_reward_episode_reward_mean": "mean_reward",
                 "collection_octobench_food_collected_pct": "food_collected_pct",
                 "collection_octobench_net_energy": "net_energy"}


def curves_csv(experiment_folders: Sequence[Path], rows: list[dict]) -> str:
    """``curves.csv``: every BenchMARL CSV scalar (``<folder>/<name>/scalars/*.csv``, lines
    ``iteration,value``) and our per-iteration env steps and wall time, long format. A resumed
    run logged into one folder per start (in order): an iteration logged twice, before a stop
    and again after, keeps its later row."""
    import pandas as pd

    env_steps = {r["step"]: r["env_steps"] for r in rows}
    frames = [pd.DataFrame([{"step": r["step"], "metric": m, "value": r[m]} for r in rows
                            for m in ("wall_s", "iteration_s")], columns=["step", "metric", "value"])]
    for folder in experiment_folders:
        for path in sorted(Path(folder).glob("*/scalars/*.csv")):
            for name in (path.stem, CURVE_ALIASES.get(path.stem)):
                if name is not None:
                    frame = pd.read_csv(path, header=None, names=["step", "value"])
                    frames.append(frame.assign(metric=name)[["step", "metric", "value"]])
    curve = pd.concat(frames, ignore_index=True).drop_duplicates(["step", "metric"], keep="last")
    curve = curve[curve["step"].isin(env_steps)]  # an iteration cut short by the budget logs no row
    curve.insert(1, "env_steps", curve["step"].map(env_steps).astype(int))
    return curve.sort_values(["step", "metric"], kind="stable").to_csv(index=False)


def export_policy(experiment: Any, path: Path, *, algorithm: str, env_id: str, seed: int,
                  stats: Mapping[str, Any]) -> Path:
    """Write the experiment's actor as a plain-torch checkpoint (no BenchMARL needed to load):
    one ``nn.Sequential`` state dict (``0.weight``, ``0.bias``, ``2.weight``, ...: Linear layers,
    the activation between them) per distinct network, one if the arms share parameters, else
    one per arm, with the layer sizes, the activation's ``torch.nn`` class name, the output
    (``logits`` or ``action_value``: the greedy action is the argmax) and the run's identity."""
    import torch
    from benchmarl.models import Mlp

    models = [m for m in experiment.policy.modules() if isinstance(m, Mlp)]
    if len(models) != 1:
        raise ValueError(f"expected one MLP actor in the policy, found {len(models)}")
    config = experiment.model_config
    if config.layer_class is not torch.nn.Linear or config.norm_class is not None \
            or config.activation_kwargs:
        raise ValueError("export_policy supports plain MLPs (Linear layers, no norm layers, an "
                         "activation without arguments)")
    multi = models[0].mlp
    linear = [m for m in multi.get_stateful_net(copy=True).modules() if isinstance(m, torch.nn.Linear)]
    nets = 1 if multi.share_params else multi.n_agents
    state_dicts = []
    for a in range(nets):
        state = {}
        for j, layer in enumerate(linear):
            weight, bias = layer.weight.detach(), layer.bias.detach()
            state[f"{2 * j}.weight"] = (weight if multi.share_params else weight[a]).clone()
            state[f"{2 * j}.bias"] = (bias if multi.share_params else bias[a]).clone()
        state_dicts.append(state)
    sizes = [linear[0].in_features, *(layer.out_features for layer in linear)]
    payload = {"format_version": FORMAT_VERSION, "kind": CHECKPOINT_KIND, "algorithm": algorithm,
               "env_id": env_id, "seed": seed, "env_steps": int(stats["env_steps"]),
               "output": OUTPUTS[algorithm], "layer_sizes": sizes,
               "activation": config.activation_class.__name__, "share_params": multi.share_params,
               "n_agents": multi.n_agents, "actor_state_dicts": state_dicts, "stats": dict(stats)}
    buffer = io.BytesIO()
    torch.save(payload, buffer)
    return atomic_write_bytes(path, buffer.getvalue())


def ship(out_dir: Path, algorithm: str, env_id: str, seed: int) -> Path:
    """Copy a run's checkpoint, ``train.json`` and ``curves.csv`` to the baseline
    ``benchmarl-<algorithm>``'s ``seed_<s>.pt``, ``.json`` and ``.curves.csv``."""
    from octobench.bench.core.baselines import baseline

    target = baseline(f"benchmarl-{algorithm}").checkpoint_path(env_id, seed)
    target.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_bytes(target, (out_dir / "checkpoint.pt").read_bytes())
    atomic_write_text(target.with_suffix(".json"), (out_dir / "train.json").read_text())
    atomic_write_text(target.with_name(f"seed_{seed}.curves.csv"), (out_dir / "curves.csv").read_text())
    return target


