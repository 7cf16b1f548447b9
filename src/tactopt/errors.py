"""The library's user-facing errors, and reading the text files a user hands in.

Every error caused by what a user gave (an unknown name, a malformed file, an impossible
number, a store that cannot be used) is a :class:`TactoptError`; its message names the
offending value or file and says what would be accepted. The command line prints such an
error as one ``error: ...`` line and exits with status 2. Any other exception is a bug in
tactopt and is shown as one (exit status 1, with the traceback).

This module imports nothing from the package, so every layer can use it.
"""

from __future__ import annotations

import json
import re
import sys
import tomllib
from pathlib import Path


class TactoptError(Exception):
    """Base of every user-facing error: the input, not the code, is at fault."""


class EvaluationError(RuntimeError):
    """An evaluation failed, or a run it needs is held by another process (the store holds the
    run and its error). Not the user's input and not a bug: the command line prints it as one
    ``error:`` line and exits 1."""


class InputError(TactoptError, ValueError):
    """An invalid value or file given by the user (unknown name, out of range, malformed)."""


class FieldError(InputError):
    """An invalid setting of a library call, named by its field (the parameter): the message
    starts with the field's name and the value given, where ``value`` is
    (``"retrains 2: needs ..."``). The command line names the option instead (``--retrains``)."""

    def __init__(self, field_name: str, message: str, value=None):
        self.field = field_name
        super().__init__(f"{field_name}{'' if value is None else f' {value}'}: {message}")


class NotFoundError(InputError, KeyError):
    """An unknown name looked up like a key (e.g. a touch sensor).

    A :class:`KeyError` for code that catches lookups; printed without ``KeyError``'s quotes.
    """

    def __str__(self) -> str:
        return str(self.args[0]) if self.args else ""


def read_text(path: str | Path, what: str, error: type[TactoptError] = InputError) -> str:
    """The UTF-8 text of the user's file ``path``; any problem is ``error`` naming the file.

    Accepts a UTF-8 byte-order mark (Excel's "CSV UTF-8"). A missing file, a directory, an
    unreadable file, a binary file and a file in another encoding (UTF-16, Latin-1 ...)
    each get their own message.

    Parameters
    ----------
    path : str or Path
    what : str
        What the file is, for the message (``"config file"``, ``"plan file"`` ...).
    error : type
        The :class:`TactoptError` subclass to raise.

    Returns
    -------
    str
    """
    p = Path(path)
    name = f"{what} {str(p)!r}"
    if p.is_dir():
        raise error(f"{name} is a directory, not a file")
    if not p.exists():
        raise error(f"{name} does not exist")
    try:
        data = p.read_bytes()
    except PermissionError:
        raise error(f"{name} is not readable (permission denied)") from None
    except OSError as e:
        raise error(f"{name} cannot be read: {e.strerror or e}") from None
    if data.startswith((b"\xff\xfe", b"\xfe\xff")):
        raise error(f"{name} is UTF-16 text; save it as UTF-8")
    if b"\x00" in data:
        raise error(f"{name} is a binary file, not UTF-8 text")
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as e:
        raise error(
            f"{name} is not UTF-8 text (invalid byte at offset {e.start}); save it as UTF-8"
        ) from None


def parse_table_file(text: str, suffix: str, malformed: str, error: type[TactoptError]):
    """The value of a TOML (``suffix`` ``.toml``) or JSON file's ``text``; any failure is ``error``.

    Each message is ``MALFORMED: what is wrong`` (``malformed``: e.g. ``config file 'c.toml'
    is malformed``). Besides a syntax error, the parsers raise two errors of
    their own that are the file's fault too, each an ``error`` here: a value nested too deeply
    for Python's recursion limit (``[[[[...]]]]`` a thousand deep), and an integer of more
    than 4300 digits (Python's limit on converting a decimal string to an int).
    """
    try:
        return tomllib.loads(text) if suffix.lower() == ".toml" else json.loads(text)
    except (json.JSONDecodeError, tomllib.TOMLDecodeError) as e:
        raise error(f"{malformed}: {e}") from None
    except RecursionError:
        raise error(f"{malformed}: its values are nested too deeply") from None
    except ValueError as e:  # int("9" * 5000): Python's limit on digits
        if "digits" in str(e):
            raise error(f"{malformed}: {_too_many_digits(text)}") from None
        raise error(f"{malformed}: {e}") from None


def _too_many_digits(text: str) -> str:
    """``a number on line N has more than 4300 digits`` (the first such run of digits)."""
    limit = sys.get_int_max_str_digits()
    m = re.search(rf"\d{{{limit + 1}}}", text)
    line = f" on line {text.count(chr(10), 0, m.start()) + 1}" if m else ""
    return f"a number{line} has more than {limit} digits"


def read_user_file(path: Path, what: str, error: type[TactoptError]) -> str:
    """:func:`tactopt.errors.read_text`, also when the OS refuses the name itself.

    A name longer than the file system allows (``File name too long``) makes the checks in
    ``read_text`` raise :class:`OSError`; here it is ``error`` naming the file (clipped).
    """
    try:
        return read_text(path, what, error)
    except OSError as e:
        raise error(f"{what} {clip(str(path))} cannot be read: {e.strerror or e}") from None


#: The most characters of a user's value an error message quotes (:func:`clip`): enough to
#: recognize any real name (an ``A21[...]`` with all 21 channels is about 200 characters, and
#: its start says which it is), short enough that a 7 MB field gives a one-line message.
QUOTE_CHARS = 80


def clip(value, limit: int = QUOTE_CHARS) -> str:
    """``repr(value)`` for an error message, at most about ``limit`` characters of it.

    A longer string is quoted as ``'its first 80 characters'... (N characters)``; a list or
    tuple as ``[item, item, ... (N items)]``, its items clipped so, as many as fit in
    ``limit``; anything else as the start of its repr and ``... (N characters)``. A short
    value is its plain repr, so messages about ordinary values read as they always did.
    """
    if isinstance(value, str):
        if len(value) <= limit:
            return repr(value)
        return f"{value[:limit]!r}... ({len(value)} characters)"
    if isinstance(value, (list, tuple)):
        parts: list[str] = []
        used = 0
        for x in value:
            part = clip(x, limit)
            if parts and used + len(part) > limit:
                break
            parts.append(part)
            used += len(part) + 2
        more = f", ... ({len(value)} items)" if len(parts) < len(value) else ""
        return "[" + ", ".join(parts) + more + "]"
    text = repr(value)
    if len(text) <= limit:
        return text
    return f"{text[:limit]}... ({len(text)} characters)"


#: Exit status of the command line for a :class:`StorageError` (2 is bad input, 1 a bug or a
#: failed run): the machine's disk, not the input or the code, stopped the command.
STORAGE_EXIT = 3

_NO_SPACE = {28, 122}  # ENOSPC, EDQUOT (Linux)
_IO_ERROR = {5}  # EIO
_SQLITE_FULL, _SQLITE_IOERR = 13, 10  # primary result codes (the low byte of an extended one)


class StorageError(TactoptError):
    """The disk under a store or its artifact folder failed: full, or an I/O error.

    Not the user's input and not a bug: the command stops with one ``error:`` line naming
    the file and what happened, and exit status :data:`STORAGE_EXIT`. Finished runs are kept;
    an interrupted run resumes when the same command is rerun after the space is freed.
    """

    @classmethod
    def of(cls, fault: str, path: str | Path | None, what: str = "") -> StorageError:
        """``no space left on the device holding PATH: free space and rerun ...``.

        ``fault``: what :func:`storage_fault` says; ``path`` None where no file is known.
        """
        problem = "no space left" if fault == "no space" else fault
        if path is None:
            msg = f"{problem} on a device this command writes to"
        else:
            msg = f"{problem} on the device holding {f'{what} ' if what else ''}{str(path)!r}"
        return cls(
            f"{msg}: free space (or fix the disk) and rerun the same command; finished runs are"
            " kept and the rerun resumes where this one stopped"
        )


def storage_fault(exc: BaseException | None) -> str | None:
    """``"no space"`` or ``"an I/O error"`` if ``exc`` (or an exception it was raised from or
    while handling) is a full disk or an I/O error, from the OS, SQLite or a library that
    wraps them (torch's checkpoint writer raises a ``RuntimeError`` from the ``OSError``).
    Else None."""
    for e in _chain(exc):
        if isinstance(e, StorageError):
            return "no space" if str(e).startswith("no space") else "an I/O error"
        if isinstance(e, OSError):
            if e.errno in _NO_SPACE:
                return "no space"
            if e.errno in _IO_ERROR:
                return "an I/O error"
            if e.errno is None and "No space left on device" in str(e):  # pyarrow's writer
                return "no space"
        code = getattr(e, "sqlite_errorcode", None)  # sqlite3.Error, Python >= 3.11
        if isinstance(code, int):
            if code & 0xFF == _SQLITE_FULL:
                return "no space"
            if code & 0xFF == _SQLITE_IOERR:
                return "an I/O error"
    return None


def storage_error(exc: BaseException, path: str | Path | None = None, what: str = "") -> StorageError | None:
    """``exc`` as the :class:`StorageError` to raise, naming ``path``, if it is a full disk or an
    I/O error (:func:`storage_fault`); else None. Without ``path``, the file the OS named in
    ``exc``'s chain, if any. Every layer that writes turns its faults into one this way::

        except OSError as e:
            if (err := storage_error(e, path, "export file")) is not None:
                raise err from None
            raise
    """
    fault = storage_fault(exc)
    if fault is None:
        return None
    if path is None:
        path = next((e.filename for e in _chain(exc) if isinstance(e, OSError) and e.filename), None)
        what = "file" if path is not None else what
    return StorageError.of(fault, path, what)


def _chain(exc: BaseException | None, limit: int = 8):
    """``exc``, then what it was raised from or while handling, and so on (at most ``limit``)."""
    while exc is not None and limit > 0:
        yield exc
        exc = exc.__cause__ or exc.__context__
        limit -= 1
