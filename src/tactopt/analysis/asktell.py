"""The ask/tell loop through files: ``tactopt suggest`` and ``tactopt importance``.

A user who trains elsewhere keeps a ``runs.csv`` (read by :mod:`tactopt.analysis.csvio`,
which sits below the strategies and the importance analysis that also read it);
:func:`suggest_from_csv` proposes the next configurations from it, :func:`importance_from_csv`
ranks the channels it measured. The whole pipeline is :mod:`tactopt.analysis.pipeline`.
"""

from __future__ import annotations

import logging
import math
from pathlib import Path

import numpy as np

from tactopt.analysis import paper as paper_method
from tactopt.analysis.crossrobot import four_finger_importance
from tactopt.analysis.csvio import read_runs_csv
from tactopt.analysis.importance import (
    MULTI_TASK_MODES,
    LassoImportance,
    MultiTaskImportance,
    group_rows,
    verification_groups,
)
from tactopt.analysis.signal import anchor_pairs, assess_signal
from tactopt.analysis.strategies import (
    DEFAULT_STRATEGY,
    UncertaintyStrategy,
    make_strategy,
    suggest_for_runs_budget,
)
from tactopt.analysis.surrogate import masks_to_ints
from tactopt.configs import canonical_subset_name, mask_to_config, mask_to_string
from tactopt.errors import FieldError, InputError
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


def _shadow_only(field: str, hand, value=None) -> None:
    """Refuse a setting that works on the Shadow Hand's A21 only (the paper's loop, the
    four-finger map), given with another hand: a :class:`FieldError` naming ``field``."""
    h = get_hand(hand)
    if h.name != "shadow":
        raise FieldError(field, f"works on the Shadow Hand's A21; not with hand {h.name!r}", value=value)


def _with_four_finger(res: dict, four_finger: bool) -> dict:
    """``res`` with its ranking mapped to a four-fingered hand (Sec. V-C) when asked."""
    if four_finger:
        res["four_finger"] = four_finger_importance([c["coef"] for c in res["channels"]])
    return res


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
        Hand: A21 subsets); e.g. ``"allegro"``: ``A17`` subsets, 17-character masks. Not
        with ``method="paper"``, which is the Shadow Hand's A21.

    Returns
    -------
    dict
        ``{"suggestions": [{"config", "mask", "label"}], "stop": bool, "strategy": str,
        "n_observations": int, "n_configs": int, "ignored_rows": [...],
        "max_std": float | None}`` (``max_std``: the GP's largest latent std, uncertainty only).
    """
    method = parse_method(method)
    if method is Method.paper:  # its loop is fixed: a setting that would change it is refused
        _shadow_only("method", hand, value="'paper'")
        for name, value in (("strategy", strategy), ("max_evals", max_evals), ("runs_budget", runs_budget)):
            if value is not None:
                raise FieldError(
                    name, f"does not apply to method 'paper' ({paper_method.STAGE2})", value=repr(value)
                )
    if runs_budget is not None:
        if max_evals is not None:
            raise FieldError(
                "max_evals", "conflicts with runs_budget: both set a budget; give one", value=max_evals
            )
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
    four_finger: bool = False,
) -> dict:
    """Lasso importance (Eq. 4) and the D-groups from ``runs.csv``.

    ``method="paper"``: ``lambda = 0.001`` and the sign partition of Sec. IV-C (``alpha``
    is then ignored); the default partition is by bootstrap interval over seeds (ours), or,
    when a configuration has one row, by the least-squares posterior. ``hand``: whose
    configurations the rows are (default the Shadow Hand's A21 subsets; e.g. ``"allegro"``).
    ``four_finger``: also the ranking mapped to a four-fingered hand (Allegro/LEAP rule,
    Sec. V-C), as ``"four_finger"``; the Shadow Hand's rows only.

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
    if four_finger:
        _shadow_only("four_finger", hand)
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
    res = {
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
    return _clean(_with_four_finger(res, four_finger))


def multitask_importance_from_csv(
    path,
    mode: str = "shared",
    alpha: float = 0.001,
    n_bootstrap: int = 200,
    random_state: int = 0,
    classify: str | None = None,
    hand: str | Hand | None = None,
    method: str | Method = Method.default,
    four_finger: bool = False,
) -> dict:
    """Multi-task importance (:class:`MultiTaskImportance`) from ``runs.csv`` with a ``task`` column.

    ``hand``: whose configurations the rows are (default the Shadow Hand's A21 subsets).
    ``method="paper"``: Sec. IV-C's ``lambda`` and sign partition (``alpha`` and ``classify``
    are then ignored), as :func:`~tactopt.analysis.asktell.importance_from_csv` does.
    ``classify``: the three-way rule; by default as the single-task analysis chooses
    (:func:`~tactopt.analysis.asktell.importance_from_csv`): ``"posterior"`` when a
    (task, configuration) has one seed, where the bootstrap can only resample
    configurations, else ``"interval"`` (the seed bootstrap). ``four_finger``: as
    :func:`importance_from_csv`'s.

    Returns
    -------
    dict
        ``{"mode", "tasks", "offsets": {task: b0}, "channels": [{"name", "coef",
        "normalized", "class", "ci", "rank"[, "per_task"]}], "ranking": [names],
        "groups": {"D1": [names], ...}, "group_configs": {"D1": name} (shared mode; the
        thresholds of D2/D3 are in coefficient units, which the pooled normalized score of
        per-task mode is not),
        "n_configs", "n_observations", "ignored_rows", "classify"}`` (``classify``: the rule
        the classes came from, after any fallback, as ``partition_rule_``)

    Raises
    ------
    InputError
        On a malformed file (:class:`~tactopt.analysis.csvio.RunsCSVError`), no A21 rows,
        a row without a task, or an unknown ``mode``.
    """
    if mode not in MULTI_TASK_MODES:
        raise InputError(f"unknown multi-task mode {mode!r}; choose one of {list(MULTI_TASK_MODES)}")
    if four_finger:
        _shadow_only("four_finger", hand)
    if parse_method(method) is Method.paper:
        alpha, classify = paper_method.ALPHA, paper_method.CLASSIFY
    h = get_hand(hand)
    names = h.channel_names
    table = read_runs_csv(path, hand=h)
    if len(table) == 0:
        raise InputError(f"{path}: no runs of {h.base_config} subsets to analyse")
    missing = [r for r, t in zip(table.rows, table.tasks) if t is None]
    if missing:
        raise InputError(
            f"{path}: row {missing[0]} has no task; a multi-task analysis needs a 'task' on every row"
        )
    if classify is None:
        # the rule choice of importance_from_csv and ImportanceStage, per (task, configuration)
        task_id = np.unique(np.asarray(table.tasks, dtype=str), return_inverse=True)[1].ravel()
        _, n_seeds = np.unique(np.c_[task_id, group_rows(table.masks)], axis=0, return_counts=True)
        classify = "posterior" if (n_seeds < 2).any() else "interval"
    try:
        imp = MultiTaskImportance(
            mode=mode,
            alpha=alpha,
            n_bootstrap=n_bootstrap,
            random_state=random_state,
            classify=classify,
            n_channels=h.n_channels,
        ).fit(table.masks.astype(float), table.success, table.tasks)
    except ValueError as e:
        raise InputError(f"{path}: {e}") from None
    rank_of = {int(j): k + 1 for k, j in enumerate(imp.ranking_)}
    channels = imp.channels(names)
    for j, c in enumerate(channels):
        c["rank"] = rank_of[j]
    out = {
        "mode": mode,
        "tasks": imp.tasks_,
        "offsets": imp.offsets_,
        "channels": channels,
        "ranking": [names[j] for j in imp.ranking_],
        "n_configs": imp.n_configs_,
        "n_observations": imp.n_observations_,
        "ignored_rows": list(table.ignored),
        "classify": imp.partition_rule_,
    }
    if mode == "shared":
        groups = verification_groups(imp.coef_)
        out["groups"] = {k: [names[j] for j in np.flatnonzero(m)] for k, m in groups.items()}
        out["group_configs"] = {k: mask_to_config(m, h).name for k, m in groups.items()}
    return _with_four_finger(out, four_finger)


__all__ = ["importance_from_csv", "multitask_importance_from_csv", "suggest_from_csv"]
