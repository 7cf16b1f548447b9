"""The report of a real (synthetic-evaluator) run of ``tactopt.analysis.pipeline``.

Checks that the loader reads the pipeline's stored schema (``tactopt.pipeline/1``) and that
the figures show the pipeline's own numbers.
"""

from __future__ import annotations

import numpy as np
import pytest

pipeline = pytest.importorskip("tactopt.analysis.pipeline")

from tactopt.report import build_report, load_report_data  # noqa: E402
from tactopt.report import builders as B  # noqa: E402
from tactopt.store import SQLiteStore  # noqa: E402


@pytest.fixture(scope="module")
def piped(tmp_path_factory):
    st = SQLiteStore(tmp_path_factory.mktemp("pipe") / "results.db")
    res = pipeline.run_pipeline(
        st, task="block", budget="smoke", evaluator="synthetic", seeds=(0, 1, 2), max_evals=14, n_bootstrap=30
    )
    return st, res.data


def test_loader_reads_the_pipeline_schema(piped):
    st, raw = piped
    d = load_report_data(st)
    assert d.pipeline_id == raw["id"] and d.synthetic and d.seeds == tuple(raw["seeds"])
    s1 = {c["config"]: c for c in raw["stage1"]["configs"]}
    assert list(d.stage1["config"]) == list(s1)
    for r in d.stage1.itertuples():
        assert r.mean == pytest.approx(s1[r.config]["mean_success"])
        assert r.normalized == pytest.approx(100 * s1[r.config]["P"])
        assert r.per_seed == pytest.approx([p["final_success"] for p in s1[r.config]["per_seed"]])
    assert list(d.designs["label"]) == [r["label"] for r in raw["design"]]
    assert list(d.groups["label"]) == ["D1", "D2", "D3", "D4", "D5", "D6"]
    assert len(d.epochs) > 0 and set(d.epochs["config"]) == set(s1)


def test_figures_show_the_pipeline_numbers(piped):
    st, raw = piped
    d = load_report_data(st)
    imp = B.importance_data(d.importance, synthetic=d.synthetic)
    want = [100 * c["normalized"] for c in raw["importance"]["channels"]]
    np.testing.assert_allclose(imp.normalized, want, atol=1e-9)
    perf = B.performance_data(d.verification, reference="A92")
    for i, task in enumerate(perf.tasks):
        for j, label in enumerate(perf.configs):
            v = raw["verification"][task].get(label)
            if v is not None:
                assert perf.normalized[i, j] == pytest.approx(100 * v["normalized"])
    cg = raw["cost_gap"]
    g = B.cost_gap_data(cg["budgets"], cg["performance"], cg["cost"], recommended=cg["recommended_budget"])
    np.testing.assert_allclose(g.gap, 100 * np.array(cg["gap"]), atol=1e-9)
    assert g.recommended == int(np.argmax(cg["gap"]))
    # learning curves: the store's epochs average to the pipeline's stored curve
    lc = B.learning_curve_data(d.epochs, ["A21"])
    np.testing.assert_allclose(lc.curves[0].mean, raw["stage1"]["configs"][4]["curve"]["mean"], atol=1e-9)


def test_report_of_the_pipeline(piped, tmp_path):
    st, raw = piped
    page = build_report(st, tmp_path).read_text()
    assert raw["id"] in page and 'id="synthetic-banner"' in page
    assert raw["cost_gap"]["recommended_config"] in page


def test_learning_curves_fall_back_on_the_pipeline_summary(piped, tmp_path):
    st, raw = piped
    # a result whose runs' epochs are not in the store (here: another training budget)
    st.put_meta("pipeline", "no-epochs", {**raw, "id": "no-epochs", "budget": "paper"})
    d = load_report_data(st, "no-epochs")
    assert d.epochs.empty
    build_report(st, tmp_path, pipeline_id="no-epochs")
    svg = (tmp_path / "figures" / "fig6a_learning_curves.svg").read_text()
    assert "no per-epoch metrics" not in svg and "A92" in svg and "n=3" in svg
