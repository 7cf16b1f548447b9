"""Stage ``stage1``, coarse pruning (Sec. IV-A, Eq. 1): A92, A62, A39, A29, A21, A0 and ``P = S
/ S_max``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from tactopt.analysis.evaluators import ConfigResult
from tactopt.analysis.result import (
    Curve,
    SeedRun,
    Stage1,
    Stage1Config,
)
from tactopt.analysis.stages.base import PipelineContext, Stage
from tactopt.store import Store


@dataclass
class CoarsePruning(Stage):
    """Stage 1: the coarse configurations on the main task, ``P = S / S_max`` (Eq. 1)."""

    task: str
    configs: tuple[str, ...]
    name = "stage1"

    def run(self, ctx: PipelineContext) -> tuple[list[ConfigResult], Stage1]:
        res = ctx.evaluate(self.configs, self.task)
        s_max = max(r.mean for r in res)
        rows = []
        for r in res:
            keys = tuple(p.key for p in r.per_seed)
            rows.append(
                Stage1Config(
                    config=r.config,
                    n_channels=ctx.n_channels(r.config),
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


def _curve(store: Store, keys: Sequence[str]) -> Curve:
    curves = [[e.get("test_success") for e in store.epochs(k)] for k in keys]
    curves = [c for c in curves if c]
    if not curves:
        return Curve()
    n = min(len(c) for c in curves)
    arr = np.array([[np.nan if v is None else v for v in c[:n]] for c in curves], dtype=float)
    return Curve(tuple(range(n)), tuple(np.nanmean(arr, 0).tolist()), tuple(np.nanstd(arr, 0).tolist()))
