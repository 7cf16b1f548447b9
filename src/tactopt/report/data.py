"""What the report reads: the pipeline's :class:`PipelineResult` and the runs of a store.

:func:`load_report_data` reads the stored result (meta namespace ``"pipeline"``) as exactly
:class:`~tactopt.analysis.result.PipelineResult` (older schemas are migrated by that type,
nothing here guesses spellings or units), turns its sections into the tables the figure
builders take (:class:`ReportData`) and reads the runs and per-epoch metrics the figures
need. The functions below that derive numbers for the page (the guide's rows, the
recommendation, wall times, the fidelity of each figure) are here, not in the HTML code.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field
from datetime import timedelta
from typing import Any

import numpy as np
import pandas as pd

from tactopt.analysis.result import Fidelity, PipelineResult, ResultSchemaError, combine_fidelity
from tactopt.analysis.robustness import NAMESPACE as ROBUSTNESS
from tactopt.analysis.signal import SignalVerdict, assess_signal
from tactopt.analysis.stages import cross_robot_runs, hand_runs
from tactopt.configs import A21_CHANNELS
from tactopt.errors import InputError
from tactopt.hands import Hand, get_hand
from tactopt.training.policy import policy_path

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
    """The pipeline result and the tables the figures are built from.

    Tables (``pandas.DataFrame``), each derived from :attr:`result` only:

    ``stage1``        config, n_channels, mean, normalized (P in %), per_seed, curve, fidelity
    ``designs``       label, config, mask (21-char 0/1), n_channels, mean, fidelity
    ``importance``    name, coef, ci_low, ci_high, class
    ``groups``        label (D1..), config, mask, n_channels
    ``verification``  task, config (label), mean, normalized (% of the first baseline), fidelity
    ``stats``         task, comparison, t, p, stars, n (the paper's paired test over epoch x
                      seed pairs); p_seeds, n_seeds_a, n_seeds_b (Welch over training seeds)
    ``cross_robot``   robot, config, successes (list), fidelity
    ``runs``          the complete runs of the store (``started_at``/``finished_at`` datetimes)
    ``epochs``        per-epoch metrics of the stage-1 runs of the result's task/budget/evaluator
    ``source_epochs`` per-epoch metrics of the conditioned runs an amortized result was
                      evaluated from (empty otherwise); ``config`` is :data:`SOURCE_LABEL`
    """

    pipeline_id: str
    result: PipelineResult
    stage1: pd.DataFrame
    designs: pd.DataFrame
    importance: pd.DataFrame
    groups: pd.DataFrame
    verification: pd.DataFrame
    stats: pd.DataFrame
    cross_robot: pd.DataFrame
    runs: pd.DataFrame
    epochs: pd.DataFrame
    source_epochs: pd.DataFrame = field(
        default_factory=lambda: pd.DataFrame(columns=["config", "seed", "epoch"])
    )

    task = property(lambda self: self.result.task)
    budget = property(lambda self: self.result.budget)
    evaluator = property(lambda self: self.result.evaluator)
    seeds = property(lambda self: tuple(self.result.seeds))
    strategy = property(lambda self: self.result.strategy)
    synthetic = property(lambda self: self.result.synthetic)
    cost_gap = property(lambda self: self.result.cost_gap)
    provenance = property(lambda self: self.result.provenance)

    @property
    def tasks(self) -> tuple[str, ...]:
        """The main task, then every verification or transfer task."""
        return tuple(dict.fromkeys([self.task, *self.verification["task"].tolist()]))

    def label_to_config(self) -> dict[str, str]:
        """Design/group label (B1, C3, D1 ...) -> canonical configuration name."""
        out = dict(zip(self.designs["label"], self.designs["config"]))
        out.update(zip(self.groups["label"], self.groups["config"]))
        return out


# ---------------------------------------------------------------------------------------
# Finding the pipeline result
# ---------------------------------------------------------------------------------------


def pipeline_ids(store) -> list[str]:
    """Keys of the pipeline results stored in meta namespace ``"pipeline"``."""
    return sorted(store.meta_keys(PIPELINE_NAMESPACE))


def load_pipeline_result(store, pipeline_id: str | None = None) -> tuple[str, PipelineResult]:
    """The result to report on: ``pipeline_id``'s, or the most recently finished readable one.

    Raises
    ------
    ReportError
        If there is none (or ``pipeline_id`` is unknown or unreadable); the message lists
        the ids found.
    """
    path = getattr(store, "path", "the store")
    if pipeline_id is not None:
        raw = store.get_meta(PIPELINE_NAMESPACE, pipeline_id)
        if raw is None:
            raise ReportError(
                f"no pipeline result {pipeline_id!r} in {path}; stored results: {pipeline_ids(store) or 'none'}"
            )
        try:
            return pipeline_id, PipelineResult.from_dict(raw)
        except ResultSchemaError as e:
            raise ReportError(f"pipeline result {pipeline_id!r} in {path}: {e}") from None
    found, unreadable = [], []
    for k in pipeline_ids(store):
        try:
            found.append((k, PipelineResult.from_dict(store.get_meta(PIPELINE_NAMESPACE, k))))
        except ResultSchemaError as e:
            log.warning("skipping pipeline result %s: %s", k, e)
            unreadable.append(k)
    if not found:
        what = f" readable by this version (unreadable: {unreadable})" if unreadable else ""
        raise ReportError(f"{path} holds no pipeline result{what}: {RUN_FIRST}")
    found.sort(key=lambda kv: (kv[1].provenance.finished_at is not None, kv[1].provenance.finished_at, kv[0]))
    if len(found) > 1:
        log.info("store holds %d pipeline results; reporting the latest, %s", len(found), found[-1][0])
    return found[-1]


def find_pipeline_result(store, pipeline_id: str | None = None) -> tuple[str, dict]:
    """:func:`load_pipeline_result` as the stored JSON dict (in the current schema)."""
    pid, result = load_pipeline_result(store, pipeline_id)
    return pid, result.to_dict()


# ---------------------------------------------------------------------------------------
# Tables from the typed result
# ---------------------------------------------------------------------------------------


def _nan(v: float | None) -> float:
    return np.nan if v is None else float(v)


def stage1_table(result: PipelineResult) -> pd.DataFrame:
    """Stage 1 in the paper's order; ``normalized`` is ``P`` (Eq. 1) in percent."""
    order = {c: i for i, c in enumerate(STAGE1_ORDER)}
    rows = sorted(result.stage1.configs, key=lambda c: order.get(c.config, len(order)))
    return pd.DataFrame(
        [
            {
                "config": c.config,
                "n_channels": c.n_channels,
                "mean": _nan(c.mean_success),
                "normalized": 100.0 * _nan(c.P),
                "per_seed": [_nan(p.final_success) for p in c.per_seed],
                "curve": {"epoch": list(c.curve.epoch), "mean": list(c.curve.mean), "std": list(c.curve.std)}
                if c.curve.epoch
                else None,
                "fidelity": c.fidelity,
            }
            for c in rows
        ],
        columns=["config", "n_channels", "mean", "normalized", "per_seed", "curve", "fidelity"],
    )


def designs_table(result: PipelineResult) -> pd.DataFrame:
    cols = ["label", "config", "mask", "n_channels", "mean", "fidelity"]
    rows = [
        (r.label, r.config, r.mask, r.n_channels, _nan(r.mean_success), r.fidelity) for r in result.design
    ]
    return pd.DataFrame(rows, columns=cols)


def importance_table(result: PipelineResult) -> pd.DataFrame:
    rows = [(c.name, _nan(c.coef), _nan(c.ci[0]), _nan(c.ci[1]), c.cls) for c in result.importance.channels]
    return pd.DataFrame(rows, columns=["name", "coef", "ci_low", "ci_high", "class"])


def groups_table(result: PipelineResult) -> pd.DataFrame:
    rows = [(lab, g.config, g.mask, g.n) for lab, g in result.importance.groups.items()]
    return pd.DataFrame(rows, columns=["label", "config", "mask", "n_channels"])


def verification_table(result: PipelineResult) -> pd.DataFrame:
    rows = [
        (task, label, _nan(r.mean_success), 100.0 * _nan(r.normalized), r.fidelity)
        for task, by in result.verification.items()
        for label, r in by.items()
    ]
    return pd.DataFrame(rows, columns=["task", "config", "mean", "normalized", "fidelity"])


def stats_table(result: PipelineResult) -> pd.DataFrame:
    cols = ["task", "comparison", "t", "p", "stars", "n", "p_seeds", "n_seeds_a", "n_seeds_b", "fidelity"]
    rows = [
        (
            s.task,
            s.comparison,
            _nan(s.t),
            _nan(s.p),
            s.stars,
            s.n,
            _nan(s.p_seeds),
            s.n_seeds_a,
            s.n_seeds_b,
            s.fidelity,
        )
        for s in result.stats
    ]
    return pd.DataFrame(rows, columns=cols)


def cross_robot_table(store, result: PipelineResult, labels: dict[str, str]) -> pd.DataFrame:
    """Runs of other hands: the store's now (they may postdate the result), else the result's.

    A result whose cross-robot stage trained hands (``cross_robot.labels``) reads those runs
    from the store by the hand's own labels (A17, A0, D1, D6), at the pipeline's budget and seeds.
    """
    records = [
        r for r in store.runs(state="complete") if (r.spec.params or {}).get("hand") not in (None, "shadow")
    ]
    cross = result.cross_robot
    if cross.labels:
        found = hand_runs(records, cross, result.budget, result.seeds) if records else list(cross.runs)
    else:
        found = cross_robot_runs(records, labels) if records else list(cross.runs)
    rows = [(r.robot, r.config, list(r.successes), r.fidelity) for r in found]
    return pd.DataFrame(rows, columns=["robot", "config", "successes", "fidelity"])


def runs_table(store) -> pd.DataFrame:
    """The store's complete runs, one row each (timestamps as UTC datetimes)."""
    cols = ["key", "task", "config", "seed", "budget", "evaluator", "hand", "final_success"]
    rows = [
        (
            r.key,
            r.spec.task,
            r.spec.config,
            r.spec.seed,
            r.spec.budget,
            r.spec.evaluator,
            (r.spec.params or {}).get("hand"),
            (r.result or {}).get("final_success", np.nan),
            r.started_at,
            r.finished_at,
        )
        for r in store.runs(state="complete")
    ]
    df = pd.DataFrame(rows, columns=[*cols, "started_at", "finished_at"])
    for c in ("started_at", "finished_at"):
        df[c] = pd.to_datetime(df[c].astype(float), unit="s", utc=True)
    return df


def _epochs_frame(store, runs: pd.DataFrame) -> pd.DataFrame:
    rows = []
    for r in runs.itertuples(index=False):
        for e in store.epochs(r.key):
            rows.append({"key": r.key, "task": r.task, "config": r.config, "seed": r.seed, **e})
    return pd.DataFrame(rows) if rows else pd.DataFrame(columns=["key", "task", "config", "seed", "epoch"])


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
    runs = runs_table(store)
    if runs.empty:
        raise ReportError(f"{path} has no complete runs: {RUN_FIRST}")
    pid, res = load_pipeline_result(store, pipeline_id)
    stage1, designs, groups = stage1_table(res), designs_table(res), groups_table(res)
    labels = {
        **dict(zip(designs["label"], designs["config"])),
        **dict(zip(groups["label"], groups["config"])),
    }
    want = runs[
        (runs["task"] == res.task) & (runs["evaluator"] == res.evaluator) & (runs["budget"] == res.budget)
    ]
    want = want[want["config"].isin(set(stage1["config"]))]
    return ReportData(
        pipeline_id=pid,
        result=res,
        stage1=stage1,
        designs=designs,
        importance=importance_table(res),
        groups=groups,
        verification=verification_table(res),
        stats=stats_table(res),
        cross_robot=cross_robot_table(store, res, labels),
        runs=runs,
        epochs=_epochs_frame(store, want),
        source_epochs=_source_epochs(store, res.task) if res.evaluator == "amortized" else _no_epochs(),
    )


#: The learning-curve label of the conditioned run(s) behind amortized estimates.
SOURCE_LABEL = "conditioned run"


def _no_epochs() -> pd.DataFrame:
    return pd.DataFrame(columns=["key", "task", "config", "seed", "epoch"])


def _source_epochs(store, task: str) -> pd.DataFrame:
    recs = source_runs(store, task)
    if not recs:
        return _no_epochs()
    runs = pd.DataFrame(
        [(r.key, r.spec.task, SOURCE_LABEL, r.spec.seed) for r in recs],
        columns=["key", "task", "config", "seed"],
    )
    return _epochs_frame(store, runs)


# ---------------------------------------------------------------------------------------
# Numbers the page shows beside the figures
# ---------------------------------------------------------------------------------------


def signal_of(data: ReportData) -> SignalVerdict:
    """The result's verdict (do its data separate configurations?).

    Results written before verdicts existed carry none; it is assessed from the stage-1
    seeds, the design means and the importance intervals.
    """
    if data.result.signal is not None:
        return SignalVerdict.from_dict(data.result.signal)
    succ = {r.config: [v for v in r.per_seed if np.isfinite(v)] for r in data.stage1.itertuples()}
    for r in data.designs.itertuples():
        if np.isfinite(r.mean):
            succ.setdefault(r.config, [r.mean])
    imp = data.importance
    return assess_signal(
        {k: v for k, v in succ.items() if v},
        importance_ci=imp[["ci_low", "ci_high"]].to_numpy(dtype=float) if not imp.empty else None,
        channel_names=list(imp["name"]) if not imp.empty else None,
    )


def recommendation(data: ReportData, signal: SignalVerdict) -> tuple[int | None, str | None]:
    """The recommended sensor budget and configuration; none when the data are noise."""
    cg = data.cost_gap
    if not signal.separable or cg.recommended_budget is None:  # issue 13 item 7
        return None, None
    return cg.recommended_budget, cg.recommended_config


@dataclass(frozen=True)
class GuideRow:
    """One sensor budget of the deployment guide."""

    budget: int
    channels: tuple[str, ...]
    change: str  # "+Ring2 −Fore1": what changes from the previous budget
    performance: float  # % (the cost-gap normalization)
    cost: float  # %
    gap: float  # %
    source: str  # "measured" | "predicted"


def pipeline_hand(data: ReportData) -> Hand:
    """The pipeline's robot hand (:attr:`PipelineResult.hand_name`; the Shadow Hand for older results).

    Parameters
    ----------
    data : ReportData

    Returns
    -------
    Hand
    """
    return get_hand(data.result.hand_name)


def hand_channels(data: ReportData) -> tuple[str, ...]:
    """The base channels of the pipeline's hand (A21's for the Shadow Hand and older results)."""
    return tuple(pipeline_hand(data).channel_names)


def guide_rows(data: ReportData) -> list[GuideRow]:
    """The configuration chosen for every budget, in budget order, with what changes."""
    cg = data.cost_gap
    names = hand_channels(data)
    out, prev = [], set()
    for k in np.argsort(cg.budgets, kind="stable"):
        chans = tuple(names[j] for j, c in enumerate(cg.masks[k]) if c == "1") if cg.masks else ()
        added = [c for c in chans if c not in prev]
        removed = sorted(prev - set(chans))
        prev = set(chans)
        out.append(
            GuideRow(
                budget=int(cg.budgets[k]),
                channels=chans,
                change=" ".join([f"+{c}" for c in added] + [f"−{c}" for c in removed]),
                performance=100.0 * _nan(cg.performance[k]),
                cost=100.0 * _nan(cg.cost[k]),
                gap=100.0 * _nan(cg.gap[k]),
                source=cg.source[k] if cg.source else "",
            )
        )
    return out


def runs_wall_time(runs: pd.DataFrame) -> timedelta | None:
    """Summed run time of the store's runs (each ``finished_at - started_at``)."""
    d = runs.dropna(subset=["started_at", "finished_at"])
    if d.empty:
        return None
    return (d["finished_at"] - d["started_at"]).clip(lower=pd.Timedelta(0)).sum().to_pytimedelta()


def landscape_truth(data: ReportData) -> dict[str, float] | None:
    """True per-channel importance of the synthetic landscape, when the result records it."""
    land = data.provenance.landscape if data.synthetic else None
    truth = (land or {}).get("truth") or {}
    chans = truth.get("channels")
    if not chans or truth.get("task", data.task) != data.task:
        return None
    return {c["name"]: float(c["importance"]) for c in chans if c.get("importance") is not None}


def fidelity_label(fidelity: str | None) -> str:
    """A fidelity as the captions write it: ``retrained``, ``amortized``, ``SYNTHETIC``."""
    if not fidelity:
        return "unknown"
    return " + ".join("SYNTHETIC" if f == Fidelity.synthetic else f for f in fidelity.split("+"))


def figure_fidelity(data: ReportData) -> dict[str, str]:
    """The fidelity each figure shows (issue 13 item 3), by figure id."""
    r = data.result
    cross = combine_fidelity(f for v in data.cross_robot["fidelity"] for f in str(v or "").split("+"))
    raw = {
        "fig6a": r.stage1.fidelity,
        "fig5a": combine_fidelity([r.design_fidelity, r.importance.fidelity]),
        "fig6b": r.importance.fidelity,
        "fig5b": r.verification_fidelity,
        "table1": r.stats_fidelity,
        "fig7": cross,
        "fig8": r.cost_gap.fidelity,
    }
    return {k: fidelity_label(v) for k, v in raw.items()}


def stamp(data: ReportData) -> dict[str, Any]:
    """Values of the summary and provenance lists that come from the result."""
    p = data.provenance
    return {
        "version": p.version,
        "wall_time": timedelta(seconds=p.wall_time_s) if p.wall_time_s is not None else None,
        "started_at": p.started_at,
        "finished_at": p.finished_at,
        "n_evaluations": p.n_evaluations,
        "method": p.method,
        "stage2_stop": p.stage2_stop,
        "landscape": p.landscape,
    }


__all__ = [
    "GuideRow",
    "ReportData",
    "ReportError",
    "figure_fidelity",
    "find_pipeline_result",
    "guide_rows",
    "load_pipeline_result",
    "load_report_data",
    "pipeline_ids",
    "recommendation",
    "runs_wall_time",
    "signal_of",
    "PIPELINE_NAMESPACE",
    "A21_CHANNELS",
]


# ---------------------------------------------------------------------------------------
# The hand section: which policy and configurations a rollout shows
# ---------------------------------------------------------------------------------------

#: The reset seed of the rollouts: the evaluation protocol's first episode (common random
#: numbers: every configuration meets the same goal and start on it).
ROLLOUT_SEED = 0


@dataclass(frozen=True)
class RolloutPick:
    """One configuration to show in a rollout: its measured success and the policy that acts."""

    which: str  # "highest" or "lowest" measured success of the pipeline's design
    config: str
    mean: float
    policy: str  # the policy file
    run_key: str


def source_runs(store, task: str) -> list:
    """The conditioned runs that amortized estimates on ``task`` were evaluated from, seed order."""
    keys = {
        (r.result or {}).get("source_key")
        for r in store.runs(state="complete")
        if r.spec.evaluator == "amortized" and r.spec.task == task
    } - {None}
    recs = [rec for k in keys if (rec := store.get(k)) is not None]
    return sorted(recs, key=lambda r: (r.spec.seed, r.key))


def rollout_picks(store, data: ReportData) -> tuple[list[RolloutPick], str | None]:
    """The design's highest- and lowest-success configurations with a policy on this machine.

    Amortized results show the conditioned policy (lowest seed) under each configuration;
    retrained ones each configuration's own run (lowest seed). Returns the picks and, when
    there are none, why (one line for the report).
    """
    if data.synthetic:
        return [], "the synthetic evaluator trains no policy, so there is no rollout to show"
    table = data.designs if not data.designs.empty else data.stage1.assign(label=data.stage1["config"])
    table = table.dropna(subset=["mean"])
    if table.empty:
        return [], "the result has no evaluated configuration"
    ranked = table.sort_values(["mean", "config"], ascending=[False, True], kind="stable")
    chosen = [("highest", ranked.iloc[0])]
    if ranked.iloc[-1]["config"] != ranked.iloc[0]["config"]:
        chosen.append(("lowest", ranked.iloc[-1]))
    picks: list[RolloutPick] = []
    if data.evaluator == "amortized":
        sources = [r for r in source_runs(store, data.task) if policy_path(r, store)]
        if not sources:
            return [], "the conditioned run's policy file is not on this machine"
        src = sources[0]
        path = policy_path(src, store)
        picks = [RolloutPick(w, str(r["config"]), float(r["mean"]), path, src.key) for w, r in chosen]
    else:
        for w, r in chosen:
            recs = sorted(
                (
                    x
                    for x in store.runs(state="complete")
                    if x.spec.evaluator == data.evaluator
                    and x.spec.task == data.task
                    and x.spec.budget == data.budget
                    and x.spec.config == r["config"]
                ),
                key=lambda x: (x.spec.seed, x.key),
            )
            found = next(((x, p) for x in recs if (p := policy_path(x, store))), None)
            if found is not None:
                picks.append(RolloutPick(w, str(r["config"]), float(r["mean"]), found[1], found[0].key))
        if not picks:
            return [], "no policy file of the shown configurations' runs is on this machine"
    return picks, None


@dataclass(frozen=True)
class StageGap:
    """Stage 1's top configuration minus A0, as measured (beside the verdict, issue 24 item 2)."""

    top: str
    diff: float
    se: float | None  # Welch over training seeds; None with one seed on a side
    seeds: tuple[int, int]


def stage1_gap(data: ReportData) -> StageGap | None:
    """The largest stage-1 configuration's success minus A0's, with its seed-level standard error."""
    st = data.stage1.dropna(subset=["mean"])
    if "A0" not in set(st["config"]) or len(st) < 2:
        return None
    top = st[st["config"] != "A0"].sort_values("n_channels", ascending=False).iloc[0]
    a0 = st[st["config"] == "A0"].iloc[0]
    a, b = np.asarray(top["per_seed"], float), np.asarray(a0["per_seed"], float)
    se = None
    if len(a) >= 2 and len(b) >= 2:
        se = float(np.sqrt(a.var(ddof=1) / len(a) + b.var(ddof=1) / len(b)))
    return StageGap(str(top["config"]), float(top["mean"] - a0["mean"]), se, (len(a), len(b)))


def estimate_command(data: ReportData) -> str:
    """The `tactopt estimate` line for this pipeline's task, budget, seeds and evaluator."""
    r = data.result
    parts = ["tactopt estimate", f"--task {r.task}", f"--budget {r.budget}"]
    parts.append("--seeds " + ",".join(str(s) for s in r.seeds))
    if r.evaluator != "rl":
        parts.append(f"--evaluator {r.evaluator}")
    if r.hand:
        parts.append(f"--hand {r.hand}")
    return " ".join(parts)


def robustness_results(store, data: ReportData) -> list[dict]:
    """The sensor-failure results kept in the store (``tactopt robustness``) for this pipeline's
    policies: its conditioned runs, or the complete runs of its task; newest settings last."""
    ours = {r.key for r in source_runs(store, data.task)} | set(
        data.runs.loc[data.runs["task"] == data.task, "key"]
    )
    out = []
    for k in sorted(store.meta_keys(ROBUSTNESS)):
        d = store.get_meta(ROBUSTNESS, k)
        if isinstance(d, dict) and d.get("run") in ours:
            out.append(d)
    return out
