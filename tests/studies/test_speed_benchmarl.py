"""``octobench speed benchmarl`` (:mod:`octobench.studies.speed_benchmarl`), on tiny iterations:
both runs collect the same frames per iteration, the figures are BenchMARL's own timers, the VMAS
run takes the octobench run's ExperimentConfig, and the command prints one JSON object."""

from __future__ import annotations

import functools
import json

import pytest

pytest.importorskip("benchmarl", reason="BenchMARL is not installed (benchmarl extra)")
pytest.importorskip("vmas", reason="VMAS is not installed (dev dependencies)")
pytestmark = [pytest.mark.filterwarnings("ignore::DeprecationWarning"),
              pytest.mark.filterwarnings("ignore:No episode terminated:UserWarning")]

from octobench import cli  # noqa: E402
from octobench.studies import speed_benchmarl as sb  # noqa: E402

#: Iterations of 60 frames and one minibatch pass, so that both runs take seconds.
TINY = {"on_policy_collected_frames_per_batch": 60, "on_policy_n_minibatch_iters": 1,
        "on_policy_minibatch_size": 60}


def test_both_runs_collect_the_same_frames_and_report_benchmarls_timers(tmp_path):
    result = sb.speed_benchmarl(envs_per_worker=3, iterations=2, env_id="octobench/forage-2arm-v1",
                                experiment=TINY)
    assert result["envs_per_worker"] == 3 and result["frames_per_iteration"] == 60
    for side in ("octobench", "vmas"):
        figures = result[side]
        assert figures["frames_per_iteration"] == 60
        assert len(figures["iteration_s"]) == len(figures["collection_s"]) == 2
        assert all(c <= i for c, i in zip(figures["collection_s"], figures["iteration_s"], strict=True))
        assert figures["frames_per_s"] == pytest.approx(120 / sum(figures["iteration_s"]))
        assert 0 < figures["collection_share"] < 1
    assert result["frames_per_s_ratio"] == pytest.approx(
        result["octobench"]["frames_per_s"] / result["vmas"]["frames_per_s"])
    assert result["collection_speedup"] == pytest.approx(
        sum(result["vmas"]["collection_s"]) / sum(result["octobench"]["collection_s"]))
    assert result["targets_met"] == (result["frames_per_s_ratio"] >= 1.0
                                     and result["octobench"]["collection_share"] <= 0.25)
    with pytest.raises(ValueError, match=r"envs_per_worker = 0 is invalid"):
        sb.speed_benchmarl(envs_per_worker=0)


def test_the_vmas_run_takes_the_octobench_runs_experiment_config(tmp_path):
    from benchmarl.experiment import ExperimentConfig

    default = ExperimentConfig.get_from_yaml()
    recorded = {"experiment": {"loggers": ["csv"], "evaluation": False, "render": True,
                               "adam_extra_kwargs": "{}", "save_folder": "elsewhere"},
                "algorithm": {}, "model": {}, "critic_model": {}}
    config = sb._experiment_config(recorded["experiment"], tmp_path)
    assert (config.loggers, config.evaluation, config.render) == (["csv"], False, default.render)
    assert config.save_folder == str(tmp_path) and config.adam_extra_kwargs == {}
    with pytest.raises(ValueError, match="adam_extra_kwargs of the octobench run"):
        sb._experiment_config({"adam_extra_kwargs": "{'foo': 1}"}, tmp_path)
    with pytest.raises(ValueError, match=r"algorithm config differs .* \['clip_epsilon'\]"):
        sb._check_defaults({**recorded, "algorithm": {"clip_epsilon": 0.5}})


def test_the_command_prints_one_json_object(monkeypatch, capsys):
    monkeypatch.setattr(sb, "speed_benchmarl", functools.partial(
        sb.speed_benchmarl, iterations=1, env_id="octobench/forage-2arm-v1", experiment=TINY))
    cli.main(["speed", "benchmarl", "--envs-per-worker", "2", "--json"])
    result = json.loads(capsys.readouterr().out)
    assert result["envs_per_worker"] == 2 and result["iterations"] == 1
    assert result["frames_per_s_ratio_after_first"] is None
