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
from collections.abc import Sequence

from tactopt.analysis.costgap import CostModel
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
from tactopt.method import Method

log = logging.getLogger(__name__)


def _tuple(values: Sequence[str] | None) -> tuple[str, ...] | None:
    """A sequence as a tuple; None (the hand's default, :class:`PipelineConfig`) as it is."""
    return None if values is None else tuple(values)


def run_pipeline(
    store,
    task: str = "block",
    budget: str = "quick",
    evaluator: str | Evaluator = "synthetic",
    seeds: Sequence[int] = (0, 1, 2),
    strategy: str | None = None,
    max_evals: int | None = None,
    batch_size: int = 1,
    verify_tasks: Sequence[str] | None = None,
    landscape: SyntheticLandscape | int | None = None,
    cost_model: CostModel | None = None,
    alpha: float = 0.001,
    n_bootstrap: int = 200,
    random_state: int = 0,
    strategy_params: dict | None = None,
    transfer: Sequence[Sequence[str]] = (),
    evaluator_params: dict | None = None,
    pipeline_key: str | None = None,
    progress: ProgressFn | None = None,
    method: str | Method = Method.default,
    stage1_configs: Sequence[str] | None = None,
    verify_baselines: Sequence[str] | None = None,
    runs_budget: int | None = None,
    cross_robot: Sequence[str] = (),
    retrains: int = 0,
) -> StudyRun:
    """Run every stage of the selection pipeline (see the module docstring).

    Parameters
    ----------
    store : Store
        Holds every evaluation, the pipeline state and the result.
    task : str
        Task of stages 1-2, the importance analysis and the cost gap.
    budget : str
        Training budget preset of each evaluation.
    evaluator : {"synthetic", "rl"} or Evaluator
        Backend (an object for custom backends, e.g. in tests).
    seeds : sequence of int
        Training seeds of every configuration.
    strategy : str, optional
        Stage-2 strategy name (:data:`tactopt.analysis.strategies.STRATEGIES`; default
        ``plackett_burman``, ``budget`` with a ``runs_budget``).
    max_evals : int, optional
        Stage-2 evaluations at most (initial design included; default 24).
    batch_size : int
        Configurations asked per stage-2 round (``q``).
    verify_tasks : sequence of str, optional
        Tasks of the D-group verification and the t-tests (default block, egg, pen).
    transfer : sequence of (source_task, target_task)
        Zero-shot transfer (Sec. V-B): the verification configurations trained on
        ``source_task`` are deployed on ``target_task`` without training, e.g.
        ``[("block", "pentagonal-prism"), ("egg", "capsule")]``. Results join
        ``verification`` and ``stats`` under the target task.
    landscape : SyntheticLandscape or int, optional
        The synthetic landscape (or its seed); synthetic evaluator only.
    cost_model : CostModel, optional
    alpha, n_bootstrap : float, int
        Lasso's ``lambda`` and the bootstrap replicates.
    random_state : int
    strategy_params : dict, optional
        Extra keyword arguments of the strategy.
    evaluator_params : dict, optional
        Keyword arguments of the evaluator built from its name (``rl``: ``executor``,
        ``jobs``, ``progress``); they do not enter the pipeline id.
    pipeline_key : str, optional
        Override the derived id.
    progress : callable, optional
        ``progress(event, info)`` with events ``stage`` and ``evaluated``.
    method : {"default", "paper"}
        ``paper``: exactly Sec. IV (:mod:`tactopt.analysis.paper`): ``B1..B10`` then GP
        uncertainty sampling until std < 0.05 or ``C10`` (``strategy``, ``max_evals`` and
        ``runs_budget`` given are refused), Lasso ``lambda = 0.001`` with the
        sign partition, and the paper's cost gap beside the per-budget one.
    stage1_configs : sequence of str, optional
        Stage 1's configurations (default the paper's A92..A0). An evaluator that cannot
        answer some of them at the chosen fidelity (the amortized one answers only subsets
        of its base, e.g. A21 and A0) runs stage 1 over the ones it can: ``make demo``.
    verify_baselines : sequence of str, optional
        The baselines evaluated beside D1..D6 (default A92, A21, A0); the first is the
        100 % of ``normalized``. t-tests whose pair is not evaluated are left out.
    runs_budget : int, optional
        Stage 2's budget in training runs instead of ``max_evals`` configurations (issue 14):
        the strategy decides configurations and seeds per configuration
        (:func:`~tactopt.analysis.strategies.runs_plan`; ``budget``: 1 seed each), each
        suggestion is trained with its ``seeds_for(mask)`` and stage 2 ends when the runs are
        spent (or the strategy's stopping rule). Stage 1's A21 and A0 are told as measured,
        so stage 2 spends ``runs_budget`` new runs. Not with ``method="paper"`` or a
        ``max_evals`` other than 24; enters the pipeline id only when given.
    cross_robot : sequence of str
        Hands of the cross-robot stage (Sec. V-C, Fig. 7), e.g. ``("allegro", "leap")``: on
        each hand's cube task, its all-sensor base (A17), A0, D1 and D6 mapped from this
        study's ranking are trained with ``budget`` and ``seeds`` through ``evaluator``, and
        t-tested (result ``cross_robot``). Refused with the synthetic evaluator (its
        landscapes are the Shadow Hand's).
    retrains : int
        Amortized evaluator only: after stage 2, this many configurations chosen by the
        multi-fidelity strategy are retrained by the evaluator's fallback (result
        ``retrain``, :mod:`tactopt.analysis.stages.retrain`); 0 (default) for none.

    Returns
    -------
    PipelineResult
    """
    if not isinstance(evaluator, str):
        ev, name = evaluator, getattr(evaluator, "name", "custom")
    else:
        ev, name = None, evaluator
    cfg = PipelineConfig(
        task=task,
        budget=budget,
        evaluator=name,
        seeds=tuple(seeds),
        strategy=strategy,
        max_evals=max_evals,
        batch_size=batch_size,
        verify_tasks=_tuple(verify_tasks),
        transfer=tuple(tuple(p) for p in transfer),
        landscape=None if isinstance(landscape, SyntheticLandscape) else landscape,
        cost_model=cost_model,
        alpha=alpha,
        n_bootstrap=n_bootstrap,
        random_state=random_state,
        strategy_params=strategy_params or {},
        evaluator_params=evaluator_params or {},
        method=method,
        stage1_configs=_tuple(stage1_configs),
        verify_baselines=_tuple(verify_baselines),
        pipeline_key=pipeline_key,
        runs_budget=runs_budget,
        cross_robot=tuple(cross_robot),
        retrains=retrains,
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
