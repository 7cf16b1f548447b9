"""Reading ``runs.csv``: one row per evaluated (configuration, seed).

Columns: ``config`` (``A21[Thumb2,Ring2]``, ``A21``, ``A0`` or a 21-character 0/1 mask;
required), ``success`` (in [0, 1]; required), ``task`` and ``seed`` (optional). Other
columns are ignored; blank lines are skipped; a UTF-8 byte-order mark (Excel's "CSV UTF-8")
is accepted. A column named twice and a negative seed are errors. A ``config`` such as
``A21[Thumb2,Ring2]`` may be quoted or not (an unquoted one is rejoined at its commas).
Rows whose configuration is a valid configuration but not a subset
of A21 (``A92`` ...) are returned separately, as they cannot enter the A21 analysis.

Another hand (``hand="allegro"``): configurations are that hand's (``A17``,
``A17[Thumb1,Palm]``, 17-character masks); one of another hand is an error naming it.

A row is at most :data:`MAX_ROW_CHARS` characters and :data:`MAX_ROW_FIELDS` fields, and a
field at most csv's field limit (131072 characters); a longer one is an error naming the row
and its line. Reading is linear in the file's size, and an error message quotes at most
:data:`~tactopt.configs.QUOTE_CHARS` characters of any value.
"""

from __future__ import annotations

import csv
import io
import itertools
import math
from collections import Counter
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from tactopt.configs import A21_CHANNELS, ConfigError, config_to_mask, mask_to_int, resolve
from tactopt.errors import QUOTE_CHARS, InputError, clip, read_user_file
from tactopt.hands import Hand, get_hand


class RunsCSVError(InputError):
    """A malformed ``runs.csv``; the message names the row and the reason."""


#: The most characters one row of a runs CSV may hold (its fields' characters and the
#: commas between them; a quoted field may carry the row over several lines). A real row is
#: far shorter: an ``A21[...]`` naming all 21 channels is about 200 characters, the longest
#: built-in subset (``A92[...]`` with all 92 channels) 1725, and a file exported from a store
#: (``tactopt export``, columns renamed) adds an error traceback, a result and its parameters
#: as JSON, a few kB each. 1 MiB leaves a wide margin and refuses at once a file such as one
#: 7 MB line ``A21[Thumb2,Thumb2,...`` of 10**6 commas.
MAX_ROW_CHARS = 1 << 20

#: The most fields one row (and the header) may have. An unquoted ``A92[...]`` with all 92
#: channels splits into 92 fields, and an export has 29 columns; 10 000 is generous for any
#: spreadsheet and keeps the row's work bounded.
MAX_ROW_FIELDS = 10_000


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
    """Undo the split of an unquoted ``A21[Thumb2,Ring2]`` at its commas.

    One pass over the fields after ``ci`` to the first holding ``]``, one join and one slice
    assignment: linear in the row (the list is changed in place and returned).
    """
    if len(fields) <= n_cols or ci >= len(fields) or "[" not in fields[ci] or "]" in fields[ci]:
        return fields
    end = next((j for j in range(ci + 1, len(fields)) if "]" in fields[j]), len(fields) - 1)
    fields[ci : end + 1] = [",".join(fields[ci : end + 1])]
    return fields


def _rows(text: str, p: Path):
    """``(line, fields)`` for each row of the CSV ``text``: the line the row starts on (1-based).

    Each row is checked against :data:`MAX_ROW_FIELDS` and :data:`MAX_ROW_CHARS`, and csv's
    own errors (a field past its limit, ...) are a :class:`RunsCSVError` naming the row (data
    rows from 1, as :func:`read_runs_csv` counts them) and its line.
    """
    reader = csv.reader(io.StringIO(text, newline=""))
    line = 1
    for row in itertools.count():
        where = f"{p}: the header (line 1)" if row == 0 else f"{p}: row {row} (line {line})"
        try:
            fields = next(reader)
        except StopIteration:
            return
        except csv.Error as e:
            if "field limit" in str(e):
                why = (
                    f"a field is longer than {csv.field_size_limit()} characters (csv's field limit;"
                    f" a runs CSV row holds at most {MAX_ROW_CHARS})"
                )
            else:
                why = f"not readable as CSV ({e})"
            raise RunsCSVError(f"{where}: {why}") from None
        if len(fields) > MAX_ROW_FIELDS:
            raise RunsCSVError(
                f"{where}: {len(fields)} fields; a runs CSV row has at most {MAX_ROW_FIELDS} (MAX_ROW_FIELDS)"
            )
        n_chars = sum(map(len, fields)) + len(fields) - 1
        if n_chars > MAX_ROW_CHARS:
            raise RunsCSVError(
                f"{where}: {n_chars} characters; a runs CSV row has at most {MAX_ROW_CHARS} (MAX_ROW_CHARS)"
            )
        yield line, fields
        line = reader.line_num + 1


_A21_INDEX = {name: j for j, name in enumerate(A21_CHANNELS)}


def _plain_a21_code(cfg: str, base: str = "A21", index: dict[str, int] = _A21_INDEX) -> int | None:
    """The integer code (bit i = channel i) of a plainly valid A21 subset, else None.

    Accepts ``A21``, ``A0``, ``A21[ch,...]`` with known, distinct channels and no spaces,
    and 21-character 0/1 masks. A fast path for large files: :func:`resolve` builds a full
    :class:`Config` per row (seconds at 100k rows). Everything else goes through
    :func:`resolve`, so what is accepted and every error message stay resolve's.
    ``base`` and ``index`` (channel name -> position) are another hand's base and channels.
    """
    n = len(index)
    if cfg == base:
        return 2**n - 1
    if cfg == "A0":
        return 0
    if len(cfg) == n and cfg.count("0") + cfg.count("1") == n:
        return int(cfg[::-1], 2)  # character i is channel i, the lowest bit first
    if not (cfg.startswith(base + "[") and cfg.endswith("]")):
        return None
    z = 0
    for name in cfg[len(base) + 1 : -1].split(","):
        j = index.get(name)
        if j is None or z >> j & 1:
            return None
        z |= 1 << j
    return z


def read_runs_csv(path: str | Path, task: str | None = None, hand: str | Hand | None = None) -> RunsTable:
    """Parse ``runs.csv`` (see the module docstring); a missing or empty file gives no rows.

    Parameters
    ----------
    path : path
    task : str, optional
        Keep only rows of this task (rows without a task are kept).
    hand : str or Hand, optional
        Whose configurations the rows name (default the Shadow Hand); masks are over its
        base channels (:attr:`~tactopt.hands.Hand.channel_names`).

    Raises
    ------
    RunsCSVError
        On a missing required column or a malformed row (row number = data row, 1-based;
        the file line is one more because of the header).
    """
    p = Path(path)
    h = get_hand(hand)
    base, index = h.base_config, {name: j for j, name in enumerate(h.channel_names)}
    n_ch = len(index)
    empty = RunsTable(np.zeros((0, n_ch), bool), np.zeros(0), (), (), (), ())
    try:
        missing = not p.exists() and not p.is_symlink()
    except OSError:  # a name the OS refuses (too long): read_user_file says so
        missing = False
    if missing:
        return empty
    text = read_user_file(p, "runs file", RunsCSVError)  # a directory, binary or UTF-16 file: an error
    if not text.strip():
        return empty
    records = _rows(text, p)
    header = [c.strip() for c in next(records, (1, []))[1]]
    dup = sorted(c for c, k in Counter(header).items() if k > 1)
    if dup:
        raise RunsCSVError(
            f"{p}: the header names column(s) {clip(dup)} more than once (columns: {clip(header)})"
        )
    for need in ("config", "success"):
        if need not in header:
            raise RunsCSVError(f"{p}: missing column {need!r} (columns: {clip(header)})")
    ci = header.index("config")
    codes, succ, tasks, seeds, rows, ignored = [], [], [], [], [], []
    for i, (line, fields) in enumerate(records, start=1):
        where = f"{p}: row {i} (line {line})"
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
            raise RunsCSVError(f"{where}: 'success' {clip(s)} is not a number") from None
        if not math.isfinite(val) or not 0.0 <= val <= 1.0:
            raise RunsCSVError(f"{where}: 'success' {val} is outside [0, 1]")
        seed = r.get("seed") or None
        if seed is not None:
            try:
                seed = int(seed)
            except ValueError:  # also more than 4300 digits
                raise RunsCSVError(f"{where}: 'seed' {clip(seed)} is not an integer") from None
            if seed < 0:
                n = str(seed)
                raise RunsCSVError(
                    f"{where}: 'seed' {n if len(n) <= QUOTE_CHARS else clip(n)} is negative;"
                    " seeds are integers >= 0"
                )
        t = r.get("task") or None
        if task is not None and t is not None and t != task:
            continue
        z = _plain_a21_code(cfg, base, index)
        if z is None:
            try:
                conf = resolve(cfg, hand)
            except ConfigError as e:
                raise RunsCSVError(f"{where}: bad 'config' {clip(cfg)}: {e}") from None
            try:
                z = mask_to_int(config_to_mask(conf), h)
            except ConfigError:
                ignored.append({"row": i, "config": conf.name, "reason": f"not a subset of {base}"})
                continue
        codes.append(z)
        succ.append(val)
        tasks.append(t)
        seeds.append(seed)
        rows.append(i)
    if not rows:
        return RunsTable(empty.masks, empty.success, (), (), (), tuple(ignored))
    masks = ((np.array(codes, dtype=np.int64)[:, None] >> np.arange(n_ch)) & 1).astype(bool)
    return RunsTable(masks, np.array(succ), tuple(tasks), tuple(seeds), tuple(rows), tuple(ignored))
