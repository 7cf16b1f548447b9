"""SQLite backend (WAL). Safe for several writer processes on one machine."""

from __future__ import annotations

import json
import os
import socket
import sqlite3
import time
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from tactopt.store.base import RunRecord, RunSpec, RunState, Store, StoreError, canonical_json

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


def default_worker() -> str:
    return f"{socket.gethostname()}:{os.getpid()}"


class SQLiteStore(Store):
    """:class:`Store` in one SQLite file (WAL journal, 60 s busy timeout).

    Each method opens a short ``BEGIN IMMEDIATE`` transaction, so concurrent writers
    serialise on SQLite's lock instead of failing. The connection is per process: a store
    object pickled to another process (pool, Ray) reconnects there.
    """

    def __init__(self, path: str | Path):
        self.path = str(Path(path))
        Path(self.path).parent.mkdir(parents=True, exist_ok=True)
        self._conn = None
        self._pid = None
        # executescript manages its own transaction; the schema is idempotent
        self._connect().executescript(_SCHEMA)

    def __getstate__(self):
        return {"path": self.path}

    def __setstate__(self, state):
        self.path = state["path"]
        self._conn = None
        self._pid = None

    def _connect(self) -> sqlite3.Connection:
        if self._conn is None or self._pid != os.getpid():
            conn = sqlite3.connect(self.path, timeout=60.0, isolation_level=None)
            conn.execute("PRAGMA journal_mode=WAL")
            conn.execute("PRAGMA synchronous=NORMAL")
            conn.execute("PRAGMA foreign_keys=ON")
            conn.row_factory = sqlite3.Row
            self._conn, self._pid = conn, os.getpid()
        return self._conn

    class _Tx:
        def __init__(self, conn):
            self.conn = conn

        def __enter__(self):
            self.conn.execute("BEGIN IMMEDIATE")
            return self.conn

        def __exit__(self, exc_type, exc, tb):
            if exc_type is None:
                self.conn.execute("COMMIT")
            else:
                self.conn.execute("ROLLBACK")
            return False

    def _tx(self):
        return self._Tx(self._connect())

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
        row = self._connect().execute("SELECT * FROM runs WHERE key=?", (key,)).fetchone()
        return self._record(row) if row else None

    def claim(self, key: str, worker: str | None = None, steal: bool = False) -> bool:
        worker = worker or default_worker()
        allowed = ("pending", "failed", "running") if steal else ("pending", "failed")
        with self._tx() as c:
            cur = c.execute(
                f"UPDATE runs SET state='running', worker=?, started_at=?, attempts=attempts+1, error=NULL"
                f" WHERE key=? AND state IN ({','.join('?' * len(allowed))})",
                (worker, time.time(), key, *allowed),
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
        return [self._record(r) for r in self._connect().execute(sql, args).fetchall()]

    def put_meta(self, namespace, key, value) -> None:
        with self._tx() as c:
            c.execute(
                "INSERT OR REPLACE INTO meta (namespace, key, value) VALUES (?,?,?)",
                (namespace, key, canonical_json(value)),
            )

    def get_meta(self, namespace, key, default=None):
        row = (
            self._connect()
            .execute("SELECT value FROM meta WHERE namespace=? AND key=?", (namespace, key))
            .fetchone()
        )
        return json.loads(row["value"]) if row else default

    def meta_keys(self, namespace):
        rows = (
            self._connect()
            .execute("SELECT key FROM meta WHERE namespace=? ORDER BY key", (namespace,))
            .fetchall()
        )
        return [r["key"] for r in rows]


def open_store(url: str | Path) -> Store:
    """Open a store from a path (``results.db``) or URL (``sqlite:///results.db``)."""
    s = str(url)
    if s.startswith("sqlite:///"):
        s = s[len("sqlite:///") :]
    elif "://" in s:
        raise StoreError(f"unsupported store URL {url!r}: use a path or sqlite:///PATH")
    return SQLiteStore(s)
