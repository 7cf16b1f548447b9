"""The results store: runs keyed by the hash of their canonical spec.

:class:`SQLiteStore` (WAL mode) is the embedded default. See :class:`Store` for the
contract every backend keeps.
"""

from tactopt.store.base import Claim, RunRecord, RunSpec, RunState, Store, StoreError
from tactopt.store.sqlite import SQLiteStore, open_store

__all__ = ["Claim", "RunRecord", "RunSpec", "RunState", "Store", "StoreError", "SQLiteStore", "open_store"]
