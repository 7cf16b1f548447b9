"""`tactopt evaluate` on a smoke-budget run: its own task, zero-shot, a policy file, bad input."""

import json

import numpy as np
import pytest

from tactopt.cli import main
from tactopt.store import open_store
from tactopt.training.policy import evaluate, load_policy


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("evaluate")
    store = str(tmp / "s.db")
    assert main(["train", "--budget", "smoke", "--task", "block", "--config", "A21", "--store", store]) == 0
    (rec,) = open_store(store).runs()
    return store, rec


def test_evaluate_prints_success_with_standard_error(trained, capsys):
    store, rec = trained
    capsys.readouterr()
    assert main(["evaluate", rec.key[:8], "--episodes", "6", "--store", store, "--format", "json"]) == 0
    got = json.loads(capsys.readouterr().out)
    # the library on the same seeds: the CLI reports what evaluate() measures
    ref = evaluate(load_policy(rec.key, store), episodes=6, seed=0)
    assert got["run"] == rec.key and got["task"] == "block" and got["episodes"] == 6
    assert got["success_rate"] == ref.success_rate
    assert got["standard_error"] == pytest.approx(np.std(ref.successes, ddof=1) / np.sqrt(6))
    assert main(["evaluate", rec.key, "--episodes", "2", "--store", store]) == 0
    line = capsys.readouterr().out.strip()
    assert line.startswith(f"{rec.key} A21 on block: success ") and "(standard error, 2 episodes)" in line


def test_evaluate_zero_shot_and_from_a_policy_file(trained, capsys):
    store, rec = trained
    capsys.readouterr()
    args = ["--task", "capsule", "--episodes", "2", "--format", "json"]
    assert main(["evaluate", rec.artifacts["policy"], *args]) == 0  # no store needed
    got = json.loads(capsys.readouterr().out)
    assert got["task"] == "capsule" and got["source_task"] == "block" and got["run"] == rec.key
    assert main(["evaluate", rec.key, "--store", store, "--task", "capsule", "--episodes", "2"]) == 0
    assert "(zero-shot from block)" in capsys.readouterr().out


@pytest.mark.parametrize(
    "args, message",
    [
        (["nope"], "no run 'nope'"),
        (["{key}", "--task", "cube"], "unknown task 'cube'"),
        (["{key}", "--episodes", "0"], "--episodes"),
        (["{key}", "--episodes", "1000001"], "--episodes"),
        (["missing.pt"], "'missing.pt' does not exist"),
    ],
)
def test_evaluate_bad_input(trained, capsys, tmp_path, monkeypatch, args, message):
    store, rec = trained
    monkeypatch.chdir(tmp_path)
    capsys.readouterr()
    rc = main(["evaluate", *[a.format(key=rec.key) for a in args], "--store", store])
    err = capsys.readouterr().err
    assert rc == 2 and err.startswith("error:") and message in err and "Traceback" not in err
    assert len(err.strip().splitlines()) == 1
    assert list(tmp_path.iterdir()) == []  # nothing written


def test_evaluate_missing_store_writes_nothing(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    rc = main(["evaluate", "abcdef12", "--store", "none.db"])
    err = capsys.readouterr().err
    assert rc == 2 and "'none.db' does not exist" in err
    assert list(tmp_path.iterdir()) == []
