"""A spec hand's run on the Ray executor: the worker starts without the hand and registers it
from the spec files the run options carry (as the pool's spawned worker does in
``test_spec_workers.py``)."""

from __future__ import annotations

import os

from tactopt.hands import get_hand
from tactopt.runner import Executor, RayExecutor, RunOptions, load_plan, run_plan
from tactopt.store import RunState, open_store

CONFIG = "A9[Thumb4,Palm]"


def test_a_plan_of_a_spec_hand_trains_in_a_ray_worker(tiny_dir, monkeypatch, ray_cluster):
    monkeypatch.chdir(tiny_dir)  # MuJoCo would write MUJOCO_LOG.TXT into the cwd
    (tiny_dir / "plan.toml").write_text(
        f'tasks = ["tiny.toml"]\nconfigs = ["{CONFIG}"]\nseeds = 1\nbudget = "smoke"\n'
    )
    plan = load_plan(tiny_dir / "plan.toml")
    store = open_store(tiny_dir / "s.db")
    options = RunOptions(executor="ray", jobs=1, env_procs=1, tensorboard=False, poll_s=0.2)
    assert RayExecutor.kind is Executor.RAY and options.executor is Executor.RAY
    (rec,) = run_plan(plan, store, options)
    assert rec.state is RunState.COMPLETE, rec.error
    assert rec.spec.params["hand_spec"] == get_hand("tiny").digest
    assert rec.worker.split(":")[-1] != str(os.getpid())  # trained in a Ray worker process
    assert 0.0 <= rec.result["final_success"] <= 1.0
