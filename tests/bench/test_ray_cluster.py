"""``octobench bench --executor ray --address HOST:PORT`` on a real two-node cluster:
a head node and a second node started with ``ray start`` on 127.0.0.1, one Ray worker killed by
its pid mid-unit; the run completes with the records a local run gives. The test stops the
cluster (``ray stop``)."""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

pytest.importorskip("ray")

from octobench.bench.core.results import EpisodeStore, read_manifest  # noqa: E402
from octobench.bench.core.runner import BenchConfig, run_bench  # noqa: E402
from octobench.testing import assert_same_records  # noqa: E402

REPO = Path(__file__).resolve().parents[2]
BIN = Path(sys.executable).parent
ENV_ID = "octobench/forage-1arm-v0"
POLICIES = ("greedy", "random", "tests.bench.fault_policies:blocks_once")


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def kill_when_blocked(marker: Path, killed: list[int]) -> None:
    deadline = time.monotonic() + 180
    while not marker.exists() and time.monotonic() < deadline:
        time.sleep(0.1)
    if marker.exists():
        time.sleep(0.5)
        killed.append(int(marker.read_text()))
        os.kill(killed[-1], signal.SIGKILL)


def test_two_nodes_and_a_killed_worker_give_the_local_records(tmp_path):
    marker, run = tmp_path / "pid", tmp_path / "run"
    address = f"127.0.0.1:{free_port()}"
    env = {**os.environ, "PYTHONPATH": str(REPO), "OCTOBENCH_TEST_MARKER": str(marker),
           "RAY_USAGE_STATS_ENABLED": "0"}
    start = [str(BIN / "ray"), "start", "--num-cpus=1", "--disable-usage-stats"]
    try:
        subprocess.run([*start, "--head", "--node-ip-address=127.0.0.1",
                        f"--port={address.split(':')[1]}", "--include-dashboard=false"],
                       env=env, check=True, capture_output=True, timeout=120)
        subprocess.run([*start, f"--address={address}"], env=env, check=True,
                       capture_output=True, timeout=120)
        killed: list[int] = []
        killer = threading.Thread(target=kill_when_blocked, args=(marker, killed), daemon=True)
        killer.start()
        done = subprocess.run([str(BIN / "octobench"), "bench", "--envs", ENV_ID, "--policies",
                               *POLICIES, "--episodes", "5", "--run-id", "run", "--results",
                               str(tmp_path), "--executor",
                               "ray", "--address", address], env=env, cwd=tmp_path,
                              capture_output=True, text=True, timeout=300)
        killer.join()
    finally:
        subprocess.run([str(BIN / "ray"), "stop", "--force"], env=env, capture_output=True,
                       timeout=120)
    assert done.returncode == 0, done.stdout + done.stderr
    assert killed, "the blocking unit never started"
    manifest = read_manifest(run)
    assert manifest["executor"] == "ray" and manifest["address"] == address
    assert manifest["cluster_cpus"] == 2 and manifest["failed"] == []
    os.environ["OCTOBENCH_TEST_MARKER"] = str(marker)  # exists now: the policy does not block
    try:
        local, _, _ = run_bench(BenchConfig(envs=(ENV_ID,), policies=POLICIES, episodes=5),
                                tmp_path / "local", progress=False)
    finally:
        del os.environ["OCTOBENCH_TEST_MARKER"]

    assert len(local.records()) == 15
    assert_same_records(EpisodeStore(run).records(), local.records())
