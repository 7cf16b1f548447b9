"""The two-stage selection pipeline, end to end, resumable (the ask/tell file helpers:
:mod:`tactopt.analysis.asktell`).

:func:`run_pipeline` runs, in order (every evaluation goes through the store, so a restart
redoes nothing that completed; the design chosen so far is kept in store meta
``("pipeline_state", <id>)`` and replayed):

1. **stage 1** (Sec. IV-A): A92, A62, A39, A29, A21, A0 on ``task``; ``P = S / S_max`` (Eq. 1).
2. **stage 2** (Sec. IV-B): the sampling strategy's initial design and acquisitions.
3. **importance** (Sec. IV-C, Eq. 4): Lasso on every A21 subset measured on ``task``
   (A21, A0 and the design: the paper's A21, A0, B1-B10, C1-C10).
4. **verification groups** D1..D6 (Sec. V-A), evaluated with A92, A21, A0 on ``verify_tasks``;
   with ``transfer``, the same configurations trained on a source task are deployed on a new
   object without training (zero-shot, Sec. V-B).
5. **statistics** (Sec. IV-D): paired t-tests A92 vs A21, A21 vs D1, D1 vs D6 per task.
6. **cost gap** (Sec. VI-G) on ``task``, with a recommendation only when
   :func:`~tactopt.analysis.signal.assess_signal` finds that the data separate
   configurations (``signal`` in the result says why or why not).

The final result is stored with ``store.put_meta("pipeline", <id>, result)``.

The stages are objects of :mod:`tactopt.analysis.stages`, run by
:class:`tactopt.analysis.study.PipelineStudy` from a validated
:class:`~tactopt.analysis.study.PipelineConfig`; :func:`run_pipeline` is the keyword-argument
entry point over them. The stored result is a :class:`tactopt.analysis.result.PipelineResult`
(schema ``tactopt.pipeline/3``; the fields, their fidelity and the migration of
older results are documented there).
"""

from __future__ import annotations

import logging

from tactopt.analysis.evaluators import Evaluator
from tactopt.analysis.landscape import SyntheticLandscape
from tactopt.analysis.result import PipelineResult
from tactopt.analysis.stages import ProgressFn
from tactopt.analysis.study import (
    STAGE1_CONFIGS,
    VERIFY_BASELINES,
    PipelineConfig,
    StudyRun,
    make_pipeline_evaluator,
    run_study,
)

log = logging.getLogger(__name__)


def run_pipeline(
    store,
    task: str = "block",
    budget: str = "quick",
    evaluator: str | Evaluator = "synthetic",
    *,
    landscape: SyntheticLandscape | int | None = None,
    progress: ProgressFn | None = None,
    **fields,
) -> StudyRun:
    """Run every stage of the selection pipeline (see the module docstring).

    A keyword front end of :func:`~tactopt.analysis.study.run_study`: the study's settings
    are the fields of :class:`PipelineConfig` (``seeds``, ``strategy``, ``max_evals``,
    ``verify_tasks``, ``transfer``, ``method``, ``stage1_configs``, ``runs_budget``,
    ``cross_robot``, ``retrains`` ...), documented there once and checked there (an invalid
    one is a :class:`~tactopt.analysis.study.PipelineConfigError` naming the field, an
    unknown one a ``TypeError``); lists are accepted where the field is a tuple.

    Parameters
    ----------
    store : Store
        Holds every evaluation, the pipeline state and the result.
    task, budget : str
        The main task and each evaluation's training budget preset.
    evaluator : {"synthetic", "rl", "amortized"} or Evaluator
        Backend by name, or an object (custom backends, e.g. in tests).
    landscape : SyntheticLandscape or int, optional
        The synthetic landscape (or its seed); synthetic evaluator only.
    progress : callable, optional
        ``progress(event, info)`` with events ``stage`` and ``evaluated``.
    **fields
        Any other :class:`PipelineConfig` field.

    Returns
    -------
    StudyRun
    """
    ev, name = (
        (None, evaluator) if isinstance(evaluator, str) else (evaluator, getattr(evaluator, "name", "custom"))
    )
    fields = {k: tuple(v) if isinstance(v, list) else v for k, v in fields.items()}
    cfg = PipelineConfig(
        task=task,
        budget=budget,
        evaluator=name,
        landscape=None if isinstance(landscape, SyntheticLandscape) else landscape,
        **fields,
    )
    if ev is None:
        ev = make_pipeline_evaluator(cfg, store, landscape)
    return run_study(store, cfg, ev, progress)


__all__ = [
    "STAGE1_CONFIGS",
    "VERIFY_BASELINES",
    "PipelineConfig",
    "PipelineResult",
    "StudyRun",
    "run_pipeline",
]
