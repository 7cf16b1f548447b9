"""``--method paper`` on pipeline, suggest and importance."""

import json

import pytest

from tactopt.cli import main


def run(capsys, *args):
    rc = main([str(a) for a in args])
    cap = capsys.readouterr()
    return rc, cap.out, cap.err


def test_pipeline_method_paper_synthetic_quick(capsys, tmp_path):
    db = tmp_path / "p.db"
    rc, out, err = run(
        capsys, "pipeline", "--method", "paper", "--evaluator", "synthetic", "--budget", "quick",
        "--seeds", "0", "--store", db, "--verify-tasks", "block", "--report", tmp_path / "rep",
    )  # fmt: skip
    assert rc == 0, err
    assert "stage 2 stopped:" in out and "paper cost gap" in out
    html = (tmp_path / "rep" / "index.html").read_text()
    assert "the paper&#x27;s Sec. IV" in html or "the paper's Sec. IV" in html  # provenance shows the method
    from tactopt.store import SQLiteStore

    st = SQLiteStore(db)
    (key,) = st.meta_keys("pipeline")
    d = st.get_meta("pipeline", key)
    labels = [x["label"] for x in d["design"]]
    assert d["method"] == "paper" and labels[:10] == [f"B{i}" for i in range(1, 11)]
    assert labels[10:] == [f"C{i}" for i in range(1, len(labels) - 9)] and len(labels) <= 20
    assert d["active_learning"]["stop_reason"] in ("max_std_below_threshold", "c_configurations_exhausted")


def test_suggest_method_paper_on_empty_csv(capsys, tmp_path):
    p = tmp_path / "runs.csv"
    p.write_text("")
    rc, out, err = run(capsys, "suggest", "--method", "paper", "--runs", p)
    assert rc == 0, err
    data = json.loads(out)
    assert [s["label"] for s in data["suggestions"]] == [f"B{i}" for i in range(1, 11)]


@pytest.mark.parametrize(
    "args, message",
    [
        (["suggest", "--method", "paper", "--strategy", "random"], "--strategy 'random': does not apply"),
        (["suggest", "--method", "paper", "--max-evals", "5"], "--max-evals 5: does not apply"),
        (
            ["pipeline", "--method", "paper", "--evaluator", "synthetic", "--strategy", "random"],
            "does not apply",
        ),
        (["pipeline", "--method", "bogus", "--evaluator", "synthetic"], "bogus"),
    ],
)
def test_method_paper_bad_input(capsys, tmp_path, monkeypatch, args, message):
    monkeypatch.chdir(tmp_path)
    rc, out, err = run(capsys, *args)
    assert rc == 2 and message in err
    assert not (tmp_path / "results").exists() or not any((tmp_path / "results").iterdir())
