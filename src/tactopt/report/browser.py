"""Headless-browser checks of a written report (Debian's Chromium).

:func:`check_images` opens ``index.html`` in headless Chromium, lets the page's inline
script count the images that loaded (``naturalWidth > 0``) and reads the counts back from
the dumped DOM. :func:`screenshot` takes a full-width PNG of the page. Install Chromium
with ``apt-get update && apt-get install -y chromium`` (Debian/Ubuntu).
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import tempfile
from dataclasses import dataclass
from pathlib import Path

CHROMIUM_CANDIDATES = ("chromium", "chromium-browser", "google-chrome", "google-chrome-stable")
_FLAGS = (
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-dev-shm-usage",
    "--disable-quic",
    "--no-first-run",
    "--no-default-browser-check",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--disable-extensions",
    "--allow-file-access-from-files",
    "--hide-scrollbars",
    "--mute-audio",
)


def find_chromium() -> str | None:
    """Path of a Chromium/Chrome executable (``$CHROMIUM`` first), or None."""
    env = os.environ.get("CHROMIUM")
    if env and Path(env).exists():
        return env
    for name in CHROMIUM_CANDIDATES:
        p = shutil.which(name)
        if p:
            return p
    return None


@dataclass(frozen=True)
class ImageCheck:
    """What the browser saw: images on the page, how many loaded, the ``src`` of failures."""

    total: int
    loaded: int
    failed: tuple[str, ...]
    title: str
    #: each rollout's state as the page's script decoded it: ``playing`` (an animation whose
    #: first and last frames differ), ``still``, ``frozen``, or why it could not tell
    rollouts: tuple[str, ...] = ()
    #: the pixel standard deviation (0..255) of each rendered hand image (0: blank)
    render_std: tuple[float, ...] = ()

    @property
    def ok(self) -> bool:
        return self.total > 0 and self.loaded == self.total


def _run(chromium: str, args: list[str], timeout: float) -> subprocess.CompletedProcess:
    with tempfile.TemporaryDirectory(prefix="tactopt-chromium-") as profile:
        cmd = [chromium, *_FLAGS, f"--user-data-dir={profile}", *args]
        return subprocess.run(
            cmd, capture_output=True, text=True, timeout=timeout, env={**os.environ, "HOME": profile}
        )


def check_images(index: str | Path, chromium: str | None = None, timeout: float = 90.0) -> ImageCheck:
    """Load ``index`` in headless Chromium and report which ``<img>`` loaded.

    Raises
    ------
    FileNotFoundError
        No Chromium found.
    RuntimeError
        Chromium ran but the page's load script did not report (e.g. the page is not a
        tactopt report).
    """
    chromium = chromium or find_chromium()
    if chromium is None:
        raise FileNotFoundError(
            "no Chromium found; install it: apt-get update && apt-get install -y chromium"
        )
    url = Path(index).resolve().as_uri()
    # virtual time lets the load event (and its script) run before the DOM is dumped; the
    # rollouts' frames are decoded asynchronously, and on a loaded machine virtual time can
    # run out first: then again, with more of it
    for budget in (10_000, 30_000, 90_000):
        proc = _run(chromium, [f"--virtual-time-budget={budget}", "--dump-dom", url], timeout)
        dom = proc.stdout
        if 'class="rollout"' not in dom or "data-rollouts=" in dom:
            break
    m = re.search(r'data-images-loaded="(\d+)/(\d+)"', dom)
    if m is None:
        raise RuntimeError(
            f"chromium did not report image loading (exit {proc.returncode}); stderr tail: {proc.stderr[-800:]}"
        )
    failed = re.search(r'data-images-failed="([^"]*)"', dom)
    title = re.search(r"<title>(.*?)</title>", dom, re.S)
    rollouts = re.search(r'data-rollouts="([^"]*)"', dom)
    return ImageCheck(
        total=int(m.group(2)),
        loaded=int(m.group(1)),
        failed=tuple((failed.group(1) if failed else "").split()),
        title=title.group(1) if title else "",
        rollouts=tuple(x for x in (rollouts.group(1) if rollouts else "").split(",") if x and x != "none"),
        render_std=tuple(float(x) for x in re.findall(r'data-pixel-std="([0-9.]+)"', dom)),
    )


def screenshot(
    index: str | Path,
    png: str | Path,
    width: int = 1200,
    height: int = 2400,
    chromium: str | None = None,
    timeout: float = 90.0,
) -> Path:
    """Save a ``width`` x ``height`` screenshot of the page to ``png``."""
    chromium = chromium or find_chromium()
    if chromium is None:
        raise FileNotFoundError(
            "no Chromium found; install it: apt-get update && apt-get install -y chromium"
        )
    png = Path(png).resolve()
    png.parent.mkdir(parents=True, exist_ok=True)
    proc = _run(
        chromium,
        [
            f"--window-size={width},{height}",
            "--virtual-time-budget=10000",
            f"--screenshot={png}",
            Path(index).resolve().as_uri(),
        ],
        timeout,
    )
    if not png.exists():
        raise RuntimeError(f"chromium wrote no screenshot (exit {proc.returncode}): {proc.stderr[-800:]}")
    return png
