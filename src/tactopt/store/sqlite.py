"""SQLite backend (WAL). Safe for several writer processes on one machine."""

from __future__ import annotations

import json
import os
import sqlite3
import time
import uuid
from collections.abc import Iterator, Mapping
from contextlib import contextmanager, suppress
from pathlib import Path
from typing import Any

from tactopt.errors import storage_error
from tactopt.store.base import RunRecord, RunSpec, RunState, Store, StoreError, canonical_json
from tactopt.store.workers import default_worker, worker_is_dead

__all__ = ["SQLiteStore", "default_worker", "open_store", "worker_is_dead"]

#: The write-ahead log is checkpointed into the database every this many pages (SQLite's
#: default is 1,000: a WAL of ~4 MB before the first checkpoint) and truncated to
#: :data:`WAL_LIMIT` bytes after one, so a store needs little free space beyond its own
#: size, and a disk that filled up needs little freed before a rerun can checkpoint.
WAL_PAGES = 256
WAL_LIMIT = 1 << 20

#: How long a connection waits for another writer's lock before "database is locked".
BUSY_S = 60.0


def _journal_mode_wal(conn: sqlite3.Connection) -> None:
    """``PRAGMA journal_mode=WAL``, retried while another connection holds a lock.

    SQLite does not call its busy handler for this pragma: where two processes (or threads)
    open a new store at once, one of them gets "database is locked" at once instead of
    waiting ``timeout`` (measured: 4 of 100 tries of four threads opening one new store).
    So it is retried here, with a short back-off, for as long as any other statement waits.
    """
    end = time.monotonic() + BUSY_S
    delay = 0.001
    while True:
        try:
            conn.execute("PRAGMA journal_mode=WAL")
            return
        except sqlite3.OperationalError as e:
            if "locked" not in str(e) or time.monotonic() > end:
                raise
            time.sleep(delay)
            delay = min(delay * 2, 0.1)


_SCHEMA = """
CREATE TABLE IF NOT EXISTS runs (
    key TEXT PRIMARY KEY,
    spec TEXT NOT NULL,
    task TEXT NOT NULL, config TEXT NOT NULL, seed INTEGER NOT NULL,
    budget TEXT NOT NULL, evaluator TEXT NOT NULL,
    state TEXT NOT NULL,
    result TEXT, artifacts TEXT NOT NULL DEFAULT '{}', error TEXT,
    worker TEXT, attempts INTEGER NOT NULL DEFAULT 0,
    created_at REAL, started_at REAL, finished_at REAL
);
CREATE INDEX IF NOT EXISTS runs_state ON runs(state);
CREATE TABLE IF NOT EXISTS epochs (
    key TEXT NOT NULL REFERENCES runs(key), epoch INTEGER NOT NULL, metrics TEXT NOT NULL,
    PRIMARY KEY (key, epoch)
);
CREATE TABLE IF NOT EXISTS meta (
    namespace TEXT NOT NULL, key TEXT NOT NULL, value TEXT NOT NULL,
    PRIMARY KEY (namespace, key)
);
-- A complete run is immutable, whatever code (or person) writes to the file.
CREATE TRIGGER IF NOT EXISTS runs_complete_immutable BEFORE UPDATE ON runs
WHEN OLD.state = 'complete'
BEGIN SELECT RAISE(ABORT, 'run is complete and immutable'); END;
CREATE TRIGGER IF NOT EXISTS runs_complete_no_delete BEFORE DELETE ON runs
WHEN OLD.state = 'complete'
BEGIN SELECT RAISE(ABORT, 'run is complete and immutable'); END;
CREATE TRIGGER IF NOT EXISTS epochs_complete_immutable BEFORE INSERT ON epochs
WHEN (SELECT state FROM runs WHERE key = NEW.key) = 'complete'
BEGIN SELECT RAISE(ABORT, 'run is complete and immutable'); END;
"""


class SQLiteStore(Store):
    """:class:`Store` in one SQLite file (WAL journal, 60 s busy timeout).

    Each method opens a short ``BEGIN IMMEDIATE`` transaction, so concurrent writers
    serialise on SQLite's lock instead of failing. The connection is per process: a store
    object pickled to another process (pool, Ray) reconnects there.

    Parameters
    ----------
    path : str or Path
        The SQLite file; created (with its folder) if it does not exist.
    readonly : bool, optional
        Open for reading only. The default (None) opens read-only exactly when the file or
        its folder is not writable (a read-only file system, a file without write
        permission), so ``runs``, ``report`` and ``export`` work on such a store; every
        write then raises :class:`StoreError`.

    Raises
    ------
    StoreError
        If ``path`` is a directory, not an SQLite file, an SQLite file that is not a tactopt
        store, or cannot be created; the message names the path.
    StorageError
        From any method, when the disk holding the file is full or fails (SQLite's
        ``SQLITE_FULL`` / ``SQLITE_IOERR``): the transaction is rolled back, so the store
        holds what it held before the call. Free space and retry.

    Notes
    -----
    Free space: the file grows with its runs (a synthetic pipeline's store fits the 3 MiB
    file system of ``tests/faults``), plus the WAL beside it: about :data:`WAL_PAGES` pages
    (1 MiB) between checkpoints, truncated to :data:`WAL_LIMIT` after each (docs/training.md,
    "Disk space, a full disk and other I/O faults").
    """

    def __init__(self, path: str | Path, readonly: bool | None = None):
        self.path = str(Path(path))
        p = Path(self.path)
        if p.is_dir():
            raise StoreError(f"store {self.path!r} is a directory, not an SQLite file")
        if p.exists():
            _check_sqlite_header(p)
            if readonly is None:
                readonly = not (os.access(p, os.W_OK) and os.access(p.parent, os.W_OK))
        elif readonly:
            raise StoreError(f"store {self.path!r} does not exist")
        else:
            try:
                p.parent.mkdir(parents=True, exist_ok=True)
            except OSError as e:
                raise StoreError(f"cannot create store {self.path!r}: {e.strerror or e}") from None
            readonly = False
        self.readonly = bool(readonly)
        self._conn = None
        self._pid = None
        self._immutable = False
        try:
            conn = self._connect()
            names = {r[0] for r in conn.execute("SELECT name FROM sqlite_master WHERE type='table'")}
            if names and "runs" not in names:
                raise StoreError(
                    f"store {self.path!r} is an SQLite file but not a tactopt store (no runs table)"
                )
            if not self.readonly:
                # executescript manages its own transaction; the schema is idempotent
                conn.executescript(_SCHEMA)
                # the id artifact folders are claimed with (tactopt.store.artifacts)
                conn.execute(
                    "INSERT OR IGNORE INTO meta (namespace, key, value) VALUES ('store', 'id', ?)",
                    (canonical_json(uuid.uuid4().hex),),
                )
        except sqlite3.DatabaseError as e:
            self.close()
            if (fault := storage_error(e, self.path, "store")) is not None:
                raise fault from None
            raise StoreError(f"cannot open store {self.path!r}: {e}") from None

    def __getstate__(self):
        return {"path": self.path, "readonly": self.readonly}

    def __setstate__(self, state):
        self.path = state["path"]
        self.readonly = state.get("readonly", False)
        self._conn = None
        self._pid = None
        self._immutable = False

    def _connect(self) -> sqlite3.Connection:
        if self._conn is None or self._pid != os.getpid():
            if self.readonly:
                conn = self._connect_readonly()
            else:
                conn = sqlite3.connect(self.path, timeout=BUSY_S, isolation_level=None)
                _journal_mode_wal(conn)
                conn.execute("PRAGMA synchronous=NORMAL")
                conn.execute("PRAGMA foreign_keys=ON")
                conn.execute(f"PRAGMA wal_autocheckpoint={WAL_PAGES}")
                conn.execute(f"PRAGMA journal_size_limit={WAL_LIMIT}")
            conn.row_factory = sqlite3.Row
            self._conn, self._pid = conn, os.getpid()
        return self._conn

    def _connect_readonly(self) -> sqlite3.Connection:
        """``mode=ro`` sees other writers; where WAL's shared-memory file cannot be made (a
        read-only folder) SQLite refuses it, and ``immutable=1`` reads the file as it is."""
        base = Path(self.path).resolve().as_uri()
        for query in ("mode=ro", "immutable=1"):
            conn = None
            try:
                conn = sqlite3.connect(f"{base}?{query}", uri=True, timeout=BUSY_S, isolation_level=None)
                conn.execute("SELECT count(*) FROM sqlite_master").fetchone()
            except sqlite3.OperationalError:
                if conn is not None:
                    conn.close()
                continue
            self._immutable = query == "immutable=1"
            return conn
        raise StoreError(f"cannot open store {self.path!r} for reading")

    @contextmanager
    def _faults(self) -> Iterator[None]:
        """A full disk or an I/O error from SQLite as :class:`StorageError` naming the store."""
        try:
            yield
        except sqlite3.Error as e:
            if (fault := storage_error(e, self.path, "store")) is None:
                raise
            raise fault from None

    @contextmanager
    def _tx(self) -> Iterator[sqlite3.Connection]:
        """One ``BEGIN IMMEDIATE`` transaction: committed, or rolled back on any error."""
        if self.readonly:
            raise StoreError(
                f"store {self.path!r} is open read-only (the file or its folder is not writable)"
            )
        with self._faults():
            conn = self._connect()
            conn.execute("BEGIN IMMEDIATE")
            try:
                yield conn
                conn.execute("COMMIT")
            except BaseException:
                # after SQLITE_FULL or SQLITE_IOERR SQLite may have rolled back already
                with suppress(sqlite3.Error):
                    conn.execute("ROLLBACK")
                raise

    def close(self):
        if self._conn is not None:
            self._conn.close()
            self._conn = None

    # -- rows -> records ----------------------------------------------------------------

    @staticmethod
    def _record(row) -> RunRecord:
        return RunRecord(
            key=row["key"],
            spec=RunSpec.from_dict(json.loads(row["spec"])),
            state=RunState(row["state"]),
            result=json.loads(row["result"]) if row["result"] else None,
            artifacts=json.loads(row["artifacts"] or "{}"),
            error=row["error"],
            worker=row["worker"],
            attempts=row["attempts"],
            created_at=row["created_at"],
            started_at=row["started_at"],
            finished_at=row["finished_at"],
        )

    def _require_mutable(self, c, key: str) -> None:
        row = c.execute("SELECT state FROM runs WHERE key=?", (key,)).fetchone()
        if row is None:
            raise StoreError(f"no run with key {key!r} in {self.path}")
        if row["state"] == RunState.COMPLETE.value:
            raise StoreError(f"run {key} is complete and immutable")

    # -- contract -------------------------------------------------------------------------

    def submit(self, spec: RunSpec) -> RunRecord:
        key = spec.key
        with self._tx() as c:
            c.execute(
                "INSERT OR IGNORE INTO runs (key, spec, task, config, seed, budget, evaluator, state, created_at)"
                " VALUES (?,?,?,?,?,?,?,?,?)",
                (
                    key,
                    canonical_json(spec.to_dict()),
                    spec.task,
                    spec.config,
                    int(spec.seed),
                    spec.budget,
                    spec.evaluator,
                    RunState.PENDING.value,
                    time.time(),
                ),
            )
        return self.get(key)

    def get(self, key: str) -> RunRecord | None:
        with self._faults():
            row = self._connect().execute("SELECT * FROM runs WHERE key=?", (key,)).fetchone()
        return self._record(row) if row else None

    def claim(
        self, key: str, worker: str | None = None, steal: bool = False, steal_from: str | None = None
    ) -> bool:
        worker = worker or default_worker()
        allowed = ("pending", "failed", "running") if steal else ("pending", "failed")
        # steal_from: take a running run over only if that worker still holds it, so of two
        # processes that both saw it die exactly one takes it over
        held = " OR (state='running' AND worker=?)" if steal_from is not None else ""
        with self._tx() as c:
            cur = c.execute(
                f"UPDATE runs SET state='running', worker=?, started_at=?, attempts=attempts+1, error=NULL"
                f" WHERE key=? AND (state IN ({','.join('?' * len(allowed))}){held})",
                (worker, time.time(), key, *allowed, *([steal_from] if steal_from is not None else [])),
            )
            return cur.rowcount == 1

    def log_epoch(self, key: str, epoch: int, metrics: Mapping[str, Any]) -> None:
        with self._tx() as c:
            self._require_mutable(c, key)
            c.execute(
                "INSERT OR REPLACE INTO epochs (key, epoch, metrics) VALUES (?,?,?)",
                (key, int(epoch), canonical_json(dict(metrics))),
            )

    def epochs(self, key: str) -> list[dict]:
        with self._faults():
            rows = (
                self._connect()
                .execute("SELECT epoch, metrics FROM epochs WHERE key=? ORDER BY epoch", (key,))
                .fetchall()
            )
        return [{"epoch": r["epoch"], **json.loads(r["metrics"])} for r in rows]

    def truncate_epochs(self, key: str, after: int) -> None:
        """Drop epochs > ``after`` (a resumed run rewinds to its checkpoint)."""
        with self._tx() as c:
            self._require_mutable(c, key)
            c.execute("DELETE FROM epochs WHERE key=? AND epoch>?", (key, int(after)))

    def complete(self, key, result, artifacts=None) -> None:
        with self._tx() as c:
            self._require_mutable(c, key)
            row = c.execute("SELECT artifacts FROM runs WHERE key=?", (key,)).fetchone()
            arts = {**json.loads(row["artifacts"] or "{}"), **dict(artifacts or {})}
            c.execute(
                "UPDATE runs SET state='complete', result=?, artifacts=?, error=NULL, finished_at=? WHERE key=?",
                (canonical_json(dict(result)), canonical_json(arts), time.time(), key),
            )

    def fail(self, key, error) -> None:
        with self._tx() as c:
            self._require_mutable(c, key)
            c.execute(
                "UPDATE runs SET state='failed', error=?, finished_at=? WHERE key=?",
                (str(error), time.time(), key),
            )

    def release(self, key, worker, error) -> bool:
        with self._tx() as c:
            cur = c.execute(
                "UPDATE runs SET state='failed', error=?, finished_at=? WHERE key=? AND state='running'"
                " AND worker=?",
                (str(error), time.time(), key, worker),
            )
            return cur.rowcount == 1

    def set_artifacts(self, key, artifacts) -> None:
        with self._tx() as c:
            self._require_mutable(c, key)
            row = c.execute("SELECT artifacts FROM runs WHERE key=?", (key,)).fetchone()
            arts = {**json.loads(row["artifacts"] or "{}"), **dict(artifacts)}
            c.execute("UPDATE runs SET artifacts=? WHERE key=?", (canonical_json(arts), key))

    _FILTERS = ("task", "config", "seed", "budget", "evaluator")

    def runs(self, state=None, **spec_filters) -> list[RunRecord]:
        where, args = [], []
        if state is not None:
            where.append("state=?")
            args.append(RunState(state).value)
        for k, v in spec_filters.items():
            if k not in self._FILTERS:
                raise ValueError(f"unknown filter {k!r}; use one of {self._FILTERS}")
            if v is None:
                continue
            where.append(f"{k}=?")
            args.append(v)
        sql = (
            "SELECT * FROM runs"
            + (" WHERE " + " AND ".join(where) if where else "")
            + " ORDER BY created_at, key"
        )
        with self._faults():
            rows = self._connect().execute(sql, args).fetchall()
        return [self._record(r) for r in rows]

    def put_meta(self, namespace, key, value) -> None:
        with self._tx() as c:
            c.execute(
                "INSERT OR REPLACE INTO meta (namespace, key, value) VALUES (?,?,?)",
                (namespace, key, canonical_json(value)),
            )

    def get_meta(self, namespace, key, default=None):
        with self._faults():
            row = (
                self._connect()
                .execute("SELECT value FROM meta WHERE namespace=? AND key=?", (namespace, key))
                .fetchone()
            )
        return json.loads(row["value"]) if row else default

    def meta_keys(self, namespace):
        with self._faults():
            rows = (
                self._connect()
                .execute("SELECT key FROM meta WHERE namespace=? ORDER BY key", (namespace,))
                .fetchall()
            )
        return [r["key"] for r in rows]


def _check_sqlite_header(p: Path) -> None:
    """Refuse a file that is not SQLite before SQLite's own 'file is not a database'."""
    try:
        with open(p, "rb") as f:
            head = f.read(16)
    except OSError as e:
        raise StoreError(f"cannot read store {str(p)!r}: {e.strerror or e}") from None
    if head and head != b"SQLite format 3\x00":
        raise StoreError(f"store {str(p)!r} is not an SQLite file")


def open_store(url: str | Path, readonly: bool | None = None) -> Store:
    """Open a store from a path (``results.db``) or URL (``sqlite:///results.db``).

    ``readonly`` as for :class:`SQLiteStore` (default: read-only where not writable).
    """
    s = str(url)
    if s.startswith("sqlite:///"):
        s = s[len("sqlite:///") :]
    elif "://" in s:
        raise StoreError(f"unsupported store URL {url!r}: use a path or sqlite:///PATH")
    return SQLiteStore(s, readonly=readonly)
