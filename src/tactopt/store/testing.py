"""Helpers for the store contract tests: worker functions that spawned processes can import."""

from __future__ import annotations

import multiprocessing as mp

from tactopt.store.base import RunSpec
from tactopt.store.sqlite import open_store


def claim_worker(path: str, key: str, queue) -> None:
    """Try to claim ``key``; report the outcome on ``queue``."""
    queue.put(open_store(path).claim(key, f"proc-{mp.current_process().pid}"))


def write_worker(path: str, worker_id: int, n: int, epochs: int = 3) -> None:
    """Submit, claim, log ``epochs`` epochs and complete ``n`` runs."""
    st = open_store(path)
    for i in range(n):
        rec = st.submit(RunSpec("block", "A21", seed=1000 * worker_id + i, budget="smoke"))
        st.claim(rec.key)
        for e in range(epochs):
            st.log_epoch(rec.key, e, {"test_success": e / epochs})
        st.complete(rec.key, {"final_success": 1.0, "eval_successes": [1.0] * 50})
