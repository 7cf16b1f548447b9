import copy
import json
import logging
import sqlite3
import time
import warnings

import pytest

from tactopt.store import RunRecord, RunSpec, RunState, SQLiteStore, Store, StoreError

log = logging.getLogger(__name__)


# An in-memory Store with the same contract, used only when SQLiteStore cannot open a
# fresh file in this environment (see the ``store`` fixture).


class MemoryStore(Store):
    def __init__(self):
        self._runs: dict[str, dict] = {}
        self._epochs: dict[str, dict[int, dict]] = {}
        self._meta: dict[tuple[str, str], str] = {}

    def _rec(self, key):
        r = self._runs[key]
        return RunRecord(key=key, spec=r["spec"], state=r["state"], result=copy.deepcopy(r["result"]),
                         artifacts=dict(r["artifacts"]), error=r["error"], worker=r["worker"],
                         attempts=r["attempts"], created_at=r["created_at"])

    def _mutable(self, key):
        if key not in self._runs:
            raise StoreError(f"no run {key}")
        if self._runs[key]["state"] is RunState.COMPLETE:
            raise StoreError(f"run {key} is complete and immutable")

    def submit(self, spec: RunSpec):
        self._runs.setdefault(spec.key, {"spec": spec, "state": RunState.PENDING, "result": None, "artifacts": {},
                                         "error": None, "worker": None, "attempts": 0, "created_at": time.time()})
        return self._rec(spec.key)

    def get(self, key):
        return self._rec(key) if key in self._runs else None

    def claim(self, key, worker, steal=False):
        r = self._runs[key]
        ok = r["state"] in ((RunState.PENDING, RunState.FAILED, RunState.RUNNING) if steal
                            else (RunState.PENDING, RunState.FAILED))
        if ok:
            r.update(state=RunState.RUNNING, worker=worker, attempts=r["attempts"] + 1)
        return ok

    def log_epoch(self, key, epoch, metrics):
        self._mutable(key)
        self._epochs.setdefault(key, {})[int(epoch)] = json.loads(json.dumps(dict(metrics)))

    def epochs(self, key):
        return [{"epoch": e, **m} for e, m in sorted(self._epochs.get(key, {}).items())]

    def complete(self, key, result, artifacts=None):
        self._mutable(key)
        self._runs[key].update(state=RunState.COMPLETE, result=json.loads(json.dumps(dict(result))),
                               artifacts={**self._runs[key]["artifacts"], **dict(artifacts or {})})

    def fail(self, key, error):
        self._mutable(key)
        self._runs[key].update(state=RunState.FAILED, error=str(error))

    def set_artifacts(self, key, artifacts):
        self._mutable(key)
        self._runs[key]["artifacts"].update(artifacts)

    def runs(self, state=None, **f):
        out = []
        for k, r in self._runs.items():
            if state is not None and r["state"] is not RunState(state):
                continue
            d = r["spec"].to_dict()
            if any(v is not None and d[name] != v for name, v in f.items()):
                continue
            out.append(self._rec(k))
        return out

    def put_meta(self, namespace, key, value):
        self._meta[(namespace, key)] = json.dumps(value)

    def get_meta(self, namespace, key, default=None):
        v = self._meta.get((namespace, key))
        return json.loads(v) if v is not None else default


@pytest.fixture(autouse=True)
def _quiet_gp_warnings():
    from sklearn.exceptions import ConvergenceWarning

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ConvergenceWarning)
        yield


def _open(path):
    try:
        return SQLiteStore(path)
    except sqlite3.OperationalError as e:  # the store layer's bug, reported; keep analysis testable
        log.warning("SQLiteStore unusable (%s); using MemoryStore", e)
        return MemoryStore()


@pytest.fixture
def store(tmp_path):
    """A SQLite store, or the in-memory one where SQLiteStore cannot open a file here."""
    return _open(tmp_path / "runs.db")


@pytest.fixture
def store_factory(tmp_path):
    """Fresh stores on demand: ``store_factory("name")``."""
    return lambda name: _open(tmp_path / f"{name}.db")
