"""BenchMARL on octobench (``octobench.integrations.benchmarl``) and the baselines that load its
exported actors with plain torch (``baselines/benchmarl_policy.py``).

One real MAPPO iteration (60 env steps; one of IPPO, and one of QMIX, one network per arm) trains
on the vectorised task env, exports, loads through the registry's builder and is evaluated by
octobench; the loaded actor must give BenchMARL's own logits (Q-values) and deterministic actions.
"""

from __future__ import annotations

import json
import sys

import numpy as np
import pandas as pd
import pytest
import torch

import octobench
import octobench.envs
from baselines.benchmarl_policy import BenchmarlPolicy
from octobench.bench.core.baselines import baseline
from octobench.envs import EnvInfo, EnvSpec

pytest.importorskip("benchmarl", reason="BenchMARL is not installed (benchmarl extra)")
pytestmark = [pytest.mark.filterwarnings("ignore:PettingZoo in TorchRL is tested:UserWarning"),
              pytest.mark.filterwarnings("ignore::DeprecationWarning"),
              pytest.mark.filterwarnings("ignore:No episode terminated:UserWarning")]

from octobench.integrations import benchmarl as bm  # noqa: E402

ENV_ID = "octobench/forage-2arm-v0"
#: The id the training runs use (the v1 release's).
TRAIN_ID = "octobench/forage-2arm-v1"
#: One tiny iteration: 2 envs x 30 steps, one minibatch pass (QMIX: one optimizer step); episodes
#: of 20 steps end in it.
TINY = {"on_policy_collected_frames_per_batch": 60, "on_policy_n_envs_per_worker": 2,
        "on_policy_n_minibatch_iters": 1, "on_policy_minibatch_size": 60,
        "off_policy_collected_frames_per_batch": 60, "off_policy_n_envs_per_worker": 2,
        "off_policy_n_optimizer_steps": 1, "off_policy_train_batch_size": 60}
EXTRA = "pip install 'octobench[benchmarl]'"


class Recorder:
    """Passes ``act`` through and keeps every observation batch and its actions."""

    def __init__(self, policy) -> None:
        self.policy, self.calls = policy, []

    def act(self, observations: np.ndarray) -> np.ndarray:
        actions = self.policy.act(observations)
        self.calls.append((observations.copy(), actions))
        return actions


@pytest.mark.parametrize(("algorithm", "shared"), [("mappo", True), ("ippo", True), ("qmix", False)])
def test_one_iteration_exports_an_actor_that_octobench_evaluates(tmp_path, algorithm, shared):
    """MAPPO and IPPO with BenchMARL's defaults (one actor for all arms) and QMIX with one network
    per arm, each collecting from one env of 2 episodes (no SerialEnv of copies)."""
    from tensordict import TensorDict
    from torchrl.envs.utils import ExplorationType, set_exploration_type

    from octobench.integrations.torchrl import OctobenchTorchRLEnv

    config = bm.TrainConfig(algorithm=algorithm, env_id=TRAIN_ID, seed=0, max_env_steps=60,
                            max_minutes=None, env={"max_cycles": 20},
                            experiment={**TINY, "share_policy_params": shared})
    trained = bm.train(config, tmp_path)
    collected_from = trained.experiment.env_func()
    assert isinstance(collected_from.base_env, OctobenchTorchRLEnv)
    assert collected_from.batch_size == torch.Size([2])
    stats = json.loads((tmp_path / "train.json").read_text())
    assert stats["stopped_by"] == "max_env_steps" and stats["env_steps"] == 60
    assert stats["iterations"] == 1 and stats["config"]["model"]["num_cells"] == [256, 256]
    curve = (tmp_path / "curves.csv").read_text().splitlines()
    assert curve[0] == "step,env_steps,metric,value"
    logged = {line.split(",")[2] for line in curve[1:] if line.startswith("0,60,")}
    assert {"mean_reward", "food_collected_pct", "net_energy", "wall_s"} <= logged

    name = f"benchmarl-{algorithm}"
    policy = baseline(name).build(EnvInfo.of(TRAIN_ID), tmp_path / "checkpoint.pt", 0)
    assert len(policy.nets) == (1 if shared else 2)
    recorder = Recorder(policy)
    records = octobench.evaluate(recorder, TRAIN_ID, episodes=2, name=name)
    assert set(records["episode_seed"]) == {0, 1} and len(recorder.calls) > 1
    observations = np.concatenate([obs for obs, _ in recorder.calls])
    actions = np.concatenate([a for _, a in recorder.calls])
    assert actions.dtype == np.int64 and actions.shape == observations.shape[:2]
    assert set(np.unique(actions)) <= {0, 1}

    # BenchMARL's own deterministic policy on the same observations: the same logits (Q-values)
    # and argmax actions (what the registered QMIX acts; MAPPO and IPPO sample from those logits).
    td = TensorDict({"arm": TensorDict({"observation": torch.from_numpy(observations)},
                                       batch_size=observations.shape[:2])},
                    batch_size=observations.shape[:1])
    with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
        out = trained.experiment.policy(td)
    output = "action_value" if algorithm == "qmix" else "logits"
    np.testing.assert_allclose(policy.outputs(observations), out["arm", output].numpy(), rtol=0,
                               atol=1e-6)
    greedy = BenchmarlPolicy(tmp_path / "checkpoint.pt", TRAIN_ID, deterministic=True)
    np.testing.assert_array_equal(greedy.act(observations), out["arm", "action"].numpy())
    assert policy.deterministic == (algorithm == "qmix")
    if algorithm == "qmix":
        np.testing.assert_array_equal(actions, out["arm", "action"].numpy())


def test_tasks_cover_every_hierarchical_id_also_one_registered_later(monkeypatch):
    later = "octobench/forage-8arm-v0"
    monkeypatch.setitem(octobench.envs.REGISTRY, later, EnvSpec(
        later, "4arm", config_overrides={"arm_directions_deg": tuple(range(0, 360, 45))}))
    names = {member.name for member in bm.task_enum()}
    assert {"FORAGE_1ARM_V0", "FORAGE_2ARM_V0", "FORAGE_4ARM_V0", "FORAGE_8ARM_V0"} <= names
    assert "FORAGE_1ARM_E2E_V0" not in names
    task = bm.task_enum().FORAGE_8ARM_V0.get_task()
    env = task.get_env_fun(num_envs=2, continuous_actions=False, seed=3, device="cpu")()
    assert env.batch_size == torch.Size([2])
    assert task.group_map(env) == {"arm": [f"arm_{i}" for i in range(8)]}
    assert "state" in task.state_spec(env).keys() and task.max_steps(env) > 0
    # each row draws its own episodes
    first = env.reset()["arm", "observation"]
    assert first.shape[:2] == (2, 8) and not torch.equal(first[0], first[1])
    with pytest.raises(ValueError, match="not a hierarchical id"):
        bm.make_task("octobench/forage-1arm-e2e-v0")


def test_a_missing_extra_names_it(monkeypatch):
    monkeypatch.setitem(sys.modules, "benchmarl", None)  # import benchmarl raises ImportError
    with pytest.raises(ImportError, match=EXTRA.replace("[", r"\[").replace("]", r"\]")):
        bm.make_task(ENV_ID)
    with pytest.raises(ImportError, match="octobench\\[benchmarl\\]"):
        bm.main(["--algorithm", "mappo", "--task", ENV_ID, "--out", "unused"])


def test_a_corrupt_checkpoint_is_named(tmp_path):
    path = tmp_path / "seed_0.pt"
    path.write_bytes(b"not a torch file")
    spec = baseline("benchmarl-qmix")
    with pytest.raises(ValueError, match=f"{path}.*corrupt"):
        spec.build(EnvInfo.of(ENV_ID), path, 0)
    torch.save({"format_version": 1, "kind": "something-else"}, path)
    with pytest.raises(ValueError, match=f"{path}.*BenchMARL policy checkpoint"):
        spec.build(EnvInfo.of(ENV_ID), path, 0)


def test_supports_only_ids_whose_checkpoint_env_has_shipped_checkpoints(tmp_path):
    from baselines import benchmarl_policy

    def supports(env_id: str) -> bool:
        return benchmarl_policy.supports("benchmarl-ippo", tmp_path, EnvInfo.of(env_id))

    assert not supports(ENV_ID)
    (tmp_path / "benchmarl-ippo" / "forage-2arm-v0").mkdir(parents=True)
    (tmp_path / "benchmarl-ippo" / "forage-2arm-v0" / "seed_0.pt").write_bytes(b"")
    assert supports(ENV_ID) and supports("octobench/forage-2arm-dynamic-v0")
    assert not supports("octobench/forage-4arm-v0") and not supports("octobench/forage-1arm-e2e-v0")


def test_octobench_sweep_trains_benchmarl_and_evaluates_what_it_trained(tmp_path):
    """`octobench sweep` drives BenchMARL through the registry's ``train`` (the path of a Ray
    sweep, one unit a task): one MAPPO iteration of BenchMARL's defaults (6,000 env steps), its
    train.json naming both commands, and the benchmark's episodes evaluated from the sweep's own
    checkpoint."""
    from octobench.bench.commands.sweep import SweepConfig, sweep

    config = SweepConfig(policies=("benchmarl-mappo",), envs=(ENV_ID,), seeds=(4,), iterations=1,
                         episodes=2)
    sweep(config, run_id="s", root=tmp_path, progress=False)
    [info_path] = (tmp_path / "s" / "checkpoints" / "benchmarl-mappo").glob("*/*/seed_4/train.json")
    info = json.loads(info_path.read_text())
    assert info["command"] == (f"octobench train --policy benchmarl-mappo --env {ENV_ID} "
                               "--train-seed 4 --iterations 1 --ship")
    assert info["benchmarl_command"] == (f"python -m octobench.integrations.benchmarl --algorithm "
                                         f"mappo --env {ENV_ID} --train-seed 4 --max-env-steps 6000")
    assert (info["env_steps"], info["stopped_by"], info["checkpoint"]) == (6000, "max_env_steps",
                                                                           "checkpoint.pt")
    assert (info_path.parent / "curves.csv").is_file()
    records = json.loads((tmp_path / "s" / "manifest.json").read_text())
    assert records["failed"] == [] and len(records["trainings"]) == 1
    from octobench.bench.core.results import EpisodeStore

    frame = EpisodeStore(tmp_path / "s").frame()
    assert set(frame["train_seed"]) == {4} and set(frame["episode_seed"]) == {0, 1}
    assert set(frame["policy"]) == {"benchmarl-mappo"}


def test_benchmarl_trains_on_any_hierarchical_id_and_names_bad_settings(tmp_path):
    spec = baseline("benchmarl-ippo")
    eight = EnvInfo.of("octobench/forage-8arm-v0")  # no shipped BenchMARL checkpoints
    assert spec.can_train_on(eight) and not spec.supports(eight)
    assert not spec.can_train_on(EnvInfo.of("octobench/forage-1arm-e2e-v0"))
    assert bm.iteration_env_steps("ippo") == 6000 and bm.iteration_env_steps("qmix", TINY) == 60
    with pytest.raises(ValueError, match=r"\['lr'\] are invalid for benchmarl-ippo.*max_minutes"):
        spec.train(env_id=ENV_ID, seed=0, iterations=1, out_dir=tmp_path, progress=False,
                   overrides={"lr": 0.1})
    assert not any(tmp_path.iterdir())  # nothing written


def test_algorithm_config_sets_the_algorithms_fields_and_names_unknown_ones(tmp_path):
    config = bm.TrainConfig(algorithm="mappo", env_id="octobench/forage-2arm-v1",
                            algorithm_config={"entropy_coef": 0.01})
    algorithm = bm._configs(config, tmp_path)[0]
    assert algorithm.entropy_coef == 0.01
    assert "(mappo config overrides {'entropy_coef': 0.01})" in bm.command(config)
    with pytest.raises(ValueError, match=r"unknown MappoConfig fields \['nope'\]"):
        bm._configs(bm.TrainConfig(algorithm="mappo", env_id="octobench/forage-2arm-v1",
                                   algorithm_config={"nope": 1}), tmp_path)


def test_the_reward_and_learning_rate_settings_reach_the_task_and_the_optimiser(tmp_path):
    """``octobench train/sweep --set reward=team --set learning_rate=...``: the task trains on the
    team reward, ExperimentConfig's lr is set, and the command line says both."""
    spec = baseline("benchmarl-mappo")
    result = spec.train(env_id=TRAIN_ID, seed=0, iterations=1, out_dir=tmp_path, progress=False,
                        overrides={"reward": "team", "learning_rate": 1e-3,
                                   "env": {"max_cycles": 20}, "experiment": TINY})
    assert result.stats["reward"] == "team" and result.stats["stopped_by"] == "max_env_steps"
    assert result.config["experiment"]["lr"] == 1e-3
    assert "--reward team --learning-rate 0.001" in result.stats["benchmarl_command"]
    with pytest.raises(ValueError, match=r"TrainConfig.reward = 'all' is invalid"):
        bm.TrainConfig(algorithm="mappo", env_id=TRAIN_ID, reward="all")
    with pytest.raises(ValueError, match=r"TrainConfig.learning_rate = -1 is invalid"):
        bm.TrainConfig(algorithm="mappo", env_id=TRAIN_ID, learning_rate=-1)


def test_a_run_the_clock_stopped_is_a_failed_training(tmp_path):
    """Runs stop by env steps: a clock guard that ends one early makes ``train`` (what
    ``octobench train`` and each sweep training call) raise, so it is recorded as failed."""
    spec = baseline("benchmarl-ippo")
    with pytest.raises(RuntimeError, match=r"stopped by its 1e-06-minute clock at 60 of 120 env "
                                           r"steps: a failed training"):
        spec.train(env_id=TRAIN_ID, seed=0, iterations=2, out_dir=tmp_path, progress=False,
                   overrides={"max_minutes": 1e-6, "env": {"max_cycles": 20}, "experiment": TINY})
    assert bm.TrainConfig(algorithm="ippo", env_id=TRAIN_ID).max_minutes is None  # no clock


def test_a_snapshot_is_the_actor_a_shorter_run_ends_with(tmp_path):
    """``snapshot_at``: the actor exported after the first iteration reaching the asked env steps
    (60 per iteration: 61 -> after 2 of 3), as a 2-iteration run of the same seed exports it."""
    spec = baseline("benchmarl-mappo")
    settings = {"env": {"max_cycles": 20}, "experiment": TINY}
    result = spec.train(env_id=TRAIN_ID, seed=3, iterations=3, out_dir=tmp_path / "a",
                        progress=False, overrides=settings, snapshot_at=(61,))
    [(at, steps, path)] = result.snapshots
    assert (at, steps, path.name) == (61, 120, "snapshot_61.pt")
    shorter = spec.train(env_id=TRAIN_ID, seed=3, iterations=2, out_dir=tmp_path / "b",
                         progress=False, overrides=settings)
    snap, two = (torch.load(p, weights_only=False) for p in (path, shorter.checkpoint))
    assert snap["env_steps"] == 120 == two["env_steps"]
    for mine, theirs in zip(snap["actor_state_dicts"], two["actor_state_dicts"], strict=True):
        assert all(torch.equal(v, theirs[k]) for k, v in mine.items())
    assert BenchmarlPolicy(path, TRAIN_ID).algorithm == "mappo"


def test_the_tuned_settings_of_an_id_apply_before_the_overrides(tmp_path, monkeypatch):
    """``TUNED[(algorithm, id)]`` (the equal tuning protocol's choice) is what ``octobench train``
    trains with on that id; a ``--set`` override still wins; other ids keep BenchMARL's defaults."""
    monkeypatch.setitem(bm.TUNED, ("mappo", TRAIN_ID), {"reward": "team", "learning_rate": 1e-3})
    spec = baseline("benchmarl-mappo")
    tiny = {"env": {"max_cycles": 20}, "experiment": TINY}
    tuned = spec.train(env_id=TRAIN_ID, seed=0, iterations=1, out_dir=tmp_path / "a",
                       progress=False, overrides=tiny)
    assert (tuned.stats["reward"], tuned.config["experiment"]["lr"]) == ("team", 1e-3)
    mine = spec.train(env_id=TRAIN_ID, seed=0, iterations=1, out_dir=tmp_path / "b",
                      progress=False, overrides={**tiny, "reward": "own"})
    assert (mine.stats["reward"], mine.config["experiment"]["lr"]) == ("own", 1e-3)
    other = spec.train(env_id=ENV_ID, seed=0, iterations=1, out_dir=tmp_path / "c",
                       progress=False, overrides=tiny)
    assert (other.stats["reward"], other.config["experiment"]["lr"]) == ("own", 5e-5)


@pytest.mark.parametrize("algorithm", ["mappo", "qmix"])
def test_an_interrupted_run_resumes_where_it_stopped_bit_for_bit(tmp_path, monkeypatch, algorithm):
    """A run stopped in its 4th iteration (Ctrl-C) and started again on its directory continues
    from the state saved before that iteration's collection, and ends with the actor, the
    snapshot and the curves (all but the clocks) of the same run never stopped. QMIX: its replay
    buffer, target network and annealing epsilon come back too."""
    from octobench.integrations import benchmarl_resume
    from octobench.integrations.benchmarl_task import SnapshotCallback

    monkeypatch.setattr(benchmarl_resume, "EVERY_S", 0.0)  # save before every iteration
    spec = baseline(f"benchmarl-{algorithm}")

    def run(name: str):
        return spec.train(env_id=TRAIN_ID, seed=3, iterations=5, out_dir=tmp_path / name,
                          progress=False, overrides={"env": {"max_cycles": 20}, "experiment": TINY},
                          snapshot_at=(61,))

    whole = run("whole")
    original = SnapshotCallback.on_train_end

    def stop_in_the_fourth(self, training_td, group):
        original(self, training_td, group)
        if self.experiment.n_iters_performed == 3:
            raise KeyboardInterrupt

    monkeypatch.setattr(SnapshotCallback, "on_train_end", stop_in_the_fourth)
    with pytest.raises(KeyboardInterrupt):
        run("cut")
    assert (tmp_path / "cut" / "resume.pt").is_file() and not (tmp_path / "cut" / "checkpoint.pt").exists()
    monkeypatch.setattr(SnapshotCallback, "on_train_end", original)
    resumed = run("cut")
    assert (resumed.stats["resumed"], whole.stats["resumed"]) == (1, 0)
    assert not (tmp_path / "cut" / "resume.pt").exists()
    for mine, theirs in ((resumed.checkpoint, whole.checkpoint),
                         (resumed.snapshots[0][2], whole.snapshots[0][2])):
        a, b = (torch.load(p, weights_only=False)["actor_state_dicts"] for p in (mine, theirs))
        for x, y in zip(a, b, strict=True):
            assert x.keys() == y.keys() and all(torch.equal(x[k], y[k]) for k in x)
    curves = [pd.read_csv(tmp_path / name / "curves.csv") for name in ("cut", "whole")]
    clocks = [c["metric"].str.contains("time") | c["metric"].isin(["wall_s", "iteration_s"])
              for c in curves]
    kept = [c[~t].reset_index(drop=True) for c, t in zip(curves, clocks, strict=True)]
    assert len(kept[0]) > 5 * 10 and sorted(set(kept[0]["step"])) == [0, 1, 2, 3, 4]
    pd.testing.assert_frame_equal(kept[0], kept[1])
