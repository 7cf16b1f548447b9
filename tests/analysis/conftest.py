import logging
import warnings

import pytest

from tactopt.store import SQLiteStore

log = logging.getLogger(__name__)


@pytest.fixture(autouse=True)
def _quiet_gp_warnings():
    from sklearn.exceptions import ConvergenceWarning

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ConvergenceWarning)
        yield


@pytest.fixture
def store(tmp_path):
    """A fresh SQLite store."""
    return SQLiteStore(tmp_path / "runs.db")


@pytest.fixture
def store_factory(tmp_path):
    """Fresh stores on demand: ``store_factory("name")``."""
    return lambda name: SQLiteStore(tmp_path / f"{name}.db")
