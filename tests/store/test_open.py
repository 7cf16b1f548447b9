"""Opening a store: read-only stores are readable; a path that is no store is one StoreError."""

import os
import sqlite3

import pytest

from tactopt.store import RunSpec, RunState, SQLiteStore, StoreError, open_store
from tactopt.store import sqlite as sqlite_backend


def _filled(path):
    s = SQLiteStore(path)
    k = s.submit(RunSpec("block", "A21", 0, "smoke")).key
    s.claim(k, "w")
    s.log_epoch(k, 0, {"test_success": 0.5})
    s.complete(k, {"final_success": 0.5, "eval_successes": [0.5]})
    s.put_meta("pipeline", "p", {"done": True})
    s.close()
    return k


def _files(folder):
    """The folder's files and their bytes; SQLite's -shm/-wal of a reader do not count."""
    return {p.name: p.read_bytes() for p in folder.iterdir() if not p.name.endswith(("-shm", "-wal"))}


def test_the_store_id_is_kept_and_differs_between_stores(tmp_path):
    a, b = SQLiteStore(tmp_path / "a.db"), SQLiteStore(tmp_path / "b.db")
    assert a.store_id != b.store_id
    assert SQLiteStore(tmp_path / "a.db").store_id == a.store_id


@pytest.mark.parametrize("how", ["explicit", "not writable"])
def test_a_read_only_store_can_be_read_and_refuses_writes(tmp_path, monkeypatch, how):
    """Read-only file systems cannot be made in a test; ``os.access`` answering "not
    writable" is what the store sees there (as root, chmod would not stop writes)."""
    k = _filled(tmp_path / "r.db")
    before = _files(tmp_path)
    if how == "explicit":
        st = open_store(tmp_path / "r.db", readonly=True)
    else:
        real = os.access
        monkeypatch.setattr(
            sqlite_backend.os, "access", lambda p, mode: False if mode == os.W_OK else real(p, mode)
        )
        st = open_store(tmp_path / "r.db")
    assert st.readonly
    assert [r.state for r in st.runs()] == [RunState.COMPLETE]
    assert st.epochs(k)[0]["test_success"] == 0.5
    assert st.get_meta("pipeline", "p") == {"done": True} and st.meta_keys("pipeline") == ["p"]
    assert len(st.dataframe()) == 1 and len(st.epochs_dataframe()) == 1
    for write in (
        lambda: st.submit(RunSpec("block", "A21", 1, "smoke")),
        lambda: st.put_meta("pipeline", "q", 1),
        lambda: st.claim(k, "w2"),
    ):
        with pytest.raises(StoreError, match=r"r\.db.* read-only"):
            write()
    st.close()
    assert _files(tmp_path) == before  # nothing written


def test_a_read_only_store_in_a_read_only_folder_falls_back_to_immutable(tmp_path, monkeypatch):
    """Where SQLite cannot create WAL's shared-memory file, ``mode=ro`` fails to open a WAL
    database ('unable to open database file'); the store then reads the file as it is."""
    k = _filled(tmp_path / "r.db")
    real = sqlite3.connect

    def no_shm(database, *a, **kw):
        if "mode=ro" in str(database):
            raise sqlite3.OperationalError("unable to open database file")
        return real(database, *a, **kw)

    monkeypatch.setattr(sqlite_backend.sqlite3, "connect", no_shm)
    st = SQLiteStore(tmp_path / "r.db", readonly=True)
    assert st._immutable and st.get(k).state is RunState.COMPLETE


def test_a_directory_is_not_a_store(tmp_path):
    with pytest.raises(StoreError, match=f"store '{tmp_path}' is a directory"):
        open_store(tmp_path)


@pytest.mark.parametrize(
    "content, match",
    [
        (b"config,success\nA21,0.5\n", "is not an SQLite file"),
        (b"SQLite", "is not an SQLite file"),
    ],
)
def test_a_file_that_is_not_sqlite_is_refused_by_name_and_left_alone(tmp_path, content, match):
    p = tmp_path / "runs.csv"
    p.write_bytes(content)
    with pytest.raises(StoreError, match=f"'{p}' {match}"):
        open_store(p)
    assert p.read_bytes() == content and sorted(x.name for x in tmp_path.iterdir()) == ["runs.csv"]


def test_an_sqlite_file_of_another_program_is_not_taken_over(tmp_path):
    p = tmp_path / "other.db"
    c = sqlite3.connect(p)
    c.execute("CREATE TABLE photos (id INTEGER)")
    c.commit()
    c.close()
    with pytest.raises(StoreError, match="not a tactopt store"):
        open_store(p)
    names = {r[0] for r in sqlite3.connect(p).execute("SELECT name FROM sqlite_master")}
    assert names == {"photos"}


def test_a_store_that_cannot_be_created_names_its_path(tmp_path):
    (tmp_path / "file").write_text("x")
    with pytest.raises(StoreError, match="cannot create store .*file/sub/r.db"):
        open_store(tmp_path / "file" / "sub" / "r.db")
    with pytest.raises(StoreError, match="does not exist"):
        open_store(tmp_path / "nope.db", readonly=True)


def test_a_new_store_opened_at_once_by_several_threads(tmp_path):
    """SQLite skips its busy handler for `PRAGMA journal_mode=WAL`: without the retry in
    `_journal_mode_wal`, one of four threads opening one new store got "database is locked"
    in about 4 of 100 tries (measured), so 100 tries fail on such code almost surely."""
    import threading

    errors = []

    def open_close(path):
        try:
            open_store(path).close()
        except Exception as e:  # collected: the assertion shows the first
            errors.append(e)

    for trial in range(100):
        path = tmp_path / f"s{trial}.db"
        threads = [threading.Thread(target=open_close, args=(path,)) for _ in range(4)]
        for t in threads:
            t.start()
        for t in threads:
            t.join()
    assert not errors, errors[0]
