"""Stages ``verification`` (Sec. V-A: D1..D6 with the baselines on the verification tasks) and
``transfer`` (Sec. V-B: the same configurations trained on one task, deployed zero-shot on
another).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tactopt.analysis.landscape import COARSE_CHANNELS
from tactopt.analysis.result import VerificationRow
from tactopt.analysis.stages.base import PipelineContext, Stage
from tactopt.configs import mask_to_config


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

    def run(self, ctx: PipelineContext, groups: dict[str, np.ndarray], out: VerificationOutput | None = None):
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
