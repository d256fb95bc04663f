"""Fixtures of the benchmark's tests."""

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
    id), each once."""
    ids = [path.stem.replace("__", "/") for path in sorted(committed_leaderboards().glob("*.csv"))]
    return sorted({committed_run(env_id) for env_id in ids})
