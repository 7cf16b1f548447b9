"""`tactopt robustness`: failure costs of a conditioned and of a plain run, and its bad input.

The runs are trained here at the smoke budget (seconds), copied into each case's folder, so
the bad-input cases can check that nothing in the folder changes.
"""

from __future__ import annotations

import json
import shutil

import pytest

import tactopt.cli as cli
from tactopt.store import open_store
from tactopt.training.policy import policy_path


def _train(root, *extra):
    store = root / "s.db"
    args = ["train", "--task", "block-rotate-z", "--budget", "smoke", "--env-procs", "1", *extra]
    assert cli.main([*args, "--store", str(store)]) == 0
    st = open_store(store)
    (rec,) = st.runs(state="complete")
    return shutil.copy(policy_path(rec, st), root / f"{rec.key}.pt")


@pytest.fixture(scope="module")
def policies(tmp_path_factory):
    out = {}
    for name, extra in (
        ("conditioned", ["--config", "A21", "--conditioned"]),
        ("plain", ["--config", "A21[Thumb2,Palm]"]),
    ):
        out[name] = _train(tmp_path_factory.mktemp(name), *extra)
    return out


def _json(capsys, argv):
    capsys.readouterr()
    assert cli.main(argv) == 0
    return json.loads(capsys.readouterr().out)


def test_conditioned_run_every_channel_and_mode(policies, capsys):
    argv = ["robustness", str(policies["conditioned"]), "--config", "A21[Thumb2,Ring2,Palm]"]
    d = _json(capsys, [*argv, "--episodes", "4", "--patterns", "3", "--format", "json"])
    assert d["conditioned"] and not d["out_of_distribution"] and d["config"] == "A21[Thumb2,Ring2,Palm]"
    # every channel of the configuration under test, in every mode, on the same 4 episodes
    assert sorted((c["channel"], c["mode"]) for c in d["costs"]) == sorted(
        (ch, m) for ch in ("Thumb2", "Ring2", "Palm") for m in ("absent", "stuck", "flicker")
    )
    for c in d["costs"]:
        assert c["cost"] == pytest.approx(d["intact"]["success"] - c["success"])
    e = d["expected"]
    assert e["channels"] == ["Thumb2", "Ring2", "Palm"] and e["p"] == 0.05 and e["patterns"] == 3
    # the table: one row per channel, the expected success and the n.s. legend
    assert cli.main([*argv, "--episodes", "4", "--patterns", "3", "--modes", "absent"]) == 0
    out = capsys.readouterr().out
    assert all(ch in out for ch in ("Thumb2", "Ring2", "Palm")) and "expected success" in out


def test_plain_run_is_marked_out_of_distribution(policies, capsys):
    argv = ["robustness", str(policies["plain"]), "--episodes", "2", "--patterns", "2", "--modes", "stuck"]
    d = _json(capsys, [*argv, "--format", "json"])
    assert d["out_of_distribution"] and not d["conditioned"]
    assert {c["channel"] for c in d["costs"]} == {"Thumb2", "Palm"}
    assert cli.main(argv) == 0
    assert "out of distribution" in capsys.readouterr().out


@pytest.mark.parametrize(
    "which, extra, offender",
    [
        ("conditioned", ["--failure-p", "1"], "--failure-p 1 is outside [0, 1)"),
        ("conditioned", ["--failure-p", "-0.1"], "--failure-p -0.1"),
        ("conditioned", ["--flicker-q", "1.5"], "--flicker-q 1.5"),
        ("conditioned", ["--modes", "absent,melted"], "'melted'"),
        ("conditioned", ["--config", "A92"], "A92"),  # not a subset of the run's base A21
        ("conditioned", ["--config", "A17"], "A17"),  # another hand's channel set
        ("conditioned", ["--config", "A21[Thumb9]"], "Thumb9"),
        ("plain", ["--config", "A21"], "is not conditioned"),
    ],
)
def test_bad_input(policies, bad_input, which, extra, offender):
    bad_input(["robustness", str(policies[which]), *extra], {}, offender)


def test_no_such_store(bad_input):
    bad_input(["robustness", "zzzz9999", "--store", "missing.db"], {}, "missing.db")


def test_guide_failure_p_bad_input(bad_input):
    bad_input(["guide", "--failure-p", "1.0", "--store", "missing.db"], {}, "--failure-p 1")


def test_guide_failure_p_needs_a_conditioned_run(tmp_path, monkeypatch, capsys):
    """A synthetic study has no conditioned run to evaluate failures on: one error line."""
    monkeypatch.chdir(tmp_path)
    assert cli.main(["pipeline", "--evaluator", "synthetic", "--store", "s.db", "--max-evals", "4"]) == 0
    capsys.readouterr()
    assert cli.main(["guide", "--store", "s.db", "--failure-p", "0.05"]) == 2
    err = capsys.readouterr().err
    assert err.count("error:") == 1 and "configuration-conditioned run" in err
