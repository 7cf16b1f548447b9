"""Where a store's runs keep their files (checkpoints, TensorBoard logs), one folder per store.

A run's key is a hash of its spec only, so two stores holding the same spec would share
``<folder>/<key>`` if they shared a folder: the second store would "resume" the first one's
checkpoint and complete with none of its epochs. So:

* a file store ``results/tactopt.db`` keeps its runs under ``results/tactopt.db.artifacts/``
  (:func:`default_artifacts_root`), next to SQLite's own ``-wal`` and ``-shm`` files;
* the first store to use an artifact folder claims it with a marker file
  (:data:`MARKER`, holding the store's :attr:`~tactopt.store.Store.store_id`), and
  :func:`claim_artifacts_root` refuses a folder whose marker names another store.

Stores written before this layout kept their runs in ``<store folder>/runs/<key>``, shared by
every store in that folder. Complete runs keep their recorded paths (nothing is moved). An
unfinished run's checkpoint is moved from there into the store's own folder by
:func:`adopt_legacy_run` only when nothing else owns ``runs/`` and the checkpoint's epochs
are all in this store (the training layer checks the second part when it loads it).
"""

from __future__ import annotations

import json
import logging
import os
from pathlib import Path

from tactopt.errors import StorageError, storage_error
from tactopt.store.base import Store, StoreError

log = logging.getLogger(__name__)

#: File in an artifact folder naming the store that owns it.
MARKER = ".tactopt-store.json"
#: The folder name of the shared layout used before artifact folders belonged to a store.
LEGACY_DIR = "runs"


def default_artifacts_root(store: Store) -> Path:
    """``<store file>.artifacts`` for a file store (e.g. ``results/tactopt.db.artifacts``),
    else ``./tactopt-runs``."""
    path = getattr(store, "path", None)
    return Path(f"{path}.artifacts") if path else Path("tactopt-runs")


def _read_marker(marker: Path) -> dict:
    try:
        return json.loads(marker.read_text())
    except (OSError, ValueError) as e:
        raise StoreError(
            f"artifact folder {str(marker.parent)!r}: unreadable owner file {MARKER}: {e}"
        ) from None


def artifacts_owner(root: str | Path) -> dict | None:
    """The owner recorded in ``root`` (``{"store_id": ..., "store": path}``), or None."""
    marker = Path(root) / MARKER
    return _read_marker(marker) if marker.exists() else None


def claim_artifacts_root(store: Store, root: str | Path) -> Path:
    """Make ``root`` this store's artifact folder, or refuse one another store owns.

    The marker is created with ``O_EXCL``, so of two stores claiming a new folder at once
    exactly one wins and the other is refused.

    Parameters
    ----------
    store : Store
        The store whose runs will write under ``root``.
    root : str or Path
        The artifact folder (created if missing).

    Returns
    -------
    Path
        ``root``.

    Raises
    ------
    StoreError
        If another store owns ``root``, or the folder cannot be made.
    """
    root = Path(root)
    if getattr(store, "readonly", False):
        raise StoreError(f"store {getattr(store, 'path', store)!r} is open read-only; it cannot train runs")
    sid = store.store_id
    if sid is None:
        raise StoreError(
            f"store {getattr(store, 'path', store)!r} has no id (read-only?); it cannot write runs"
        )
    try:
        root.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        if (fault := storage_error(e, root, "artifact folder")) is not None:
            raise fault from None
        raise StoreError(f"cannot create artifact folder {str(root)!r}: {e.strerror or e}") from None
    marker = root / MARKER
    mine = {"store_id": sid, "store": str(Path(getattr(store, "path", "")).resolve())}
    try:
        fd = os.open(marker, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o644)
    except FileExistsError:
        owner = _read_marker(marker)
        if owner.get("store_id") != sid:
            raise StoreError(
                f"artifact folder {str(root)!r} belongs to another store ({owner.get('store')!r}); "
                f"runs of {mine['store']!r} would overwrite its checkpoints. Use another folder."
            ) from None
        return root
    except OSError as e:
        if (fault := storage_error(e, root, "artifact folder")) is not None:
            raise fault from None
        raise StoreError(f"cannot claim artifact folder {str(root)!r}: {e.strerror or e}") from None
    try:
        with os.fdopen(fd, "w") as f:
            json.dump(mine, f)
    except OSError as e:  # a full disk: no half-written marker left to refuse the next run
        marker.unlink(missing_ok=True)
        raise storage_error(e, root, "artifact folder") or StorageError.of(
            "an I/O error", root, "artifact folder"
        ) from None
    return root


def legacy_run_dir(store: Store, key: str) -> Path | None:
    """``<store folder>/runs/<key>`` (the layout before per-store folders) of a file store."""
    path = getattr(store, "path", None)
    return Path(path).parent / LEGACY_DIR / key if path else None


def adopt_legacy_run(store: Store, key: str, run_dir: str | Path, checkpoint: str) -> bool:
    """Move an unfinished run's files from the old shared ``runs/`` folder into ``run_dir``.

    Only where ``run_dir`` holds no checkpoint, the old folder holds one, no store claimed the
    old folder, and this store logged epochs for the run (it trained there). Whether the
    checkpoint's epochs are this store's is checked again when it is loaded.

    Returns
    -------
    bool
        True if the run's folder was moved.
    """
    old, new = legacy_run_dir(store, key), Path(run_dir)
    if old is None or (new / checkpoint).exists() or not (old / checkpoint).is_file():
        return False
    if (old.parent / MARKER).exists() or not store.epochs(key):
        return False
    new.parent.mkdir(parents=True, exist_ok=True)
    if new.exists():
        if any(new.iterdir()):
            return False
        new.rmdir()
    try:
        os.replace(old, new)
    except OSError as e:
        log.warning("run %s: could not move its old checkpoint folder %s: %s", key, old, e)
        return False
    log.info("run %s: moved its checkpoint from the old shared folder %s to %s", key, old, new)
    return True
