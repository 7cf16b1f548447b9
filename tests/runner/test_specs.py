"""make_spec (runner/specs.py) reads the task's hand once."""

import pytest

import tactopt.runner.specs as specs
from tactopt.envs.tasks import task_hand


@pytest.mark.parametrize("task, config", [("block", "A21"), ("allegro-cube", "A17")])
def test_make_spec_reads_the_task_hand_once(monkeypatch, task, config):
    calls = []

    def counted(t):
        calls.append(t)
        return task_hand(t)

    expected = specs.make_spec(task, config, 0, "smoke")
    monkeypatch.setattr(specs, "task_hand", counted)
    spec = specs.make_spec(task, config, 0, "smoke")
    assert calls == [task]
    # the hand read once gives the same key (hand, model version and spec digest included)
    assert spec.key == expected.key and spec.params == expected.params
