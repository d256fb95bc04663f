"""The executors of ``octobench bench``: Ray gives the records the local run gives, a
run resumes across executors, a unit that raises is reported while the others complete, a worker
killed mid-unit is retried. On a real local Ray cluster (``ray.init`` with two CPUs); Ctrl-C on
the driver is in test_ray_interrupt.py and the multi-node case (``ray start``) in
test_ray_cluster.py, each without another cluster alive beside it."""

from __future__ import annotations

import os
import signal
import sys
import threading
import time
from pathlib import Path

import pytest

ray = pytest.importorskip("ray")

from octobench import cli  # noqa: E402
from octobench.bench.core.executors import (  # noqa: E402
    LocalExecutor,
    MissingExtraError,
    RayExecutor,
    make_executor,
)
from octobench.bench.core.results import EpisodeStore, read_manifest  # noqa: E402
from octobench.bench.core.runner import BenchConfig, run_bench  # noqa: E402
from octobench.testing import assert_same_records  # noqa: E402

REPO = Path(__file__).resolve().parents[2]
FAULTS = "tests.bench.fault_policies"
ENVS = ("octobench/forage-1arm-v0", "octobench/forage-2arm-v0")
CONFIG = BenchConfig(envs=ENVS, policies=("greedy", "random", "ppo-central"), episodes=10,
                     train_seeds=(0, 1))


def test_ray_gives_the_local_records(cluster, tmp_path):
    local, _, _ = run_bench(CONFIG, tmp_path / "local", progress=False)
    remote, manifest, _ = run_bench(CONFIG, tmp_path / "ray", progress=False,
                                    executor=RayExecutor())
    assert len(local.records()) == 10 * 8
    assert_same_records(remote.records(), local.records())
    assert manifest["executor"] == "ray" and manifest["cluster_cpus"] == 2
    assert manifest["failed"] == []
    assert read_manifest(tmp_path / "local")["executor"] == "local"


class Interrupted(LocalExecutor):
    """The local executor, with Ctrl-C after ``after`` units."""

    def __init__(self, after: int) -> None:
        self.after = after

    def map(self, fn, items, args):
        for count, pair in enumerate(super().map(fn, items, args)):
            if count == self.after:
                raise KeyboardInterrupt
            yield pair


def test_a_run_started_locally_finishes_on_ray(cluster, tmp_path):
    with pytest.raises(KeyboardInterrupt):
        run_bench(CONFIG, tmp_path / "run", progress=False, executor=Interrupted(after=3))
    files = sorted((tmp_path / "run" / "episodes").glob("*.jsonl"))
    assert len(files) == 3
    before = {p: (p.stat().st_mtime_ns, p.read_bytes()) for p in files}
    store, _, _ = run_bench(CONFIG, tmp_path / "run", resume=True, progress=False,
                            executor=RayExecutor())
    assert {p: (p.stat().st_mtime_ns, p.read_bytes()) for p in files} == before  # not redone
    full, _, _ = run_bench(CONFIG, tmp_path / "full", progress=False)
    assert_same_records(store.records(), full.records())


@pytest.mark.parametrize("executor", ["local", "ray"])
def test_a_unit_that_raises_is_reported_and_the_others_complete(cluster, tmp_path, capsys, executor):
    run = tmp_path / "run"
    with pytest.raises(SystemExit) as exit_info:
        cli.main(["bench", "--envs", ENVS[0], "--policies", "greedy", f"{FAULTS}:exploding",
                  "--episodes", "3", "--run-id", "run", "--results", str(tmp_path),
                  "--executor", executor])
    assert exit_info.value.code == 1
    out = capsys.readouterr().out
    assert f"FAILED: {ENVS[0]}|{FAULTS}:exploding|-1: RuntimeError: this policy explodes" in out
    assert "1 unit(s) failed" in out and "--resume" in out
    assert "| greedy" in out                                     # the others' tables are printed
    manifest = read_manifest(run)
    assert [f["unit"] for f in manifest["failed"]] == [f"{ENVS[0]}|{FAULTS}:exploding|-1"]
    assert set(EpisodeStore(run).frame()["policy"]) == {"greedy"}


def test_a_killed_worker_is_retried_and_the_records_are_unchanged(cluster, tmp_path):
    marker = tmp_path / "pid"
    policy = f"{FAULTS}:blocks_once"
    config = BenchConfig(envs=ENVS[:1], policies=(policy,), episodes=5,
                         checkpoints={f"{policy}|{ENVS[0]}|0": str(marker)})
    killed = []

    def kill_when_blocked() -> None:
        deadline = time.monotonic() + 120
        while not marker.exists() and time.monotonic() < deadline:
            time.sleep(0.1)
        time.sleep(0.5)
        pid = int(marker.read_text())
        os.kill(pid, signal.SIGKILL)
        killed.append(pid)

    thread = threading.Thread(target=kill_when_blocked, daemon=True)
    thread.start()
    store, manifest, _ = run_bench(config, tmp_path / "ray", progress=False, executor=RayExecutor())
    thread.join()
    assert killed and killed[0] != os.getpid()                   # a Ray worker, not this process
    assert manifest["failed"] == []
    local, _, _ = run_bench(config, tmp_path / "local", progress=False)  # marker exists: no block
    assert len(store.records()) == 5
    assert_same_records(store.records(), local.records())


def test_executor_arguments_are_checked():
    with pytest.raises(ValueError, match="executor = 'dask' is invalid"):
        make_executor("dask")
    with pytest.raises(ValueError, match="--address 'auto' is for --executor ray"):
        make_executor("local", "auto")
    with pytest.raises(ValueError, match="--num-cpus 2 sizes the private cluster"):
        make_executor("ray", "auto", 2)


def test_without_ray_the_error_names_the_extra(monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "ray", None)               # import ray raises ImportError
    with pytest.raises(MissingExtraError, match=r"pip install 'octobench\[ray\]'"):
        make_executor("ray")
    with pytest.raises(SystemExit, match=r"needs Ray: pip install 'octobench\[ray\]'"):
        cli.main(["bench", "--envs", ENVS[0], "--policies", "greedy", "--executor", "ray"])
