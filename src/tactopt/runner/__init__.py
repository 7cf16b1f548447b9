"""Experiment runner: specs, job kinds, executors (inline, process pool, Ray), plans, progress.

The functions the CLI calls, each taking one :class:`RunOptions`:

* :func:`train_one` - one run in this process (``tactopt train``);
* :func:`run_plan` / :func:`run_specs` - many jobs through an executor (``tactopt run``); a job
  trains (``train``) or evaluates a stored policy (``evaluate``, :mod:`tactopt.runner.jobs`);
* :func:`list_runs` - a table of the store's runs (``tactopt runs``).
"""

from __future__ import annotations

from tactopt.configs import Config
from tactopt.runner.executors import (
    BatchedExecutor,
    ExecutorBackend,
    InlineExecutor,
    JobOptions,
    PoolExecutor,
    RayExecutor,
    _PollEachEpoch,
    _Poller,
    _Progress,
    artifacts_root_for,
    backend_for,
    default_artifacts_root,
    run_specs,
)
from tactopt.runner.jobs import JobKind, SourceRunError, check_source, evaluate_spec, job_kind, run_job
from tactopt.runner.options import Executor, RunOptions, RunOptionsError, options_from
from tactopt.runner.plan import Plan, PlanError, load_plan, run_plan
from tactopt.runner.progress import JobStatus, ProgressCallback, RichProgress, job_status
from tactopt.runner.specs import make_spec
from tactopt.store import RunRecord, RunSpec, Store
from tactopt.training import Budget, DDPGHerArgs

__all__ = [
    "Executor",
    "ExecutorBackend",
    "BatchedExecutor",
    "InlineExecutor",
    "JobKind",
    "JobOptions",
    "JobStatus",
    "Plan",
    "PlanError",
    "PoolExecutor",
    "ProgressCallback",
    "RayExecutor",
    "RichProgress",
    "RunOptions",
    "RunOptionsError",
    "SourceRunError",
    "backend_for",
    "check_source",
    "default_artifacts_root",
    "evaluate_spec",
    "job_kind",
    "job_status",
    "list_runs",
    "load_plan",
    "make_spec",
    "run_job",
    "run_plan",
    "run_spec",
    "run_specs",
    "train_one",
]


def train_one(
    task: str,
    config: str | Config,
    seed: int,
    budget: str | Budget,
    store: Store,
    options: RunOptions | None = None,
    *,
    args: DDPGHerArgs | None = None,
    conditioning=None,
    **legacy,
) -> RunRecord:
    """Train one run in this process (resuming it if it was interrupted) and return its record.

    Parameters
    ----------
    task, config, seed, budget, args, conditioning : the run, as for :func:`make_spec`
        (``config`` and ``budget`` may be resolved :class:`~tactopt.configs.Config` and
        :class:`~tactopt.training.Budget` objects, used as they are). ``conditioning`` (a
        mask distribution or its text) trains a configuration-conditioned policy for the
        subsets of ``config``.
    store : the results store.
    options : :class:`RunOptions`; its executor is ignored (the run trains here), its
        ``env_procs`` default to all the machine's cores and its ``callbacks`` are called.
    **legacy : the old keyword arguments (``env_procs=``, ``tensorboard=``, ``progress=`` ...),
        accepted for one release: they build the :class:`RunOptions`.

    Returns
    -------
    RunRecord
        A complete run is returned without training. A run that fails is returned with state
        ``failed`` and its traceback in ``error`` (as :func:`run_specs` does).
    """
    options = options_from(options, legacy, "train_one")
    return run_spec(
        make_spec(task, config, seed, budget, args=args, conditioning=conditioning), store, options
    )


def run_spec(spec: RunSpec, store: Store, options: RunOptions | None = None) -> RunRecord:
    """:func:`train_one` of a spec already made (:func:`make_spec`), in this process (what
    :func:`run_specs` does through an executor): the CLI reads and checks every value into
    the spec before it opens the store, then trains it here."""
    options = options or RunOptions()
    job = options.resolved(artifacts_root_for(store, options.artifacts_root), 1)
    store.submit(spec)
    with _Progress(options.progress) as callback:
        poll = _Poller(store, [spec.key], callback)
        run_job(spec, store, job, callbacks=[*options.callbacks, _PollEachEpoch(poll)])
        poll()
    return store.get(spec.key)


#: The columns of :func:`list_runs` (a subset of the export schema, docs/export.md).
LIST_COLUMNS = (
    "key",
    "task",
    "config",
    "seed",
    "budget",
    "evaluator",
    "state",
    "epochs",
    "epochs_total",
    "test_success",
    "final_success",
    "stderr",
    "env_steps",
    "wall_time_s",
    "attempts",
    "worker",
    "error",
)


def list_runs(store: Store, **filters):
    """A :class:`pandas.DataFrame`, one row per run: spec, state, epochs, success, timings.

    The :data:`LIST_COLUMNS` of :meth:`Store.dataframe` (the export schema, same meanings:
    ``epochs`` logged so far of ``epochs_total`` planned, ``test_success`` of the last
    logged epoch), with ``error`` shortened to the last line of its traceback.
    ``filters`` as for :meth:`Store.runs` (``state``, ``task``, ``config``, ``seed``,
    ``budget``, ``evaluator``).
    """
    df = store.dataframe(**filters).loc[:, list(LIST_COLUMNS)]
    df["error"] = [
        e.strip().splitlines()[-1] if isinstance(e, str) and e.strip() else None for e in df["error"]
    ]
    return df
