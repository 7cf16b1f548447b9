"""`--conditioned` training and `--evaluator amortized` on the command line: bad input, runs table."""

import pytest

from tactopt.cli import main
from tactopt.runner import make_spec, train_one
from tactopt.store import SQLiteStore

TASK = "block-rotate-z"
AMORTIZED = ("pipeline", "--evaluator", "amortized", "--budget", "smoke")


def run(capsys, *args):
    rc = main([str(a) for a in args])
    cap = capsys.readouterr()
    return rc, cap.out, cap.err


def run_on_source(capsys, task: str, source: str, db) -> tuple[int, str, str]:
    """`pipeline --evaluator amortized` at the smoke budget on `task`, its source run `source`."""
    return run(capsys, *AMORTIZED, "--task", task, "--source", source, "--store", db)


def _one_error(err: str, *needles: str) -> None:
    lines = [x for x in err.strip().splitlines() if x.strip()]
    assert len(lines) == 1 and lines[0].startswith("error:"), err
    for n in needles:
        assert n in " ".join(err.split()), err


@pytest.mark.parametrize(
    "dist, needle",
    [("gaussian", "choose one of"), ("list:A21[Thumb2];A92", "'A92' is not a subset"), ("keep-p:2:3", "low")],
)
def test_unsamplable_mask_distribution_writes_nothing(capsys, tmp_path, dist, needle):
    db = tmp_path / "s.db"
    rc, _, err = run(capsys, *AMORTIZED, "--mask-dist", dist, "--store", db)
    assert rc == 2
    _one_error(err, needle)
    rc, _, err = run(
        capsys,
        "train",
        "--task",
        TASK,
        "--conditioned",
        "--mask-dist",
        dist,
        "--budget",
        "smoke",
        "--store",
        db,
    )
    assert rc == 2
    _one_error(err, needle)
    assert list(tmp_path.iterdir()) == []


def test_missing_incomplete_or_unconditioned_source(capsys, tmp_path):
    db = tmp_path / "s.db"
    st = SQLiteStore(db)
    pending = make_spec(TASK, "A21", 0, "smoke", conditioning="keep-p")
    st.submit(pending)
    plain = make_spec(TASK, "A21", 1, "smoke")
    st.submit(plain)
    st.claim(plain.key, "test")
    st.complete(plain.key, {"final_success": 0.0}, {})
    before = sorted(r.key for r in st.runs())
    for key, needle in [
        ("0123456789abcdef0123", "not in store"),
        (pending.key, "is pending, not complete"),
        (plain.key, "not configuration-conditioned"),
    ]:
        rc, _, err = run_on_source(capsys, TASK, key, db)
        assert rc == 2
        _one_error(err, needle, key)
    assert sorted(r.key for r in SQLiteStore(db).runs()) == before
    assert not (tmp_path / "s.db.artifacts").exists()


def test_wrong_task_for_the_source_and_the_runs_table(capsys, tmp_path):
    from tactopt.analysis.evaluators.amortized import AmortizedEvaluator

    db = tmp_path / "s.db"
    st = SQLiteStore(db)
    src = train_one(TASK, "A21", 0, "smoke", st, env_procs=1, tensorboard=False, conditioning="keep-p")
    n = len(st.runs())
    rc, _, err = run_on_source(capsys, "egg", src.key, db)
    assert rc == 2
    _one_error(err, "was trained on")
    assert len(st.runs()) == n
    with AmortizedEvaluator(st, source=src.key, episodes=50, procs=1) as ev:
        recs = [ev.evaluate_one(src, c) for c in ("A0", "A21[Thumb2,Ring2]")]
    rc, out, _ = run(capsys, "runs", "--store", db, "--evaluator", "amortized")
    assert rc == 0 and "evaluator amortized" in " ".join(out.split()) and out.count("±") == 2
    rc, out, _ = run(capsys, "runs", "--store", db, "--format", "json", "--evaluator", "amortized")
    import json

    rows = json.loads(out)
    assert {r["key"] for r in rows} == {r.key for r in recs}
    assert all(r["stderr"] is not None and r["evaluator"] == "amortized" for r in rows)
