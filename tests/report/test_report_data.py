"""The report reads exactly PipelineResult: fidelity per figure, stored v1 results, derived rows."""

from __future__ import annotations

import json
import re
from datetime import timedelta
from pathlib import Path

import numpy as np
import pytest

from tactopt.configs import A21_CHANNELS
from tactopt.report import ReportError, build_report, load_report_data
from tactopt.report import data as D
from tactopt.store import RunSpec, SQLiteStore

from .conftest import PIPELINE_ID, build_fixture_store

V1 = Path(__file__).parents[1] / "analysis" / "data" / "pipeline_v1.json"


def _captions(page: str) -> list[str]:
    return re.findall(r"<figcaption>(.*?)</figcaption>", page, flags=re.S)


def test_every_figure_caption_names_its_fidelity(report_dir, tmp_path):
    caps = _captions((report_dir / "index.html").read_text())
    assert len(caps) >= 6 and all("Fidelity: SYNTHETIC." in c for c in caps)
    st = build_fixture_store(tmp_path / "rl.db", synthetic=False)
    page = build_report(st, tmp_path / "out").read_text()
    caps = _captions(page)
    assert len(caps) >= 6 and all("Fidelity: retrained." in c for c in caps) and "SYNTHETIC" not in page
    assert "Fidelity: retrained." in page.split('class="sig-table"')[1]  # Table I too


def _store_with_v1(path, evaluator: str = "synthetic") -> SQLiteStore:
    st = SQLiteStore(path)
    rec = st.submit(RunSpec("block", "A21", 0, "smoke", evaluator=evaluator))
    st.claim(rec.key, "t")
    st.complete(rec.key, {"final_success": 0.5, "eval_successes": [0.5] * 50})
    raw = json.loads(V1.read_text())
    st.put_meta("pipeline", raw["id"], {**raw, "evaluator": evaluator})
    return st


def test_a_result_stored_by_the_previous_schema_is_reported(tmp_path):
    st = _store_with_v1(tmp_path / "v1.db")
    d = load_report_data(st)
    assert d.result.schema_version == 3 and set(D.figure_fidelity(d).values()) - {"unknown"} == {"SYNTHETIC"}
    assert d.tasks == ("block", "egg")  # the transfer target joins the verified tasks
    page = build_report(st, tmp_path / "out").read_text()
    assert d.pipeline_id in page and "tactopt.pipeline/3" in page


def test_amortized_figures_say_which_parts_were_retrained(tmp_path):
    d = load_report_data(_store_with_v1(tmp_path / "am.db", evaluator="amortized"))
    fid = D.figure_fidelity(d)
    assert fid["fig6a"] == "amortized + retrained"  # A92..A29 are outside the A21 base
    assert fid["fig6b"] == "amortized" and fid["fig5b"] == "amortized + retrained"  # transfer rows


def test_a_result_in_another_spelling_is_refused_naming_the_field(tmp_path):
    st = _store_with_v1(tmp_path / "bad.db")
    raw = st.get_meta("pipeline", json.loads(V1.read_text())["id"])
    raw["designs"] = raw.pop("design")  # a spelling nothing writes
    st.put_meta("pipeline", "other", raw)
    with pytest.raises(ReportError, match=r"'other'.*result\.design is missing"):
        load_report_data(st, "other")


def test_guide_rows_follow_the_ranking(fixture_store):
    d = load_report_data(fixture_store, PIPELINE_ID)
    rows = D.guide_rows(d)
    assert [g.budget for g in rows] == list(range(22))
    assert all(len(g.channels) == g.budget for g in rows)
    first = rows[1].channels[0]
    assert rows[1].change == f"+{first}" and rows[0].change == ""
    assert set(rows[-1].channels) == set(A21_CHANNELS)
    cg = d.cost_gap
    np.testing.assert_allclose([g.gap for g in rows], 100 * np.array(cg.gap))


def test_timestamps_are_datetimes(fixture_store):
    d = load_report_data(fixture_store, PIPELINE_ID)
    recs = fixture_store.runs(state="complete")
    want = sum(max(r.finished_at - r.started_at, 0.0) for r in recs)
    got = D.runs_wall_time(d.runs)
    assert isinstance(got, timedelta) and got.total_seconds() == pytest.approx(want, abs=1e-3)
    assert d.provenance.finished_at - d.provenance.started_at == timedelta(minutes=1)
    assert str(d.runs["started_at"].dtype).startswith("datetime64")


@pytest.mark.parametrize("stored", [None, "shadow"])
def test_the_report_reads_the_study_hand_from_the_result(tmp_path, stored):
    """Every "which hand" of the report is PipelineResult.hand_name: a result naming the
    Shadow Hand (or none, as older ones) is reported as the Shadow's (A92 the 100 %, A21 drawn)."""
    st = build_fixture_store(tmp_path / "s.db")
    raw = st.get_meta("pipeline", PIPELINE_ID)
    st.put_meta("pipeline", PIPELINE_ID, {**raw, "hand": stored})
    d = load_report_data(st)
    assert D.pipeline_hand(d).name == "shadow" and D.hand_channels(d) == A21_CHANNELS
    page = build_report(st, tmp_path / "out").read_text()
    assert "in % of the reference (A92 where evaluated" in page
    assert (tmp_path / "out" / "figures" / "fig6c_hand_A21.png").exists()
    assert "shadow hand" not in page
