import os

os.environ.setdefault("MPLBACKEND", "Agg")

import pytest  # noqa: E402  (after the backend is chosen)


@pytest.fixture(scope="module")
def ray_cluster():
    """A one-CPU local Ray instance for a module's tests (skipped where Ray is missing or
    cannot start), shut down after the module."""
    ray = pytest.importorskip("ray")
    try:
        ray.init(num_cpus=1, include_dashboard=False, log_to_driver=False)
    except Exception as e:  # no local cluster can start here
        pytest.skip(f"ray.init failed: {e!r}")
    yield
    ray.shutdown()
