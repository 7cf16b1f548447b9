"""The store contract (see tactopt.store.base.Store), run against every backend."""

import multiprocessing as mp
import sqlite3

import pandas as pd
import pytest

from tactopt.store import RunSpec, RunState, SQLiteStore, StoreError, open_store
from tactopt.store.testing import claim_worker, write_worker

BACKENDS = {"sqlite": lambda tmp: SQLiteStore(tmp / "r.db")}


@pytest.fixture(params=sorted(BACKENDS))
def store(request, tmp_path):
    return BACKENDS[request.param](tmp_path)


def spec(seed=0, **kw):
    return RunSpec(task="block", config="A21", seed=seed, budget="smoke", params={"lr": 1e-3, **kw})


def test_key_is_hash_of_canonical_spec():
    a = RunSpec("block", "A21", 0, "smoke", params={"b": 1, "a": 2})
    b = RunSpec("block", "A21", 0, "smoke", params={"a": 2, "b": 1})
    assert a.key == b.key
    assert a.key != RunSpec("block", "A21", 1, "smoke", params={"a": 2, "b": 1}).key
    assert a.key != RunSpec("block", "A21", 0, "smoke", params={"a": 2, "b": 2}).key
    assert a.key != RunSpec("block", "A21", 0, "smoke", params={"a": 2, "b": 1}, version="9.9").key
    assert RunSpec.from_dict(a.to_dict()) == a


def test_submit_is_idempotent(store):
    r1 = store.submit(spec())
    r2 = store.submit(spec())
    assert r1.key == r2.key and r1.state is RunState.PENDING
    assert len(store.runs()) == 1


def test_lifecycle_and_immutability(store):
    k = store.submit(spec()).key
    assert store.claim(k, "w1")
    assert not store.claim(k, "w2")  # running: not claimable without steal
    store.log_epoch(k, 0, {"test_success": 0.1})
    store.log_epoch(k, 1, {"test_success": 0.2})
    store.log_epoch(k, 1, {"test_success": 0.25})  # a resumed epoch replaces, never duplicates
    assert [e["test_success"] for e in store.epochs(k)] == [0.1, 0.25]
    store.complete(k, {"final_success": 0.3, "eval_successes": [0.3] * 50}, {"checkpoint": "/x"})
    rec = store.get(k)
    assert rec.state is RunState.COMPLETE and rec.result["final_success"] == 0.3
    assert rec.artifacts == {"checkpoint": "/x"}
    for write in (
        lambda: store.log_epoch(k, 2, {}),
        lambda: store.complete(k, {"final_success": 0.9}),
        lambda: store.fail(k, "boom"),
        lambda: store.set_artifacts(k, {"a": "b"}),
    ):
        with pytest.raises(StoreError, match="immutable"):
            write()
    assert not store.claim(k, "w3", steal=True)
    assert store.get(k).result["final_success"] == 0.3
    assert len(store.epochs(k)) == 2


def test_steal_from_takes_a_run_over_only_from_the_worker_named(store):
    k = store.submit(spec()).key
    assert store.claim(k, "dead")
    assert not store.claim(k, "w1", steal_from="someone-else")
    assert store.claim(k, "w1", steal_from="dead")
    # a second process that also saw "dead" die gets nothing: w1 holds it now
    assert not store.claim(k, "w2", steal_from="dead")
    rec = store.get(k)
    assert rec.worker == "w1" and rec.attempts == 2 and rec.state is RunState.RUNNING


def test_release_fails_a_run_only_while_its_worker_holds_it_and_counts_no_attempt(store):
    k = store.submit(spec()).key
    assert not store.release(k, "dead", "x")  # pending: nobody holds it
    assert store.claim(k, "dead")
    assert not store.release(k, "someone-else", "x")
    assert store.get(k).state is RunState.RUNNING
    assert store.release(k, "dead", "interrupted")
    rec = store.get(k)
    assert rec.state is RunState.FAILED and rec.error == "interrupted" and rec.attempts == 1
    assert not store.release(k, "dead", "again")  # a second releaser gets nothing
    assert store.claim(k, "w1") and store.get(k).attempts == 2  # the rerun is the second attempt


def test_every_store_has_an_id(store):
    assert isinstance(store.store_id, str) and len(store.store_id) >= 16


def test_failed_run_records_traceback_and_can_be_retried(store):
    k = store.submit(spec()).key
    store.claim(k, "w")
    store.fail(k, "Traceback (most recent call last):\n  ValueError: boom")
    rec = store.get(k)
    assert rec.state is RunState.FAILED and "ValueError: boom" in rec.error
    assert store.claim(k, "w2")
    assert store.get(k).attempts == 2 and store.get(k).error is None


def test_filters_meta_and_exports(store, tmp_path):
    for s in range(3):
        k = store.submit(spec(seed=s)).key
        if s < 2:
            store.claim(k)
            store.log_epoch(k, 0, {"test_success": 0.1 * s})
            store.complete(k, {"final_success": 0.1 * s, "eval_successes": [0.1 * s] * 50})
    assert len(store.runs(state="complete")) == 2
    assert len(store.runs(seed=2)) == 1
    with pytest.raises(ValueError, match="unknown filter"):
        store.runs(colour="red")
    store.put_meta("pipeline", "p1", {"stage": 2, "done": ["B1"]})
    assert store.get_meta("pipeline", "p1") == {"stage": 2, "done": ["B1"]}
    assert store.get_meta("pipeline", "nope", 7) == 7
    store.put_meta("pipeline", "p0", {})
    store.put_meta("other", "p9", {})
    assert store.meta_keys("pipeline") == ["p0", "p1"]
    df = store.dataframe()
    assert len(df) == 3 and set(df.state) == {"complete", "pending"}
    store.export(tmp_path / "r.csv")
    store.export(tmp_path / "r.parquet")
    assert len(pd.read_csv(tmp_path / "r.csv")) == 3
    assert sorted(pd.read_parquet(tmp_path / "r.parquet").seed) == [0, 1, 2]
    assert len(store.epochs_dataframe(state="complete")) == 2
    with pytest.raises(ValueError, match="csv or .parquet"):
        store.export(tmp_path / "r.xlsx")


def test_complete_run_is_protected_at_the_sql_level(tmp_path):
    s = SQLiteStore(tmp_path / "r.db")
    k = s.submit(spec()).key
    s.claim(k)
    s.complete(k, {"final_success": 0.5})
    conn = sqlite3.connect(tmp_path / "r.db")
    with pytest.raises(sqlite3.DatabaseError, match="immutable"):
        conn.execute("UPDATE runs SET result='{}' WHERE key=?", (k,))
    with pytest.raises(sqlite3.DatabaseError, match="immutable"):
        conn.execute("DELETE FROM runs WHERE key=?", (k,))


# -- several writer processes --------------------------------------------------------


def test_exactly_one_concurrent_claim_wins(tmp_path):
    path = str(tmp_path / "r.db")
    key = SQLiteStore(path).submit(spec()).key
    ctx = mp.get_context("spawn")
    q = ctx.Queue()
    procs = [ctx.Process(target=claim_worker, args=(path, key, q)) for _ in range(4)]
    for p in procs:
        p.start()
    for p in procs:
        p.join(60)
    results = [q.get(timeout=5) for _ in procs]
    assert sorted(results) == [False, False, False, True]


def test_concurrent_writers_lose_nothing(tmp_path):
    path = str(tmp_path / "r.db")
    SQLiteStore(path)
    ctx = mp.get_context("spawn")
    procs = [ctx.Process(target=write_worker, args=(path, w, 10)) for w in range(4)]
    for p in procs:
        p.start()
    for p in procs:
        p.join(120)
    assert all(p.exitcode == 0 for p in procs)
    st = SQLiteStore(path)
    done = st.runs(state="complete")
    assert len(done) == 40
    assert all(len(st.epochs(r.key)) == 3 for r in done)


def test_store_pickles_and_reconnects(tmp_path):
    import pickle

    s = SQLiteStore(tmp_path / "r.db")
    s.submit(spec())
    s2 = pickle.loads(pickle.dumps(s))
    assert len(s2.runs()) == 1
    with pytest.raises(StoreError, match="unsupported store URL"):
        open_store("postgres://x")
    assert len(open_store(f"sqlite:///{tmp_path / 'r.db'}").runs()) == 1


def test_acquire_is_the_one_claim_or_take_over(store):
    """Training and the evaluators claim through Store.acquire (issue 25 item 3, part)."""
    s = spec()
    got = store.acquire(s, "w1")
    assert got.claimed and not got.done and store.get(s.key).worker == "w1"
    busy = store.acquire(s, "w2")  # w1 is not a process of this host: it cannot be seen dead
    assert not busy.claimed and not busy.done and busy.record.worker == "w1"
    taken = store.acquire(s, "w2", holder_gone=lambda h: h == "w1")
    assert taken.claimed and store.get(s.key).worker == "w2"
    assert store.acquire(s, "w3", steal=True).claimed  # steal takes it from a live holder
    store.complete(s.key, {"final_success": 0.5}, {})
    done = store.acquire(s, "w4")
    assert done.done and done.record.result["final_success"] == 0.5
    assert store.get(s.key).attempts == 3  # w1, w2, w3; the complete run was not claimed again
