"""`tactopt tasks` and `tactopt hands` at 80 columns and in a pipe (issue 28 item 5).

A name or id the user types (a task, an env id, a hand, a configuration) stands whole on one
line, no line is wider than the terminal, and a pipe gets no colour codes.
"""

from __future__ import annotations

import io

import pytest
from rich.console import Console

from tactopt import cli
from tactopt.envs import TASKS
from tactopt.hands import hands
from tactopt.report import text


def _render(renderable, width: int = 80) -> list[str]:
    buf = io.StringIO()
    Console(file=buf, width=width, color_system=None).print(renderable)
    return buf.getvalue().splitlines()


def _task_entries():
    return [(n, t.description, [("env id", t.env_id())]) for n, t in TASKS.items()]


@pytest.mark.parametrize("width", [80, 120])
def test_tasks_keep_every_name_and_env_id_whole(width):
    lines = _render(text.listing("tasks", _task_entries()), width)
    assert max(len(ln) for ln in lines) <= width
    stripped = [ln.strip() for ln in lines]
    for name, t in TASKS.items():
        assert name in stripped  # the name alone on its line, never cut
        assert any(ln.endswith(t.env_id()) for ln in stripped), t.env_id()
    assert not any("…" in ln for ln in lines)


def test_a_long_list_wraps_between_items_not_inside_one():
    names = [n for n in TASKS if TASKS[n].hand == "shadow"]
    lines = _render(text.listing("hands", [("shadow", "d", [("tasks", ", ".join(names))])]))
    words = " ".join(ln.strip() for ln in lines).replace(",", " ").split()
    assert all(n in words for n in names)  # each task name survives as one word


def test_the_commands_in_a_pipe(capsys):
    for argv in (["tasks"], ["hands"]):
        capsys.readouterr()
        assert cli.main(argv) == 0
        text = capsys.readouterr().out
        assert "\x1b[" not in text  # no colour codes in a pipe
        assert "…" not in text
        lines = [ln.strip() for ln in text.splitlines()]
        if argv == ["tasks"]:
            assert all(name in lines for name in TASKS)
        else:
            assert all(h.name in lines for h in hands())
