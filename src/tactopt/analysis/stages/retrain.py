"""The retrain stage: a handful of full retrains chosen by the multi-fidelity strategy.

With ``--evaluator amortized --retrains K`` the pipeline runs this stage between stage 2 and
importance (issue 13 items 4 and 6):

1. :class:`~tactopt.analysis.multifidelity.MultiFidelityStrategy` is told every amortized
   estimate of stages 1 and 2 (``tell_amortized``);
2. it asks for ``K`` configurations (``A21`` and ``A0`` first, then the subsets that most
   reduce the uncertainty of the per-channel bias between the fidelities);
3. each is trained for real by the amortized evaluator's retraining fallback (the RL
   evaluator at the pipeline's budget and seeds, into the same store, so a retrained run
   is an ordinary ``rl`` run, deduplicated by its key) and told to the strategy;
4. the fitted :class:`~tactopt.analysis.multifidelity.BiasCorrectedLinearModel` gives the
   channel effects and predictions on the retrained scale, stored beside the amortized
   Lasso's as :class:`~tactopt.analysis.result.RetrainResult` (fidelity
   ``amortized+retrained``; each retrained row ``retrained``).

Resume: the configurations asked so far are the stage's ``state_dict``, saved before they
are trained; a resumed pipeline replays them (complete runs are read back from the store, an
interrupted one is trained again) and asks only for the rest.

The bias-corrected estimates are *used* (the report's and the CLI's ranking) when
``K >= MIN_RETRAINS``: with fewer than the two anchors the scale and offset between the
fidelities come from the prior, not from data, and the result says so. When used, they also
choose D1..D6 (``Importance.groups_from``) and draw the cost gap (``CostGapResult.scale``):
its ranking and every budget's predicted success are the model's, on the retrained scale,
and only retrained runs count as measured there. The D-groups are then evaluated and
t-tested as before (amortized, on the same episodes), and the verdict on whether the data
separate configurations stays the amortized data's: the amortized Lasso is kept beside.
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from tactopt.analysis.evaluators import ConfigResult, EvalRequest
from tactopt.analysis.multifidelity import (
    MIN_RETRAINS,
    BiasCorrectedLinearModel,
    MultiFidelityStrategy,
    make_retrain_strategy,
)
from tactopt.analysis.result import (
    BiasCorrectedChannel,
    Fidelity,
    Prediction,
    RetrainResult,
    RetrainRow,
    combine_fidelity,
)
from tactopt.analysis.stages.base import PipelineContext, Stage, subset_mask
from tactopt.configs import A21_CHANNELS, mask_to_config, mask_to_string
from tactopt.errors import InputError

log = logging.getLogger(__name__)

#: Normal quantile of the effects' intervals (95 %, two-sided).
Z95 = 1.959963984540054


@dataclass
class RetrainOutput:
    """What the retrain stage produced: the retrained results, the model and the section."""

    results: list[ConfigResult]
    model: BiasCorrectedLinearModel
    strategy: MultiFidelityStrategy
    section: RetrainResult


@dataclass
class Retrain(Stage):
    """Retrain ``retrains`` configurations chosen by the multi-fidelity strategy (see the module docstring)."""

    task: str
    retrains: int
    batch_size: int = 1
    random_state: int = 0
    strategy_name: str = "multifidelity"
    asked: list[dict] = field(default_factory=list)  # [{"label", "config"}] in the order asked
    name = "retrain"

    def state_dict(self) -> dict:
        return {"asked": [dict(e) for e in self.asked]} if self.asked else {}

    def load_state_dict(self, state: dict) -> None:
        self.asked = [dict(e) for e in state.get("asked", [])]

    def run(
        self, ctx: PipelineContext, stage1: Sequence[ConfigResult], design_results: Sequence[ConfigResult]
    ) -> RetrainOutput | None:
        """Ask, retrain and tell ``retrains`` configurations; None when ``retrains`` is 0."""
        if not self.retrains:
            return None
        retrain_ev = getattr(ctx.evaluator, "fallback", None)
        if retrain_ev is None:
            raise InputError(
                f"retrains: evaluator {getattr(ctx.evaluator, 'name', '?')!r} has no retraining fallback"
            )
        low: dict[str, ConfigResult] = {}
        for r in (*stage1, *design_results):
            if ctx.fidelity(r.config) == Fidelity.amortized and ctx.subset_mask(r.config) is not None:
                low[r.config] = r
        strat = make_retrain_strategy(
            self.strategy_name, max_evals=self.retrains, random_state=self.random_state
        )
        strat.tell_amortized([ctx.mask(c) for c in low], [r.mean for r in low.values()])
        done: list[tuple[dict, ConfigResult]] = []

        def retrain(entries: list[dict]) -> None:
            reqs = [
                EvalRequest(ctx.config(e["config"]), self.task, tuple(ctx.seeds), ctx.budget) for e in entries
            ]
            res = retrain_ev.evaluate(reqs)
            ctx.n_evaluations += len(res)
            for e, r in zip(entries, res):
                strat.tell(ctx.mask(r.config), r.mean)
                done.append((e, r))
                ctx.emit("evaluated", config=r.config, task=self.task, mean=r.mean, fidelity="retrained")

        if self.asked:  # replay (resume): finished runs are read back, an interrupted one retrained
            retrain([dict(e) for e in self.asked])
        while not strat.should_stop():
            # the anchors (A21, A0) in one batch: their choice depends on nothing measured
            n = max(self.batch_size, MIN_RETRAINS - strat.n_told)
            masks = strat.ask(n)
            if not masks:
                break
            entries = [{"label": strat.label(m), "config": mask_to_config(m).name} for m in masks]
            self.asked = [dict(e) for e, _ in done] + entries
            ctx.checkpoint()  # before training: a resumed pipeline asks nothing again
            retrain(entries)
        model = strat.model()
        return RetrainOutput([r for _, r in done], model, strat, self._section(ctx, strat, model, low, done))

    def _section(self, ctx, strat, model, low, done) -> RetrainResult:
        k = len(done)
        sd = np.sqrt(np.clip(np.diag(model.coef_cov_)[1:], 0.0, None))
        order = np.argsort(-model.coef_, kind="stable")
        rank_of = {int(j): i + 1 for i, j in enumerate(order)}
        channels = tuple(
            BiasCorrectedChannel(
                name=name,
                coef=float(model.coef_[j]),
                sd=float(sd[j]),
                ci=(float(model.coef_[j] - Z95 * sd[j]), float(model.coef_[j] + Z95 * sd[j])),
                amortized_coef=float(model.low_coef_[j]),
                bias=float(model.bias_coef_[j]),
                rank=rank_of[j],
            )
            for j, name in enumerate(A21_CHANNELS)
        )
        rows = []
        for e, r in done:
            m = ctx.mask(r.config)
            rows.append(
                RetrainRow(
                    label=e["label"],
                    config=r.config,
                    mask=mask_to_string(m),
                    n_channels=int(m.sum()),
                    mean_success=r.mean,
                    per_seed=tuple(r.successes.tolist()),
                    keys=tuple(p.key for p in r.per_seed),
                    amortized=low[r.config].mean if r.config in low else None,
                    predicted=float(model.predict(m[None])[0]),
                    fidelity=Fidelity.retrained,
                )
            )
        names = list(low)
        if names:
            mu, psd = model.predict(np.array([ctx.mask(c) for c in names], float), return_std=True)
        predictions = tuple(
            Prediction(config=c, amortized=low[c].mean, predicted=float(mu[i]), sd=float(psd[i]))
            for i, c in enumerate(names)
        )
        used = k >= MIN_RETRAINS
        labels = ", ".join(e["label"] for e, _ in done)
        if used:
            reason = (
                f"{k} retrains ({labels}) at budget {ctx.budget.name}, seeds {list(ctx.seeds)}: effects = "
                f"rho x amortized + a per-channel correction (rho {model.rho_:.2f})"
            )
        else:
            reason = (
                f"{k} retrain ({labels}) is below the {MIN_RETRAINS} (A21 and A0) that fix the scale and "
                "offset between the fidelities; the ranking is the amortized Lasso's"
            )
        return RetrainResult(
            strategy=strat.name,
            retrains=k,
            min_retrains=MIN_RETRAINS,
            used=used,
            reason=reason,
            n_amortized=len(low),
            intercept=float(model.intercept_),
            rho=float(model.rho_),
            tau=float(model.tau_),
            sigma=float(model.sigma_),
            channels=channels,
            ranking=tuple(A21_CHANNELS[j] for j in order),
            retrained=tuple(rows),
            predictions=predictions,
            fidelity=combine_fidelity([Fidelity.amortized, Fidelity.retrained]),
        )


def n_amortized_configs(stage1_configs: Sequence[str], n_stage2: int) -> int:
    """Distinct amortized configurations that stages 1 and 2 give the model at least.

    Stage 2's configurations are distinct among themselves, but its design may repeat stage
    1's A21 or A0, so only the larger of the two counts is certain.
    """
    return max(sum(subset_mask(c) is not None for c in stage1_configs), int(n_stage2))


__all__ = ["RetrainOutput", "Retrain", "n_amortized_configs"]
