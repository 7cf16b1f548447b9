"""The Lasso table the pipeline and `importance` print: one uncertainty rule per table.

Issue 24 item 3: the demo said "0 of 21 channels have a 95% bootstrap interval excluding 0"
and its class column called 8 channels beneficial, from the least-squares posterior. Now the
interval column is shown only when it decided the classes, and under NO SIGNAL no class is.
"""

from __future__ import annotations

import io

from rich.console import Console

from tactopt.analysis.result import ChannelImportance
from tactopt.report.text import importance_table as _importance_table

CH = [
    ChannelImportance("Ring2", 0.03, 1.0, "beneficial", (0.01, 0.05), 1),
    ChannelImportance("Palm", -0.01, -0.3, "redundant", (-0.04, 0.02), 2),
]


def _text(table) -> str:
    buf = io.StringIO()
    Console(file=buf, width=200, color_system=None).print(table)
    return " ".join(buf.getvalue().split())  # words, whatever rich wraps


def test_interval_rule_shows_the_interval_that_decided_the_class():
    t = _text(_importance_table(CH, noise=False, rule="interval"))
    assert "95% CI" in t and "[+0.0100, +0.0500]" in t
    assert "beneficial" in t and "from the 95% bootstrap interval shown" in t


def test_posterior_rule_shows_no_bootstrap_interval():
    t = _text(_importance_table(CH, noise=False, rule="posterior"))
    assert "95% CI" not in t and "beneficial" in t and "least-squares posterior" in t


def test_no_signal_withholds_every_class():
    t = _text(_importance_table(CH, noise=True, rule="posterior"))
    assert "NOT SEPARABLE FROM NOISE" in t and "classes withheld" in t
    assert "beneficial" not in t and "redundant" not in t and "Ring2" in t
