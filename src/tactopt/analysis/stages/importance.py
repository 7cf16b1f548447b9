"""Stage ``importance`` (Sec. IV-C, Eq. 4): Lasso on every A21 subset measured, and the D1..D6
groups it gives.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from tactopt.analysis import paper as paper_method
from tactopt.analysis.evaluators import ConfigResult
from tactopt.analysis.importance import LassoImportance, groups_to_dict, verification_groups
from tactopt.analysis.result import (
    BIAS_CORRECTED,
    ChannelImportance,
    Group,
    Importance,
    combine_fidelity,
)
from tactopt.analysis.stages.base import PipelineContext, Stage
from tactopt.analysis.stages.design import DesignOutput
from tactopt.hands import get_hand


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

    def run(self, ctx: PipelineContext, stage1, design: DesignOutput, corrected=None) -> ImportanceOutput:
        """The Lasso and D1..D6; with ``corrected`` the D-groups come from its effects.

        ``corrected`` is the retrain stage's fitted
        :class:`~tactopt.analysis.multifidelity.BiasCorrectedLinearModel` when its estimates
        are used (``retrains`` >= 2): its ``coef_`` are the channel effects on the retrained
        scale, the same units as the Lasso's, so Sec. V-A's thresholds apply unchanged. The
        Lasso is still fitted and shown: it is what the amortized data say alone.
        """
        h = get_hand(ctx.hand)
        by_conf = {r.config: r for r in stage1 if r.config in (h.base_config, "A0")}
        by_conf.update({r.config: r for r in design.results})
        X, y, g = [], [], []
        for i, (name, r) in enumerate(by_conf.items()):
            m = ctx.mask(name)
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
