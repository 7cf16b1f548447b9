"""Experiment runner: specs, executors (inline, process pool, Ray), plans, progress, listings.

The functions the CLI calls:

* :func:`train_one` - one run in this process (``tactopt train``);
* :func:`run_plan` / :func:`run_specs` - many runs through an executor (``tactopt run``);
* :func:`list_runs` - a table of the store's runs (``tactopt runs``).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from tactopt.runner.executors import (
    Executor,
    JobOptions,
    artifacts_root_for,
    default_artifacts_root,
    run_job,
    run_specs,
)
from tactopt.runner.plan import Plan, PlanError, load_plan, run_plan
from tactopt.runner.progress import JobStatus, ProgressCallback, RichProgress, job_status
from tactopt.runner.specs import make_spec
from tactopt.store import RunRecord, Store
from tactopt.training import Budget, DDPGHerArgs, TrainingCallback

__all__ = [
    "Executor",
    "JobOptions",
    "JobStatus",
    "Plan",
    "PlanError",
    "ProgressCallback",
    "RichProgress",
    "default_artifacts_root",
    "job_status",
    "list_runs",
    "load_plan",
    "make_spec",
    "run_job",
    "run_plan",
    "run_specs",
    "train_one",
]


def train_one(
    task: str,
    config: str,
    seed: int,
    budget: str | Budget,
    store: Store,
    artifacts_root: str | Path | None = None,
    args: DDPGHerArgs | None = None,
    env_procs: int | None = None,
    torch_threads: int | None = 1,
    callbacks: Sequence[TrainingCallback] = (),
    progress: bool | ProgressCallback | None = None,
    steal: bool = False,
    tensorboard: bool = True,
    conditioning=None,
) -> RunRecord:
    """Train one run in this process (resuming it if it was interrupted) and return its record.

    A complete run is returned without training. A run that fails is returned with state
    ``failed`` and its traceback in ``error`` (as :func:`run_specs` does). ``env_procs``
    defaults to the machine's cores, ``torch_threads`` to 1 (see :func:`run_specs`);
    ``progress`` as in :func:`run_specs`. ``conditioning`` (a mask distribution or its text)
    trains a configuration-conditioned policy for the subsets of ``config``
    (:func:`make_spec`).
    """
    import os

    from tactopt.runner.executors import _PollEachEpoch, _Poller

    spec = make_spec(task, config, seed, budget, args=args, conditioning=conditioning)
    opts = JobOptions(
        artifacts_root=artifacts_root_for(store, artifacts_root),
        env_procs=env_procs or (os.cpu_count() or 1),
        torch_threads=torch_threads,
        steal=steal,
        tensorboard=tensorboard,
    )
    store.submit(spec)
    own = RichProgress() if progress is True else None
    poll = _Poller(store, [spec.key], own or progress or None)
    try:
        run_job(spec.to_dict(), store, opts, callbacks=[*callbacks, _PollEachEpoch(poll)])
        poll()
    finally:
        if own is not None and own._live is not None:
            own.__exit__(None, None, None)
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
