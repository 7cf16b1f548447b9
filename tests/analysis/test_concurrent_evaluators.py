"""Two synthetic evaluators (two pipelines) on one store cooperate: a run is computed once.

The interleavings are forced rather than hoped for: a second evaluator runs inside the
first one's ``on_evaluate`` hook, and the "other worker" finishes its run inside the
evaluator's wait (its ``time.sleep`` is replaced), so no test depends on timing.
"""

import socket
import subprocess
import sys

import pytest

from tactopt.analysis.evaluators import EvalRequest, EvaluationError, SyntheticEvaluator
from tactopt.analysis.evaluators import synthetic as evaluators
from tactopt.analysis.landscape import SyntheticLandscape
from tactopt.store import RunState, SQLiteStore

REQ = [EvalRequest("A21", "block", (0,), "smoke")]


@pytest.fixture
def live_worker():
    """``host:pid`` of a process that stays alive for the test (another pipeline)."""
    p = subprocess.Popen([sys.executable, "-c", "import sys; sys.stdin.read()"], stdin=subprocess.PIPE)
    yield f"{socket.gethostname()}:{p.pid}"
    p.stdin.close()
    p.wait()


@pytest.fixture
def dead_worker():
    p = subprocess.Popen([sys.executable, "-c", "pass"])
    p.wait()
    return f"{socket.gethostname()}:{p.pid}"


def _held_by(store, worker):
    ev = SyntheticEvaluator(store, SyntheticLandscape(seed=0))
    spec = ev.spec("A21", "block", 0, "smoke")
    store.submit(spec)
    assert store.claim(spec.key, worker)
    return spec


def test_a_run_another_evaluator_is_computing_is_waited_for_and_read_back(tmp_path, live_worker, monkeypatch):
    store = SQLiteStore(tmp_path / "s.db")
    spec = _held_by(store, live_worker)
    other = SyntheticEvaluator(SQLiteStore(tmp_path / "s.db"), SyntheticLandscape(seed=0))
    waits = []

    def the_other_finishes(seconds):  # while we wait, the other worker completes its run
        waits.append(seconds)
        other.store.complete(spec.key, {"final_success": 0.5, "eval_successes": [0.5]})

    monkeypatch.setattr(evaluators.time, "sleep", the_other_finishes)
    ev = SyntheticEvaluator(store, SyntheticLandscape(seed=0))
    (res,) = ev.evaluate(REQ)
    assert waits and ev.n_computed == 0
    assert res.per_seed[0].eval_successes == (0.5,)  # the other worker's result, read back
    rec = store.get(spec.key)
    assert rec.state is RunState.COMPLETE and rec.attempts == 1 and rec.worker == live_worker


def test_waiting_too_long_for_another_worker_is_a_clear_error_and_changes_nothing(tmp_path, live_worker):
    store = SQLiteStore(tmp_path / "s.db")
    spec = _held_by(store, live_worker)
    ev = SyntheticEvaluator(store, SyntheticLandscape(seed=0), wait_s=0)
    with pytest.raises(EvaluationError, match=f"being computed by worker {live_worker}"):
        ev.evaluate(REQ)
    rec = store.get(spec.key)
    assert rec.state is RunState.RUNNING and rec.worker == live_worker and rec.attempts == 1
    assert store.epochs(spec.key) == [] and ev.n_computed == 0


def test_a_run_left_by_a_dead_pipeline_is_taken_over_once(tmp_path, dead_worker):
    store = SQLiteStore(tmp_path / "s.db")
    spec = _held_by(store, dead_worker)
    ev = SyntheticEvaluator(store, SyntheticLandscape(seed=0), wait_s=0)
    ev.evaluate(REQ)
    rec = store.get(spec.key)
    assert ev.n_computed == 1 and rec.state is RunState.COMPLETE and rec.attempts == 2


def test_an_evaluation_started_while_another_computes_the_run_does_not_crash_either(tmp_path):
    """The issue's crash: the first evaluator found the run completed under it
    ('run ... is complete and immutable'), after both had computed it."""
    land = SyntheticLandscape(seed=0)
    second = SyntheticEvaluator(SQLiteStore(tmp_path / "s.db"), land, wait_s=0)
    seen = []

    def second_pipeline_starts(spec):
        try:
            second.evaluate(REQ)
            seen.append("computed")
        except EvaluationError as e:  # it refuses to compute what the first one holds
            seen.append(str(e))

    first = SyntheticEvaluator(SQLiteStore(tmp_path / "s.db"), land, on_evaluate=second_pipeline_starts)
    (res,) = first.evaluate(REQ)
    assert first.n_computed == 1 and second.n_computed == 0
    assert len(seen) == 1 and "being computed" in seen[0]
    rec = first.store.get(res.per_seed[0].key)
    assert rec.state is RunState.COMPLETE and rec.attempts == 1
    # afterwards the second pipeline reads the run back
    (again,) = second.evaluate(REQ)
    assert second.n_computed == 0 and again.per_seed == res.per_seed


def test_an_interrupted_evaluation_is_released_for_the_next_pipeline(tmp_path):
    class Interrupted(Exception):
        pass

    def boom(spec):
        raise Interrupted

    store = SQLiteStore(tmp_path / "s.db")
    with pytest.raises(Interrupted):
        SyntheticEvaluator(store, SyntheticLandscape(seed=0), on_evaluate=boom).evaluate(REQ)
    (rec,) = store.runs()
    assert rec.state is RunState.FAILED and "Interrupted" in rec.error
    ev = SyntheticEvaluator(store, SyntheticLandscape(seed=0), wait_s=0)  # same process, no wait
    ev.evaluate(REQ)
    assert ev.n_computed == 1 and store.get(rec.key).state is RunState.COMPLETE
