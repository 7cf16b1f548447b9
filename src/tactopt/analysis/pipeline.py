"""The two-stage selection pipeline, end to end, resumable; and the ask/tell file helpers.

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
(schema ``tactopt.pipeline/2``; the fields, their fidelity and the migration of
``tactopt.pipeline/1`` results are documented there).
"""

from __future__ import annotations

import logging
import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from tactopt.analysis import paper as paper_method
from tactopt.analysis.costgap import CostModel
from tactopt.analysis.csvio import read_runs_csv
from tactopt.analysis.evaluators import Evaluator
from tactopt.analysis.importance import LassoImportance, verification_groups
from tactopt.analysis.landscape import SyntheticLandscape
from tactopt.analysis.result import PipelineResult
from tactopt.analysis.signal import anchor_pairs, assess_signal
from tactopt.analysis.stages import ProgressFn
from tactopt.analysis.strategies import (
    DEFAULT_STRATEGY,
    UncertaintyStrategy,
    make_strategy,
    suggest_for_runs_budget,
)
from tactopt.analysis.study import (
    STAGE1_CONFIGS,
    VERIFY_BASELINES,
    PipelineConfig,
    StudyRun,
    make_pipeline_evaluator,
    run_study,
)
from tactopt.analysis.surrogate import masks_to_ints
from tactopt.configs import canonical_subset_name, mask_to_config, mask_to_string
from tactopt.errors import InputError
from tactopt.hands import Hand, get_hand
from tactopt.method import Method, parse_method

log = logging.getLogger(__name__)


def _clean(o):
    """JSON-safe copy: numpy scalars to Python, non-finite floats to None."""
    if isinstance(o, dict):
        return {str(k): _clean(v) for k, v in o.items()}
    if isinstance(o, (list, tuple)):
        return [_clean(v) for v in o]
    if isinstance(o, np.ndarray):
        return _clean(o.tolist())
    if isinstance(o, (np.integer,)):
        return int(o)
    if isinstance(o, (float, np.floating)):
        return float(o) if math.isfinite(float(o)) else None
    return o


def _tuple(values: Sequence[str] | None) -> tuple[str, ...] | None:
    """A sequence as a tuple; None (the hand's default, :class:`PipelineConfig`) as it is."""
    return None if values is None else tuple(values)


def run_pipeline(
    store,
    task: str = "block",
    budget: str = "quick",
    evaluator: str | Evaluator = "synthetic",
    seeds: Sequence[int] = (0, 1, 2),
    strategy: str = DEFAULT_STRATEGY,
    max_evals: int = 24,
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
    strategy : str
        Stage-2 strategy name (:data:`tactopt.analysis.strategies.STRATEGIES`).
    max_evals : int
        Stage-2 evaluations at most (initial design included).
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
        uncertainty sampling until std < 0.05 or ``C10`` (``strategy`` and ``max_evals``
        must be left at their defaults and are ignored), Lasso ``lambda = 0.001`` with the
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
        ``multifidelity``, :mod:`tactopt.analysis.stages.retrain`); 0 (default) for none.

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


# ---------------------------------------------------------------------------------------
# ask/tell through files (``tactopt suggest`` / ``tactopt importance``)
# ---------------------------------------------------------------------------------------


def _observations(table) -> tuple[np.ndarray, np.ndarray]:
    """Per-configuration masks (k x 21; k x n on an n-channel hand) and mean success, in order of first appearance.

    Rows of one configuration (its seeds) become one observation: the strategies and the
    GP work on configurations, so their cost grows with distinct configurations, not rows.
    """
    if len(table) == 0:
        return np.zeros((0, table.masks.shape[1]), bool), np.zeros(0)
    codes = masks_to_ints(table.masks)
    _, first, inv = np.unique(codes, return_index=True, return_inverse=True)
    inv = inv.ravel()
    means = np.bincount(inv, weights=table.success) / np.bincount(inv)
    order = np.argsort(first, kind="stable")
    return table.masks[first[order]], means[order]


def suggest_from_csv(
    path: str | Path,
    n: int = 1,
    strategy: str | None = None,
    max_evals: int | None = None,
    task: str | None = None,
    random_state: int = 0,
    method: str | Method = Method.default,
    runs_budget: int | None = None,
    hand: str | Hand | None = None,
) -> dict:
    """Next configuration(s) to train, given the runs so far in ``runs.csv``.

    Parameters
    ----------
    path : path
        ``runs.csv`` (see :mod:`tactopt.analysis.csvio`); missing or empty: nothing measured.
    n : int
        Configurations to suggest (a batch; ignored while nothing is measured, where the
        whole initial design is returned).
    strategy : str, optional
        Default :data:`~tactopt.analysis.strategies.DEFAULT_STRATEGY`, or ``budget`` with
        ``runs_budget``.
    max_evals : int, optional
        The strategy's evaluation cap (its default when omitted).
    task : str, optional
        Use only rows of this task.
    random_state : int
    method : {"default", "paper"}
        ``paper``: the paper's loop (:class:`~tactopt.analysis.paper.PaperStrategy`:
        ``B1..B10``, then GP picks until std < 0.05 or ``C10``); ``strategy`` and
        ``max_evals`` do not apply.
    runs_budget : int, optional
        A budget in training runs (rows of the CSV) instead of ``max_evals``: the answer of
        :func:`~tactopt.analysis.strategies.suggest_for_runs_budget` (each suggestion lists
        its ``seeds``). Not with ``max_evals`` or ``method="paper"``.
    hand : str or Hand, optional
        Whose configurations the CSV holds and the suggestions are (default the Shadow
        Hand: A21 subsets); e.g. ``"allegro"``: ``A17`` subsets, 17-character masks.

    Returns
    -------
    dict
        ``{"suggestions": [{"config", "mask", "label"}], "stop": bool, "strategy": str,
        "n_observations": int, "n_configs": int, "ignored_rows": [...],
        "max_std": float | None}`` (``max_std``: the GP's largest latent std, uncertainty only).
    """
    method = parse_method(method)
    if runs_budget is not None:
        if max_evals is not None:
            raise InputError("runs_budget and max_evals both set a budget; give one")
        if method is Method.paper:
            raise InputError("runs_budget does not apply to method 'paper' (B1..B10, then GP picks to C10)")
        return suggest_for_runs_budget(
            path,
            runs_budget,
            n=n,
            strategy=strategy or "budget",
            task=task,
            random_state=random_state,
            hand=hand,
        )
    strategy = strategy or DEFAULT_STRATEGY
    table = read_runs_csv(path, task=task, hand=hand)
    kw = {"random_state": random_state, "hand": hand}
    if max_evals is not None:
        kw["max_evals"] = max_evals
    if method is Method.paper:
        strategy = "paper"
        strat = paper_method.PaperStrategy(random_state=random_state, hand=hand)
    else:
        strat = make_strategy(strategy, **kw)
    masks, vals = _observations(table)
    strat.tell_many(masks, vals)
    stop = strat.should_stop()
    if not len(masks):
        n = len(strat.initial_design()[1]) or n
    out = [] if stop else strat.ask(n)
    max_std = None
    if isinstance(strat, UncertaintyStrategy) and strat.max_std_history:
        max_std = strat.max_std_history[-1][1]
    return _clean(
        {
            "suggestions": [
                {
                    "config": mask_to_config(m, hand).name,
                    "mask": mask_to_string(m, hand),
                    "label": strat.label(m),
                }
                for m in out
            ],
            "stop": bool(stop),
            "stop_reason": getattr(strat, "stop_reason", None) if stop else None,
            "method": method.value,
            "strategy": strategy,
            "n_observations": len(table),
            "n_configs": len(masks),
            "ignored_rows": list(table.ignored),
            "max_std": max_std,
        }
    )


def importance_from_csv(
    path: str | Path,
    alpha: float = 0.001,
    n_bootstrap: int = 200,
    task: str | None = None,
    random_state: int = 0,
    method: str | Method = Method.default,
    hand: str | Hand | None = None,
) -> dict:
    """Lasso importance (Eq. 4) and the D-groups from ``runs.csv``.

    ``method="paper"``: ``lambda = 0.001`` and the sign partition of Sec. IV-C (``alpha``
    is then ignored); the default partition is by bootstrap interval over seeds (ours), or,
    when a configuration has one row, by the least-squares posterior. ``hand``: whose
    configurations the rows are (default the Shadow Hand's A21 subsets; e.g. ``"allegro"``).

    Returns
    -------
    dict
        ``{"channels": [{"name", "coef", "normalized", "class", "ci": [lo, hi], "rank"}],
        "groups": {"D1": [channel names], ..., "D6": [...]}, "group_configs": {"D1": name},
        "ranking": [names], "intercept": float, "n_configs": int, "n_observations": int,
        "ignored_rows": [...], "signal": SignalVerdict.to_dict()}`` (``signal``: whether
        the rows separate configurations at all; rows of one configuration are its seeds)

    Raises
    ------
    RunsCSVError
        On a malformed row.
    ValueError
        When the file holds no A21-subset rows, or several tasks and ``task`` is not given.
    """
    h = get_hand(hand)
    names = h.channel_names
    table = read_runs_csv(path, task=task, hand=h)
    if len(table) == 0:
        raise InputError(f"{path}: no runs of {h.base_config} subsets to analyse")
    tasks = sorted({t for t in table.tasks if t is not None})
    if task is None and len(tasks) > 1:
        raise InputError(f"{path}: rows of several tasks {tasks}; choose one with task=")
    method = parse_method(method)
    paper = method is Method.paper
    # rows grouped by integer code and named once per configuration: building a Config per
    # row (mask_to_config) takes minutes at 100k rows
    per_code: dict[int, list[float]] = {}
    for z, v in zip(masks_to_ints(table.masks).tolist(), table.success.tolist()):
        per_code.setdefault(z, []).append(v)
    # as the pipeline's importance stage: with a configuration of one seed the bootstrap can
    # only resample configurations, which classifies badly; classes then come from the
    # least-squares posterior (analysis.importance). --method paper keeps the sign rule.
    one_seed = any(len(v) < 2 for v in per_code.values())
    rule = paper_method.CLASSIFY if paper else ("posterior" if one_seed else "interval")
    imp = LassoImportance(
        alpha=paper_method.ALPHA if paper else alpha,
        n_bootstrap=n_bootstrap,
        random_state=random_state,
        classify=rule,
        n_channels=h.n_channels,
    ).fit(table.masks.astype(float), table.success)
    groups = verification_groups(imp.coef_)
    rank_of = {int(j): k + 1 for k, j in enumerate(imp.ranking_)}
    channels = imp.channels(names)
    for j, c in enumerate(channels):
        c["rank"] = rank_of[j]
    per_config = {
        canonical_subset_name(h.base_config, [n for j, n in enumerate(names) if z >> j & 1], h): v
        for z, v in per_code.items()
    }
    signal = assess_signal(
        per_config,
        importance_ci=imp.ci_,
        channel_names=names,
        anchors=anchor_pairs(h.base_config),
        ci_level=imp.ci,
        importance_resample=imp.resample_,
    )
    return _clean(
        {
            "method": method.value,
            "channels": channels,
            "signal": signal.to_dict(),
            "groups": {k: [names[j] for j in np.flatnonzero(m)] for k, m in groups.items()},
            "group_configs": {k: mask_to_config(m, h).name for k, m in groups.items()},
            "ranking": [names[j] for j in imp.ranking_],
            "intercept": imp.intercept_,
            "n_configs": imp.n_configs_,
            "n_observations": imp.n_observations_,
            "classify": imp.partition_rule_,
            "ci_level": imp.ci,
            "resample": getattr(imp, "resample_", None),
            "ignored_rows": list(table.ignored),
        }
    )


__all__ = [
    "STAGE1_CONFIGS",
    "VERIFY_BASELINES",
    "PipelineConfig",
    "PipelineResult",
    "StudyRun",
    "importance_from_csv",
    "run_pipeline",
    "suggest_from_csv",
]
