"""`tactopt demo --retrains 2` end to end at the smoke budget: the conditioned source run, the
amortized pipeline, and two full retrains chosen by the multi-fidelity strategy (A21, A0)
stored as ordinary rl runs beside the amortized results; the result holds the bias-corrected
estimates, the report says which fidelity each number shows, and a re-run trains nothing.
Three smoke trainings in all (the real demo differs in its budget and episodes)."""

from __future__ import annotations

import tactopt.cli as cli
from tactopt.store import open_store


def _runs(st):
    return {r.key: (r.spec.evaluator, r.attempts, r.finished_at) for r in st.runs()}


def test_demo_with_two_retrains(tmp_path, monkeypatch, capsys):
    small = {**cli.DEMO, "budget": "smoke", "amortized": {**cli.DEMO["amortized"], "episodes": 50}}
    monkeypatch.setattr(cli, "DEMO", small)
    monkeypatch.chdir(tmp_path)
    argv = ["demo", "--store", "d.db", "--out", "rep", "--seed", "3", "-j", "1", "--retrains", "2"]
    rc = cli.main(argv)
    cap = capsys.readouterr()
    out = cap.out
    assert rc == 0, out + cap.err[-3000:]
    st = open_store("d.db")
    recs = list(st.runs())
    source = [r for r in recs if "conditioning" in (r.spec.params or {})]
    retrained = [r for r in recs if r.spec.evaluator == "rl" and "conditioning" not in (r.spec.params or {})]
    amort = [r for r in recs if r.spec.evaluator == "amortized"]
    assert len(source) == 1 and len(amort) >= 26
    # the two retrains: real training runs at the demo's budget and seed, in the same store
    assert sorted(r.spec.config for r in retrained) == ["A0", "A21"]
    assert all(
        r.spec.seed == 3 and r.spec.budget == "smoke" and r.state.value == "complete" for r in retrained
    )
    (pid,) = st.meta_keys("pipeline")
    d = st.get_meta("pipeline", pid)
    mf = d["retrain"]
    assert mf["retrains"] == 2 and mf["used"] is True and mf["fidelity"] == "amortized+retrained"
    by = {r.key: r for r in retrained}
    for row in mf["retrained"]:
        (key,) = row["keys"]
        assert row["fidelity"] == "retrained" and row["mean_success"] == by[key].result["final_success"]
        assert row["amortized"] is not None  # stage 1 evaluated A21 and A0 amortized too
    assert len(mf["channels"]) == 21 and len(mf["ranking"]) == 21
    assert d["importance"]["fidelity"] == "amortized"  # the Lasso stays on the amortized data
    assert "retrained configurations (2, fidelity retrained)" in " ".join(out.split())
    # used, the bias-corrected effects choose the D-groups and draw the cost gap; the CLI says so
    assert d["importance"]["groups_from"] == "bias-corrected" and d["cost_gap"]["scale"] == "bias-corrected"
    flat = " ".join(out.split())
    if "NO SIGNAL at budget" in flat:  # the demo's one screen ranks nothing (issue 24 item 3)
        assert "D-groups from" not in flat and "bias-corrected ranking" not in flat
    else:
        assert "D-groups from the bias-corrected channel effects (not this Lasso):" in flat
    page = (tmp_path / "rep" / "index.html").read_text()
    assert "Retrained configurations (2, multi-fidelity strategy)" in page
    assert "Fidelity: amortized + retrained." in page and "Fidelity: amortized." in page
    # a re-run reads everything back: no run trained or evaluated again
    before = _runs(st)
    rc = cli.main(argv)
    assert rc == 0, capsys.readouterr().err[-3000:]
    assert _runs(open_store("d.db")) == before
