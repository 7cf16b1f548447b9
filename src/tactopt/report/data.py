"""What the report reads: the pipeline's result and the runs of a store, in one object.

:func:`load_report_data` finds the pipeline result (meta namespace ``"pipeline"``), adapts
its JSON to plain tables (:class:`ReportData`) and reads the runs and per-epoch metrics
the figures need. The adapter accepts the schema of ``tactopt.analysis.pipeline`` and a
few spellings of each field (lists of rows or dicts keyed by name), so that the report
keeps working while that schema settles; a missing optional section gives an empty table
and the report says so.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pandas as pd

from tactopt.configs import A21_CHANNELS, BUILTIN_NAMES, ConfigError, config_to_mask, mask_to_string, resolve
from tactopt.errors import InputError

log = logging.getLogger(__name__)

PIPELINE_NAMESPACE = "pipeline"
#: What to run before a report can be built (named in the errors).
RUN_FIRST = (
    "run the selection pipeline first (`tactopt pipeline ...`, or tactopt.analysis.pipeline.run_pipeline)"
)
#: Stage-1 configurations in the paper's order (Sec. IV-A).
STAGE1_ORDER = ("A92", "A62", "A39", "A29", "A21", "A0")


class ReportError(InputError):
    """The store cannot be reported on (no pipeline result, no runs); the message says what to run."""


@dataclass(frozen=True)
class ReportData:
    """Everything the report shows, as plain tables.

    Tables (``pandas.DataFrame``):

    ``stage1``        config, n_channels, mean, normalized (%), per_seed (list), curve (dict|None)
    ``designs``       label, config, mask (21-char 0/1), n_channels, mean
    ``importance``    name, coef, ci_low, ci_high, class
    ``groups``        label (D1..), config, mask, n_channels
    ``verification``  task, config (label or name), mean, normalized (% as stored, may be NaN)
    ``stats``         task, comparison, t, p, stars, n (the paper's paired test over epoch x
                      seed pairs); p_seeds, n_seeds_a, n_seeds_b (Welch over training seeds)
    ``cross_robot``   robot, config, successes (list)
    ``runs``          :meth:`Store.dataframe` of the complete runs
    ``epochs``        :meth:`Store.epochs_dataframe` of the pipeline's task/budget/evaluator
    """

    pipeline_id: str
    task: str
    tasks: tuple[str, ...]
    budget: str
    evaluator: str
    synthetic: bool
    seeds: tuple[int, ...]
    strategy: str
    stage1: pd.DataFrame
    designs: pd.DataFrame
    importance: pd.DataFrame
    groups: pd.DataFrame
    verification: pd.DataFrame
    stats: pd.DataFrame
    cost_gap: Mapping[str, Any]
    cross_robot: pd.DataFrame
    runs: pd.DataFrame
    epochs: pd.DataFrame
    provenance: Mapping[str, Any]
    raw: Mapping[str, Any] = field(default_factory=dict)

    def label_to_config(self) -> dict[str, str]:
        """Design/group label (B1, C3, D1 ...) -> canonical configuration name."""
        out = {}
        for df in (self.designs, self.groups):
            if not df.empty:
                out.update(dict(zip(df["label"], df["config"])))
        return out


# ---------------------------------------------------------------------------------------
# Finding the pipeline result
# ---------------------------------------------------------------------------------------


def pipeline_ids(store) -> list[str]:
    """Keys of the pipeline results stored in meta namespace ``"pipeline"``."""
    return sorted(store.meta_keys(PIPELINE_NAMESPACE))


def _finished_at(result: Mapping) -> float:
    prov = result.get("provenance") or {}
    for k in ("finished_at", "created_at", "timestamp"):
        v = prov.get(k, result.get(k))
        if isinstance(v, (int, float)):
            return float(v)
    return float("-inf")


def _is_final(result: Any) -> bool:
    """A finished pipeline result (not a checkpoint of a pipeline still running)."""
    if not isinstance(result, Mapping):
        return False
    state = result.get("state") or result.get("status")
    return state in (None, "complete", "done", "finished")


def find_pipeline_result(store, pipeline_id: str | None = None) -> tuple[str, dict]:
    """The pipeline result to report on: ``pipeline_id``'s, or the most recent finished one.

    Raises
    ------
    ReportError
        If there is none (or ``pipeline_id`` is unknown); the message lists the ids found.
    """
    path = getattr(store, "path", "the store")
    if pipeline_id is not None:
        res = store.get_meta(PIPELINE_NAMESPACE, pipeline_id)
        if res is None:
            raise ReportError(
                f"no pipeline result {pipeline_id!r} in {path}; stored results: {pipeline_ids(store) or 'none'}"
            )
        return pipeline_id, res
    found = [(k, store.get_meta(PIPELINE_NAMESPACE, k)) for k in pipeline_ids(store)]
    final = [(k, v) for k, v in found if _is_final(v) and _looks_like_result(v)]
    if not final:
        what = "only unfinished pipeline state" if found else "no pipeline result"
        raise ReportError(f"{path} holds {what}: {RUN_FIRST}")
    final.sort(key=lambda kv: (_finished_at(kv[1]), kv[0]))
    if len(final) > 1:
        log.info("store holds %d pipeline results; reporting the latest, %s", len(final), final[-1][0])
    return final[-1]


def _looks_like_result(v: Mapping) -> bool:
    return any(k in v for k in ("stage1", "importance", "cost_gap", "designs", "design"))


# ---------------------------------------------------------------------------------------
# Schema adapter
# ---------------------------------------------------------------------------------------

_MISSING = object()


def _get(d: Mapping | None, *names, default=None):
    """The first of ``names`` present in ``d`` (and not None)."""
    if not isinstance(d, Mapping):
        return default
    for n in names:
        if n in d and d[n] is not None:
            return d[n]
    return default


def _rows(x, key: str) -> list[dict]:
    """A list of row dicts from a list of dicts or a dict keyed by ``key``'s value."""
    if x is None:
        return []
    if isinstance(x, pd.DataFrame):
        return x.to_dict("records")
    if isinstance(x, Mapping):
        out = []
        for k, v in x.items():
            row = dict(v) if isinstance(v, Mapping) else {"value": v}
            row.setdefault(key, k)
            out.append(row)
        return out
    return [dict(r) for r in x]


def _num(v, default=float("nan")) -> float:
    if isinstance(v, Mapping):
        v = _get(v, "mean", "mean_success", "final_success", "success", "value")
    try:
        f = float(v)
    except (TypeError, ValueError):
        return default
    return f


def _n_channels(config: str) -> int:
    try:
        return resolve(config).n_channels
    except (ConfigError, KeyError, ValueError):
        return -1


def _mask_of(row: Mapping, config: str) -> str | None:
    m = _get(row, "mask")
    if m is not None:
        return m if isinstance(m, str) else mask_to_string(m)
    try:
        return mask_to_string(config_to_mask(resolve(config)))
    except (ConfigError, KeyError, ValueError):
        return None


def _per_seed(row: Mapping) -> list[float]:
    ps = _get(row, "per_seed", "seeds_success", "successes", default=[])
    if isinstance(ps, Mapping):
        ps = list(ps.values())
    return [_num(v) for v in ps]


def _stage1(raw) -> pd.DataFrame:
    st1 = _get(raw, "stage1", "coarse")
    if isinstance(st1, Mapping) and isinstance(st1.get("configs"), list):
        st1 = st1["configs"]  # tactopt.pipeline/1: {"configs": [...], "s_max": ...}
    rows = []
    for r in _rows(st1, "config"):
        cfg = str(_get(r, "config", "name"))
        n = _get(r, "n_channels")
        rows.append(
            {
                "config": cfg,
                "n_channels": int(n) if n is not None else _n_channels(cfg),
                "mean": _num(_get(r, "mean", "mean_success", "success")),
                "normalized": _num(_get(r, "normalized", "P", "performance")),
                "per_seed": _per_seed(r),
                "curve": _get(r, "curve"),
            }
        )
    df = pd.DataFrame(rows, columns=["config", "n_channels", "mean", "normalized", "per_seed", "curve"])
    if not df.empty and df["normalized"].notna().any() and df["normalized"].abs().max() <= 1.5:
        df["normalized"] = df["normalized"] * 100.0  # stored as a fraction
    order = {c: i for i, c in enumerate(STAGE1_ORDER)}
    return df.sort_values(
        "config", key=lambda s: s.map(lambda c: order.get(c, 99)), kind="stable"
    ).reset_index(drop=True)


def _designs(raw) -> pd.DataFrame:
    rows = []
    for r in _rows(_get(raw, "designs", "design", "evaluated"), "label"):
        cfg = str(_get(r, "config", "name", default=""))
        label = str(_get(r, "label", default=cfg))
        mask = _mask_of(r, cfg)
        if not cfg and mask:
            from tactopt.configs import mask_to_config

            cfg = mask_to_config(mask).name
        rows.append(
            {
                "label": label,
                "config": cfg,
                "mask": mask,
                "n_channels": mask.count("1") if mask else _n_channels(cfg),
                "mean": _num(_get(r, "mean", "mean_success", "success")),
            }
        )
    return pd.DataFrame(rows, columns=["label", "config", "mask", "n_channels", "mean"])


def _importance(raw) -> tuple[pd.DataFrame, pd.DataFrame]:
    imp = _get(raw, "importance", default={})
    chans = _rows(_get(imp, "channels", default=imp if isinstance(imp, list) else None), "name")
    rows = []
    for r in chans:
        ci = _get(r, "ci", "interval")
        lo, hi = ci if isinstance(ci, (list, tuple)) and len(ci) == 2 else (None, None)
        lo = _get(r, "ci_low", default=lo)
        hi = _get(r, "ci_high", default=hi)
        rows.append(
            {
                "name": str(_get(r, "name", "channel")),
                "coef": _num(_get(r, "coef", "coefficient")),
                "ci_low": _num(lo),
                "ci_high": _num(hi),
                "class": _get(r, "class", "partition"),
            }
        )
    imp_df = pd.DataFrame(rows, columns=["name", "coef", "ci_low", "ci_high", "class"])
    groups = []
    graw = _get(imp, "groups", default=None) if isinstance(imp, Mapping) else None
    if graw is None:
        graw = _get(raw, "groups")
    for r in _rows(graw, "label"):
        cfg = str(_get(r, "config", "name", default=""))
        mask = _mask_of(r, cfg) if cfg or "mask" in r else None
        if not cfg and mask:
            from tactopt.configs import mask_to_config

            cfg = mask_to_config(mask).name
        groups.append(
            {
                "label": str(r["label"]),
                "config": cfg,
                "mask": mask,
                "n_channels": mask.count("1") if mask else _n_channels(cfg),
            }
        )
    return imp_df, pd.DataFrame(groups, columns=["label", "config", "mask", "n_channels"])


def _verification(raw) -> pd.DataFrame:
    ver = _get(raw, "verification", default=None)
    rows = []
    if isinstance(ver, Mapping) and not _get(ver, "rows"):
        # {task: {label: {config, mean_success, normalized}}} (tactopt.pipeline/1: the key is the
        # label, A92/A21/A0/D1..D6, and "config" its canonical name) or {task: [{label, mean}]}
        for task, by in ver.items():
            for r in _rows(by, "label"):
                rows.append(
                    {
                        "task": str(task),
                        "config": str(_get(r, "label", "config", "name")),
                        "mean": _num(_get(r, "mean", "mean_success", "success", "value")),
                        "normalized": _num(_get(r, "normalized", "P")),
                    }
                )
    else:
        for r in _rows(_get(ver, "rows") if isinstance(ver, Mapping) else ver, "label"):
            rows.append(
                {
                    "task": str(r["task"]),
                    "config": str(_get(r, "label", "config", "name")),
                    "mean": _num(_get(r, "mean", "mean_success", "success")),
                    "normalized": _num(_get(r, "normalized", "P")),
                }
            )
    return pd.DataFrame(rows, columns=["task", "config", "mean", "normalized"])


def _stats(raw) -> pd.DataFrame:
    st = _get(raw, "stats", "significance", "ttests", default=[])
    if isinstance(st, Mapping):
        st = _get(st, "rows", "table", default=[])
    rows = []
    for r in _rows(st, "comparison"):
        comp = _get(r, "comparison")
        if comp is None and "a" in r and "b" in r:
            comp = f"{r['a']} vs {r['b']}"
        rows.append(
            {
                "task": str(r["task"]),
                "comparison": str(comp),
                "t": _num(r.get("t")),
                "p": _num(r.get("p")),
                "stars": r.get("stars"),
                "n": r.get("n"),
                # Welch's test over independent training seeds (analysis.stats.seed_level_ttest)
                "p_seeds": _num(r.get("p_seeds")),
                "n_seeds_a": r.get("n_seeds_a"),
                "n_seeds_b": r.get("n_seeds_b"),
            }
        )
    cols = ["task", "comparison", "t", "p", "stars", "n", "p_seeds", "n_seeds_a", "n_seeds_b"]
    return pd.DataFrame(rows, columns=cols)


def _cross_robot_rows(raw, runs: pd.DataFrame, labels: Mapping[str, str]) -> pd.DataFrame:
    rows = []
    for r in _rows(_get(raw, "cross_robot"), "robot"):
        succ = _get(r, "successes", "per_seed", default=None)
        if succ is None:
            succ = [_num(_get(r, "mean"))]
        rows.append(
            {
                "robot": str(r["robot"]),
                "config": str(_get(r, "config", "label")),
                "successes": [float(v) for v in np.atleast_1d(succ)],
            }
        )
    if not rows and not runs.empty and "hand" in runs.columns:
        # runs of another hand (params.hand), grouped by hand and configuration; a configuration
        # stands for every label it has (D1 and D2 can be the same subset), and for its own name
        names: dict[str, list[str]] = {}
        for label, cfg in labels.items():
            names.setdefault(cfg, []).append(label)
        other = runs[runs["hand"].notna() & (runs["hand"] != "shadow")]
        for (hand, cfg), d in other.groupby(["hand", "config"], sort=False):
            for label in dict.fromkeys([cfg, *names.get(cfg, [])]):
                rows.append(
                    {
                        "robot": str(hand),
                        "config": label,
                        "successes": d["final_success"].astype(float).tolist(),
                    }
                )
    return pd.DataFrame(rows, columns=["robot", "config", "successes"])


def adapt_pipeline_result(raw: Mapping) -> dict:
    """Normalize a pipeline result dict to the fields of :class:`ReportData` (without runs)."""
    prov = dict(_get(raw, "provenance", default={}))
    evaluator = str(_get(raw, "evaluator", default=_get(prov, "evaluator", default="rl")))
    synthetic = bool(
        _get(prov, "synthetic", default=_get(raw, "synthetic", default=evaluator == "synthetic"))
    )
    synthetic = synthetic or evaluator == "synthetic"
    seeds = _get(raw, "seeds", default=[])
    imp, groups = _importance(raw)
    ver = _verification(raw)
    task = str(_get(raw, "task", default=_get(prov, "task", default="block")))
    tasks = tuple(dict.fromkeys([task, *ver["task"].tolist()]))
    strategy = _get(raw, "strategy", default="")
    if isinstance(strategy, Mapping):
        strategy = _get(strategy, "name", default=str(strategy))
    budget = _get(raw, "budget", default=_get(prov, "budget", default=""))
    if isinstance(budget, Mapping):
        budget = _get(budget, "name", default=str(budget))
    return {
        "task": task,
        "tasks": tasks,
        "budget": str(budget),
        "evaluator": evaluator,
        "synthetic": synthetic,
        "seeds": tuple(int(s) for s in seeds),
        "strategy": str(strategy),
        "stage1": _stage1(raw),
        "designs": _designs(raw),
        "importance": imp,
        "groups": groups,
        "verification": ver,
        "stats": _stats(raw),
        "cost_gap": dict(_get(raw, "cost_gap", "costgap", "guide", default={})),
        "provenance": prov,
    }


def _runs_frame(store) -> pd.DataFrame:
    recs = store.runs(state="complete")
    rows = []
    for r in recs:
        res = r.result or {}
        rows.append(
            {
                "key": r.key,
                "task": r.spec.task,
                "config": r.spec.config,
                "seed": r.spec.seed,
                "budget": r.spec.budget,
                "evaluator": r.spec.evaluator,
                "hand": (r.spec.params or {}).get("hand"),
                "final_success": res.get("final_success", math.nan),
                "started_at": r.started_at,
                "finished_at": r.finished_at,
            }
        )
    return pd.DataFrame(
        rows,
        columns=[
            "key",
            "task",
            "config",
            "seed",
            "budget",
            "evaluator",
            "hand",
            "final_success",
            "started_at",
            "finished_at",
        ],
    )


def load_report_data(store, pipeline_id: str | None = None) -> ReportData:
    """Read the pipeline result and the runs the report needs from ``store``.

    Parameters
    ----------
    store : Store
        An open store (e.g. :func:`tactopt.store.open_store`).
    pipeline_id : str, optional
        Key of the result in meta namespace ``"pipeline"``; default the latest finished one.

    Returns
    -------
    ReportData

    Raises
    ------
    ReportError
        (a ``ValueError``) if the store has no complete runs or no pipeline result.
    """
    path = getattr(store, "path", "the store")
    runs = _runs_frame(store)
    if runs.empty:
        raise ReportError(f"{path} has no complete runs: {RUN_FIRST}")
    pid, raw = find_pipeline_result(store, pipeline_id)
    a = adapt_pipeline_result(raw)
    labels = {}
    for df in (a["designs"], a["groups"]):
        if not df.empty:
            labels.update(dict(zip(df["label"], df["config"])))
    evaluator = a["evaluator"]
    want = runs[(runs["task"] == a["task"]) & (runs["evaluator"] == evaluator)]
    if a["budget"]:
        want = want[want["budget"] == a["budget"]]
    stage1_cfgs = set(a["stage1"]["config"]) or set(BUILTIN_NAMES)
    want = want[want["config"].isin(stage1_cfgs)]
    epochs = _epochs_frame(store, want)
    return ReportData(
        pipeline_id=pid,
        runs=runs,
        epochs=epochs,
        cross_robot=_cross_robot_rows(raw, runs, labels),
        raw=raw,
        **a,
    )


def _epochs_frame(store, runs: pd.DataFrame) -> pd.DataFrame:
    rows = []
    for r in runs.itertuples(index=False):
        for e in store.epochs(r.key):
            rows.append({"key": r.key, "task": r.task, "config": r.config, "seed": r.seed, **e})
    return pd.DataFrame(rows) if rows else pd.DataFrame(columns=["key", "task", "config", "seed", "epoch"])


__all__ = [
    "ReportData",
    "ReportError",
    "load_report_data",
    "pipeline_ids",
    "find_pipeline_result",
    "adapt_pipeline_result",
    "PIPELINE_NAMESPACE",
    "A21_CHANNELS",
]
