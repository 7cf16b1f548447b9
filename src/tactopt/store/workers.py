"""Who holds a run: a worker is ``host:pid``, and one on this host can be checked for life."""

from __future__ import annotations

import os
import socket


def default_worker() -> str:
    """``host:pid`` of this process (what :func:`worker_is_dead` can check)."""
    return f"{socket.gethostname()}:{os.getpid()}"


def worker_is_dead(worker: str | None) -> bool:
    """True for a ``host:pid`` worker on this host whose process is gone."""
    if not worker or ":" not in worker:
        return False
    host, _, pid = worker.rpartition(":")
    if host != socket.gethostname() or not pid.isdigit():
        return False
    try:
        os.kill(int(pid), 0)
    except ProcessLookupError:
        return True
    except PermissionError:
        return False
    return False
