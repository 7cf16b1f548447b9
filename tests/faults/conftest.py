"""A small file system to fill: a tmpfs mounted for one test (root only; skipped elsewhere)."""

from __future__ import annotations

import os
import subprocess
from pathlib import Path

import pytest


class Tmpfs:
    """A tmpfs at ``path`` whose size can be changed while mounted (``resize``)."""

    def __init__(self, path: Path):
        self.path = path

    def _mount(self, *opts: str) -> subprocess.CompletedProcess:
        return subprocess.run(["mount", "-t", "tmpfs", *opts, "tmpfs", str(self.path)], capture_output=True)

    def resize(self, size: str) -> None:
        r = self._mount("-o", f"remount,size={size}")
        assert r.returncode == 0, r.stderr

    def fill(self, leave: int) -> Path:
        """A filler file that leaves ``leave`` bytes free; delete it to free the space."""
        filler = self.path / "filler"
        free = os.statvfs(self.path).f_bavail * os.statvfs(self.path).f_frsize
        with open(filler, "wb") as f:
            f.write(b"\0" * max(0, free - leave))
        return filler


@pytest.fixture
def tmpfs(tmp_path):
    """``tmpfs.path``: an empty 64 MiB tmpfs, unmounted after the test."""
    if os.geteuid() != 0:
        pytest.skip("mounting a tmpfs needs root (CI runs as root)")
    fs = Tmpfs(tmp_path / "fs")
    fs.path.mkdir()
    r = fs._mount("-o", "size=64m")
    if r.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here: {r.stderr.decode().strip()}")
    try:
        yield fs
    finally:
        subprocess.run(["umount", "-l", str(fs.path)], capture_output=True)
