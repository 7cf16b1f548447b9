"""The synthetic pipeline's result, pinned: a refactor that changes what a study computes fails here.

Two studies run end to end on the SYNTHETIC evaluator (known answer, no training): tactopt's
default method with a transfer pair, and the paper's protocol (``method="paper"``). Each
result (``PipelineResult.to_json()``) is compared with the file committed under
``data/pinned/``: every key, string, integer, boolean and list length exactly, every float to
a relative 1e-6 (a different BLAS kernel on another CPU may change the last bits of a GP or
Lasso fit; it must not change a choice). Only the clock fields (``started_at``,
``finished_at``, ``wall_time_s``) are left out.

After an intended change of results, rewrite the files and review their diff::

    TACTOPT_REPIN=1 .venv/bin/python -m pytest tests/analysis/test_pipeline_pinned.py
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path

import pytest

from tactopt.analysis import pipeline
from tactopt.store import SQLiteStore

PINNED = Path(__file__).parent / "data" / "pinned"
CLOCK = {"started_at", "finished_at", "wall_time_s"}
STUDIES = {
    "default_transfer": dict(transfer=[("block", "egg")], max_evals=14),
    "paper": dict(method="paper"),  # its own stage-2 budget (a max_evals given is refused)
}


def _strip(o):
    if isinstance(o, dict):
        return {k: _strip(v) for k, v in o.items() if k not in CLOCK}
    if isinstance(o, list):
        return [_strip(v) for v in o]
    return o


def _differences(got, want, path="$") -> list[str]:
    """Where ``got`` differs from ``want``: exact for all but floats (relative 1e-6)."""
    if isinstance(want, dict):
        if not isinstance(got, dict) or set(got) != set(want):
            extra = sorted(set(got) - set(want)) if isinstance(got, dict) else got
            missing = sorted(set(want) - set(got)) if isinstance(got, dict) else None
            return [f"{path}: keys differ (new {extra}, gone {missing})"]
        return [d for k in want for d in _differences(got[k], want[k], f"{path}.{k}")]
    if isinstance(want, list):
        if not isinstance(got, list) or len(got) != len(want):
            return [f"{path}: a list of {len(want)} became {got!r:.80}"]
        return [d for i, (g, w) in enumerate(zip(got, want)) for d in _differences(g, w, f"{path}[{i}]")]
    if isinstance(want, float) and isinstance(got, (int, float)) and not isinstance(got, bool):
        same = math.isclose(got, want, rel_tol=1e-6, abs_tol=1e-12) or (math.isnan(got) and math.isnan(want))
        return [] if same else [f"{path}: {got!r} != {want!r}"]
    return [] if (type(got), got) == (type(want), want) else [f"{path}: {got!r} != {want!r}"]


@pytest.mark.parametrize("name", sorted(STUDIES))
def test_synthetic_pipeline_result_is_pinned(name, tmp_path):
    st = SQLiteStore(tmp_path / "results.db")
    run = pipeline.run_pipeline(
        st,
        task="block",
        budget="smoke",
        evaluator="synthetic",
        seeds=(0, 1, 2),
        n_bootstrap=30,
        **STUDIES[name],
    )
    got = _strip(json.loads(run.result.to_json()))
    path = PINNED / f"{name}.json"
    if os.environ.get("TACTOPT_REPIN"):
        path.write_text(json.dumps(got, indent=1, sort_keys=True) + "\n")
    want = json.loads(path.read_text())
    diffs = _differences(got, want)
    assert not diffs, f"{len(diffs)} differences from {path.name}, first: " + "; ".join(diffs[:5])


def test_the_comparison_can_fail():
    want = {"a": [1, 2.0, "x"], "b": {"c": True}}
    assert _differences(want, want) == []
    assert _differences({"a": [1, 2.0 + 1e-9, "x"], "b": {"c": True}}, want) == []  # float noise
    assert _differences({"a": [1, 2.1, "x"], "b": {"c": True}}, want) == ["$.a[1]: 2.1 != 2.0"]
    assert _differences({"a": [1, 2.0], "b": {"c": True}}, want)[0].startswith("$.a: a list of 3")
    assert _differences({"a": [1, 2.0, "x"], "b": {"c": 1}}, want) == ["$.b.c: 1 != True"]
    assert _differences({"a": [1, 2.0, "x"]}, want)[0].startswith("$: keys differ")
