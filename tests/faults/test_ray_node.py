"""A Ray node dies mid-study (issue 23): the run is retried on a surviving node, from its checkpoint.

A two-node cluster on this machine (``ray.cluster_utils.Cluster``: a head without CPUs, so
every task runs on a worker node). The study's run starts on node 1; once its epoch-0
checkpoint is saved, node 1 is killed (its raylet and the training process, as a lost
machine would be), then node 2 joins (from the main thread; the study's driver loop runs in
another). The executor sees the task die, records the run as
failed and submits it again; it runs on node 2, resumes from the checkpoint and finishes.
Checked: the study completes, epoch 0 is the dead node's (not trained again from scratch),
and the results equal the same run on a cluster that lost nothing.
"""

from __future__ import annotations

import logging
import os
import signal
import threading
import time

import pytest

from tactopt.runner import RunOptions, make_spec, run_specs
from tactopt.store import RunState, open_store

ray = pytest.importorskip("ray")

TIMING = {"wall_time", "epoch_time"}
DEADLINE_S = 600  # a bound on the wait, not a timing assertion
#: Nodes found dead within seconds, not Ray's default half minute.
FAST_HEALTH = {
    "health_check_initial_delay_ms": 0,
    "health_check_period_ms": 500,
    "health_check_failure_threshold": 3,
}


@pytest.fixture
def cluster():
    from ray.cluster_utils import Cluster

    try:
        c = Cluster(
            initialize_head=True,
            head_node_args={"num_cpus": 0, "include_dashboard": False, "_system_config": FAST_HEALTH},
        )
    except Exception as e:  # no local cluster can start here
        pytest.skip(f"a Ray cluster cannot start here: {e!r}")
    try:
        yield c
    finally:
        ray.shutdown()
        c.shutdown()


def _strip(epochs):
    return [{k: v for k, v in e.items() if k not in TIMING} for e in epochs]


def test_a_run_on_a_node_that_dies_resumes_on_another(cluster, tmp_path, caplog):
    node1 = cluster.add_node(num_cpus=1)
    cluster.wait_for_nodes()
    ray.init(address=cluster.address, log_to_driver=False)
    spec = make_spec("block-rotate-z", "A21", 0, "smoke")
    options = RunOptions(executor="ray", env_procs=1, tensorboard=False)

    ref_store = open_store(tmp_path / "ref.db")
    (ref,) = run_specs([spec], ref_store, options)  # the same run, on a cluster that lost nothing
    assert ref.state is RunState.COMPLETE, ref.error
    ref_epochs = ref_store.epochs(spec.key)

    checkpoint = tmp_path / "s.db.artifacts" / spec.key / "checkpoint.pt"
    seen, out = {}, {}

    def study():  # the driver's loop, in a thread: the cluster is changed from the main thread
        store = open_store(tmp_path / "s.db")  # a SQLite connection is used by its own thread
        try:
            with caplog.at_level(logging.WARNING, logger="tactopt.runner.executors"):
                out["records"] = run_specs([spec], store, options)
        except BaseException as e:  # shown by the assertion below
            out["error"] = e
        finally:
            store.close()

    driver = threading.Thread(target=study)
    driver.start()
    watcher = open_store(tmp_path / "s.db")
    end = time.monotonic() + DEADLINE_S
    while not checkpoint.exists() and driver.is_alive() and time.monotonic() < end:
        time.sleep(0.01)  # polling the artifacts folder: the kill point is a state, not a time
    if checkpoint.exists():
        rec = watcher.get(spec.key)
        seen["worker"], seen["epochs"] = rec.worker, watcher.epochs(spec.key)
        cluster.remove_node(node1, allow_graceful=False)
        try:
            os.kill(int(rec.worker.rpartition(":")[2]), signal.SIGKILL)  # it dies with its machine
        except ProcessLookupError:
            pass
        seen["killed_at_state"] = watcher.get(spec.key).state
        cluster.add_node(num_cpus=1)  # the surviving node the retry runs on
    watcher.close()
    driver.join(DEADLINE_S)
    assert not driver.is_alive(), "the study did not finish after the node died"
    assert "error" not in out, out.get("error")
    (rec,) = out["records"]
    store = open_store(tmp_path / "s.db")

    assert "epochs" in seen, "node 1 was never killed"
    assert seen["killed_at_state"] is not RunState.COMPLETE  # killed mid-run, not after it
    assert any("its Ray task died" in r.getMessage() for r in caplog.records), caplog.text
    assert rec.state is RunState.COMPLETE, rec.error
    assert rec.worker != seen["worker"] and rec.attempts == 2  # node 1's, then node 2's
    epochs = store.epochs(spec.key)
    assert epochs[0] == seen["epochs"][0]  # epoch 0, timings included, is node 1's: not retrained
    assert _strip(epochs) == _strip(ref_epochs)
    assert rec.result["eval_successes"] == ref.result["eval_successes"]
    assert rec.result["env_steps"] == ref.result["env_steps"]
    assert not store.runs(state=RunState.RUNNING)
    assert not list((tmp_path / "s.db.artifacts").rglob("*.tmp"))
