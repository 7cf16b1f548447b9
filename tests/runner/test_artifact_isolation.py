"""Two stores in one folder never share run artifacts (issue 8, item 1).

The issue's reproduction: the same A0 smoke run trained into ``d/a.db`` and then
``d/b.db``; b.db used to "complete" from a.db's checkpoint with no epochs of its own.
"""

import json

import pytest

from tactopt.runner import make_spec, run_specs, train_one
from tactopt.store import RunState, StoreError, open_store
from tactopt.store.artifacts import MARKER, adopt_legacy_run, claim_artifacts_root, default_artifacts_root
from tactopt.training import get_budget
from tactopt.training.run import CHECKPOINT

SMOKE1 = get_budget("smoke").with_(epochs=1, eval_epochs=2)


def test_the_same_run_in_two_stores_of_one_folder_trains_in_each(tmp_path):
    a, b = open_store(tmp_path / "a.db"), open_store(tmp_path / "b.db")
    ra = train_one("block-rotate-z", "A0", 0, SMOKE1, a, tensorboard=False)
    rb = train_one("block-rotate-z", "A0", 0, SMOKE1, b, tensorboard=False)
    assert ra.key == rb.key and ra.state is rb.state is RunState.COMPLETE
    assert [e["epoch"] for e in b.epochs(rb.key)] == [0]  # its own curve, not a's checkpoint's
    assert b.epochs_dataframe().shape[0] == 1
    ca, cb = ra.artifacts["checkpoint"], rb.artifacts["checkpoint"]
    assert ca != cb
    assert ca.startswith(str(tmp_path / "a.db.artifacts")) and cb.startswith(str(tmp_path / "b.db.artifacts"))
    for store, folder in ((a, "a.db.artifacts"), (b, "b.db.artifacts")):
        assert json.loads((tmp_path / folder / MARKER).read_text())["store_id"] == store.store_id
    assert not (tmp_path / "runs").exists()


def test_a_folder_another_store_owns_is_refused_before_anything_is_written(tmp_path):
    a, b = open_store(tmp_path / "a.db"), open_store(tmp_path / "b.db")
    shared = tmp_path / "shared"
    assert claim_artifacts_root(a, shared) == shared
    assert claim_artifacts_root(a, shared) == shared  # its owner may come back
    spec = make_spec("block-rotate-z", "A0", 0, SMOKE1)
    with pytest.raises(StoreError, match=r"artifact folder .*shared.* belongs to another store .*a\.db"):
        run_specs([spec], b, executor="inline", progress=False, artifacts_root=shared)
    with pytest.raises(StoreError, match="belongs to another store"):
        train_one("block-rotate-z", "A0", 0, SMOKE1, b, artifacts_root=shared)
    assert b.runs() == [] and sorted(p.name for p in shared.iterdir()) == [MARKER]


def test_a_read_only_store_claims_no_folder(tmp_path):
    open_store(tmp_path / "a.db").close()
    with pytest.raises(StoreError, match="read-only"):
        claim_artifacts_root(open_store(tmp_path / "a.db", readonly=True), tmp_path / "x")
    assert not (tmp_path / "x").exists()


def test_default_folders_differ_for_stores_in_one_folder(tmp_path):
    roots = {default_artifacts_root(open_store(tmp_path / n)) for n in ("a.db", "a.sqlite", "b.db")}
    assert len(roots) == 3


def _legacy(tmp_path, epochs_logged):
    st = open_store(tmp_path / "old.db")
    spec = make_spec("block-rotate-z", "A0", 0, SMOKE1)
    st.submit(spec)
    st.claim(spec.key, "w")
    for e in range(epochs_logged):
        st.log_epoch(spec.key, e, {"test_success": 0.0})
    old = tmp_path / "runs" / spec.key
    old.mkdir(parents=True)
    (old / CHECKPOINT).write_bytes(b"checkpoint of epoch 0")
    return st, spec, old


def test_an_unfinished_run_in_the_old_shared_folder_is_moved_into_its_stores_folder(tmp_path):
    st, spec, old = _legacy(tmp_path, epochs_logged=1)
    new = default_artifacts_root(st) / spec.key
    assert adopt_legacy_run(st, spec.key, new, CHECKPOINT)
    assert (new / CHECKPOINT).read_bytes() == b"checkpoint of epoch 0" and not old.exists()


@pytest.mark.parametrize("why", ["no epochs in this store", "another store claimed runs/"])
def test_an_old_checkpoint_that_may_be_another_stores_is_left_alone(tmp_path, why):
    st, spec, old = _legacy(tmp_path, epochs_logged=0 if why.startswith("no") else 1)
    if why.startswith("another"):
        claim_artifacts_root(open_store(tmp_path / "other.db"), tmp_path / "runs")
    new = default_artifacts_root(st) / spec.key
    assert not adopt_legacy_run(st, spec.key, new, CHECKPOINT)
    assert (old / CHECKPOINT).exists() and not new.exists()
