import pytest


@pytest.fixture(scope="module")
def cluster():
    """A private local Ray cluster with 2 CPUs for the module; the executors join it."""
    ray = pytest.importorskip("ray")
    ray.init(address="local", num_cpus=2, include_dashboard=False, log_to_driver=False,
             configure_logging=False)
    yield
    ray.shutdown()
