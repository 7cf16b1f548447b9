"""Spec hands outside the process that loaded the spec: the spec's content hash in the run key,
the spec files in the run options, a spawned pool worker registering the hand itself."""

from __future__ import annotations

import pytest

from tactopt import hands as hands_mod
from tactopt.envs import TASKS
from tactopt.envs.spec_tasks import ensure_spec_task
from tactopt.hands import HandError, get_hand
from tactopt.hands.spec import load_hand_spec
from tactopt.runner import PoolExecutor, RunOptions, load_plan, make_spec, run_plan
from tactopt.store import RunState, open_store

CONFIG = "A9[Thumb4,Palm]"


def _forget(monkeypatch, name="tiny"):
    """This process as a fresh worker sees it: neither the hand nor its task registered."""
    monkeypatch.delitem(hands_mod._HANDS, name, raising=False)
    monkeypatch.delitem(TASKS, f"{name}-cube", raising=False)


def test_the_key_carries_the_specs_content_and_builtin_keys_do_not(tiny_dir):
    from tactopt.envs.spec_tasks import register_cube_task

    task = register_cube_task(load_hand_spec(tiny_dir / "tiny.toml")).name
    spec = make_spec(task, CONFIG, 0, "smoke")
    assert spec.params["hand_spec"] == get_hand("tiny").digest
    assert make_spec(task, CONFIG, 0, "smoke").key == spec.key  # loading again: same key
    # an edited model is another hand, so another run
    (tiny_dir / "tiny.xml").write_text((tiny_dir / "tiny.xml").read_text().replace('kp="1"', 'kp="2"'))
    register_cube_task(load_hand_spec(tiny_dir / "tiny.toml"))
    assert make_spec(task, CONFIG, 0, "smoke").key != spec.key
    for t in ("allegro-cube", "leap-cube", "block"):
        assert "hand_spec" not in make_spec(t, "A0", 0, "smoke").params


def test_options_carry_the_registered_spec_files(tiny_dir):
    load_hand_spec(tiny_dir / "tiny.toml")
    job = RunOptions(hand_specs=["extra.toml"]).resolved(str(tiny_dir / "art"), 1)
    assert job.hand_specs[0] == "extra.toml"
    assert str((tiny_dir / "tiny.toml").resolve()) in job.hand_specs


def test_a_worker_registers_the_spec_whose_hash_matches(tiny_dir, monkeypatch):
    from tactopt.envs.spec_tasks import register_cube_task

    task = register_cube_task(load_hand_spec(tiny_dir / "tiny.toml")).name
    params = make_spec(task, CONFIG, 0, "smoke").params
    _forget(monkeypatch)
    spec_file = str(tiny_dir / "tiny.toml")
    with pytest.raises(HandError, match="none given"):
        ensure_spec_task(task, params, [])
    ensure_spec_task(task, params, ["missing.toml", spec_file])
    assert TASKS[task].hand == "tiny" and get_hand("tiny").digest == params["hand_spec"]
    # the spec edited since the run was submitted: not the run's hand, said so
    _forget(monkeypatch)
    (tiny_dir / "tiny.toml").write_text((tiny_dir / "tiny.toml").read_text() + "# edited\n")
    with pytest.raises(HandError, match=r"sha256 .*not loaded.*tiny\.toml \(hand 'tiny', sha256"):
        ensure_spec_task(task, params, [spec_file])
    assert task not in TASKS


def test_a_plan_of_a_spec_hand_trains_in_a_spawned_pool_worker(tiny_dir, monkeypatch):
    """`tactopt run` with the pool: the worker process starts without the spec hand."""
    monkeypatch.chdir(tiny_dir)  # MuJoCo would write MUJOCO_LOG.TXT into the cwd
    (tiny_dir / "plan.toml").write_text(
        f'tasks = ["tiny.toml"]\nconfigs = ["{CONFIG}"]\nseeds = 1\nbudget = "smoke"\n'
    )
    plan = load_plan(tiny_dir / "plan.toml")
    assert plan.tasks == ("tiny-cube",)
    store = open_store(tiny_dir / "s.db")
    options = RunOptions(executor="pool", jobs=1, env_procs=1, tensorboard=False, poll_s=0.2)
    assert PoolExecutor.kind.value == options.executor.value
    (rec,) = run_plan(plan, store, options)
    assert rec.state is RunState.COMPLETE, rec.error
    assert rec.spec.params["hand_spec"] == get_hand("tiny").digest
    assert rec.worker.split(":")[-1] != str(__import__("os").getpid())  # trained elsewhere
    assert 0.0 <= rec.result["final_success"] <= 1.0


def test_a_worker_without_the_spec_records_the_run_failed(tiny_dir, monkeypatch):
    """No spec file reaches the worker: the run fails with the reason, nothing trains."""
    from tactopt.runner import run_job

    spec, store, job = _unregistered_spec_run(tiny_dir, monkeypatch)
    assert str((tiny_dir / "tiny.toml").resolve()) not in job.hand_specs  # no longer registered
    error = run_job(spec, store, job)
    rec = store.get(spec.key)
    assert rec.state is RunState.FAILED and "not loaded in this process" in rec.error
    assert error is not None and "not loaded in this process" in error
    assert not (tiny_dir / "art" / spec.key).exists()


@pytest.mark.parametrize(
    ("task", "names"),
    [("missing.toml", "missing.toml"), ("bad.toml", "'fingers'")],
)
def test_a_plan_naming_a_bad_hand_spec_is_one_error_line(tiny_dir, monkeypatch, capsys, task, names):
    from tactopt.cli import main

    monkeypatch.chdir(tiny_dir)
    (tiny_dir / "bad.toml").write_text((tiny_dir / "tiny.toml").read_text() + 'fingers = "thumb"\n')
    (tiny_dir / "plan.toml").write_text(
        f'tasks = ["{task}"]\nconfigs = ["A0"]\nseeds = 1\nbudget = "smoke"\n'
    )
    before = sorted(p.name for p in tiny_dir.iterdir())
    assert main(["run", "plan.toml", "--store", "s.db"]) == 2
    err = [ln for ln in capsys.readouterr().err.splitlines() if ln.strip()]
    assert len(err) == 1 and err[0].startswith("error: ") and "plan.toml" in err[0] and names in err[0]
    assert sorted(p.name for p in tiny_dir.iterdir()) == before  # no store written


def _unregistered_spec_run(tiny_dir, monkeypatch):
    from tactopt.envs.spec_tasks import register_cube_task

    monkeypatch.chdir(tiny_dir)
    task = register_cube_task(load_hand_spec(tiny_dir / "tiny.toml")).name
    spec = make_spec(task, CONFIG, 0, "smoke")
    store = open_store(tiny_dir / "s.db")
    store.submit(spec)
    _forget(monkeypatch)
    return spec, store, RunOptions(executor="inline").resolved(str(tiny_dir / "art"), 1)


def test_a_run_another_worker_trains_is_not_marked_failed_by_a_worker_without_the_spec(tiny_dir, monkeypatch):
    from tactopt.runner import run_job

    spec, store, job = _unregistered_spec_run(tiny_dir, monkeypatch)
    assert store.claim(spec.key, "other-host:1")
    error = run_job(spec, store, job)
    assert error is not None and "not loaded in this process" in error
    rec = store.get(spec.key)
    assert rec.state is RunState.RUNNING and rec.worker == "other-host:1" and not rec.error


def test_a_complete_spec_hand_run_is_read_back_without_its_spec(tiny_dir, monkeypatch):
    from tactopt.runner import run_job

    spec, store, job = _unregistered_spec_run(tiny_dir, monkeypatch)
    assert store.claim(spec.key, "other-host:1")
    store.complete(spec.key, {"final_success": 0.5}, {})
    assert run_job(spec, store, job) is None
    rec = store.get(spec.key)
    assert rec.state is RunState.COMPLETE and rec.result["final_success"] == 0.5


def test_a_spec_loaded_by_a_relative_path_is_found_after_a_chdir(tiny_dir, monkeypatch):
    from tactopt.hands import spec_hand_files

    monkeypatch.chdir(tiny_dir)
    hand = load_hand_spec("tiny.toml")
    monkeypatch.chdir(tiny_dir.parent)
    assert hand.source == str((tiny_dir / "tiny.toml").resolve())
    assert hand.source in spec_hand_files()
