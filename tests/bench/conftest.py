"""Fixtures of the benchmark's tests."""

import csv
from pathlib import Path

import pytest

from octobench.bench.report.leaderboard import committed_leaderboards, committed_run


@pytest.fixture(scope="module")
def cluster():
    """A private local Ray cluster with 2 CPUs for the module; the executors join it."""
    ray = pytest.importorskip("ray")
    ray.init(address="local", num_cpus=2, include_dashboard=False, log_to_driver=False,
             configure_logging=False)
    yield
    ray.shutdown()


@pytest.fixture(scope="session")
def committed_runs() -> list[Path]:
    """The committed runs behind the committed leaderboards (``committed_run`` of each board's
    rows: a board may cite several runs), each once."""
    runs = set()
    for path in sorted(committed_leaderboards().glob("*.csv")):
        with path.open(newline="") as handle:
            policies = [row["policy"] for row in csv.DictReader(handle)]
        runs |= {committed_run(path.stem.replace("__", "/"), policy) for policy in policies}
    return sorted(runs)
