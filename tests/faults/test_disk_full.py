"""A full disk under the store (issue 23): one `error:` line, exit 3, nothing lost, resumable.

Each case runs a command on a small tmpfs that fills part-way, checks the promise (exit
status :data:`~tactopt.errors.STORAGE_EXIT`, one ``error:`` line naming the file, no run left
``running``, no temporary checkpoint left), frees the space, reruns the same command and
checks that its results equal those of the same command on a disk that never filled.
"""

from __future__ import annotations

import json

import pytest

from tactopt.cli import main
from tactopt.errors import STORAGE_EXIT
from tactopt.store import RunState, open_store

TRAIN = ["train", "--task", "block-rotate-z", "--budget", "smoke", "--env-procs", "1"]
TIMING = {"wall_time", "epoch_time"}


def _cli(argv, capsys):
    capsys.readouterr()
    rc = main(argv)
    cap = capsys.readouterr()
    return rc, cap.out, cap.err


def _one_storage_error(rc, err, names):
    assert rc == STORAGE_EXIT, err
    assert "Traceback" not in err and "internal error" not in err, err
    lines = [ln for ln in err.splitlines() if ln.startswith("error:")]
    assert len(lines) == 1, err
    assert "no space left on the device holding" in lines[0] and names in lines[0], lines[0]
    assert "rerun the same command" in lines[0]


def _runs(path):
    st = open_store(path)
    try:
        return {r.key: (r, st.epochs(r.key)) for r in st.runs()}
    finally:
        st.close()


def _same_results(got, want):
    assert set(got) == set(want)
    for key, (rec, eps) in want.items():
        g_rec, g_eps = got[key]
        assert g_rec.state is RunState.COMPLETE and rec.state is RunState.COMPLETE
        assert g_rec.result["eval_successes"] == rec.result["eval_successes"]
        assert g_rec.result["final_success"] == rec.result["final_success"]
        strip = lambda es: [{k: v for k, v in e.items() if k not in TIMING} for e in es]  # noqa: E731
        assert strip(g_eps) == strip(eps)


def _no_temp_files(root):
    assert not [p for p in root.rglob("*.tmp")], list(root.rglob("*.tmp"))


def _free_and_rerun(filler, argv, store, ref, capsys):
    """Delete the filler, rerun ``argv`` on ``store``: it finishes with the results of ``ref``."""
    filler.unlink()
    rc, _, err = _cli([*argv, "--store", str(store)], capsys)
    assert rc == 0, err
    _same_results(_runs(store), _runs(ref))
    _no_temp_files(store.parent)


def test_train_on_a_disk_that_fills_stops_with_one_line_and_resumes(tmpfs, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    rc, _, err = _cli([*TRAIN, "--store", str(tmp_path / "ref.db")], capsys)
    assert rc == 0, err
    (ckpt,) = (tmp_path / "ref.db.artifacts").glob("*/checkpoint.pt")
    size = ckpt.stat().st_size
    # room for the first epoch's checkpoint, not for the second one's temporary file
    filler = tmpfs.fill(leave=size * 3 // 2 + 256 * 1024)
    store = tmpfs.path / "t.db"
    rc, _, err = _cli([*TRAIN, "--store", str(store)], capsys)
    _one_storage_error(rc, err, "checkpoint.pt")
    ((rec, eps),) = _runs(store).values()
    assert rec.state is RunState.FAILED and "no space left" in (rec.error or "")
    # epoch 1 was logged, then its checkpoint did not fit: the rerun resumes from epoch 0's
    assert [e["epoch"] for e in eps] == [0, 1]
    assert len(list((tmpfs.path / "t.db.artifacts").glob("*/checkpoint.pt"))) == 1
    _no_temp_files(tmpfs.path)

    _free_and_rerun(filler, TRAIN, store, tmp_path / "ref.db", capsys)


PLAN = 'tasks = ["block-rotate-z"]\nconfigs = ["A21", "A0"]\nseeds = [0]\nbudget = "smoke"\n'


@pytest.mark.parametrize("executor", ["inline", "pool"])
def test_a_plan_on_a_disk_that_fills_stops_the_batch_and_resumes(
    executor, tmpfs, tmp_path, capsys, monkeypatch
):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "p.toml").write_text(PLAN)
    run = ["run", "p.toml", "--executor", executor, "--jobs", "1"]
    rc, _, err = _cli([*run, "--store", str(tmp_path / "ref.db")], capsys)
    assert rc == 0, err
    size = max(p.stat().st_size for p in (tmp_path / "ref.db.artifacts").glob("*/checkpoint.pt"))
    filler = tmpfs.fill(leave=size * 3 // 2 + 256 * 1024)
    store = tmpfs.path / "p.db"
    rc, _, err = _cli([*run, "--store", str(store)], capsys)
    _one_storage_error(rc, err, "checkpoint.pt")
    runs = _runs(store)
    assert not [r for r, _ in runs.values() if r.state is RunState.RUNNING]
    assert [r.state for r, _ in runs.values()].count(RunState.COMPLETE) == 0
    _no_temp_files(tmpfs.path)

    _free_and_rerun(filler, run, store, tmp_path / "ref.db", capsys)


PIPELINE = ["pipeline", "--evaluator", "synthetic", "--budget", "smoke", "--seeds", "0"]


def test_a_synthetic_pipeline_on_a_full_disk_resumes_to_the_same_result(tmpfs, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    rc, _, err = _cli([*PIPELINE, "--store", str(tmp_path / "ref.db")], capsys)
    assert rc == 0, err
    # 1 MiB holds the WAL (bounded to 1 MiB, tactopt.store.sqlite.WAL_LIMIT) but not the store
    tmpfs.resize("1m")
    store = tmpfs.path / "p.db"
    rc, _, err = _cli([*PIPELINE, "--store", str(store)], capsys)
    _one_storage_error(rc, err, "p.db")
    # freeing the few MB the store needs is enough, even though the WAL filled the disk
    tmpfs.resize("3m")
    rc, _, err = _cli([*PIPELINE, "--store", str(store)], capsys)
    assert rc == 0, err
    guides = []
    for db in (store, tmp_path / "ref.db"):
        rc, out, err = _cli(["guide", "--store", str(db), "--format", "json"], capsys)
        assert rc == 0, err
        guides.append(json.loads(out))
    assert guides[0] == guides[1]
    assert not (tmpfs.path / "p.db-wal").exists() or (tmpfs.path / "p.db-wal").stat().st_size <= 1 << 20


def test_export_and_report_to_a_full_disk_say_so_and_leave_nothing(tmpfs, tmp_path, capsys, monkeypatch):
    """The store is fine; the output folder is full: exit 3 naming the output, no half file."""
    monkeypatch.chdir(tmp_path)
    store = str(tmp_path / "s.db")
    rc, _, err = _cli([*PIPELINE, "--store", store], capsys)
    assert rc == 0, err
    filler = tmpfs.fill(leave=0)
    for argv, names in (
        (["export", str(tmpfs.path / "runs.parquet")], "runs.parquet"),
        (["export", str(tmpfs.path / "runs.csv")], "runs.csv"),
        (["report", "--out", str(tmpfs.path / "report")], str(tmpfs.path)),
    ):
        rc, _, err = _cli([*argv, "--store", store], capsys)
        _one_storage_error(rc, err, names)
        _no_temp_files(tmpfs.path)
        assert not (tmpfs.path / "runs.parquet").exists() and not (tmpfs.path / "runs.csv").exists()
    filler.unlink()
    rc, _, err = _cli(["export", str(tmpfs.path / "runs.csv"), "--store", store], capsys)
    assert rc == 0, err
    assert (tmpfs.path / "runs.csv").read_text().startswith("key,task,config,seed,")
