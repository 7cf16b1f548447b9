"""SIGKILL mid-run (issue 23): a conditioned training run and an amortized evaluation.

Each case starts the work in a child process, kills it with SIGKILL once the store shows it
has made progress (a checkpoint saved; an evaluation stored), reruns the same work and
checks: nothing left ``running``, no temporary files, what was finished before the kill is
kept (not computed again), and the results equal those of the same work never killed. The
reference runs in a child process too, so both sides use the same process setup (threads,
imports).
"""

from __future__ import annotations

import os
import signal
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import pytest

from tactopt.cli import main
from tactopt.store import RunState, open_store

TIMING = {"wall_time", "epoch_time"}
TRAIN = [
    "train", "--task", "block-rotate-z", "--config", "A21", "--conditioned",
    "--budget", "smoke", "--seed", "0", "--env-procs", "1",
]  # fmt: skip
CLI = "import sys; from tactopt.cli import main; sys.exit(main(sys.argv[1:]))"

#: Evaluate each configuration of argv[3:] on the conditioned run argv[2] of store argv[1],
#: one after another (each is stored as its own run); print how many were computed.
EVALUATE = """
import sys
from tactopt.analysis.evaluators.amortized import AmortizedEvaluator
from tactopt.analysis.evaluators import EvalRequest
from tactopt.store import open_store
store = open_store(sys.argv[1])
with AmortizedEvaluator(store, source=sys.argv[2], episodes=50, procs=1) as ev:
    ev.evaluate([EvalRequest(c, "block-rotate-z", (0,), "smoke") for c in sys.argv[3:]])
print("computed", ev.n_computed)
"""
CONFIGS = [
    "A21", "A0", "A21[Thumb2,Ring2]", "A21[Palm]", "A21[Thumb1,Thumb2,Thumb3]",
    "A21[Fore1,Fore2,Fore3]", "A21[Mid1,Mid2,Mid3]", "A21[Ring1,Ring2,Ring3]",
    "A21[Little1,Little2,Little3]", "A21[Thumb4,Fore4,Mid4,Ring4,Little4]",
]  # fmt: skip
DEADLINE_S = 600  # a bound on the wait, not a timing assertion: a child stuck this long fails


def _env():
    return {**os.environ, "PYTHONUNBUFFERED": "1"}


def _run(args, cwd) -> subprocess.CompletedProcess:
    r = subprocess.run([sys.executable, *args], cwd=cwd, env=_env(), capture_output=True, text=True)
    assert r.returncode == 0, r.stderr[-3000:]
    return r


def _kill_when(args, cwd, ready) -> None:
    """Start ``args``; SIGKILL it as soon as ``ready()`` is true; assert it died of the kill."""
    child = subprocess.Popen(
        [sys.executable, *args], cwd=cwd, env=_env(), stdout=subprocess.DEVNULL, stderr=subprocess.PIPE
    )
    end = time.monotonic() + DEADLINE_S
    try:
        while not ready():
            assert child.poll() is None, (
                f"the child ended before the kill point: {child.stderr.read()[-3000:]}"
            )
            assert time.monotonic() < end, "the child made no progress"
            time.sleep(0.01)  # polling the store: the kill point is a state, not a time
        child.send_signal(signal.SIGKILL)
    finally:
        child.wait()
        child.stderr.close()
    assert child.returncode == -signal.SIGKILL, "the child finished before it could be killed"


def _count(db: Path, sql: str) -> int:
    """A read of the store by plain SQLite, while its writer runs (WAL readers never block)."""
    if not db.exists():
        return 0
    try:
        con = sqlite3.connect(f"file:{db}?mode=ro", uri=True, timeout=1)
        try:
            return con.execute(sql).fetchone()[0]
        finally:
            con.close()
    except sqlite3.OperationalError:  # the schema is not created yet
        return 0


def _records(db: Path):
    st = open_store(db)
    try:
        return {r.key: (r, st.epochs(r.key)) for r in st.runs()}
    finally:
        st.close()


def _strip(epochs):
    return [{k: v for k, v in e.items() if k not in TIMING} for e in epochs]


def _no_temp_files(root: Path):
    assert not list(root.rglob("*.tmp")), list(root.rglob("*.tmp"))


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """The conditioned smoke run, trained by a child process that nobody kills."""
    d = tmp_path_factory.mktemp("ref")
    _run(["-c", CLI, *TRAIN, "--store", str(d / "ref.db")], d)
    ((key, (rec, epochs)),) = _records(d / "ref.db").items()
    assert rec.state is RunState.COMPLETE
    return d / "ref.db", key, rec, epochs


def test_sigkill_during_a_conditioned_training_run_resumes_from_its_checkpoint(reference, tmp_path, capsys):
    _, key, ref, ref_epochs = reference
    db = tmp_path / "s.db"
    checkpoint = tmp_path / "s.db.artifacts" / key / "checkpoint.pt"
    # killed once epoch 0 is checkpointed (saved atomically: its existence means it is whole)
    _kill_when(["-c", CLI, *TRAIN, "--store", str(db)], tmp_path, checkpoint.exists)
    ((_, (killed, before)),) = _records(db).items()
    assert killed.state is RunState.RUNNING  # what SIGKILL leaves: a run nobody trains
    assert [e["epoch"] for e in before][:1] == [0]
    capsys.readouterr()
    assert main(["runs", "--store", str(db)]) == 0  # `runs` only reads, and says so
    shown = capsys.readouterr().out
    assert "stopped" in shown and "running" not in shown and "rerun its command" in shown

    _run(["-c", CLI, *TRAIN, "--store", str(db)], tmp_path)
    ((_, (rec, epochs)),) = _records(db).items()
    assert rec.state is RunState.COMPLETE and rec.attempts == 2  # the killed one and the rerun
    assert epochs[0] == before[0]  # epoch 0, timings included, is the killed process's: not retrained
    assert _strip(epochs) == _strip(ref_epochs)  # the resumed run continues as one never killed
    assert rec.result["eval_successes"] == ref.result["eval_successes"]
    assert rec.result["env_steps"] == ref.result["env_steps"]
    assert not [r for r, _ in _records(db).values() if r.state is RunState.RUNNING]
    _no_temp_files(tmp_path)


def _copy_store(src: Path, dst: Path) -> None:
    a, b = sqlite3.connect(src), sqlite3.connect(dst)
    try:
        a.backup(b)
    finally:
        a.close()
        b.close()


def test_sigkill_during_an_amortized_evaluation_keeps_what_was_stored(reference, tmp_path):
    src_db, key, _, _ = reference
    ref_db, db = tmp_path / "ref.db", tmp_path / "s.db"
    _copy_store(src_db, ref_db)  # the same conditioned run (its artifacts stay where they are)
    _copy_store(src_db, db)
    out = _run(["-c", EVALUATE, str(ref_db), key, *CONFIGS], tmp_path).stdout
    assert f"computed {len(CONFIGS)}" in out

    done_sql = "SELECT count(*) FROM runs WHERE evaluator = 'amortized' AND state = 'complete'"
    _kill_when(["-c", EVALUATE, str(db), key, *CONFIGS], tmp_path, lambda: _count(db, done_sql) >= 2)
    kept = {k: r for k, (r, _) in _records(db).items() if r.state is RunState.COMPLETE and k != key}
    assert 2 <= len(kept) < len(CONFIGS)

    out = _run(["-c", EVALUATE, str(db), key, *CONFIGS], tmp_path).stdout
    assert f"computed {len(CONFIGS) - len(kept)}" in out  # the stored ones are read back
    got, want = _records(db), _records(ref_db)
    assert set(got) == set(want)
    for k, (rec, _) in want.items():
        assert got[k][0].state is RunState.COMPLETE, got[k][0].error
        for field in ("successes", "eval_successes", "final_success"):  # the source has no "successes"
            assert got[k][0].result.get(field) == rec.result.get(field), (k, field)
    assert sum(r.spec.evaluator == "amortized" for r, _ in want.values()) == len(CONFIGS)
    for k, rec in kept.items():
        assert got[k][0].finished_at == rec.finished_at and got[k][0].attempts == rec.attempts  # untouched
    _no_temp_files(tmp_path)
