"""`tactopt evaluate` of a spec hand's run in a process that did not train it: --hand-spec."""

from __future__ import annotations

import json
import subprocess
import sys

from tactopt import hands as hands_mod
from tactopt.cli import main
from tactopt.envs import TASKS
from tactopt.store import open_store
from tactopt.training.policy import evaluate, load_policy

CONFIG = "A9[Thumb4,Palm]"


def _error_lines(text: str) -> list[str]:
    return [ln for ln in text.splitlines() if ln.strip()]


def test_evaluate_a_spec_hand_run_in_a_fresh_process(tiny_dir, monkeypatch, capsys):
    monkeypatch.chdir(tiny_dir)  # MuJoCo would write MUJOCO_LOG.TXT into the cwd
    args = ["--budget", "smoke", "--task", "tiny.toml", "--config", CONFIG, "--store", "s.db"]
    assert main(["train", *args]) == 0
    (rec,) = open_store(tiny_dir / "s.db").runs()
    ref = evaluate(load_policy(rec.key, str(tiny_dir / "s.db")), episodes=3, seed=0)
    evaluate_args = ["evaluate", rec.key[:10], "--store", "s.db", "--episodes", "3", "--format", "json"]
    # a new process has neither the hand nor its task: the spec file registers them
    r = subprocess.run(
        [sys.executable, "-m", "tactopt.cli", *evaluate_args, "--hand-spec", "tiny.toml"],
        capture_output=True,
        text=True,
        cwd=tiny_dir,
    )
    assert r.returncode == 0, r.stderr
    got = json.loads(r.stdout)
    assert got["run"] == rec.key and got["task"] == "tiny-cube" and got["success_rate"] == ref.success_rate

    # this process as a fresh one sees it (the hand and task forgotten)
    monkeypatch.delitem(hands_mod._HANDS, "tiny")
    monkeypatch.delitem(TASKS, "tiny-cube")
    capsys.readouterr()
    assert main(evaluate_args) == 2
    cap = capsys.readouterr()
    (line,) = _error_lines(cap.err)
    assert line.startswith("error: ") and "--hand-spec" in line and "'tiny'" in line and cap.out == ""
    # another spec (or this one edited): its hash is not the run's, said naming the file
    (tiny_dir / "edited.toml").write_text((tiny_dir / "tiny.toml").read_text() + "# edited\n")
    assert main([*evaluate_args, "--hand-spec", "edited.toml"]) == 2
    cap = capsys.readouterr()
    (line,) = _error_lines(cap.err)
    assert line.startswith("error: ") and "edited.toml" in line and "does not match" in line
    assert "tiny-cube" not in TASKS and cap.out == ""
    # the run's own spec file, in this process too
    assert main([*evaluate_args, "--hand-spec", "tiny.toml"]) == 0
    assert json.loads(capsys.readouterr().out)["success_rate"] == ref.success_rate
