"""Ctrl-C on the driver of ``octobench bench --executor ray``: the CLI on a private Ray
cluster, interrupted while a unit blocks, exits with status 130 and keeps what finished;
``--resume`` computes only what is missing. In a module of its own, so that no other cluster is
alive beside the one the CLI starts."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

pytest.importorskip("ray")

from octobench.bench.core.results import EpisodeStore  # noqa: E402

REPO = Path(__file__).resolve().parents[2]
FAULTS = "tests.bench.fault_policies"
ENV_ID = "octobench/forage-1arm-v0"


def test_ctrl_c_on_the_driver_then_resume_redoes_nothing(tmp_path):
    """The CLI on a private Ray cluster, interrupted while a unit blocks; ``--resume`` (here on
    the local executor) computes only what is missing."""
    marker, run = tmp_path / "pid", tmp_path / "run"
    command = [str(Path(sys.executable).parent / "octobench"), "bench", "--envs", ENV_ID, "--policies",
               "greedy", "random", f"{FAULTS}:blocks_once", "--episodes", "5", "--run-id", "run",
               "--results", str(tmp_path)]
    env = {**os.environ, "PYTHONPATH": str(REPO), "OCTOBENCH_TEST_MARKER": str(marker)}
    # SIGINT as a terminal delivers it: a shell's background job (CI) ignores SIGINT, and the
    # ignoring would pass on to the CLI, which then never sees Ctrl-C
    process = subprocess.Popen([*command, "--executor", "ray", "--num-cpus", "2"], env=env,
                               cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                               text=True, preexec_fn=lambda: signal.signal(signal.SIGINT,
                                                                           signal.SIG_DFL))
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and not (
            marker.exists() and len(list((run / "episodes").glob("*.jsonl"))) == 2):
        time.sleep(0.2)
    started = marker.exists() and len(list((run / "episodes").glob("*.jsonl"))) == 2
    process.send_signal(signal.SIGINT)
    try:
        out, _ = process.communicate(timeout=120)
    finally:
        process.kill()  # no stray driver (and its cluster) if it did not stop
    assert started, f"the two short units and the blocking one did not start in 120 s: {out}"
    assert process.returncode == 130, out
    assert "interrupted" in out and "--resume" in out
    files = sorted((run / "episodes").glob("*.jsonl"))
    before = {p: (p.stat().st_mtime_ns, p.read_bytes()) for p in files}
    assert len(before) == 2
    resumed = subprocess.run([*command, "--resume"], env=env, cwd=tmp_path, capture_output=True,
                             text=True, timeout=120)
    assert resumed.returncode == 0, resumed.stdout + resumed.stderr
    assert {p: (p.stat().st_mtime_ns, p.read_bytes()) for p in files} == before
    assert len(EpisodeStore(run).records()) == 15
