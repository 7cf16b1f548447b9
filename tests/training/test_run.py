"""A run on the real env at the smoke budget: store contents, kill + resume, evaluation keys."""

import numpy as np
import pytest
import torch

from tactopt.configs import resolve
from tactopt.store import RunSpec, RunState, open_store
from tactopt.training import DDPGHerArgs, RunInterrupted, StopAfterEpoch, get_budget, run_params, train_spec

TIMING = {"wall_time", "epoch_time"}


def _spec(epochs=3, seed=0, config="A21[Thumb2,Ring2]"):
    b = get_budget("smoke").with_(epochs=epochs)
    c = resolve(config)
    return RunSpec("block-rotate-z", c.name, seed, b.name, params=run_params(b, DDPGHerArgs(), c.n_channels))


def test_smoke_run_writes_a_complete_run(tmp_path):
    store = open_store(tmp_path / "r.db")
    spec = _spec(epochs=2)
    rec = train_spec(spec, store, tmp_path / "art")
    assert rec.state is RunState.COMPLETE
    r = rec.result
    assert len(r["eval_successes"]) == 50
    assert all(0.0 <= s <= 1.0 for s in r["eval_successes"])
    assert r["final_success"] == pytest.approx(np.mean(r["eval_successes"]))
    assert r["env_steps"] == 2 * 2 * 2 * 10  # epochs x cycles x episodes x T
    assert r["wall_time_s"] > 0
    eps = store.epochs(spec.key)
    assert [e["epoch"] for e in eps] == [0, 1]
    for e in eps:
        assert {"test_success", "env_steps", "wall_time", "critic_loss", "actor_loss"} <= set(e)
        assert 0.0 <= e["test_success"] <= 1.0 and np.isfinite(e["critic_loss"])
    assert eps[1]["env_steps"] == 2 * eps[0]["env_steps"]
    assert (tmp_path / "art" / "checkpoint.pt").exists()
    assert list((tmp_path / "art" / "tb").glob("events.out.tfevents.*"))
    # TensorBoard's steps are env steps (as SB3 logs them), not epoch numbers
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    tb = EventAccumulator(str(tmp_path / "art" / "tb")).Reload()
    assert [ev.step for ev in tb.Scalars("test_success")] == [e["env_steps"] for e in eps]
    assert [ev.value for ev in tb.Scalars("epoch")] == [0, 1]
    # Boolean touch: every channel is kept as a bit in the buffer (the 61 others as float32)
    buf = torch.load(tmp_path / "art" / "checkpoint.pt", weights_only=False)["agent"]["buffer"]
    n = resolve("A21[Thumb2,Ring2]").n_channels
    assert (buf["n_bool"], buf["replacement"]) == (n, "random")
    assert buf["o"].shape[-1] == 61 and buf["o_bits"].shape[-1] == (n + 7) // 8
    # a complete run is returned as is, not retrained
    again = train_spec(spec, store, tmp_path / "art")
    assert again.finished_at == rec.finished_at
    # another run never resumes from this run's checkpoint
    other = _spec(epochs=2, seed=1)
    with pytest.raises(ValueError, match="belongs to run"):
        train_spec(other, store, tmp_path / "art")
    assert store.get(other.key).state is RunState.FAILED and store.epochs(other.key) == []


def test_killed_run_resumes_from_its_checkpoint_exactly(tmp_path):
    spec = _spec(epochs=2)
    ref_store = open_store(tmp_path / "ref.db")
    ref = train_spec(spec, ref_store, tmp_path / "ref", tensorboard=False)

    store = open_store(tmp_path / "r.db")
    with pytest.raises(RunInterrupted):
        train_spec(spec, store, tmp_path / "art", callbacks=[StopAfterEpoch(0)], tensorboard=False)
    rec = store.get(spec.key)
    assert rec.state is RunState.FAILED and "RunInterrupted" in rec.error
    assert [e["epoch"] for e in store.epochs(spec.key)] == [0]
    # a stray epoch logged after the checkpoint (a kill between log and checkpoint) is dropped
    store.log_epoch(spec.key, 1, {"test_success": 0.5})

    seen = []

    class Record(StopAfterEpoch):
        def on_run_start(self, key, start_epoch, total_epochs):
            seen.append(start_epoch)

    done = train_spec(spec, store, tmp_path / "art", callbacks=[Record(99)], tensorboard=False)
    assert seen == [1]
    assert done.state is RunState.COMPLETE and done.attempts == 2
    got, want = store.epochs(spec.key), ref_store.epochs(spec.key)
    assert [e["epoch"] for e in got] == [0, 1]
    # the resumed run continues exactly as the uninterrupted one
    for g, w in zip(got, want):
        assert {k: v for k, v in g.items() if k not in TIMING} == {
            k: v for k, v in w.items() if k not in TIMING
        }
    assert done.result["eval_successes"] == ref.result["eval_successes"]
    assert done.result["env_steps"] == ref.result["env_steps"]


def test_a_run_of_an_older_learner_is_not_resumed_with_this_one(tmp_path):
    spec = _spec(epochs=1)
    old = {k: v for k, v in spec.params.items() if k != "learner"}  # params as version 1 wrote them
    old_spec = RunSpec(spec.task, spec.config, spec.seed, spec.budget, params=old)
    assert old_spec.key != spec.key  # the learner version is part of the run key
    store = open_store(tmp_path / "r.db")
    with pytest.raises(ValueError, match="learner version 1"):
        train_spec(old_spec, store, tmp_path / "art", tensorboard=False)
    assert store.get(old_spec.key).state is RunState.FAILED
    assert not (tmp_path / "art" / "checkpoint.pt").exists()


def test_each_epoch_is_stored_logged_and_checkpointed_before_the_users_callbacks(tmp_path):
    """The loop's own callbacks (training/loop.py) run first, in order: store, TensorBoard,
    checkpoint; a user callback sees the epoch in the store and in the checkpoint."""
    from tactopt.training.callbacks import TrainingCallback

    store = open_store(tmp_path / "r.db")
    spec = _spec(epochs=2)
    art = tmp_path / "art"
    seen = []

    class Look(TrainingCallback):
        def on_epoch_end(self, key, epoch, metrics):
            ck = torch.load(art / "checkpoint.pt", weights_only=False)
            logged = [e["epoch"] for e in store.epochs(key)]
            events = list((art / "tb").glob("events.out.tfevents.*"))
            seen.append(
                (epoch, ck["epoch"], logged[-1], ck["env_steps"] == metrics["env_steps"], bool(events))
            )

    train_spec(spec, store, art, callbacks=[Look()], tensorboard=True)
    assert seen == [(0, 0, 0, True, True), (1, 1, 1, True, True)]
