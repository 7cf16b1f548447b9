import json

import numpy as np
import pytest

from tactopt.analysis.asktell import importance_from_csv, suggest_from_csv
from tactopt.analysis.csvio import RunsCSVError, read_runs_csv
from tactopt.analysis.designs import paper_initial_design, plackett_burman
from tactopt.analysis.evaluators import SyntheticEvaluator
from tactopt.analysis.landscape import SyntheticLandscape
from tactopt.analysis.pipeline import run_pipeline
from tactopt.configs import A21_CHANNELS, mask_to_config, mask_to_string

KW = dict(budget="smoke", n_bootstrap=20, verify_tasks=("block", "egg", "pen"))


def test_pipeline_runs_every_stage_and_stores_json(store):
    r = run_pipeline(store, strategy="plackett_burman", max_evals=24, **KW)
    d = store.get_meta("pipeline", r.id)
    assert d == json.loads(json.dumps(r.data))
    assert d["schema"] == "tactopt.pipeline/3" and d["provenance"]["synthetic"] is True
    assert d["schema_version"] == 3 and d["stage1"]["configs"][0]["fidelity"] == "synthetic"
    s1 = {c["config"]: c for c in d["stage1"]["configs"]}
    assert list(s1) == ["A92", "A62", "A39", "A29", "A21", "A0"]
    smax = max(c["mean_success"] for c in s1.values())
    assert s1["A21"]["P"] == pytest.approx(s1["A21"]["mean_success"] / smax)  # Eq. (1)
    assert len(s1["A21"]["curve"]["mean"]) == 60 and len(s1["A21"]["per_seed"]) == 3
    assert [x["label"] for x in d["design"]][:2] == ["PB1", "PB2"] and len(d["design"]) == 24
    imp = d["importance"]
    assert [c["name"] for c in imp["channels"]] == list(A21_CHANNELS)
    assert set(imp["groups"]) == {"D1", "D2", "D3", "D4", "D5", "D6"}
    assert imp["n_configs"] == 25  # 24 PB rows (PB24 is A0) + A21
    assert set(d["verification"]) == {"block", "egg", "pen"}
    assert d["verification"]["block"]["A92"]["normalized"] == pytest.approx(1.0)
    assert [(row["task"], row["comparison"]) for row in d["stats"]][:3] == [
        ("block", "A92 vs A21"),
        ("block", "A21 vs D1"),
        ("block", "D1 vs D6"),
    ]
    assert len(d["cost_gap"]["budgets"]) == 22 and 0 <= d["cost_gap"]["recommended_budget"] <= 21
    assert all(run.spec.evaluator == "synthetic" for run in store.runs())
    # the synthetic landscape's beneficial set: D1 should beat D6 clearly
    assert d["verification"]["block"]["D1"]["mean_success"] > d["verification"]["block"]["D6"]["mean_success"]


def test_uncertainty_pipeline_uses_paper_design(store):
    r = run_pipeline(store, strategy="uncertainty", max_evals=14, **{**KW, "verify_tasks": ("block",)})
    labels = [x["label"] for x in r.data["design"]]
    assert labels == ["A21", "A0"] + [f"B{i}" for i in range(1, 11)] + ["C1", "C2"]
    assert r.data["active_learning"]["max_std_history"]


def test_batched_uncertainty_pipeline_resumes(store, store_factory):
    kw = {**KW, "verify_tasks": ("block",)}
    land = SyntheticLandscape(seed=2)
    count = {"n": 0}

    def boom(spec):
        count["n"] += 1
        if count["n"] > 18 + 12 * 3 + 4:  # stage 1, the paper's 12, then inside the first batch
            raise Interrupted

    with pytest.raises(Interrupted):
        run_pipeline(
            store,
            evaluator=SyntheticEvaluator(store, land, on_evaluate=boom),
            strategy="uncertainty",
            max_evals=16,
            batch_size=2,
            **kw,
        )
    ev = SyntheticEvaluator(store, land)
    r = run_pipeline(store, evaluator=ev, strategy="uncertainty", max_evals=16, batch_size=2, **kw)
    clean_store = store_factory("clean")
    evc = SyntheticEvaluator(clean_store, land)
    c = run_pipeline(clean_store, evaluator=evc, strategy="uncertainty", max_evals=16, batch_size=2, **kw)
    assert [x["label"] for x in r.data["design"]][12:] == ["C1", "C2", "C3", "C4"]
    assert [x["config"] for x in r.data["design"]] == [x["config"] for x in c.data["design"]]
    assert ev.n_computed == evc.n_computed - (18 + 12 * 3 + 4)
    al = r.data["active_learning"]
    assert al["max_std_history"][0][0] == 12 and len(al["mean_std_history"]) == len(al["max_std_history"])


class Interrupted(Exception):
    pass


@pytest.mark.parametrize("k", [25, 80])  # inside stage 2, inside verification
def test_resume_after_interruption_redoes_nothing(store, store_factory, k):
    land = SyntheticLandscape(seed=1)
    count = {"n": 0}

    def boom(spec):
        count["n"] += 1
        if count["n"] > k:
            raise Interrupted

    ev1 = SyntheticEvaluator(store, land, on_evaluate=boom)
    with pytest.raises(Interrupted):
        run_pipeline(store, evaluator=ev1, strategy="d_optimal", max_evals=16, **KW)
    assert ev1.n_computed == k
    ev2 = SyntheticEvaluator(store, land)
    res = run_pipeline(store, evaluator=ev2, strategy="d_optimal", max_evals=16, **KW)
    clean_store = store_factory("clean")
    ev_clean = SyntheticEvaluator(clean_store, land)
    clean = run_pipeline(clean_store, evaluator=ev_clean, strategy="d_optimal", max_evals=16, **KW)
    assert ev2.n_computed == ev_clean.n_computed - k  # nothing finished is redone
    assert res.id == clean.id
    assert [x["config"] for x in res.data["design"]] == [x["config"] for x in clean.data["design"]]
    np.testing.assert_allclose(res.importance.coef_, clean.importance.coef_)
    assert store.get_meta("pipeline_state", res.id)["stage"] == "done"
    # a third run is pure read-back
    ev3 = SyntheticEvaluator(store, land)
    run_pipeline(store, evaluator=ev3, strategy="d_optimal", max_evals=16, **KW)
    assert ev3.n_computed == 0


def _write_runs(path, X, land, seeds=(0, 1), extra=""):
    lines = ["config,success,task,seed"]
    for m in X:
        for s in seeds:
            v = land.simulate("x", m.astype(float), int(m.sum()), "block", s, 100)["final_success"]
            lines.append(f"{mask_to_config(m).name},{v:.6f},block,{s}")
    path.write_text("\n".join(lines) + "\n" + extra)


def test_suggest_from_missing_or_empty_csv_gives_initial_design(tmp_path):
    for p in (tmp_path / "missing.csv", tmp_path / "empty.csv"):
        if p.name == "empty.csv":
            p.write_text("")
        out = suggest_from_csv(p, strategy="uncertainty")
        labels, X = paper_initial_design()
        assert [s["label"] for s in out["suggestions"]] == labels
        assert [s["mask"] for s in out["suggestions"]] == [mask_to_string(m) for m in X]
        assert out["stop"] is False and out["n_observations"] == 0
    assert (
        len(suggest_from_csv(tmp_path / "missing.csv", strategy="plackett_burman")["suggestions"]) == 24
    )  # capped by max_evals


def test_suggest_continues_after_observations(tmp_path):
    land = SyntheticLandscape(seed=0)
    labels, X = paper_initial_design()
    p = tmp_path / "runs.csv"
    _write_runs(p, X, land, extra="A92,0.5,block,0\n")
    out = suggest_from_csv(p, n=2, strategy="uncertainty")
    assert [s["label"] for s in out["suggestions"]] == ["C1", "C2"]
    assert out["n_configs"] == 12 and out["ignored_rows"][0]["config"] == "A92"
    assert out["max_std"] is not None and out["max_std"] > 0
    done = suggest_from_csv(p, strategy="random", max_evals=12)
    assert done["stop"] is True and done["suggestions"] == []
    with pytest.raises(ValueError, match="unknown strategy"):
        suggest_from_csv(p, strategy="bogus")


def test_importance_from_csv(tmp_path):
    land = SyntheticLandscape(seed=0)
    p = tmp_path / "runs.csv"
    _write_runs(p, plackett_burman(24), land)
    out = importance_from_csv(p, n_bootstrap=20)
    assert [c["name"] for c in out["channels"]] == list(A21_CHANNELS)
    for c in out["channels"]:
        assert set(c) >= {"name", "coef", "normalized", "class", "ci"} and len(c["ci"]) == 2
    pos = {c["name"] for c in out["channels"] if c["coef"] > 0}
    assert set(out["groups"]["D1"]) == pos and set(out["groups"]) == {f"D{i}" for i in range(1, 7)}
    assert out["n_configs"] == 24 and out["n_observations"] == 48
    json.dumps(out)


@pytest.mark.parametrize(
    "body,match",
    [
        ("config,success\nA21,0.5\nA21[Thumb2,Nope],0.4\n", r"row 2 \(line 3\).*bad 'config'"),
        ("config,success\nA21,abc\n", r"row 1 .*not a number"),
        ("config,success\nA21,1.5\n", r"row 1 .*outside \[0, 1\]"),
        ("config,success\n,0.5\n", r"row 1 .*empty 'config'"),
        ("config,success,seed\nA0,0.3,x\n", r"row 1 .*'seed'"),
        ("config,success\n0101,0.3\n", r"row 1 .*bad 'config'"),
        ("config,success\nA0,0.3,9\n", r"row 1 .*more fields"),
        ("cfg,success\nA0,0.3\n", r"missing column 'config'"),
    ],
)
def test_malformed_csv_rows(tmp_path, body, match):
    p = tmp_path / "runs.csv"
    p.write_text(body)
    with pytest.raises(RunsCSVError, match=match):
        read_runs_csv(p)
    with pytest.raises(ValueError, match=match):  # RunsCSVError is a ValueError
        importance_from_csv(p)


def test_csv_accepts_masks_and_filters_tasks(tmp_path):
    p = tmp_path / "runs.csv"
    p.write_text("config,success,task\n" + "1" * 21 + ",0.5,block\n" + "0" * 21 + ",0.3,egg\n")
    t = read_runs_csv(p)
    assert len(t) == 2 and t.masks[0].all() and not t.masks[1].any()
    assert len(read_runs_csv(p, task="egg")) == 1
    with pytest.raises(ValueError, match="several tasks"):
        importance_from_csv(p)
