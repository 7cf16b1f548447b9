"""`tactopt demo --task`: the task reaches the pipeline (run and verification); a bad one is refused.

No case trains: the pipeline call is replaced where the argument's path is checked, and the
bad-input cases stop at validation (one `error:` line, exit 2, nothing written).
"""

from __future__ import annotations

import pytest

import tactopt.cli as cli


def test_task_reaches_the_pipeline(monkeypatch, tmp_path):
    seen = {}
    monkeypatch.setattr(cli, "_pipeline", lambda **kw: seen.update(kw))
    monkeypatch.chdir(tmp_path)
    assert cli.main(["demo", "--task", "block-rotate-z-pose-only"]) == 0
    assert seen["task"] == "block-rotate-z-pose-only" and seen["verify_tasks"] == "block-rotate-z-pose-only"
    seen.clear()
    assert cli.main(["demo"]) == 0
    assert seen["task"] == cli.DEMO["task"] == "block-rotate-z"


@pytest.mark.parametrize(
    "task, offender",
    [("nope", "unknown task 'nope'"), ("leap-cube", "task 'leap-cube' is a task of hand 'leap'")],
)
def test_bad_task_is_refused(task, offender, bad_input):
    bad_input(["demo", "--task", task], {}, offender)
