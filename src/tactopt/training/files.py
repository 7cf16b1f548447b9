"""Writing a run's files (checkpoints, policy artifacts) so that no fault leaves half of one.

Both :mod:`tactopt.training.run` and :mod:`tactopt.training.policy` write through
:func:`atomic_save`; it imports nothing above :mod:`tactopt.errors`.
"""

from __future__ import annotations

import os
from contextlib import suppress
from pathlib import Path
from typing import Any

import torch

from tactopt.errors import storage_error


def temp_name(path: Path) -> Path:
    """``.<name>.<pid>.tmp`` beside ``path``: the temporary file :func:`atomic_save` writes."""
    return path.with_name(f".{path.name}.{os.getpid()}.tmp")


def atomic_save(obj: Any, path: str | Path, what: str = "checkpoint") -> Path:
    """``torch.save`` to a temporary file renamed onto ``path``.

    A reader sees the old file or the new one, never half of one. On any failure the
    temporary file is removed (on a full disk it would keep the space it took), and a full
    disk or an I/O error is a :class:`~tactopt.errors.StorageError` naming ``path``.

    Returns
    -------
    Path
        ``path``.
    """
    path = Path(path)
    tmp = temp_name(path)
    try:
        # through a Python file object, so a full disk surfaces as the OSError it is (given a
        # path, torch's writer reports only "unexpected pos ...")
        with open(tmp, "wb") as f:
            torch.save(obj, f)
        os.replace(tmp, path)
    except BaseException as e:
        with suppress(OSError):
            tmp.unlink()
        if (fault := storage_error(e, path, what)) is not None:
            raise fault from None
        raise
    return path
