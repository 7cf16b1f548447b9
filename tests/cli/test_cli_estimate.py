"""`tactopt estimate`: the done-criterion's command, its JSON, its bad input, and the pipeline's
first line. The calibration is a cached one written here (so no case measures the machine)."""

from __future__ import annotations

import json

import pytest

from tactopt.analysis import estimate as E
from tactopt.cli import main

from .conftest import STORE

PAPER = ["estimate", "--task", "block", "--budget", "paper", "--method", "paper", "--seeds", "0,1,2"]


@pytest.fixture
def calibrated(tmp_path, monkeypatch):
    """A cached calibration of this machine under a private XDG_CACHE_HOME."""
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    key = E.machine_key()
    cal = E.Calibration(
        **key,
        task="block",
        n_envs=2,
        env_steps_per_s=500.0,
        batch_sizes=(256, 1024),
        batch_seconds=(0.03, 0.08),
        measured_at="2026-12-24T00:00:00+00:00",
        wall_s=4.0,
        loadavg=(1.0, 1.0, 1.0),
    )
    E.save_calibration(cal)
    return cal


def run(capsys, *args):
    rc = main([str(a) for a in args])
    cap = capsys.readouterr()
    return rc, cap.out, cap.err


def test_the_done_criterion_command(calibrated, capsys, monkeypatch):
    monkeypatch.setenv("COLUMNS", "80")
    rc, out, err = run(capsys, *PAPER)
    assert rc == 0, err
    text = " ".join(out.split())
    for needle in (
        "≤150",  # training runs (stage 2 and the D-groups are upper bounds)
        "≤8.01G",  # env steps
        "core-hours",
        "wall with 2 run(s) at once",
        "extrapolated from its calibration (cached",
        "GPU: no GPU measurement",
        "smallest detectable difference",
        "per channel: SE",
        "benchmarks/results/amortized_validation.json",
        "power for the paper's block gaps",
        "touch_vs_budget.json",  # the measured curve, or that it does not exist yet
    ):
        assert needle in text, needle
    assert max(len(line) for line in out.splitlines()) <= 80


def test_json_is_the_estimates_dict(calibrated, capsys):
    rc, out, _ = run(capsys, *PAPER, "--format", "json", "--workers", "4")
    assert rc == 0
    d = json.loads(out)
    assert d["schema"] == E.SCHEMA and d["totals"]["training_runs"] == 150
    assert d["calibration"]["cached"] is True
    assert d["time"]["workers"] == 4 and d["time"]["workers_wall_hours"] < d["time"]["wall_hours"]
    assert d["time"]["workers_source"].startswith("projection: 4 x this machine's measured throughput")


def test_workers_are_labelled_a_projection(calibrated, capsys):
    rc, out, _ = run(capsys, *PAPER, "--workers", "8")
    assert rc == 0
    assert "(projection: 8 x this machine's measured throughput, assumes no scheduling overhead)" in " ".join(
        out.split()
    )


def test_a_store_gives_the_seed_noise(calibrated, capsys, tmp_path):
    db = tmp_path / "s.db"
    assert (
        main(["pipeline", "--evaluator", "synthetic", "--budget", "smoke", "--seeds", "0,1", "--store", db])
        == 0
    )
    capsys.readouterr()
    rc, out, _ = run(capsys, "estimate", "--evaluator", "synthetic", "--budget", "smoke", "--store", db)
    assert rc == 0
    text = " ".join(out.split())
    assert f"measured in --store '{db}'" in text and "measured in the store: A92-A0" in text


#: (id, files to create, the options after `estimate`, a substring the error line must name)
BAD = [
    ("budget", {}, ["--budget", "huge"], "'huge'"),
    ("task", {}, ["--task", "nope"], "'nope'"),
    ("hand", {}, ["--hand", "octopus"], "'octopus'"),
    ("executor", {}, ["--executor", "bogus"], "'bogus'"),
    ("negative-workers", {}, ["--workers", "-1"], "'--workers'"),
    ("store-missing", {}, ["--store", "s.db"], "'s.db' does not exist"),
    ("store-without-the-task", {"s.db": STORE}, ["--store", "s.db"], "holds no runs of task 'block'"),
    ("seeds", {}, ["--seeds", "0,0"], "[0] listed twice"),
    ("verify-task", {}, ["--verify-tasks", "block,nope"], "'nope'"),
]


@pytest.mark.parametrize("case_id, files, args, offender", BAD, ids=[c[0] for c in BAD])
def test_bad_input(case_id, files, args, offender, bad_input, tmp_path, monkeypatch):
    """One `error:` line naming it, exit 2, nothing written (no calibration either)."""
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))  # inside the watched folder
    bad_input(["estimate", *args], files, offender)


def test_the_pipeline_says_its_estimate_first(calibrated, capsys, tmp_path):
    rc, _, err = run(
        capsys,
        "pipeline",
        "--evaluator",
        "synthetic",
        "--budget",
        "smoke",
        "--seeds",
        "0",
        "--store",
        tmp_path / "s.db",
    )
    assert rc == 0
    first = err.splitlines()[0]
    assert first.startswith("estimate: at most ") and "training runs (synthetic: simulated" in first
    assert "on this machine" in first and "detectable A92-A0 difference" in first


def test_the_pipeline_estimate_never_calibrates(capsys, tmp_path, monkeypatch):
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "empty"))
    rc, _, err = run(
        capsys,
        "pipeline",
        "--evaluator",
        "synthetic",
        "--budget",
        "smoke",
        "--seeds",
        "0",
        "--store",
        tmp_path / "s.db",
    )
    assert rc == 0
    assert "run `tactopt estimate` once to calibrate this machine" in err.splitlines()[0]
    assert not (tmp_path / "empty").exists()


def test_pipeline_and_estimate_take_every_pipeline_option_the_same_way():
    """`estimate` plans what `pipeline` would run: each of the pipeline's options is one
    declaration (PIPELINE_OPTIONS) that both commands take, with the same flags, help and default."""
    import typer.main

    from tactopt.cli import app
    from tactopt.cli.options import PIPELINE_OPTIONS

    commands = typer.main.get_command(app).commands

    def options(name: str) -> dict:
        return {p.name: (tuple(p.opts), p.help, p.default) for p in commands[name].params}

    pipeline, estimate = options("pipeline"), options("estimate")
    for name in PIPELINE_OPTIONS:
        assert name in pipeline and name in estimate, name
        assert pipeline[name] == estimate[name], name
    assert "--seeds" in pipeline["seeds"][0] and pipeline["seeds"][2] == "0,1,2"
