"""An unusable checkpoint is quarantined and the run trains again, instead of failing forever."""

import logging

import pytest

from tactopt.configs import resolve
from tactopt.store import RunSpec, RunState, open_store
from tactopt.training import DDPGHerArgs, RunInterrupted, StopAfterEpoch, get_budget, run_params, train_spec
from tactopt.training.run import CHECKPOINT


def _spec(epochs=2):
    b = get_budget("smoke").with_(epochs=epochs, eval_epochs=2)
    c = resolve("A0")
    return RunSpec("block-rotate-z", c.name, 0, b.name, params=run_params(b, DDPGHerArgs(), c.n_channels))


def _interrupted_run(tmp_path):
    store = open_store(tmp_path / "r.db")
    spec = _spec()
    with pytest.raises(RunInterrupted):
        train_spec(spec, store, tmp_path / "art", callbacks=[StopAfterEpoch(0)], tensorboard=False)
    assert (tmp_path / "art" / CHECKPOINT).exists()
    return store, spec


@pytest.mark.parametrize(
    "damage",
    [
        lambda p: p.write_bytes(p.read_bytes()[: p.stat().st_size // 2]),  # a torn write
        lambda p: p.write_bytes(b"\x00garbage" * 64),  # disk corruption, a foreign file
    ],
    ids=["truncated", "garbage"],
)
def test_a_corrupted_checkpoint_is_quarantined_and_the_run_restarts(tmp_path, caplog, damage):
    store, spec = _interrupted_run(tmp_path)
    ckpt = tmp_path / "art" / CHECKPOINT
    damage(ckpt)
    seen = []

    class Record(StopAfterEpoch):
        def on_run_start(self, key, start_epoch, total_epochs):
            seen.append(start_epoch)

    with caplog.at_level(logging.WARNING, logger="tactopt.training.run"):
        rec = train_spec(spec, store, tmp_path / "art", callbacks=[Record(99)], tensorboard=False)
    assert rec.state is RunState.COMPLETE and seen == [0]  # from scratch
    assert [e["epoch"] for e in store.epochs(spec.key)] == [0, 1]
    (aside,) = (tmp_path / "art").glob("checkpoint.quarantined-*.pt")
    assert ckpt.exists() and aside.read_bytes() != ckpt.read_bytes()
    msg = " ".join(r.getMessage() for r in caplog.records)
    assert "unreadable" in msg and str(aside) in msg and "from scratch" in msg


def test_a_checkpoint_of_another_stores_run_is_not_resumed(tmp_path, caplog):
    """The same spec in a second store (same key) must not 'complete' from the first store's
    checkpoint with none of its epochs (issue 8, item 1, second line of defence)."""
    _, spec = _interrupted_run(tmp_path)
    other = open_store(tmp_path / "other.db")
    with caplog.at_level(logging.WARNING, logger="tactopt.training.run"):
        rec = train_spec(spec, other, tmp_path / "art", tensorboard=False)
    assert rec.state is RunState.COMPLETE
    assert [e["epoch"] for e in other.epochs(spec.key)] == [0, 1]
    assert list((tmp_path / "art").glob("checkpoint.quarantined-*.pt"))
    assert "another store" in caplog.text
