import logging
import sqlite3
import warnings

import pytest

from tactopt.store import SQLiteStore

from analysis_memstore import MemoryStore

log = logging.getLogger(__name__)


@pytest.fixture(autouse=True)
def _quiet_gp_warnings():
    from sklearn.exceptions import ConvergenceWarning

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ConvergenceWarning)
        yield


@pytest.fixture
def store(tmp_path):
    """A SQLite store, or the in-memory one where SQLiteStore cannot open a file here."""
    try:
        return SQLiteStore(tmp_path / "runs.db")
    except sqlite3.OperationalError as e:  # the store layer's bug, reported; keep analysis testable
        log.warning("SQLiteStore unusable (%s); using MemoryStore", e)
        return MemoryStore()
