"""benchmarks/bench_demo.py: the timed `make demo` in a fresh clone, on a stand-in repository.

The real benchmark takes an hour; here a tiny git repository with its own Makefile (a
bootstrap target and a `demo` target that prints pipeline stages) goes through the same
clone / bootstrap / demo / summary path, and the store summary is checked on a store whose
content is known.
"""

import json
import subprocess
import sys

import pytest

from tactopt.store import RunSpec, open_store


@pytest.fixture(scope="module")
def bench(load_benchmark):
    return load_benchmark("bench_demo")


def test_stage_times_keep_the_first_start_of_each_stage(bench):
    lines = [(0.5, "training ..."), (10.0, "pipeline stage: stage1"), (12.5, "  block A21: 0.3"),
             (20.0, "pipeline stage: design"), (30.0, "pipeline stage: stage1")]  # fmt: skip
    assert bench.stage_times(lines) == {"stage1": 10.0, "design": 20.0}


def test_run_step_keeps_lines_times_and_exit_status(bench, tmp_path):
    code = "import sys; print('a'); print('pipeline stage: x', file=sys.stderr); sys.exit(3)"
    step = bench.run_step([sys.executable, "-c", code], tmp_path, tmp_path / "log")
    assert step["rc"] == 3 and [t for _, t in step["lines"]] == ["a", "pipeline stage: x"]
    assert all(0 <= t <= step["seconds"] for t, _ in step["lines"])
    assert (tmp_path / "log").read_text().splitlines()[1].endswith("pipeline stage: x")


def _finish(store, spec, result):
    rec = store.submit(spec)
    assert store.claim(rec.key, "test")
    store.complete(rec.key, result)
    return rec.key


def test_summarize_reads_the_conditioned_run_evaluations_and_pipeline(bench, tmp_path):
    from tactopt.analysis.pipeline import run_pipeline

    path = tmp_path / "demo.db"
    st = open_store(path)
    cond = RunSpec("block-rotate-z", "A21", 0, "quick", params={"conditioning": {"base": "A21"}})
    key = _finish(st, cond, {"final_success": 0.37, "wall_time_s": 1234.5})
    for c in ("A21", "A0"):
        _finish(st, RunSpec("block-rotate-z", c, 0, "quick", evaluator="amortized"), {"final_success": 0.3})
    run = run_pipeline(st, "block", "smoke", "synthetic", seeds=(0,), n_bootstrap=10, max_evals=12)
    s = bench.summarize(path)
    assert s["conditioned_runs"] == [
        {"key": key, "task": "block-rotate-z", "seed": 0, "final_success": 0.37, "wall_time_s": 1234.5}
    ]
    assert s["amortized_evaluations"] == 2
    (p,) = s["pipelines"]
    assert p["id"] == run.id and p["evaluator"] == "synthetic"
    assert p["stage1"] == {c.config: c.mean_success for c in run.result.stage1.configs}
    assert p["separable"] == run.result.signal["separable"]
    assert set(p["checks"]) == {c["name"] for c in run.result.signal["checks"]}
    assert bench.summarize(tmp_path / "none.db") == {"store": str(tmp_path / "none.db"), "missing": True}


MAKEFILE = """\
.venv/.installed:
\tmkdir -p .venv && touch .venv/.installed && echo installed
demo: .venv/.installed
\t@echo "pipeline stage: stage1"
\t@echo "pipeline stage: done" >&2
"""


def _repo(tmp_path, makefile):
    repo = tmp_path / "repo"
    repo.mkdir()
    (repo / "Makefile").write_text(makefile)
    git = ["git", "-C", str(repo), "-c", "user.name=t", "-c", "user.email=t@t"]
    subprocess.run([*git, "init", "-q"], check=True)
    subprocess.run([*git, "add", "Makefile"], check=True)
    subprocess.run([*git, "commit", "-qm", "m"], check=True)
    return repo


def test_main_clones_bootstraps_times_the_demo_and_writes_the_result(bench, tmp_path, monkeypatch):
    monkeypatch.setattr(bench, "ROOT", _repo(tmp_path, MAKEFILE))
    out = tmp_path / "r.json"
    assert bench.main(["--workdir", str(tmp_path / "w"), "--out", str(out)]) == 0
    d = json.loads(out.read_text())
    assert d["completed"] is True and d["within_60_min"] is True and d["seed"] == 0
    assert (
        d["steps"]["bootstrap"]["rc"] == 0 and d["steps"]["bootstrap"]["command"] == "make .venv/.installed"
    )
    assert d["steps"]["demo"]["command"] == "make demo" and d["steps"]["demo"]["rc"] == 0
    assert set(d["steps"]["demo"]["stage_started_s"]) == {"stage1", "done"}
    assert d["total_seconds"] == pytest.approx(
        d["steps"]["bootstrap"]["seconds"] + d["steps"]["demo"]["seconds"], abs=0.2
    )
    assert d["store"] == {"store": str(tmp_path / "w" / "clone" / "results" / "demo.db"), "missing": True}
    assert len(d["commit"]) == 40 and "loadavg_before" in d["machine"]


def test_a_failing_demo_is_recorded_as_not_completed(bench, tmp_path, monkeypatch):
    monkeypatch.setattr(
        bench, "ROOT", _repo(tmp_path, MAKEFILE.replace('@echo "pipeline stage: stage1"', "@exit 4"))
    )
    out = tmp_path / "r.json"
    assert bench.main(["--workdir", str(tmp_path / "w"), "--out", str(out)]) == 1
    d = json.loads(out.read_text())
    assert d["completed"] is False and d["within_60_min"] is False and d["store"] is None
    assert d["steps"]["demo"]["rc"] != 0
