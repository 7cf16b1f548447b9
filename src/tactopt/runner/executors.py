"""Executors: run many specs into one store, in-process, in a local process pool, or on Ray.

Each backend is a small class behind one interface, :class:`ExecutorBackend`
(``run(todo, store, options, poll)``): :class:`InlineExecutor`, :class:`PoolExecutor` and
:class:`RayExecutor`, chosen from the :class:`Executor` enum by :func:`backend_for`. All three
keep the same contract (``tests/runner/test_executor_contract.py`` checks it for each):

* every spec is submitted first; complete runs are skipped (returned as they are), unfinished
  ones resume from their checkpoints (:func:`tactopt.training.train_spec`);
* both job kinds run (:mod:`tactopt.runner.jobs`: ``train`` and ``evaluate``) into the store;
* a job that raises is recorded as ``failed`` with its traceback and the others go on; a pool
  worker that dies without a word (segfault, OOM kill) is recorded as failed with its exit code;
* progress is polled from the store (epochs logged by whichever process trains) and handed to
  a :data:`~tactopt.runner.progress.ProgressCallback`, so it looks the same for every executor;
* the result is the list of final :class:`RunRecord` objects, in the order of the specs.

The store must be reachable by every worker: one SQLite file on a local or shared file system.
"""

from __future__ import annotations

import abc
import logging
import multiprocessing as mp
import os
import socket
import time
from collections.abc import Callable, Sequence
from contextlib import suppress
from pathlib import Path

from tactopt.errors import STORAGE_EXIT, StorageError
from tactopt.runner.jobs import JobKind, job_kind, run_job
from tactopt.runner.options import Executor, RunOptions, RunOptionsError, options_from
from tactopt.runner.progress import JobStatus, ProgressCallback, RichProgress, job_status
from tactopt.store import RunRecord, RunSpec, RunState, Store, artifacts
from tactopt.training import TrainingCallback
from tactopt.training.batched import train_specs_batched
from tactopt.training.device import GpuSlots

log = logging.getLogger(__name__)

#: Called by a backend whenever progress may have changed (after each epoch, job or poll).
Poll = Callable[[], object]

#: Kept for one release: the options a worker gets are a resolved :class:`RunOptions`.
JobOptions = RunOptions


def default_artifacts_root(store: Store) -> Path:
    """``<store file>.artifacts`` for a file store, else ``./tactopt-runs``
    (:func:`tactopt.store.artifacts.default_artifacts_root`)."""
    return artifacts.default_artifacts_root(store)


def artifacts_root_for(store: Store, artifacts_root: str | Path | None = None) -> str:
    """The artifact folder runs of ``store`` write to (default: the store's own), claimed
    for ``store``; :class:`~tactopt.store.StoreError` if another store owns it."""
    root = Path(artifacts_root) if artifacts_root else default_artifacts_root(store)
    return str(artifacts.claim_artifacts_root(store, root))


def _process_main(spec: dict, store: Store, options: RunOptions, faults=None) -> None:
    try:
        run_job(spec, store, options)
    except StorageError as e:  # told to the parent, which stops the batch with this message
        if faults is not None:
            faults.put(str(e))
        raise SystemExit(STORAGE_EXIT) from None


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
    def __init__(self, poll: Poll):
        self.poll = poll

    def on_run_start(self, key, start_epoch, total_epochs):
        self.poll()

    def on_epoch_end(self, key, epoch, metrics):
        self.poll()


def _no_poll() -> None:
    return None


class ExecutorBackend(abc.ABC):
    """Runs the specs still to do into the store; one subclass per :class:`Executor`."""

    #: The :class:`Executor` this backend implements.
    kind: Executor

    @abc.abstractmethod
    def run(
        self,
        todo: Sequence[RunSpec],
        store: Store,
        options: RunOptions,
        poll: Poll = _no_poll,
        callbacks: Sequence[TrainingCallback] = (),
    ) -> None:
        """Run every spec of ``todo`` (all submitted, none complete) into ``store``.

        Parameters
        ----------
        todo : the specs to run.
        store : the store every worker writes to.
        options : resolved options (:meth:`RunOptions.resolved`): ``jobs`` and ``env_procs``
            set, no progress display.
        poll : called whenever progress may have changed.
        callbacks : training hooks; only a backend that trains in this process takes them.

        Never raises for a failing job (it is recorded as failed); an interruption leaves no
        job running.
        """


class InlineExecutor(ExecutorBackend):
    """One job at a time in this process (training hooks and progress after each epoch)."""

    kind = Executor.INLINE

    def run(self, todo, store, options, poll=_no_poll, callbacks=()):
        for spec in todo:
            run_job(spec.to_dict(), store, options, callbacks=[*callbacks, _PollEachEpoch(poll)])
            poll()


def _fail_if_orphaned(store: Store, key: str, worker: str, why: str) -> None:
    rec = store.get(key)
    if rec.state is RunState.RUNNING and rec.worker == worker:
        store.fail(key, why)


class PoolExecutor(ExecutorBackend):
    """One fresh spawned process per job, at most ``options.jobs`` at once.

    A process per job (rather than a long-lived pool) keeps a crash to that job: a dead
    worker cannot break the pool for the others, and its memory goes back to the system.
    With a CUDA device each job's learner goes to the least-loaded GPU, at most
    ``options.runs_per_gpu`` on one (:class:`~tactopt.training.device.GpuSlots`).
    """

    kind = Executor.POOL

    def run(self, todo, store, options, poll=_no_poll, callbacks=()):
        if callbacks:
            raise RunOptionsError("run option callbacks: the pool executor trains in other processes")
        ctx = mp.get_context("spawn")
        faults = ctx.SimpleQueue()  # a worker's StorageError message
        pending, running, devices = list(todo), {}, {}
        slots = GpuSlots(options.device, options.runs_per_gpu)
        at_once = min(options.jobs, slots.capacity or options.jobs)
        host = socket.gethostname()
        try:
            while pending or running:
                while pending and len(running) < at_once:
                    spec = pending.pop(0)
                    device = slots.acquire()
                    p = ctx.Process(
                        target=_process_main,
                        args=(spec.to_dict(), store, options.replace(device=device), faults),
                        name=f"tactopt-{spec.key}",
                    )
                    p.start()
                    running[p], devices[p] = spec, device
                time.sleep(options.poll_s)
                for p in [p for p in running if not p.is_alive()]:
                    p.join()
                    spec = running.pop(p)
                    slots.release(devices.pop(p))
                    if p.exitcode == STORAGE_EXIT and not faults.empty():
                        # the disk is full: no other job would get further; stop them all
                        raise StorageError(faults.get())
                    if p.exitcode != 0:
                        log.warning("worker for run %s exited with code %s", spec.key, p.exitcode)
                    _fail_if_orphaned(
                        store,
                        spec.key,
                        f"{host}:{p.pid}",
                        f"worker process {p.pid} exited with code {p.exitcode}",
                    )
                poll()
        finally:  # interrupted (Ctrl-C, an exception in a progress callback): no orphans left
            for p, spec in running.items():
                p.terminate()
                p.join(timeout=10)
                with suppress(StorageError):  # a full disk: the run stays resumable
                    _fail_if_orphaned(store, spec.key, f"{host}:{p.pid}", "interrupted: the executor stopped")


class RayExecutor(ExecutorBackend):
    """One Ray task per job, on the cluster at ``options.address`` or a local instance.

    A Ray instance already initialised in this process is used as it is; one started here
    (``jobs`` CPUs, or the cluster at ``address``) is shut down afterwards.

    A task whose worker or node dies (a node lost from the cluster, an OOM kill) is recorded
    as failed and submitted again, up to :attr:`retries` times: the new task claims the
    failed run and resumes it from its last checkpoint, on whichever node Ray picks (the
    store and the artifact folder must be on a file system every node sees). The driver does
    this rather than Ray's own ``max_retries``, because a retried task could not tell that
    the run's holder is dead when it ran on another host.
    """

    kind = Executor.RAY
    #: Resubmissions of a job whose task died, before it is left failed.
    retries = 2

    def run(self, todo, store, options, poll=_no_poll, callbacks=()):
        if callbacks:
            raise RunOptionsError("run option callbacks: the ray executor trains in other processes")
        import ray

        started = False
        if not ray.is_initialized():
            if options.address is None:
                ray.init(num_cpus=os.cpu_count(), include_dashboard=False, log_to_driver=False)
            else:
                ray.init(address=options.address, log_to_driver=False)
            started = True
        try:
            # a task asking for more CPUs than the cluster has would never be scheduled
            resources = ray.cluster_resources()
            cpus = min(float(options.env_procs), float(resources.get("CPU", 1.0)))
            gpus = ray_gpus_per_run(options, float(resources.get("GPU", 0.0)))
            if gpus:  # Ray sets CUDA_VISIBLE_DEVICES: the run's GPU is its cuda
                options = options.replace(device="cuda")
            elif options.device == "auto":
                options = options.replace(device="cpu")
            remote = ray.remote(num_cpus=cpus, num_gpus=gpus, max_retries=0)(run_job)
            refs = {remote.remote(spec.to_dict(), store, options): spec for spec in todo}
            tries = {spec.key: 0 for spec in todo}
            while refs:
                done, _ = ray.wait(list(refs), num_returns=len(refs), timeout=options.poll_s)
                for ref in done:
                    spec = refs.pop(ref)
                    try:
                        ray.get(ref)
                    except StorageError as e:  # Ray's task error is also the error it wraps
                        for other in refs:
                            ray.cancel(other, force=True)
                        raise StorageError(_cause_message(e)) from None
                    except Exception as e:  # the worker died: run_job itself never raises
                        rec = store.get(spec.key)
                        if rec.state is RunState.COMPLETE:
                            continue
                        store.fail(spec.key, f"ray task failed: {e!r}")
                        if tries[spec.key] < self.retries:  # resumes from its checkpoint
                            tries[spec.key] += 1
                            log.warning(
                                "run %s: its Ray task died (%s); resubmitted (%d of %d)",
                                spec.key,
                                type(e).__name__,
                                tries[spec.key],
                                self.retries,
                            )
                            refs[remote.remote(spec.to_dict(), store, options)] = spec
                poll()
        finally:
            if started:
                ray.shutdown()


def ray_gpus_per_run(options: RunOptions, cluster_gpus: float) -> float:
    """The GPU share a Ray task asks for: ``1/runs_per_gpu`` when the runs go to CUDA
    (``cuda``, or ``auto`` on a cluster with GPUs), else 0; ``cuda`` on a cluster without
    GPUs is a :class:`RunOptionsError` (its tasks would never be scheduled)."""
    if options.device == "cpu" or (options.device == "auto" and cluster_gpus <= 0):
        return 0.0
    if cluster_gpus <= 0:
        raise RunOptionsError(
            f"run option device: {options.device!r}, but the Ray cluster has no GPU; use cpu or auto"
        )
    return 1.0 / options.runs_per_gpu


def _cause_message(e: BaseException) -> str:
    """The message of the StorageError a Ray task raised (Ray's wrapper adds a traceback)."""
    cause = getattr(e, "cause", None)
    return str(cause if isinstance(cause, StorageError) else e).strip().splitlines()[-1]


class BatchedExecutor(ExecutorBackend):
    """This process: the training runs of each (task, budget, hyperparameters) as one batched
    job (:func:`~tactopt.training.batched.train_specs_batched`), groups one after another;
    evaluation jobs one at a time as ``inline`` runs them. A group that fails is recorded as
    failed, run by run (each resumes from its checkpoint), and the next group goes on."""

    kind = Executor.BATCHED

    def run(self, todo, store, options, poll=_no_poll, callbacks=()):
        if callbacks:
            raise RunOptionsError("run option callbacks: the batched executor takes none (runs share epochs)")
        groups: dict[tuple, list[RunSpec]] = {}
        for spec in todo:
            if job_kind(spec) is JobKind.TRAIN:
                p = spec.params
                key = (spec.task, repr(p.get("budget")), repr(p.get("args")), repr(p.get("touch")))
                groups.setdefault(key, []).append(spec)
            else:
                run_job(spec.to_dict(), store, options)
                poll()
        for group in groups.values():
            try:
                train_specs_batched(
                    group,
                    store,
                    options.artifacts_root,
                    env_procs=options.env_procs or 1,
                    torch_threads=options.torch_threads,
                    tensorboard=options.tensorboard,
                    steal=options.steal,
                    stepper=options.stepper.value,
                    device=options.device,
                )
            except StorageError:
                raise
            except Exception:  # recorded as failed by train_specs_batched; the next group goes on
                log.warning("a batched group of %d runs failed", len(group), exc_info=True)
            poll()


_BACKENDS: dict[Executor, type[ExecutorBackend]] = {
    b.kind: b for b in (InlineExecutor, PoolExecutor, RayExecutor, BatchedExecutor)
}


def backend_for(executor: Executor | str) -> ExecutorBackend:
    """The backend of ``executor`` (an :class:`Executor` or its value)."""
    return _BACKENDS[Executor.parse(executor)]()


class _Progress:
    """The progress callback of ``options.progress``; a live table it opened is closed on exit."""

    def __init__(self, progress: bool | ProgressCallback | None):
        self.own = RichProgress() if progress is True else None
        self.callback = self.own if self.own is not None else (progress or None)

    def __enter__(self) -> ProgressCallback | None:
        if self.own is not None:
            self.own.__enter__()
        return self.callback

    def __exit__(self, *exc):
        if self.own is not None:
            self.own.__exit__(None, None, None)


def run_specs(
    specs: Sequence[RunSpec], store: Store, options: RunOptions | None = None, **legacy
) -> list[RunRecord]:
    """Run every spec into ``store``; return their final records in the order given.

    Parameters
    ----------
    specs : run specs of either job kind (:func:`tactopt.runner.make_spec` for training,
        :func:`tactopt.analysis.evaluators.amortized.amortized_spec` for an amortized evaluation);
        duplicates run once.
    store : the results store every worker writes to.
    options : :class:`RunOptions` (executor, jobs, progress, artifacts ...; default
        ``RunOptions()``: the pool, no progress display).
    **legacy : the keyword arguments of the old signature (``executor=``, ``jobs=``,
        ``progress=`` (default True, as before) ...), accepted for one release: they build
        the :class:`RunOptions`.

    Returns
    -------
    The :class:`RunRecord` of each spec after the batch: ``complete``, ``failed`` (with the
    traceback in ``error``) or, if another live worker holds it, ``running``.

    Raises
    ------
    InputError before anything is written: a spec of no runnable kind, callbacks with the
    pool or Ray, an artifacts folder another store owns.
    """
    options = options_from(options, legacy, "run_specs", progress=True)
    backend = backend_for(options.executor)
    specs = list(specs)
    unique = list({s.key: s for s in specs}.values())
    for s in unique:
        job_kind(s)  # an evaluator no executor runs: refused before anything is written
    if options.callbacks and options.executor is not Executor.INLINE:
        raise RunOptionsError(
            f"run option callbacks: only the inline executor trains in this process, not {options.executor.value}"
        )
    root = artifacts_root_for(store, options.artifacts_root)  # refused before anything is submitted
    for s in unique:
        store.submit(s)
    todo = [s for s in unique if store.get(s.key).state is not RunState.COMPLETE]
    job_opts = options.resolved(root, len(todo))
    with _Progress(options.progress) as callback:
        poll = _Poller(store, [s.key for s in unique], callback)
        poll()
        if todo:
            log.info(
                "running %d of %d runs (%s, %d at once)",
                len(todo),
                len(unique),
                backend.kind.value,
                job_opts.jobs,
            )
            backend.run(todo, store, job_opts, poll, callbacks=options.callbacks)
        poll()
    return [store.get(s.key) for s in specs]
