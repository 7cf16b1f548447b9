"""Executors: run many specs into one store, in-process, in a local process pool, or on Ray.

All three keep the same contract (``tests/runner`` checks it for each):

* every spec is submitted first; complete runs are skipped (returned as they are), unfinished
  ones resume from their checkpoints (:func:`tactopt.training.train_spec`);
* a job that raises is recorded as ``failed`` with its traceback and the others go on; a pool
  worker that dies without a word (segfault, OOM kill) is recorded as failed with its exit code;
* progress is polled from the store (epochs logged by whichever process trains) and handed to
  a :data:`~tactopt.runner.progress.ProgressCallback`, so it looks the same for every executor;
* the result is the list of final :class:`RunRecord` objects, in the order of the specs.

The store must be reachable by every worker: one SQLite file on a local or shared file system.
"""

from __future__ import annotations

import enum
import logging
import multiprocessing as mp
import os
import socket
import time
import traceback
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from tactopt.errors import InputError
from tactopt.runner.progress import JobStatus, ProgressCallback, RichProgress, job_status
from tactopt.store import RunRecord, RunSpec, RunState, Store, artifacts
from tactopt.training import RunBusy, TrainingCallback, train_spec
from tactopt.training.run import CHECKPOINT

log = logging.getLogger(__name__)


class Executor(str, enum.Enum):
    INLINE = "inline"
    POOL = "pool"
    RAY = "ray"

    @classmethod
    def parse(cls, value: Executor | str) -> Executor:
        try:
            return cls(value)
        except ValueError:
            raise InputError(f"unknown executor {value!r}; choose one of {[e.value for e in cls]}") from None


@dataclass(frozen=True)
class JobOptions:
    """How a job runs (none of it changes the result, so none of it is in the run key)."""

    artifacts_root: str
    """each run writes ``<artifacts_root>/<key>/{checkpoint.pt, tb/}``; one store's folder"""
    env_procs: int = 1
    torch_threads: int | None = None
    steal: bool = False
    """claim runs held by other live workers too"""
    tensorboard: bool = True


def default_artifacts_root(store: Store) -> Path:
    """``<store file>.artifacts`` for a file store, else ``./tactopt-runs``
    (:func:`tactopt.store.artifacts.default_artifacts_root`)."""
    return artifacts.default_artifacts_root(store)


def artifacts_root_for(store: Store, artifacts_root: str | Path | None = None) -> str:
    """The artifact folder runs of ``store`` write to (default: the store's own), claimed
    for ``store``; :class:`~tactopt.store.StoreError` if another store owns it."""
    root = Path(artifacts_root) if artifacts_root else default_artifacts_root(store)
    return str(artifacts.claim_artifacts_root(store, root))


def run_job(
    spec: dict, store: Store, opts: JobOptions, callbacks: Sequence[TrainingCallback] = ()
) -> str | None:
    """Train one spec; never raises. Returns None, or the error text (already in the store)."""
    s = RunSpec.from_dict(spec)
    run_dir = Path(opts.artifacts_root) / s.key
    try:
        rec = store.get(s.key)
        if rec is not None and rec.state is not RunState.COMPLETE:
            artifacts.adopt_legacy_run(store, s.key, run_dir, CHECKPOINT)
        train_spec(
            s,
            store,
            run_dir,
            env_procs=opts.env_procs,
            torch_threads=opts.torch_threads,
            callbacks=callbacks,
            tensorboard=opts.tensorboard,
            steal=opts.steal,
        )
        return None
    except RunBusy as e:  # someone else is training it; leave it to them
        log.warning("%s", e)
        return str(e)
    except BaseException:  # recorded by train_spec as failed
        return traceback.format_exc()


def _process_main(spec: dict, store: Store, opts: JobOptions) -> None:
    run_job(spec, store, opts)


class _Poller:
    """Turns the store's view of a batch of jobs into progress callbacks."""

    def __init__(self, store: Store, keys: Sequence[str], progress: ProgressCallback | None):
        self.store, self.keys, self.progress = store, list(keys), progress

    def __call__(self) -> list[JobStatus]:
        jobs = [job_status(self.store, self.store.get(k)) for k in self.keys]
        if self.progress is not None:
            self.progress(jobs)
        return jobs


class _PollEachEpoch(TrainingCallback):
    def __init__(self, poll: _Poller):
        self.poll = poll

    def on_run_start(self, key, start_epoch, total_epochs):
        self.poll()

    def on_epoch_end(self, key, epoch, metrics):
        self.poll()


def _inline(todo: list[RunSpec], store, opts, poll: _Poller) -> None:
    for spec in todo:
        run_job(spec.to_dict(), store, opts, callbacks=[_PollEachEpoch(poll)])
        poll()


def _fail_if_orphaned(store: Store, key: str, worker: str, why: str) -> None:
    rec = store.get(key)
    if rec.state is RunState.RUNNING and rec.worker == worker:
        store.fail(key, why)


def _pool(todo: list[RunSpec], store, opts, jobs: int, poll: _Poller, poll_s: float) -> None:
    """One fresh spawned process per job, at most ``jobs`` at once.

    A process per job (rather than a long-lived pool) keeps a crash to that job: a dead
    worker cannot break the pool for the others, and its memory goes back to the system.
    """
    ctx = mp.get_context("spawn")
    pending, running = list(todo), {}
    host = socket.gethostname()
    try:
        while pending or running:
            while pending and len(running) < jobs:
                spec = pending.pop(0)
                p = ctx.Process(
                    target=_process_main, args=(spec.to_dict(), store, opts), name=f"tactopt-{spec.key}"
                )
                p.start()
                running[p] = spec
            time.sleep(poll_s)
            for p in [p for p in running if not p.is_alive()]:
                p.join()
                spec = running.pop(p)
                if p.exitcode != 0:
                    log.warning("worker for run %s exited with code %s", spec.key, p.exitcode)
                _fail_if_orphaned(
                    store,
                    spec.key,
                    f"{host}:{p.pid}",
                    f"worker process {p.pid} exited with code {p.exitcode}",
                )
            poll()
    finally:  # interrupted (Ctrl-C, an exception in a progress callback): no orphans left training
        for p, spec in running.items():
            p.terminate()
            p.join(timeout=10)
            _fail_if_orphaned(store, spec.key, f"{host}:{p.pid}", "interrupted: the executor stopped")


def _ray(
    todo: list[RunSpec],
    store,
    opts,
    address: str | None,
    cpus_per_job: float,
    poll: _Poller,
    poll_s: float,
) -> None:
    import ray

    started = False
    if not ray.is_initialized():
        if address is None:
            ray.init(num_cpus=os.cpu_count(), include_dashboard=False, log_to_driver=False)
        else:
            ray.init(address=address, log_to_driver=False)
        started = True
    try:
        # a task asking for more CPUs than the cluster has would never be scheduled
        cpus_per_job = min(cpus_per_job, float(ray.cluster_resources().get("CPU", 1.0)))
        remote = ray.remote(num_cpus=cpus_per_job, max_retries=0)(run_job)
        refs = {remote.remote(spec.to_dict(), store, opts): spec for spec in todo}
        while refs:
            done, _ = ray.wait(list(refs), num_returns=len(refs), timeout=poll_s)
            for ref in done:
                spec = refs.pop(ref)
                try:
                    ray.get(ref)
                except Exception as e:  # the worker died: run_job itself never raises
                    rec = store.get(spec.key)
                    if rec.state is not RunState.COMPLETE:
                        store.fail(spec.key, f"ray task failed: {e!r}")
            poll()
    finally:
        if started:
            ray.shutdown()


def run_specs(
    specs: Sequence[RunSpec],
    store: Store,
    executor: Executor | str = "pool",
    jobs: int | None = None,
    address: str | None = None,
    progress: bool | ProgressCallback | None = True,
    artifacts_root: str | Path | None = None,
    env_procs: int | None = None,
    torch_threads: int | None = None,
    steal: bool = False,
    tensorboard: bool = True,
    poll_s: float = 1.0,
) -> list[RunRecord]:
    """Run every spec into ``store``; return their final records in the order given.

    Parameters
    ----------
    specs : run specs (:func:`tactopt.runner.make_spec`); duplicates run once.
    store : the results store every worker writes to.
    executor : ``inline`` (this process, one run at a time), ``pool`` (local processes, the
        default) or ``ray``.
    jobs : runs at once (pool: processes; Ray with a local instance: its CPUs). Default:
        the machine's cores, at most the number of runs to do.
    address : Ray only: ``"auto"``, ``"HOST:PORT"``, or None to start a local instance.
    progress : True for a live rich table, a callable taking ``list[JobStatus]``, or
        False/None for nothing.
    artifacts_root : where runs write checkpoints and TensorBoard logs (default
        ``<store file>.artifacts``); refused if another store owns it
        (:mod:`tactopt.store.artifacts`).
    env_procs : processes stepping each run's envs; default: the cores divided among the jobs.
    torch_threads : torch threads per run; default 1. On a shared or busy machine two
        OpenMP threads wait on each other at every barrier: a batch of 512 took 242 ms with 2
        threads against 30 ms with 1 while other work ran (docs/training.md).
    steal : also take over runs that other live workers hold. Runs held by a dead process on
        this host are taken over anyway (that is how a killed plan resumes).
    tensorboard : write TensorBoard logs.
    poll_s : how often the store is polled for progress.

    Returns
    -------
    The :class:`RunRecord` of each spec after the batch: ``complete``, ``failed`` (with the
    traceback in ``error``) or, if another live worker holds it, ``running``.
    """
    ex = Executor.parse(executor)
    specs = list(specs)
    unique = list({s.key: s for s in specs}.values())
    root = artifacts_root_for(store, artifacts_root)  # refused before anything is submitted
    for s in unique:
        store.submit(s)
    todo = [s for s in unique if store.get(s.key).state is not RunState.COMPLETE]
    cores = os.cpu_count() or 1
    jobs = max(1, jobs or min(cores, max(1, len(todo))))
    if ex is Executor.INLINE:
        jobs = 1
    share = max(1, cores // jobs)
    opts = JobOptions(
        artifacts_root=root,
        env_procs=env_procs or share,
        torch_threads=torch_threads or 1,
        steal=steal,
        tensorboard=tensorboard,
    )
    own = None
    if progress is True:
        own = RichProgress()
        own.__enter__()
        callback = own
    else:
        callback = progress or None
    poll = _Poller(store, [s.key for s in unique], callback)
    try:
        poll()
        if todo:
            log.info("running %d of %d runs (%s, %d at once)", len(todo), len(unique), ex.value, jobs)
            if ex is Executor.INLINE:
                _inline(todo, store, opts, poll)
            elif ex is Executor.POOL:
                _pool(todo, store, opts, jobs, poll, poll_s)
            else:
                _ray(todo, store, opts, address, float(opts.env_procs), poll, poll_s)
        poll()
    finally:
        if own is not None:
            own.__exit__(None, None, None)
    return [store.get(s.key) for s in specs]
