"""The pipeline end to end on real MuJoCo training (smoke budget), through the CLI."""

import json

from tactopt.cli import main
from tactopt.store import SQLiteStore


def test_rl_pipeline_smoke_on_the_real_env(capsys, tmp_path):
    db = tmp_path / "rl.db"
    args = [
        "pipeline",
        "--evaluator",
        "rl",
        "--budget",
        "smoke",
        "--seeds",
        "0",
        "--max-evals",
        "4",
        "--verify-tasks",
        "block",
        "--transfer",
        "block:capsule",
        "--transfer-episodes",
        "50",
        "--store",
        str(db),
        "--report",
        str(tmp_path / "rep"),
    ]
    rc = main(args)
    cap = capsys.readouterr()
    assert rc == 0, cap.err
    st = SQLiteStore(db)
    runs = st.runs(evaluator="rl")
    assert runs and all(r.state.value == "complete" for r in st.runs())
    assert {r.spec.evaluator for r in st.runs()} == {"rl", "zero-shot"}
    # the six stage-1 configurations were really trained, each with 50 evaluation epochs
    stage1 = {r.spec.config for r in runs} & {"A92", "A62", "A39", "A29", "A21", "A0"}
    assert stage1 == {"A92", "A62", "A39", "A29", "A21", "A0"}
    for r in runs:
        assert len(r.result["eval_successes"]) == 50
        assert all(0.0 <= x <= 1.0 for x in r.result["eval_successes"])
        assert st.epochs(r.key) and "test_success" in st.epochs(r.key)[-1]
    (pid,) = st.meta_keys("pipeline")
    data = st.get_meta("pipeline", pid)
    assert data["evaluator"] == "rl" and data["provenance"]["synthetic"] is False
    assert len(data["importance"]["channels"]) == 21
    # zero-shot transfer: block policies deployed on the capsule, one transfer run per config
    cap = data["verification"]["capsule"]
    assert set(cap) == {"A92", "A21", "A0", "D1", "D2", "D3", "D4", "D5", "D6"}
    assert all(v["source_task"] == "block" for v in cap.values())
    zs = st.runs(evaluator="zero-shot")
    assert zs and all(r.spec.task == "capsule" and r.result["episodes"] == 50 for r in zs)
    assert {r.spec.params["source_task"] for r in zs} == {"block"}
    assert any(row["task"] == "capsule" for row in data["stats"])
    index = (tmp_path / "rep" / "index.html").read_text()
    assert "SYNTHETIC" not in index
    # a second run resumes: no new runs
    n = len(st.runs())
    assert main(args[:-2]) == 0
    capsys.readouterr()
    assert len(SQLiteStore(db).runs()) == n
    assert json.dumps(data)  # the stored result is plain JSON
