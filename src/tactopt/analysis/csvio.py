"""Reading ``runs.csv``: one row per evaluated (configuration, seed).

Columns: ``config`` (``A21[Thumb2,Ring2]``, ``A21``, ``A0`` or a 21-character 0/1 mask;
required), ``success`` (in [0, 1]; required), ``task`` and ``seed`` (optional). Other
columns are ignored; blank lines are skipped; a UTF-8 byte-order mark (Excel's "CSV UTF-8")
is accepted. A column named twice and a negative seed are errors. A ``config`` such as
``A21[Thumb2,Ring2]`` may be quoted or not (an unquoted one is rejoined at its commas).
Rows whose configuration is a valid configuration but not a subset
of A21 (``A92`` ...) are returned separately, as they cannot enter the A21 analysis.
"""

from __future__ import annotations

import csv
import io
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from tactopt.configs import ConfigError, config_to_mask, resolve
from tactopt.errors import InputError, read_text


class RunsCSVError(InputError):
    """A malformed ``runs.csv``; the message names the row and the reason."""


@dataclass(frozen=True)
class RunsTable:
    """The usable rows of a runs CSV."""

    masks: np.ndarray  # (n, 21) bool
    success: np.ndarray  # (n,)
    tasks: tuple[str | None, ...]
    seeds: tuple[int | None, ...]
    rows: tuple[int, ...]  # 1-based data row numbers
    ignored: tuple[dict, ...]  # rows with a non-A21 configuration

    def __len__(self) -> int:
        return len(self.success)


def _rejoin_config(fields: list[str], ci: int, n_cols: int) -> list[str]:
    """Undo the split of an unquoted ``A21[Thumb2,Ring2]`` at its commas."""
    if len(fields) <= n_cols or ci >= len(fields) or "[" not in fields[ci] or "]" in fields[ci]:
        return fields
    j = ci
    while j + 1 < len(fields) and "]" not in fields[j]:
        j += 1
    return fields[:ci] + [",".join(fields[ci : j + 1])] + fields[j + 1 :]


def read_runs_csv(path: str | Path, task: str | None = None) -> RunsTable:
    """Parse ``runs.csv`` (see the module docstring); a missing or empty file gives no rows.

    Parameters
    ----------
    path : path
    task : str, optional
        Keep only rows of this task (rows without a task are kept).

    Raises
    ------
    RunsCSVError
        On a missing required column or a malformed row (row number = data row, 1-based;
        the file line is one more because of the header).
    """
    p = Path(path)
    empty = RunsTable(np.zeros((0, 21), bool), np.zeros(0), (), (), (), ())
    if not p.exists() and not p.is_symlink():
        return empty
    text = read_text(p, "runs file", RunsCSVError)  # a directory, binary or UTF-16 file: an error
    if not text.strip():
        return empty
    lines = list(csv.reader(io.StringIO(text, newline="")))
    header = [c.strip() for c in lines[0]] if lines else []
    dup = sorted({c for c in header if header.count(c) > 1})
    if dup:
        raise RunsCSVError(f"{p}: the header names column(s) {dup} more than once (columns: {header})")
    for need in ("config", "success"):
        if need not in header:
            raise RunsCSVError(f"{p}: missing column {need!r} (columns: {header})")
    ci = header.index("config")
    masks, succ, tasks, seeds, rows, ignored = [], [], [], [], [], []
    for i, fields in enumerate(lines[1:], start=1):
        where = f"{p}: row {i} (line {i + 1})"
        if not any(f.strip() for f in fields):
            continue  # blank line
        fields = _rejoin_config(fields, ci, len(header))
        if len(fields) != len(header):
            what = "more" if len(fields) > len(header) else "fewer"
            raise RunsCSVError(
                f"{where}: {what} fields ({len(fields)}) than the header has columns ({len(header)})"
            )
        r = {k: v.strip() for k, v in zip(header, fields)}
        cfg, s = r.get("config"), r.get("success")
        if not cfg:
            raise RunsCSVError(f"{where}: empty 'config'")
        if not s:
            raise RunsCSVError(f"{where}: empty 'success'")
        try:
            val = float(s)
        except ValueError:
            raise RunsCSVError(f"{where}: 'success' {s!r} is not a number") from None
        if not math.isfinite(val) or not 0.0 <= val <= 1.0:
            raise RunsCSVError(f"{where}: 'success' {val} is outside [0, 1]")
        seed = r.get("seed") or None
        if seed is not None:
            try:
                seed = int(seed)
            except ValueError:
                raise RunsCSVError(f"{where}: 'seed' {seed!r} is not an integer") from None
            if seed < 0:
                raise RunsCSVError(f"{where}: 'seed' {seed} is negative; seeds are integers >= 0")
        t = r.get("task") or None
        if task is not None and t is not None and t != task:
            continue
        try:
            conf = resolve(cfg)
        except ConfigError as e:
            raise RunsCSVError(f"{where}: bad 'config' {cfg!r}: {e}") from None
        try:
            m = config_to_mask(conf)
        except ConfigError:
            ignored.append({"row": i, "config": conf.name, "reason": "not a subset of A21"})
            continue
        masks.append(m)
        succ.append(val)
        tasks.append(t)
        seeds.append(seed)
        rows.append(i)
    if not rows:
        return RunsTable(empty.masks, empty.success, (), (), (), tuple(ignored))
    return RunsTable(np.array(masks), np.array(succ), tuple(tasks), tuple(seeds), tuple(rows), tuple(ignored))
