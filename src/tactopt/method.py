"""Which method a command runs: tactopt's improved default or the paper's Section IV.

Kept free of heavy imports so the CLI can parse ``--method`` at its edge; the paper's
settings and strategy are in :mod:`tactopt.analysis.paper` (see docs/method.md).
"""

from __future__ import annotations

import enum

from tactopt.errors import InputError


class Method(str, enum.Enum):
    """``default``: tactopt's own method (ours); ``paper``: exactly the paper's Section IV."""

    default = "default"
    paper = "paper"


def parse_method(value) -> Method:
    """A :class:`Method` from its name; anything else is an :class:`~tactopt.errors.InputError`."""
    if isinstance(value, Method):
        return value
    try:
        return Method(value)
    except ValueError:
        raise InputError(f"unknown method {value!r}; choose one of {[m.value for m in Method]}") from None
