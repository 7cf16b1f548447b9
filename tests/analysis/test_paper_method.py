"""``method="paper"``: the paper's Sec. IV loop, Lasso settings and cost gap."""

import numpy as np
import pytest

from tactopt.analysis.asktell import importance_from_csv, suggest_from_csv
from tactopt.analysis.designs import b_design
from tactopt.analysis.paper import N_ACQUISITIONS, STD_THRESHOLD, STOP_CAP, STOP_STD, PaperStrategy
from tactopt.analysis.pipeline import run_pipeline
from tactopt.configs import mask_to_string
from tactopt.errors import InputError

B_LABELS = [f"B{i}" for i in range(1, 11)]


def test_paper_pipeline_runs_b_then_gp_and_stops_by_the_papers_rule(store):
    r = run_pipeline(
        store, method="paper", budget="smoke", seeds=(0,), n_bootstrap=10, verify_tasks=("block",)
    )
    d = r.data
    assert d["method"] == "paper" and "paper" in d["provenance"]["method"]
    labels = [x["label"] for x in d["design"]]
    _, B = b_design()
    assert labels[:10] == B_LABELS
    assert [x["mask"] for x in d["design"][:10]] == [mask_to_string(m) for m in B]
    c = labels[10:]
    assert c == [f"C{i}" for i in range(1, len(c) + 1)] and 1 <= len(c) <= N_ACQUISITIONS
    al = d["active_learning"]
    last_std = al["max_std_history"][-1][1]
    if al["stop_reason"] == STOP_CAP:
        assert len(c) == N_ACQUISITIONS and last_std >= STD_THRESHOLD
    else:
        assert al["stop_reason"] == STOP_STD and last_std < STD_THRESHOLD
    assert al["stop_detail"] == d["provenance"]["stage2_stop"]
    # every max std before the stop was at or above the threshold: the loop did not stop early
    assert all(s >= STD_THRESHOLD for _, s in al["max_std_history"][:-1])
    imp = d["importance"]
    assert imp["alpha"] == 0.001 and imp["classify"] == "sign"
    coef = {ch["name"]: ch["coef"] for ch in imp["channels"]}
    for ch in imp["channels"]:  # the paper's sign rule
        want = "beneficial" if ch["coef"] > 0 else "detrimental" if ch["coef"] < 0 else "redundant"
        assert ch["class"] == want
    assert set(imp["groups"]["D1"]["channels"]) == {n for n, v in coef.items() if v > 0}
    assert d["cost_gap"]["normalization"] == "max"
    pg = d["paper_cost_gap"]
    assert pg["tasks"] == ["block"]
    i = pg["labels"].index("A92")
    assert pg["performance"][i] == pytest.approx(1.0) and pg["cost"][i] == pytest.approx(1.0)
    gaps = dict(zip(pg["labels"], pg["gap"]))
    if pg["optimum"] is not None:
        assert gaps[pg["optimum"]] == max(gaps.values())


def test_default_method_is_unchanged_and_labelled(store):
    r = run_pipeline(store, budget="smoke", seeds=(0,), n_bootstrap=0, verify_tasks=("block",), max_evals=6)
    assert r.data["method"] == "default" and "paper_cost_gap" not in r.data
    assert r.data["design"][0]["label"] == "PB1" and r.data["cost_gap"]["normalization"] == "minmax"
    assert r.data["active_learning"]["stop_reason"] == "max_evals"


def test_paper_strategy_stops_on_std_and_never_before_b10():
    s = PaperStrategy(std_threshold=10.0, random_state=0)  # any GP is below a std of 10
    labels, B = b_design()
    for k, m in enumerate(B):
        assert not s.should_stop()  # B1..B10 come first, whatever the std
        (asked,) = s.ask(1)
        assert s.label(asked) == labels[k]
        s.tell(m, 0.1 + 0.01 * k)
    assert s.should_stop() and s.stop_reason == STOP_STD and s.ask(3)  # ask still works; caller stops


def test_paper_strategy_caps_at_ten_c_and_anchors_are_not_c():
    s = PaperStrategy(std_threshold=0.0, random_state=0)  # never below 0: only the cap stops it
    s.tell(np.ones(21, bool), 0.5)
    s.tell(np.zeros(21, bool), 0.3)
    rng = np.random.default_rng(0)
    while not s.should_stop():
        for m in s.ask(4):
            s.tell(m, float(rng.uniform(0.2, 0.5)))
    assert s.stop_reason == STOP_CAP and s.n_c == N_ACQUISITIONS and s.ask(1) == []
    assert s.label(np.ones(21, bool)) == "A21" and s.label(np.zeros(21, bool)) == "A0"


def test_suggest_paper_on_empty_csv_returns_b1_to_b10(tmp_path):
    p = tmp_path / "runs.csv"
    p.write_text("")
    out = suggest_from_csv(p, method="paper")
    _, B = b_design()
    assert [x["label"] for x in out["suggestions"]] == B_LABELS
    assert [x["mask"] for x in out["suggestions"]] == [mask_to_string(m) for m in B]
    assert out["method"] == "paper" and out["stop"] is False
    with pytest.raises(InputError, match="unknown method 'bogus'"):
        suggest_from_csv(p, method="bogus")


def test_importance_paper_uses_sign_rule(tmp_path):
    p = tmp_path / "runs.csv"
    _, B = b_design()
    rows = ["config,success"] + [f"{mask_to_string(m)},{0.1 + 0.03 * m[:4].sum() - 0.02 * m[8]}" for m in B]
    p.write_text("\n".join(rows) + "\n")
    out = importance_from_csv(p, n_bootstrap=0, method="paper", alpha=0.5)
    assert out["method"] == "paper" and out["classify"] == "sign"
    ref = importance_from_csv(p, n_bootstrap=0, alpha=0.001)
    assert [c["coef"] for c in out["channels"]] == pytest.approx([c["coef"] for c in ref["channels"]])


@pytest.mark.parametrize(
    "kw, field",
    [
        ({"strategy": "random"}, "strategy"),
        ({"max_evals": 5}, "max_evals"),
        ({"runs_budget": 12}, "runs_budget"),
    ],
)
def test_suggest_from_python_refuses_what_the_paper_fixes(tmp_path, kw, field):
    """The library refuses it (once, for the CLI too), naming the field, instead of ignoring it."""
    from tactopt.analysis.asktell import suggest_from_csv
    from tactopt.errors import FieldError

    with pytest.raises(FieldError) as e:
        suggest_from_csv(tmp_path / "runs.csv", method="paper", **kw)
    assert e.value.field == field and "does not apply to method 'paper'" in str(e.value)
