"""RichProgress: a live table on a terminal, one line per change anywhere else (logs, pipes, CI)."""

import io

from rich.console import Console

from tactopt.runner.progress import JobStatus, RichProgress
from tactopt.store import RunState


def _job(epochs, state=RunState.RUNNING, test=None, final=None, key="k1"):
    return JobStatus(key, "block-rotate-z", "A21", 0, "quick", state, epochs, 40, test, final)


def test_without_a_terminal_each_change_is_one_line():
    buf = io.StringIO()
    with RichProgress(console=Console(file=buf, width=200)) as show:
        show([_job(0)])
        show([_job(0)])  # nothing changed: no line
        show([_job(3, test=0.2)])
        show([_job(40, RunState.COMPLETE, 0.4, 0.362)])
    lines = buf.getvalue().splitlines()
    assert lines == [
        "tactopt runs: block-rotate-z/A21/s0 (quick) running, epoch 0/40",
        "tactopt runs: block-rotate-z/A21/s0 (quick) running, epoch 3/40, test success 0.20",
        "tactopt runs: block-rotate-z/A21/s0 (quick) complete, epoch 40/40, test success 0.40, final 0.362",
    ]


def test_lines_go_to_stderr_by_default_so_stdout_keeps_results(capsys):
    with RichProgress() as show:  # pytest's captured stdout is no terminal
        show([_job(1, key="a"), _job(2, key="b")])
    cap = capsys.readouterr()
    assert cap.out == ""
    assert "epoch 1/40" in cap.err and "epoch 2/40" in cap.err


def test_on_a_terminal_it_draws_the_live_table():
    buf = io.StringIO()
    with RichProgress(console=Console(file=buf, force_terminal=True, width=120)) as show:
        show([_job(3, test=0.2)])
    out = buf.getvalue()
    assert "tactopt runs" in out and "3/40" in out and "epoch 3/40," not in out
