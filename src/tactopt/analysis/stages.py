"""The stages of the pipeline study, each a small object with ``run`` and ``state_dict``.

:class:`~tactopt.analysis.study.PipelineStudy` runs them in this order (the paper's
sections in brackets); each takes the outputs of earlier stages as arguments and returns its
own, so no stage reaches into another:

=================  ==================================================================
coarse pruning     A92, A62, A39, A29, A21, A0; ``P = S / S_max`` (Sec. IV-A, Eq. 1)
sampling           the strategy's initial design and acquisitions (Sec. IV-B)
retrain            ``retrains`` full retrains chosen by the multi-fidelity strategy, amortized
                   evaluator only (issue 13; :mod:`tactopt.analysis.retrain`)
importance         Lasso on every A21 subset measured (Sec. IV-C, Eq. 4)
verification       D1..D6 with the baselines on ``verify_tasks`` (Sec. V-A)
transfer           the same configurations trained elsewhere, deployed zero-shot (Sec. V-B)
statistics         paired t-tests A92 vs A21, A21 vs D1, D1 vs D6 (Sec. IV-D)
cost gap           performance-cost gap, gated by the signal verdict (Sec. VI-G)
cross-robot        the ranking carried to a four-fingered hand (Sec. V-C)
=================  ==================================================================

Every evaluation goes through the store, so a stage re-run after an interruption reads
back what finished. The only state that cannot be read back is the sampling stage's (the
design asked so far and the strategy's own state, :meth:`Strategy.state_dict`): that is what
``state_dict`` saves.
"""

from __future__ import annotations

import logging
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from tactopt.analysis import paper as paper_method
from tactopt.analysis.costgap import CostGap, cost_gap
from tactopt.analysis.crossrobot import cross_robot_configs, four_finger_importance, hand_task
from tactopt.analysis.evaluators import ConfigResult, EvalRequest, Evaluator
from tactopt.analysis.importance import LassoImportance, groups_to_dict, ranking, verification_groups
from tactopt.analysis.landscape import COARSE_CHANNELS
from tactopt.analysis.result import (
    BIAS_CORRECTED,
    ActiveLearning,
    ChannelImportance,
    CostGapResult,
    CrossRobot,
    CrossRobotRun,
    Curve,
    DesignRow,
    Fidelity,
    Group,
    Importance,
    SeedRun,
    Stage1,
    Stage1Config,
    StatRow,
    VerificationRow,
    combine_fidelity,
)
from tactopt.analysis.signal import SignalVerdict, anchor_pairs, assess_signal
from tactopt.analysis.stats import DEFAULT_COMPARISONS, significance_table
from tactopt.analysis.strategies import BudgetStrategy, Strategy
from tactopt.analysis.surrogate import masks_to_ints
from tactopt.configs import config_to_mask, mask_to_config, mask_to_string, resolve
from tactopt.hands import get_hand
from tactopt.store import Store

log = logging.getLogger(__name__)

ProgressFn = Callable[[str, dict], None]


def n_channels(name: str, hand: str = "shadow") -> int:
    if hand == "shadow" and name in COARSE_CHANNELS:
        return COARSE_CHANNELS[name]
    return resolve(name, hand).n_channels


def base_of(hand: str) -> str:
    """The hand's all-channel configuration: ``A21`` (Shadow), ``A17`` (four fingers)."""
    return get_hand(hand).base_config


def fidelity_of(ev: Evaluator, config: str, source_task: str | None = None) -> str:
    """The fidelity of ``ev``'s numbers for one request (see :class:`Fidelity`)."""
    if getattr(ev, "synthetic", False):
        return Fidelity.synthetic
    amortizable = getattr(ev, "amortizable", None)
    if amortizable is not None and amortizable(config, source_task):
        return Fidelity.amortized  # the amortized evaluator retrains the rest (its fallback)
    return Fidelity.retrained


@dataclass
class StudyContext:
    """What every stage needs: the store, the evaluator, the seeds and budget, progress."""

    store: Store
    evaluator: Evaluator
    seeds: tuple[int, ...]
    budget: str
    pipeline_id: str
    progress: ProgressFn | None = None
    checkpoint: Callable[[], None] = lambda: None  # persists every stage's state_dict
    n_evaluations: int = 0
    #: the robot: configurations are resolved and masks taken over its base channels
    hand: str = "shadow"

    def emit(self, event: str, **info) -> None:
        if self.progress is not None:
            self.progress(event, info)

    def evaluate(
        self,
        configs: Sequence[str],
        task: str,
        source_task: str | None = None,
        seeds: Sequence[Sequence[int]] | None = None,
    ) -> list[ConfigResult]:
        """Evaluate ``configs`` on ``task``; ``seeds``: per configuration (default the study's)."""
        per = [self.seeds] * len(configs) if seeds is None else [tuple(int(x) for x in s) for s in seeds]
        reqs = [EvalRequest(c, task, tuple(sd), self.budget, source_task) for c, sd in zip(configs, per)]
        res = self.evaluator.evaluate(reqs)
        self.n_evaluations += len(res)
        for r in res:
            self.emit("evaluated", config=r.config, task=task, mean=r.mean)
        return res

    def fidelity(self, config: str, source_task: str | None = None) -> str:
        return fidelity_of(self.evaluator, config, source_task)


class Stage:
    """A step of the study; ``state_dict`` holds what the store cannot give back on resume."""

    name = "stage"

    def state_dict(self) -> dict:
        return {}

    def load_state_dict(self, state: dict) -> None:  # noqa: B027  (stateless by default)
        pass


# -- coarse pruning (Sec. IV-A) -------------------------------------------------------------


def _curve(store: Store, keys: Sequence[str]) -> Curve:
    curves = [[e.get("test_success") for e in store.epochs(k)] for k in keys]
    curves = [c for c in curves if c]
    if not curves:
        return Curve()
    n = min(len(c) for c in curves)
    arr = np.array([[np.nan if v is None else v for v in c[:n]] for c in curves], dtype=float)
    return Curve(tuple(range(n)), tuple(np.nanmean(arr, 0).tolist()), tuple(np.nanstd(arr, 0).tolist()))


@dataclass
class CoarsePruning(Stage):
    """Stage 1: the coarse configurations on the main task, ``P = S / S_max`` (Eq. 1)."""

    task: str
    configs: tuple[str, ...]
    name = "stage1"

    def run(self, ctx: StudyContext) -> tuple[list[ConfigResult], Stage1]:
        res = ctx.evaluate(self.configs, self.task)
        s_max = max(r.mean for r in res)
        rows = []
        for r in res:
            keys = tuple(p.key for p in r.per_seed)
            rows.append(
                Stage1Config(
                    config=r.config,
                    n_channels=n_channels(r.config, ctx.hand),
                    mean_success=r.mean,
                    std_success=float(r.successes.std()),
                    P=r.mean / s_max if s_max > 0 else 0.0,  # Eq. (1)
                    per_seed=tuple(SeedRun(p.seed, p.final_success, p.key) for p in r.per_seed),
                    curve=_curve(ctx.store, keys),
                    keys=keys,
                    fidelity=ctx.fidelity(r.config),
                )
            )
        return res, Stage1(tuple(rows), s_max)


# -- sampling (Sec. IV-B) -------------------------------------------------------------------


@dataclass
class SamplingOutput:
    rows: list[DesignRow]
    results: list[ConfigResult]
    active_learning: ActiveLearning


_HISTORIES = ("max_std_history", "mean_std_history", "length_scale_history")


@dataclass
class Sampling(Stage):
    """Stage 2: ask/tell with the strategy; the design asked so far is replayed on resume."""

    task: str
    strategy: Strategy
    batch_size: int
    max_evals: int
    paper: bool = False
    #: a budget in training runs (issue 14): each suggestion is trained with the strategy's
    #: ``seeds_for(mask)``, its run count is told, and the loop ends when the runs are spent
    runs_budget: int | None = None
    design: list[dict] = field(default_factory=list)  # [{"label", "config"(, "seeds")}] asked so far
    _legacy_histories: dict = field(default_factory=dict)
    name = "design"

    def state_dict(self) -> dict:
        return {"design": [dict(d) for d in self.design], "strategy": self.strategy.state_dict()}

    def load_state_dict(self, state: dict) -> None:
        self.design = [dict(d) for d in state.get("design", [])]
        if "strategy" in state:
            self.strategy.load_state_dict(state["strategy"])
        else:  # a state written before strategies had a state_dict: the GP diagnostics only
            self._legacy_histories = dict(state.get("active_learning", {}))

    def run(self, ctx: StudyContext, stage1: Sequence[ConfigResult]) -> SamplingOutput:
        strat, hand = self.strategy, ctx.hand
        if self.paper:  # A21 and A0 are evaluated configurations: they train the GP too
            for r in stage1:
                if r.config in (base_of(hand), "A0"):
                    strat.tell(config_to_mask(resolve(r.config, hand)), r.mean)
        budget = self.runs_budget
        if budget is not None:
            self._tell_stage1(strat, stage1, hand)
        rows: list[DesignRow] = []
        results: list[ConfigResult] = []
        done: list[dict] = []

        def told(entry: dict, r: ConfigResult) -> None:
            mask = config_to_mask(resolve(r.config, hand))
            if budget is not None and isinstance(strat, BudgetStrategy):
                strat.tell(mask, r.mean, n_runs=len(r.per_seed))  # the runs behind the value
            else:
                strat.tell(mask, r.mean)
            rows.append(_design_row(entry["label"], r, len(rows), ctx.fidelity(r.config), hand))
            results.append(r)
            done.append(dict(entry))

        def evaluate(entries: list[dict]) -> list[ConfigResult]:
            seeds = [e["seeds"] for e in entries] if budget is not None else None
            return ctx.evaluate([e["config"] for e in entries], self.task, seeds=seeds)

        for entry in self.design:  # replay (resume): the store gives the values back
            told(entry, evaluate([entry])[0])
        if self._legacy_histories:
            strat.load_state_dict({k: v for k, v in self._legacy_histories.items() if k in _HISTORIES})
        while not strat.should_stop():
            masks = strat.ask(self.batch_size)
            entries = [{"label": strat.label(m), "config": mask_to_config(m, hand).name} for m in masks]
            if budget is not None:
                entries = self._affordable(strat, masks, entries, sum(len(r.per_seed) for r in results))
            if not entries:
                break
            self.design = [dict(e) for e in done] + entries
            ctx.checkpoint()  # before evaluating: resume re-asks nothing
            for e, r in zip(entries, evaluate(entries)):
                told(e, r)
        return SamplingOutput(rows, results, self._active_learning(results))

    def _tell_stage1(self, strat: Strategy, stage1: Sequence[ConfigResult], hand: str = "shadow") -> None:
        """Tell stage 1's A21 and A0 as measured: a budget in runs buys stage 2's new runs only.

        Without this the budget strategy's first two points (A21, A0) would be "spent" on runs
        stage 1 already trained. They count as 0 runs (the budget strategy) or raise the cap of
        configurations by as many (the others, whose budget is ``max_evals`` configurations).
        """
        known = [r for r in stage1 if r.config in (base_of(hand), "A0")]
        for r in known:
            mask = config_to_mask(resolve(r.config, hand))
            if isinstance(strat, BudgetStrategy):
                strat.tell(mask, r.mean, n_runs=0)
            else:
                strat.tell(mask, r.mean)
        if known and not isinstance(strat, BudgetStrategy):
            strat.max_evals += len(known)

    def _affordable(self, strat: Strategy, masks, entries: list[dict], spent: int) -> list[dict]:
        """The asked entries (with their seeds) that the runs left pay for, in order."""
        out = []
        for m, e in zip(masks, entries):
            seeds = [int(x) for x in strat.seeds_for(m)]
            if spent + len(seeds) > self.runs_budget:
                break
            spent += len(seeds)
            out.append({**e, "seeds": seeds})
        return out

    def _active_learning(self, results: Sequence[ConfigResult] = ()) -> ActiveLearning:
        strat = self.strategy
        hist = {k: tuple(tuple(x) for x in getattr(strat, k, [])) for k in _HISTORIES}
        # why the loop ended: the paper's rule (std < 0.05 or C10), else the evaluation cap
        if self.paper:
            detail = strat.stop_detail()
        elif self.runs_budget is not None:
            spent = sum(len(r.per_seed) for r in results)
            detail = f"{spent} of {self.runs_budget} training runs on {len(results)} configurations"
        else:
            detail = f"{strat.n_told} evaluations (max_evals {self.max_evals})"
        default_reason = "runs_budget" if self.runs_budget is not None else "max_evals"
        return ActiveLearning(
            **hist, stop_reason=getattr(strat, "stop_reason", None) or default_reason, stop_detail=detail
        )


def _design_row(label: str, r: ConfigResult, order: int, fidelity: str, hand: str = "shadow") -> DesignRow:
    m = config_to_mask(resolve(r.config, hand))
    return DesignRow(
        label=label,
        config=r.config,
        mask=mask_to_string(m, hand),
        n_channels=int(m.sum()),
        mean_success=r.mean,
        per_seed=tuple(r.successes.tolist()),
        order=order,
        fidelity=fidelity,
    )


# -- importance (Sec. IV-C, Eq. 4) ----------------------------------------------------------


@dataclass
class ImportanceOutput:
    model: LassoImportance
    groups: dict[str, np.ndarray]
    section: Importance
    measured: dict[str, ConfigResult]  # every A21 subset measured on the main task
    # the model whose ``coef_`` chose D1..D6: the Lasso, or the retrain stage's bias-corrected
    # model (``section.groups_from``); the cost gap and the cross-robot mapping follow it
    effects: Any = None


@dataclass
class ImportanceStage(Stage):
    """Lasso on A21, A0 and the design (the paper's A21, A0, B1-B10, C1-C10)."""

    alpha: float
    n_bootstrap: int
    random_state: int
    paper: bool = False
    name = "importance"

    def run(self, ctx: StudyContext, stage1, sampling: SamplingOutput, corrected=None) -> ImportanceOutput:
        """The Lasso and D1..D6; with ``corrected`` the D-groups come from its effects.

        ``corrected`` is the retrain stage's fitted
        :class:`~tactopt.analysis.multifidelity.BiasCorrectedLinearModel` when its estimates
        are used (``retrains`` >= 2): its ``coef_`` are the channel effects on the retrained
        scale, the same units as the Lasso's, so Sec. V-A's thresholds apply unchanged. The
        Lasso is still fitted and shown: it is what the amortized data say alone.
        """
        h = get_hand(ctx.hand)
        by_conf = {r.config: r for r in stage1 if r.config in (h.base_config, "A0")}
        by_conf.update({r.config: r for r in sampling.results})
        X, y, g = [], [], []
        for i, (name, r) in enumerate(by_conf.items()):
            m = config_to_mask(resolve(name, h))
            for p in r.per_seed:
                X.append(m)
                y.append(p.final_success)
                g.append(i)
        # With a configuration of one seed the bootstrap can only resample configurations,
        # which classifies badly; classes then come from least-squares uncertainty
        # (analysis.importance, "Three-way partition"). --method paper keeps the sign rule.
        one_seed = any(len(r.per_seed) < 2 for r in by_conf.values())
        rule = paper_method.CLASSIFY if self.paper else ("posterior" if one_seed else "interval")
        imp = LassoImportance(
            alpha=self.alpha,
            n_bootstrap=self.n_bootstrap,
            random_state=self.random_state,
            classify=rule,
            n_channels=h.n_channels,
        ).fit(np.array(X, float), np.array(y), groups=np.array(g))
        groups = verification_groups((imp if corrected is None else corrected).coef_)
        rank_of = {int(j): k + 1 for k, j in enumerate(imp.ranking_)}
        channels = tuple(
            ChannelImportance(c["name"], c["coef"], c["normalized"], c["class"], tuple(c["ci"]), rank_of[j])
            for j, c in enumerate(imp.channels(h.channel_names))
        )
        section = Importance(
            alpha=self.alpha,
            intercept=imp.intercept_,
            n_configs=imp.n_configs_,
            n_observations=imp.n_observations_,
            # how "class" was decided: the bootstrap interval at ci_level (or the sign), and
            # what that bootstrap resampled (analysis.importance, "Three-way partition")
            classify=imp.partition_rule_,
            ci_level=imp.ci,
            resample=getattr(imp, "resample_", None),
            channels=channels,
            ranking=tuple(h.channel_names[j] for j in imp.ranking_),
            groups={
                k: Group(v["config"], v["mask"], tuple(v["channels"]), v["n"])
                for k, v in groups_to_dict(groups, h).items()
            },
            fidelity=combine_fidelity(ctx.fidelity(c) for c in by_conf),
            groups_from=None if corrected is None else BIAS_CORRECTED,
        )
        return ImportanceOutput(imp, groups, section, by_conf, imp if corrected is None else corrected)


# -- verification (Sec. V-A) and transfer (Sec. V-B) ----------------------------------------


@dataclass
class VerificationOutput:
    labels: list[str]
    configs: list[str]
    rows: dict[str, dict[str, VerificationRow]]
    samples: dict[str, dict[str, np.ndarray]]  # task -> label -> eval matrix (the t-tests)
    measured_main: dict[str, float]  # A21-subset means measured on the main task


@dataclass
class Verification(Stage):
    """D1..D6 with the baselines, per verification task (and per transfer pair)."""

    task: str
    tasks: tuple[str, ...]
    baselines: tuple[str, ...]
    transfer: tuple[tuple[str, str], ...] = ()  # (source, target): zero-shot when non-empty
    name = "verification"

    def run(self, ctx: StudyContext, groups: dict[str, np.ndarray], out: VerificationOutput | None = None):
        if out is None:
            labels = list(self.baselines) + list(groups)
            configs = list(self.baselines) + [mask_to_config(m, ctx.hand).name for m in groups.values()]
            out = VerificationOutput(labels, configs, {}, {}, {})
        runs_of = [(t, None) for t in self.tasks] + [(tgt, src) for src, tgt in self.transfer]
        for vt, src in runs_of:
            res = ctx.evaluate(out.configs, vt, src)
            ref, top = res[0].mean, max(r.mean for r in res)
            out.rows[vt] = {
                lab: VerificationRow(
                    config=r.config,
                    mean_success=r.mean,
                    std_success=float(r.successes.std()),
                    normalized=r.mean / ref if ref > 0 else None,
                    P=r.mean / top if top > 0 else None,
                    per_seed=tuple(r.successes.tolist()),
                    source_task=src,
                    fidelity=ctx.fidelity(r.config, src),
                )
                for lab, r in zip(out.labels, res)
            }
            out.samples[vt] = {lab: r.eval_matrix for lab, r in zip(out.labels, res)}
            if vt == self.task:
                out.measured_main.update({r.config: r.mean for r in res if r.config not in COARSE_CHANNELS})
        return out


class Transfer(Verification):
    """Zero-shot transfer (Sec. V-B): :class:`Verification` over ``(source, target)`` pairs."""

    name = "transfer"


# -- statistics (Sec. IV-D) -----------------------------------------------------------------


class Statistics(Stage):
    """The paper's three paired comparisons where both sides were evaluated.

    ``comparisons``: another hand's (:func:`hand_comparisons`; the Shadow's are the paper's).
    """

    name = "stats"

    def __init__(self, comparisons: Sequence[tuple[str, str]] = DEFAULT_COMPARISONS):
        self.comparisons = tuple(tuple(p) for p in comparisons)

    def run(self, ver: VerificationOutput) -> tuple[Any, tuple[StatRow, ...]]:
        comparisons = [(a, b) for a, b in self.comparisons if a in ver.labels and b in ver.labels]
        df, rows = significance_table(ver.samples, comparisons)
        typed = tuple(
            StatRow(
                **r,
                fidelity=combine_fidelity(
                    ver.rows[r["task"]][x].fidelity for x in (r["a"], r["b"]) if x in ver.rows[r["task"]]
                ),
            )
            for r in rows
        )
        return df, typed


# -- cost gap (Sec. VI-G) -------------------------------------------------------------------


@dataclass
class CostGapOutput:
    cost_gap: CostGap
    section: CostGapResult
    signal: SignalVerdict
    paper_cost_gap: dict | None


@dataclass
class CostGapStage(Stage):
    """The per-budget guide; a recommendation only when the data separate configurations."""

    cost_model: Any = None
    paper: bool = False
    name = "cost_gap"

    def run(
        self,
        ctx: StudyContext,
        stage1,
        sampling: SamplingOutput,
        imp: ImportanceOutput,
        ver,
        corrected=None,
        retrained: Sequence[ConfigResult] = (),
    ):
        """The guide along the ranking; with ``corrected``, on the retrained scale.

        ``corrected`` (the retrain stage's model, when used) gives the ranking and the
        predicted success of every budget, and only the ``retrained`` runs count as measured:
        an amortized mean sits on another scale (measured over 6 configurations: 0.08-0.17
        below the retrained run of the same configuration), so mixing it into the curve
        would bend it. The verdict stays the amortized data's: it asks whether those data
        separate configurations.
        """
        if corrected is None:
            measured_main = {**ver.measured_main, **{n: r.mean for n, r in imp.measured.items()}}
        else:
            measured_main = {r.config: r.mean for r in retrained}
        h = get_hand(ctx.hand)
        measured = {int(masks_to_ints(config_to_mask(resolve(n, h)))[0]): v for n, v in measured_main.items()}
        # issue 13 item 7: never report noise as a finding; the verdict gates the recommendation
        main_results = [*stage1, *sampling.results]
        signal = assess_signal(
            {r.config: r.successes for r in main_results},
            eval_epochs={r.config: r.eval_matrix for r in main_results},
            importance_ci=imp.model.ci_,
            channel_names=h.channel_names,
            anchors=anchor_pairs(h.base_config),
            ci_level=imp.model.ci,
            importance_resample=imp.model.resample_,
        )
        if not signal.separable:
            log.warning("pipeline %s: %s", ctx.pipeline_id, signal.summary)
        model = imp.effects
        cg = cost_gap(
            ranking(model.coef_),  # the Lasso's ranking_, or the bias-corrected effects' order
            lambda M: np.clip(model.predict(M), 0.0, 1.0),
            measured,
            self.cost_model,
            # the paper normalizes by Eq. (1), not by the gain over A0 (docs/method.md)
            normalization="max" if self.paper else "minmax",
            signal=signal,
            hand=None if h.name == "shadow" else h.name,
        )
        d = cg.to_dict()
        d["fidelity"] = combine_fidelity(ctx.fidelity(n) for n in measured_main)
        if corrected is not None:  # measured budgets retrained, predicted ones from both fidelities
            d["fidelity"] = combine_fidelity([Fidelity.amortized, Fidelity.retrained])
            d["scale"] = BIAS_CORRECTED
        section = CostGapResult(**{k: tuple(v) if isinstance(v, list) else v for k, v in d.items()})
        paper_gap = None
        if self.paper:
            paper_gap = paper_method.paper_cost_gap(
                {
                    t: {lab: {"config": r.config, "mean_success": r.mean_success} for lab, r in by.items()}
                    for t, by in ver.rows.items()
                },
                {lab: n_channels(c) for lab, c in zip(ver.labels, ver.configs)},
            )
            if not signal.separable:  # never report noise as a finding
                paper_gap["optimum"] = paper_gap["optimum_config"] = None
        return CostGapOutput(cg, section, signal, paper_gap)


# -- cross-robot (Sec. V-C) -----------------------------------------------------------------


def cross_robot_runs(records, labels: dict[str, str]) -> list[CrossRobotRun]:
    """Runs of another hand (``params.hand``) per hand and configuration label.

    A configuration stands for every label it has (D1 and D2 can be the same subset) and
    for its own name.
    """
    names: dict[str, list[str]] = {}
    for label, cfg in labels.items():
        names.setdefault(cfg, []).append(label)
    by: dict[tuple[str, str], list[float]] = {}
    fid: dict[tuple[str, str], set[str]] = {}
    for r in records:
        hand = (r.spec.params or {}).get("hand")
        if hand in (None, "shadow") or "final_success" not in (r.result or {}):
            continue
        by.setdefault((str(hand), r.spec.config), []).append(float(r.result["final_success"]))
        fid.setdefault((str(hand), r.spec.config), set()).add(run_fidelity(r.spec.evaluator))
    return [
        CrossRobotRun(hand, label, tuple(v), combine_fidelity(fid[hand, cfg]))
        for (hand, cfg), v in by.items()
        for label in dict.fromkeys([cfg, *names.get(cfg, [])])
    ]


def hand_runs(records, cross: CrossRobot, budget: str, seeds: Sequence[int]) -> list[CrossRobotRun]:
    """The runs the cross-robot stage trained, read from ``records`` (the store's) by its labels.

    Per hand of ``cross.labels``: every label's configuration on the hand's task at ``budget``
    with ``seeds`` (so other studies' runs in the same store do not mix in). A label with no
    complete run is left out.
    """
    by: dict[tuple[str, str, str], dict[int, tuple[float, str]]] = {}
    seeds = {int(s) for s in seeds}
    for r in records:
        hand = (r.spec.params or {}).get("hand")
        if hand not in cross.labels or r.spec.task != cross.tasks.get(hand) or r.spec.budget != budget:
            continue
        if int(r.spec.seed) not in seeds or "final_success" not in (r.result or {}):
            continue
        key = (str(hand), r.spec.task, r.spec.config)
        by.setdefault(key, {})[int(r.spec.seed)] = (float(r.result["final_success"]), r.spec.evaluator)
    out = []
    for hand, labels in cross.labels.items():
        for label, cfg in labels.items():
            got = by.get((hand, cross.tasks[hand], cfg))
            if got:
                vals = [got[s] for s in sorted(got)]
                fid = combine_fidelity(run_fidelity(ev) for _, ev in vals)
                out.append(CrossRobotRun(hand, label, tuple(v for v, _ in vals), fid))
    return out


def run_fidelity(evaluator: str) -> str:
    """The fidelity of a stored run, from its evaluator name."""
    return {"synthetic": Fidelity.synthetic, "amortized": Fidelity.amortized}.get(
        evaluator, Fidelity.retrained
    )


#: The bars of Fig. 7 besides the hand's all-sensor base (the 100 %), in the figure's order.
CROSS_ROBOT_LABELS = ("A0", "D1", "D6")


def cross_robot_comparisons(reference: str) -> tuple[tuple[str, str], ...]:
    """The t-tests of the cross-robot runs: all vs D1, D1 vs D6 (Table I's), and D6 vs A0 (Fig. 7)."""
    return ((reference, "D1"), ("D1", "D6"), ("D6", "A0"))


def hand_comparisons(hand) -> tuple[tuple[str, str], ...]:
    """The t-tests of a study of ``hand`` (a Hand or its name).

    The paper's on the Shadow Hand (Table I); on another hand, which has no A92, the first
    two of :func:`cross_robot_comparisons`: all sensors vs D1 and D1 vs D6.
    """
    h = get_hand(hand)
    return DEFAULT_COMPARISONS if h.name == "shadow" else cross_robot_comparisons(h.base_config)[:2]


@dataclass
class CrossRobotStage(Stage):
    """The four-finger ranking and groups; with ``hands``, their Fig. 7 runs (Sec. V-C).

    Without hands, the other hands' runs found in the store are reported as they are. With
    hands, each hand's all-sensor base (``A17``), ``A0``, ``D1`` and ``D6`` -- the groups
    of :func:`~tactopt.analysis.crossrobot.cross_robot_configs`, mapped from the Shadow Hand's
    coefficients -- are trained on the hand's task through the study's evaluator (same budget
    and seeds), and the paired t-tests of :func:`cross_robot_comparisons` run on the hand's
    labels. Two labels naming one configuration (D6 empty = A0) are trained once.
    """

    hands: tuple[str, ...] = ()
    name = "cross_robot"

    def run(self, ctx: StudyContext, imp: ImportanceOutput, labels: dict[str, str]) -> CrossRobot:
        """Map the Shadow Hand's channel effects to the four-fingered hands.

        The effects are those that chose the Shadow Hand's D1..D6 (``imp.effects``: the Lasso,
        or the bias-corrected model when retrains are used), so the hands get the same ranking.
        """
        if ctx.hand != "shadow":  # the mapping of Sec. V-C starts from the Shadow Hand's ranking
            return CrossRobot()
        coef = imp.effects.coef_
        ranking_from = imp.section.groups_from
        ff = four_finger_importance(coef)
        channels = tuple(ff["channels"])
        groups = {k: tuple(v) for k, v in ff["groups"].items()}
        if not self.hands:
            runs = cross_robot_runs(ctx.store.runs(state="complete"), labels)
            return CrossRobot(channels=channels, groups=groups, runs=tuple(runs), ranking_from=ranking_from)
        runs, tasks, refs, hand_labels, stats = [], {}, {}, {}, []
        for hand in self.hands:
            h = get_hand(hand)
            task = hand_task(h)
            configs = cross_robot_configs(coef, h)
            wanted = (h.base_config, *CROSS_ROBOT_LABELS)
            lab = {k: configs[k].name for k in wanted}
            distinct = list(dict.fromkeys(lab.values()))
            by_name = dict(zip(distinct, ctx.evaluate(distinct, task)))
            for k, cfg in lab.items():
                r = by_name[cfg]
                runs.append(CrossRobotRun(h.name, k, tuple(r.successes.tolist()), ctx.fidelity(cfg)))
            samples = {task: {k: by_name[cfg].eval_matrix for k, cfg in lab.items()}}
            _, rows = significance_table(samples, cross_robot_comparisons(h.base_config))
            fid = combine_fidelity(ctx.fidelity(c) for c in distinct)
            stats += [StatRow(**r, fidelity=fid) for r in rows]
            tasks[h.name], refs[h.name], hand_labels[h.name] = task, h.base_config, lab
        return CrossRobot(
            channels=channels,
            groups=groups,
            runs=tuple(runs),
            tasks=tasks,
            references=refs,
            labels=hand_labels,
            stats=tuple(stats),
            ranking_from=ranking_from,
        )
