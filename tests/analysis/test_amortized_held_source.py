"""A rerun whose conditioned run another process still trains waits for it, and takes it over
when that process ends (the worker of an interrupted `tactopt demo` outlives its parent: a
rerun used to stop with an internal error). A holder that records nothing is a clear error."""

from __future__ import annotations

import socket
import subprocess
import sys

import pytest

import tactopt.cli as cli
from tactopt.analysis.evaluators.amortized import AmortizedEvaluator
from tactopt.errors import EvaluationError
from tactopt.store import RunState, SQLiteStore

WANT = ("block-rotate-z", 0, "smoke")


def _holder(seconds: float):
    """A live process of this host (``host:pid``) that ends after ``seconds``.

    Reaped as soon as it ends (a thread waits on it), as init reaps an orphaned worker: an
    unreaped zombie would still answer ``kill(pid, 0)``.
    """
    import threading

    p = subprocess.Popen([sys.executable, "-c", f"import time; time.sleep({seconds})"])
    threading.Thread(target=p.wait, daemon=True).start()
    return p, f"{socket.gethostname()}:{p.pid}"


def _held(tmp_path, worker):
    store = SQLiteStore(tmp_path / "s.db")
    ev = AmortizedEvaluator(store, executor="inline")
    ev.poll_s = 0.05
    spec = ev._source_spec(*WANT)
    store.submit(spec)
    assert store.claim(spec.key, worker)
    return store, ev, spec


def test_a_source_run_held_by_a_process_that_then_ends_is_taken_over(tmp_path):
    p, worker = _holder(1.0)
    try:
        store, ev, spec = _held(tmp_path, worker)
        out = ev._sources({WANT})
    finally:
        p.kill()
        p.wait()
    rec = out[WANT]
    assert rec.key == spec.key and rec.state is RunState.COMPLETE and rec.worker != worker


def test_a_holder_that_records_nothing_is_a_clear_error_exit_1(tmp_path, capsys, monkeypatch):
    p, worker = _holder(60)
    try:
        store, ev, spec = _held(tmp_path, worker)
        ev.stall_s = 0.2
        with pytest.raises(EvaluationError, match=f"held by worker {worker}.*recorded no epoch"):
            ev._sources({WANT})
        assert store.get(spec.key).state is RunState.RUNNING  # left to its holder

        def boom(*a, **k):
            raise EvaluationError("run x is held by worker y")

        # the command line prints such an error as one line, exit 1, not as a bug
        import tactopt.analysis.pipeline as pipeline

        monkeypatch.setattr(pipeline.Pipeline, "run", boom)
        rc = cli.main(["demo", "--store", str(tmp_path / "d.db"), "--out", str(tmp_path / "r")])
        err = capsys.readouterr().err
        assert rc == 1 and "error: run x is held by worker y" in err and "internal error" not in err
    finally:
        p.kill()
        p.wait()
