"""Stage ``cost_gap`` (Sec. VI-G): the performance-cost gap per sensor budget, gated by the
signal verdict.
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from tactopt.analysis import paper as paper_method
from tactopt.analysis.costgap import CostGap, cost_gap
from tactopt.analysis.evaluators import ConfigResult
from tactopt.analysis.importance import ranking
from tactopt.analysis.result import (
    BIAS_CORRECTED,
    CostGapResult,
    Fidelity,
    combine_fidelity,
)
from tactopt.analysis.signal import SignalVerdict, anchor_pairs, assess_signal
from tactopt.analysis.stages.base import PipelineContext, Stage
from tactopt.analysis.stages.design import DesignOutput
from tactopt.analysis.stages.importance import ImportanceOutput
from tactopt.analysis.surrogate import masks_to_ints
from tactopt.hands import get_hand

log = logging.getLogger(__name__)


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
        ctx: PipelineContext,
        stage1,
        design: DesignOutput,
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
        measured = {int(masks_to_ints(ctx.mask(n))[0]): v for n, v in measured_main.items()}
        # issue 13 item 7: never report noise as a finding; the verdict gates the recommendation
        main_results = [*stage1, *design.results]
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
                {lab: ctx.n_channels(c) for lab, c in zip(ver.labels, ver.configs)},
            )
            if not signal.separable:  # never report noise as a finding
                paper_gap["optimum"] = paper_gap["optimum_config"] = None
        return CostGapOutput(cg, section, signal, paper_gap)
