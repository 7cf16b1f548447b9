"""Stage ``design``, sampling (Sec. IV-B): the strategy's initial design and acquisitions over
the subsets of A21.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

from tactopt.analysis.evaluators import ConfigResult
from tactopt.analysis.result import (
    ActiveLearning,
    DesignRow,
)
from tactopt.analysis.stages.base import PipelineContext, Stage, base_of
from tactopt.analysis.strategies import BudgetStrategy, Strategy
from tactopt.configs import mask_to_config, mask_to_string


@dataclass
class DesignOutput:
    rows: list[DesignRow]
    results: list[ConfigResult]
    active_learning: ActiveLearning


_HISTORIES = ("max_std_history", "mean_std_history", "length_scale_history")


@dataclass
class Design(Stage):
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

    def run(self, ctx: PipelineContext, stage1: Sequence[ConfigResult]) -> DesignOutput:
        strat, hand = self.strategy, ctx.hand
        if self.paper:  # A21 and A0 are evaluated configurations: they train the GP too
            for r in stage1:
                if r.config in (base_of(hand), "A0"):
                    strat.tell(ctx.mask(r.config), r.mean)
        budget = self.runs_budget
        if budget is not None:
            self._tell_stage1(strat, stage1, ctx)
        rows: list[DesignRow] = []
        results: list[ConfigResult] = []
        done: list[dict] = []

        def told(entry: dict, r: ConfigResult, mask=None) -> None:
            if mask is None:  # a replayed entry: its configuration's name, read once
                mask = ctx.mask(r.config)
            if budget is not None and isinstance(strat, BudgetStrategy):
                strat.tell(mask, r.mean, n_runs=len(r.per_seed))  # the runs behind the value
            else:
                strat.tell(mask, r.mean)
            rows.append(_design_row(entry["label"], r, mask, len(rows), ctx.fidelity(r.config), hand))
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
            for m, e, r in zip(masks, entries, evaluate(entries)):  # the asked mask, not re-read
                told(e, r, m)
        return DesignOutput(rows, results, self._active_learning(results))

    def _tell_stage1(self, strat: Strategy, stage1: Sequence[ConfigResult], ctx: PipelineContext) -> None:
        """Tell stage 1's A21 and A0 as measured: a budget in runs buys stage 2's new runs only.

        Without this the budget strategy's first two points (A21, A0) would be "spent" on runs
        stage 1 already trained. They count as 0 runs (the budget strategy) or raise the cap of
        configurations by as many (the others, whose budget is ``max_evals`` configurations).
        """
        known = [r for r in stage1 if r.config in (base_of(ctx.hand), "A0")]
        for r in known:
            mask = ctx.mask(r.config)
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


def _design_row(label: str, r: ConfigResult, m, order: int, fidelity: str, hand: str = "shadow") -> DesignRow:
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
