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


def _load_benchmark(name: str):
    """The module of ``benchmarks/<name>.py`` (benchmarks/ is a folder of scripts, not a package)."""
    import importlib.util
    from pathlib import Path

    path = Path(__file__).resolve().parents[1] / "benchmarks" / f"{name}.py"
    spec = importlib.util.spec_from_file_location(name, path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.fixture(scope="session")
def load_benchmark():
    """``load_benchmark(name)``: a benchmark script's module, for testing its functions."""
    return _load_benchmark


@pytest.fixture(scope="session")
def smoke_conditioned_policy(tmp_path_factory):
    """The policy file of a smoke-budget run on block-rotate-z conditioned on every subset of
    A21 (seconds), trained once per session for the tests that act with a real policy."""
    import tactopt.cli as cli
    from tactopt.store import open_store
    from tactopt.training.policy import policy_path

    store = tmp_path_factory.mktemp("conditioned") / "s.db"
    args = ["train", "--task", "block-rotate-z", "--config", "A21", "--conditioned", "--budget", "smoke"]
    assert cli.main([*args, "--store", str(store), "--env-procs", "1"]) == 0
    st = open_store(store)
    (rec,) = st.runs(state="complete")
    path = policy_path(rec, st)
    st.close()
    return path
