"""The library's user-facing errors, and reading the text files a user hands in.

Every error caused by what a user gave (an unknown name, a malformed file, an impossible
number, a store that cannot be used) is a :class:`TactoptError`; its message names the
offending value or file and says what would be accepted. The command line prints such an
error as one ``error: ...`` line and exits with status 2. Any other exception is a bug in
tactopt and is shown as one (exit status 1, with the traceback).

This module imports nothing from the package, so every layer can use it.
"""

from __future__ import annotations

from pathlib import Path


class TactoptError(Exception):
    """Base of every user-facing error: the input, not the code, is at fault."""


class InputError(TactoptError, ValueError):
    """An invalid value or file given by the user (unknown name, out of range, malformed)."""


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
