"""The pinned numeric mode of training (docs/protocol.md, "What rebuilds bit for bit")."""

import json
import os
import subprocess
import sys

import pytest

from baselines.ppo import load_checkpoint
from octobench import numeric_mode
from octobench.numeric_mode import MODE, PINNED_ENV, why_not_reproducible

#: What a child process reports of its numeric mode.
REPORT = ("import json; from octobench import numeric_mode; numeric_mode.ensure(); "
          "import torch; print(json.dumps(numeric_mode.describe()))")


def _child(extra: dict[str, str], code: str = REPORT) -> dict:
    env = {k: v for k, v in os.environ.items() if k not in PINNED_ENV and k != numeric_mode.SWITCH}
    out = subprocess.run([sys.executable, "-c", code], env={**env, **extra}, check=True,
                         capture_output=True, text=True)
    return json.loads(out.stdout.splitlines()[-1])


def test_mismatched_names_each_pinned_variable_not_at_its_value():
    assert numeric_mode.mismatched(dict(PINNED_ENV)) == {}
    env = {**PINNED_ENV, "ATEN_CPU_CAPABILITY": "avx2"}
    del env["MKL_CBWR"]
    assert numeric_mode.mismatched(env) == {"ATEN_CPU_CAPABILITY": "avx2", "MKL_CBWR": None}


@pytest.mark.parametrize("forced", [{}, {"ATEN_CPU_CAPABILITY": "avx2", "MKL_CBWR": "AUTO",
                                         "OMP_NUM_THREADS": "2"}])
def test_ensure_reexecutes_into_the_pinned_mode_before_torch_loads(forced):
    report = _child(forced)
    assert report["mode"] == MODE
    assert report["env"] == PINNED_ENV
    assert report["torch_cpu_capability"] == "DEFAULT"
    assert report["cpu"] and report["machine"]


def test_the_native_switch_runs_as_the_machine_would():
    report = _child({numeric_mode.SWITCH: "native"})
    assert report["mode"] == "native"
    assert report["env"]["MKL_CBWR"] is None


def test_a_process_that_set_the_variables_after_it_started_is_not_pinned():
    code = ("import os; from octobench import numeric_mode; os.environ.update(numeric_mode.PINNED_ENV); "
            "import json, torch; print(json.dumps(numeric_mode.describe()))")
    assert _child({}, code)["mode"] == "native"


def test_why_not_reproducible_names_what_differs_and_accepts_another_cpu():
    here = {"mode": MODE, "machine": "x86_64", "torch": "2.13.0+cpu", "blas": "MKL 2024.2",
            "cpu": "AMD EPYC"}
    assert why_not_reproducible({**here, "cpu": "Intel(R) Xeon(R)"}, here) is None
    assert "no numeric mode" in why_not_reproducible(None, here)
    assert "'native'" in why_not_reproducible(here, {**here, "mode": "native"})
    assert "this run has None" in why_not_reproducible(here, {**here, "blas": None})
    assert "aarch64" in why_not_reproducible(here, {**here, "machine": "aarch64"})


def test_octobench_train_runs_pinned_and_records_the_mode_and_cpu(tmp_path):
    env = {k: v for k, v in os.environ.items() if k not in PINNED_ENV}
    subprocess.run([sys.executable, "-c", "from octobench.cli import main; main()", "train", "e2e",
                    "octobench/forage-1arm-e2e-v0", "--iterations", "1", "--out", str(tmp_path)],
                   env={**env, "ATEN_CPU_CAPABILITY": "avx2"}, check=True, capture_output=True)
    recorded = json.loads((tmp_path / "train.json").read_text())["numeric_mode"]
    assert recorded["mode"] == MODE and recorded["torch_threads"] == 1
    assert recorded["cpu"] == numeric_mode.cpu_model()
    # plain values only: the checkpoint, which holds them too, loads with weights_only
    assert load_checkpoint(tmp_path / "checkpoint.pt")["stats"]["numeric_mode"] == recorded


RAY_DRIVER = """
import json
from octobench import numeric_mode
numeric_mode.ensure()
from octobench.bench.core.executors import RayExecutor

def report():
    import torch
    from octobench import numeric_mode
    return numeric_mode.describe()

executor = RayExecutor(num_cpus=1)
try:
    [(_, outcome)] = executor.map(report, [0], lambda item: ())
    print(json.dumps({"error": outcome.error, "worker": outcome.value,
                      "worker_env": executor.describe()["worker_env"]}))
finally:
    executor.close()
"""


def test_the_ray_workers_of_a_pinned_driver_run_pinned():
    pytest.importorskip("ray")
    report = _child({"ATEN_CPU_CAPABILITY": "avx2"}, RAY_DRIVER)
    assert report["error"] is None
    assert report["worker_env"] == PINNED_ENV
    assert report["worker"]["mode"] == MODE
    assert report["worker"]["torch_cpu_capability"] == "DEFAULT"
