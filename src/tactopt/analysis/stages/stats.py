"""Stage ``stats`` (Sec. IV-D): paired t-tests A92 vs A21, A21 vs D1, D1 vs D6 over seeds."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from tactopt.analysis.result import (
    StatRow,
    combine_fidelity,
)
from tactopt.analysis.stages.base import Stage
from tactopt.analysis.stages.verification import VerificationOutput
from tactopt.analysis.stats import DEFAULT_COMPARISONS, significance_table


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
