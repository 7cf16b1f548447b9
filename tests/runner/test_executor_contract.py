"""The executor contract, one test class run against every backend (inline, pool, Ray).

Each backend gets its own store holding the same conditioned source run, and runs the same
batch: a training job (A0, one smoke epoch), a training job that fails (no such task) and an
``evaluate`` job (the amortized success of a subset on the source's policy). Checked for each:
every good job completes into the store, the failing one is recorded as failed while the others
finish, a second call redoes nothing complete, and the deterministic results equal the inline
backend's. It took 175 s on the shared 2-core machine at load average 12 (user CPU 41 s: the
wall time is mostly waiting for the cores, while the pool's processes and Ray's workers start).
"""

import numpy as np
import pytest

from tactopt.analysis.evaluators.amortized import EPISODE_SEED, AmortizedEvaluator, amortized_spec
from tactopt.runner import (
    BatchedExecutor,
    Executor,
    InlineExecutor,
    JobKind,
    PoolExecutor,
    RayExecutor,
    RunOptions,
    backend_for,
    job_kind,
    make_spec,
    run_specs,
    train_one,
)
from tactopt.store import RunSpec, RunState, SQLiteStore
from tactopt.training import get_budget

TASK = "block-rotate-z"
SMOKE1 = get_budget("smoke").with_(epochs=1)
SUBSET = "A21[Thumb2,Ring2]"
EPISODES = 50
#: result fields that do not depend on where or how fast a job ran
TRAIN_FIELDS = ("final_success", "eval_successes", "env_steps", "grad_steps", "last_test_success", "horizon")
EVAL_FIELDS = ("final_success", "stderr", "successes", "eval_successes", "episodes", "source_key")
EPOCH_FIELDS = ("test_success", "train_success", "env_steps", "grad_steps", "actor_loss", "critic_loss")


@pytest.fixture(scope="module")
def source(tmp_path_factory):
    """A configuration-conditioned source run at one smoke epoch (trained once, inline)."""
    st = SQLiteStore(tmp_path_factory.mktemp("source") / "s.db")
    rec = train_one(
        TASK, "A21", 0, SMOKE1, st, RunOptions(env_procs=1, tensorboard=False), conditioning="keep-p"
    )
    assert rec.state is RunState.COMPLETE, rec.error
    return rec


def _with_source(store, source):
    """``store`` holding a copy of the source run's record (its checkpoint stays where it is)."""
    store.submit(source.spec)
    assert store.claim(source.key, "copy")
    store.complete(source.key, source.result, source.artifacts)


def _batch(source):
    train = make_spec(TASK, "A0", 0, SMOKE1)
    broken = RunSpec("no-such-task", train.config, 7, train.budget, params=train.params)
    evaluate = amortized_spec(source, SUBSET, EPISODES, EPISODE_SEED)
    return train, broken, evaluate


_RUNS: dict[str, tuple] = {}


def _run(executor, source, tmp_path_factory):
    """The batch run twice through ``executor`` (cached per backend): (store, first, second)."""
    if executor not in _RUNS:
        store = SQLiteStore(tmp_path_factory.mktemp(executor) / "r.db")
        _with_source(store, source)
        opts = RunOptions(executor=executor, jobs=2, env_procs=1, tensorboard=False, poll_s=0.2)
        first = run_specs(_batch(source), store, opts)
        # the complete jobs again (the failed one would be retried: tests/runner/test_runner.py)
        second = run_specs(
            [s for s, r in zip(_batch(source), first) if r.state is RunState.COMPLETE], store, opts
        )
        _RUNS[executor] = (store, first, second)
    return _RUNS[executor]


@pytest.fixture(params=[e.value for e in Executor])
def outcome(request, source, tmp_path_factory):
    if request.param == Executor.RAY.value:
        request.getfixturevalue("ray_cluster")
    return request.param, *_run(request.param, source, tmp_path_factory)


class TestExecutorContract:
    def test_every_good_job_completes_into_the_store(self, outcome, source):
        _, store, (train, broken, evaluate), _ = outcome
        assert train.state is RunState.COMPLETE, train.error
        assert len(train.result["eval_successes"]) == 50
        assert [e["epoch"] for e in store.epochs(train.key)] == [0]
        assert evaluate.state is RunState.COMPLETE, evaluate.error
        assert evaluate.spec.evaluator == "amortized" and evaluate.result["source_key"] == source.key
        assert len(evaluate.result["successes"]) == EPISODES
        assert {r.key for r in store.runs(state="complete")} == {source.key, train.key, evaluate.key}

    def test_a_failing_job_is_recorded_and_the_others_finish(self, outcome):
        _, store, (train, broken, evaluate), _ = outcome
        assert broken.state is RunState.FAILED and "no-such-task" in broken.error
        assert "Traceback" in broken.error
        assert store.get(broken.key).state is RunState.FAILED
        assert train.state is evaluate.state is RunState.COMPLETE

    def test_a_complete_job_is_not_redone(self, outcome):
        _, store, first, second = outcome
        done = [r for r in first if r.state is RunState.COMPLETE]
        assert len(second) == len(done) == 2
        for a, b in zip(done, second):
            assert (b.state, b.finished_at, b.attempts, b.result) == (
                a.state,
                a.finished_at,
                a.attempts,
                a.result,
            )
        assert [e["epoch"] for e in store.epochs(first[0].key)] == [0]  # no epoch trained twice

    def test_results_equal_the_inline_backends(self, outcome, source, tmp_path_factory):
        name, store, (train, _, evaluate), _ = outcome
        ref_store, (ref_train, _, ref_eval), _ = _run("inline", source, tmp_path_factory)
        assert train.key == ref_train.key and evaluate.key == ref_eval.key
        assert {f: train.result[f] for f in TRAIN_FIELDS} == {f: ref_train.result[f] for f in TRAIN_FIELDS}
        got = [{f: e[f] for f in EPOCH_FIELDS} for e in store.epochs(train.key)]
        want = [{f: e[f] for f in EPOCH_FIELDS} for e in ref_store.epochs(train.key)]
        if name == Executor.BATCHED.value:  # stacked products sum in another order: losses to 1e-6
            want = [{f: pytest.approx(v, rel=1e-6) if "loss" in f else v for f, v in e.items()} for e in want]
        assert got == want
        assert {f: evaluate.result[f] for f in EVAL_FIELDS} == {f: ref_eval.result[f] for f in EVAL_FIELDS}


def test_the_evaluate_job_equals_the_amortized_evaluator(source, tmp_path, tmp_path_factory):
    """The executors' evaluate job and the in-process evaluator give one record, one key."""
    store = SQLiteStore(tmp_path / "e.db")
    _with_source(store, source)
    with AmortizedEvaluator(store, source=source.key, episodes=EPISODES, procs=1) as ev:
        rec = ev.evaluate_one(store.get(source.key), SUBSET)
    _, _, job = _run("inline", source, tmp_path_factory)[1]
    assert rec.key == job.key
    assert rec.result == job.result
    s = np.array(rec.result["successes"])
    assert rec.result["final_success"] == pytest.approx(s.mean())


def test_backends_are_chosen_from_the_enum():
    assert [type(backend_for(e)) for e in Executor] == [
        InlineExecutor,
        PoolExecutor,
        RayExecutor,
        BatchedExecutor,
    ]
    assert type(backend_for("pool")) is PoolExecutor


def test_job_kinds(source):
    assert job_kind(make_spec(TASK, "A0", 0, SMOKE1)) is JobKind.TRAIN
    assert job_kind(amortized_spec(source, "A0", EPISODES, EPISODE_SEED)) is JobKind.EVALUATE


def test_a_spec_no_executor_runs_is_refused_before_anything_is_written(tmp_path):
    store = SQLiteStore(tmp_path / "r.db")
    good = make_spec(TASK, "A0", 0, SMOKE1)
    synthetic = RunSpec(TASK, "A0", 0, "smoke", evaluator="synthetic")
    with pytest.raises(ValueError, match="synthetic"):
        run_specs([good, synthetic], store, RunOptions(executor="inline"))
    assert store.runs() == []
