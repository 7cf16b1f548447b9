"""Executors (inline, pool, Ray), plans and listings on the real env at the smoke budget."""

import os

import pytest

from tactopt.runner import Plan, PlanError, list_runs, load_plan, make_spec, run_plan, run_specs, train_one
from tactopt.store import RunSpec, RunState, open_store
from tactopt.training import get_budget

SMOKE1 = get_budget("smoke").with_(epochs=1)


def _specs(n, config="A0"):
    return [make_spec("block-rotate-z", config, s, SMOKE1) for s in range(n)]


def _broken():
    """A spec that gets past the store but fails in training (no such env)."""
    good = _specs(1)[0]
    return RunSpec("no-such-task", good.config, 7, good.budget, params=good.params)


def _check_complete(store, rec):
    assert rec.state is RunState.COMPLETE, rec.error
    assert len(rec.result["eval_successes"]) == 50
    assert [e["epoch"] for e in store.epochs(rec.key)] == [0]


def test_make_spec_key_reflects_budget_and_config():
    a = make_spec("block", "A21", 0, "smoke")
    assert a.config == "A21" and a.params["budget"]["epochs"] == 2 and a.params["n_channels"] == 21
    assert a.key != make_spec("block", "A21", 0, get_budget("smoke").with_(epochs=3)).key
    assert a.key != make_spec("block", "A21[Thumb2]", 0, "smoke").key
    assert a.key == make_spec("block", "A21", 0, "smoke").key
    with pytest.raises(ValueError, match="block-rotate-z"):
        make_spec("blok", "A21", 0, "smoke")


def test_pool_isolates_a_failing_job(tmp_path):
    store = open_store(tmp_path / "r.db")
    specs = [_broken(), *_specs(1)]
    recs = run_specs(specs, store, executor="pool", jobs=2, progress=False, tensorboard=False, poll_s=0.2)
    assert recs[0].state is RunState.FAILED and "no-such-task" in recs[0].error
    assert "Traceback" in recs[0].error
    _check_complete(store, recs[1])
    # re-running skips the complete run and retries the failed one
    seen = []
    again = run_specs(
        specs, store, executor="pool", jobs=2, progress=seen.append, tensorboard=False, poll_s=0.2
    )
    assert again[1].finished_at == recs[1].finished_at and again[0].attempts == 2
    assert seen and {j.key for j in seen[-1]} == {s.key for s in specs}
    df = list_runs(store)
    assert sorted(df["state"]) == ["complete", "failed"] and len(df) == 2


def test_pool_records_a_worker_that_dies(tmp_path, monkeypatch):
    store = open_store(tmp_path / "r.db")
    spec = _specs(1)[0]
    # the spawned worker starts a fresh interpreter: make it die there, after claiming the run,
    # through a sitecustomize on its PYTHONPATH. Only in the worker: every other Python started
    # with this PYTHONPATH runs it too (importing mujoco starts one to probe glfw, which would
    # import mujoco again, and so on without end)
    hook = tmp_path / "hook"
    hook.mkdir()
    (hook / "sitecustomize.py").write_text(
        "import os, sys\n"
        "if '--multiprocessing-fork' in sys.argv:\n"
        "    import tactopt.training.run as r\n"
        "    r._train = lambda *a, **k: os._exit(3)\n"
    )
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join([str(hook), os.environ.get("PYTHONPATH", "")]))
    recs = run_specs([spec], store, executor="pool", jobs=1, progress=False, tensorboard=False, poll_s=0.2)
    assert recs[0].state is RunState.FAILED and "exited with code 3" in recs[0].error


def test_inline_resumes_a_run_left_running_by_a_dead_process(tmp_path):
    store = open_store(tmp_path / "r.db")
    spec = _specs(1)[0]
    store.submit(spec)
    import socket
    import subprocess

    dead = subprocess.Popen(["true"])
    dead.wait()
    assert store.claim(spec.key, f"{socket.gethostname()}:{dead.pid}")
    recs = run_specs([spec], store, executor="inline", progress=False, tensorboard=False)
    _check_complete(store, recs[0])
    assert recs[0].attempts == 2


def test_train_one_reports_progress(tmp_path):
    store = open_store(tmp_path / "r.db")
    seen = []
    rec = train_one(
        "block-rotate-z", "A21[Thumb2]", 0, SMOKE1, store, progress=seen.append, tensorboard=False
    )
    _check_complete(store, rec)
    assert seen[-1][0].state is RunState.COMPLETE and seen[-1][0].epochs_done == 1
    assert any(j[0].state is RunState.RUNNING for j in seen)


def test_ray_executor_runs_two_jobs_into_the_store(tmp_path):
    ray = pytest.importorskip("ray")
    store = open_store(tmp_path / "r.db")
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    try:
        recs = run_specs(_specs(2), store, executor="ray", progress=False, tensorboard=False, poll_s=0.2)
    finally:
        ray.shutdown()
    for rec in recs:
        _check_complete(store, rec)
    assert len({r.worker for r in recs}) >= 1


@pytest.mark.parametrize(
    "body, match",
    [
        ('tasks = ["blok"]\nconfigs = ["A21"]\nseeds = 1\nbudget = "smoke"', "unknown task"),
        ('tasks = ["block"]\nconfigs = ["A21[Nose]"]\nseeds = 1\nbudget = "smoke"', "A21\\[Nose\\]"),
        ('tasks = ["block"]\nconfigs = ["A21"]\nseeds = 1\nbudget = "huge"', "unknown budget"),
        ('tasks = ["block"]\nconfigs = ["A21"]\nseeds = 0\nbudget = "smoke"', "positive"),
        ('tasks = ["block"]\nconfigs = ["A21"]\nseeds = [-1]\nbudget = "smoke"', "non-negative"),
        ('tasks = []\nconfigs = ["A21"]\nseeds = 1\nbudget = "smoke"', "tasks is empty"),
        ('tasks = ["block"]\nconfigs = ["A21"]\nseeds = 1\nbudget = "smoke"\nepochs = 3', "unknown keys"),
        ('tasks = ["block"]\nconfigs = ["A21"]\nbudget = "smoke"', "missing keys"),
        ('tasks = ["block"]\nconfigs = ["A21", "A21"]\nseeds = 1\nbudget = "smoke"', "duplicates"),
        ('tasks = ["block"\n', "is malformed"),
    ],
)
def test_bad_plans_are_rejected_before_anything_runs(tmp_path, body, match):
    p = tmp_path / "plan.toml"
    p.write_text(body)
    store = open_store(tmp_path / "r.db")
    with pytest.raises(PlanError, match=match):
        run_plan(p, store, progress=False)
    assert store.runs() == []


def test_plan_from_toml(tmp_path):
    p = tmp_path / "pruning.toml"
    p.write_text(
        'tasks = ["block", "egg"]\nconfigs = ["A92", "A21[Ring2,Thumb2]"]\nseeds = 2\nbudget = "quick"\n'
    )
    plan = load_plan(p)
    assert plan == Plan(("block", "egg"), ("A92", "A21[Ring2,Thumb2]"), (0, 1), "quick", name="pruning")
    specs = plan.specs()
    assert plan.n_runs == len(specs) == 8 and len({s.key for s in specs}) == 8
    assert {s.config for s in specs} == {"A92", "A21[Thumb2,Ring2]"}  # canonical names
