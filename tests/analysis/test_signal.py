"""Never report noise as a finding (issue 13 item 7): the verdict, the guide, the CLI, the report."""

import json

import numpy as np
import pytest

from tactopt.analysis.costgap import cost_gap, cost_gap_from_dict
from tactopt.analysis.landscape import SyntheticLandscape, TaskProfile
from tactopt.analysis.pipeline import run_pipeline
from tactopt.analysis.signal import (
    EPOCHS_UNIT,
    PAPER_COMMAND,
    SEEDS_UNIT,
    SignalVerdict,
    assess_signal,
    next_steps,
    signal_from_result,
)
from tactopt.cli import main
from tactopt.configs import A21_CHANNELS

ZERO_CI = np.zeros((21, 2))


def checks(v: SignalVerdict) -> dict:
    return {c.name: c.passed for c in v.checks}


def test_all_zero_results_are_not_separable():
    v = assess_signal({"A92": [0.0] * 3, "A21": [0.0] * 3, "A0": [0.0] * 3}, importance_ci=ZERO_CI)
    assert not v.separable
    assert checks(v) == {
        "success_floor": False,
        "spread": False,
        "anchors": False,
        "configurations": False,
        "importance": False,
    }
    assert "NO SIGNAL" in v.summary and "every interval contains 0" in v.summary


def test_all_equal_nonzero_results_are_not_separable():
    v = assess_signal({c: [0.5, 0.5] for c in ("A92", "A21", "A0", "B1")}, importance_ci=ZERO_CI)
    assert not v.separable
    assert checks(v)["success_floor"] is True and checks(v)["spread"] is False
    assert checks(v)["anchors"] is False and checks(v)["configurations"] is False


def test_indistinguishable_anchors_block_a_recommendation():
    # success well above the floor, configurations differ a little by seed noise only
    rng = np.random.default_rng(3)
    succ = {c: 0.4 + 0.03 * rng.standard_normal(3) for c in ("A92", "A21", "A0", "B1", "B2")}
    ci = np.c_[np.full(21, -0.02), np.full(21, 0.02)]
    v = assess_signal(succ, importance_ci=ci)
    tests = next(c for c in v.checks if c.name == "anchors").values["tests"]
    assert all(t["p"] >= 0.05 for t in tests.values()) and set(tests) == {"A92 vs A0", "A21 vs A0"}
    assert checks(v)["configurations"] is False
    assert not v.separable and {c.name for c in v.failed} == {"anchors", "configurations"}


def test_importance_intervals_are_advisory_unless_required():
    succ = {"A92": [0.80, 0.82, 0.79], "A21": [0.70, 0.72, 0.71], "A0": [0.30, 0.32, 0.29]}
    ci = np.c_[np.full(21, -0.01), np.full(21, 0.03)]  # every interval contains 0
    v = assess_signal(succ, importance_ci=ci)
    assert v.separable and checks(v)["importance"] is False
    assert "every interval contains 0" in json.dumps(v.to_dict())  # shown as evidence
    strict = assess_signal(succ, importance_ci=ci, require_importance=True)
    assert not strict.separable and [c.name for c in strict.failed] == ["importance"]
    # intervals from seeds resampled with the design kept decide by themselves
    seeds = assess_signal(succ, importance_ci=ci, importance_resample="seeds")
    assert not seeds.separable and [c.name for c in seeds.failed] == ["importance"]
    assert assess_signal(succ, importance_ci=ci, importance_resample="configurations").separable


def test_clear_signal_is_separable_and_the_test_unit_is_named():
    succ = {"A92": [0.80, 0.82, 0.79], "A21": [0.70, 0.72, 0.71], "A0": [0.30, 0.32, 0.29]}
    ci = np.zeros((21, 2))
    ci[3] = [0.01, 0.05]
    v = assess_signal(succ, importance_ci=ci, channel_names=A21_CHANNELS)
    assert v.separable and all(checks(v).values())
    tests = next(c for c in v.checks if c.name == "anchors").values["tests"]
    assert tests["A92 vs A0"]["unit"] == SEEDS_UNIT and tests["A92 vs A0"]["n_a"] == 3
    assert A21_CHANNELS[3] in next(c for c in v.checks if c.name == "importance").values["excluding_zero"]
    assert SignalVerdict.from_dict(json.loads(json.dumps(v.to_dict()))) == v


def test_one_seed_falls_back_on_evaluation_epochs_and_says_so():
    succ = {"A92": [0.6], "A0": [0.2]}
    ep = {"A92": np.full((1, 50), 0.6) + np.linspace(-0.05, 0.05, 50), "A0": np.full((1, 50), 0.2)}
    v = assess_signal(succ, eval_epochs=ep)
    t = next(c for c in v.checks if c.name == "anchors").values["tests"]["A92 vs A0"]
    assert t["unit"] == EPOCHS_UNIT and t["n_a"] == 50 and t["p"] < 1e-6
    # without the epochs the anchors cannot be tested at all: the check is not counted
    v2 = assess_signal(succ)
    assert checks(v2)["anchors"] is None and checks(v2)["configurations"] is None and v2.separable


def test_cost_gap_withholds_its_recommendation():
    v = assess_signal({"A21": [0.0], "A0": [0.0]})
    order = np.arange(21)
    cg = cost_gap(order, lambda M: 0.1 + 0.01 * M.sum(1), signal=v)
    assert cg.withheld and cg.recommended_budget is None and cg.recommend(5) is None
    d = cg.to_dict()
    assert d["recommended_budget"] is None and d["recommended_config"] is None
    assert cg.optimum_budget == int(np.argmax(cg.gap))  # the numbers are still there
    assert cost_gap_from_dict(d).recommended_budget == cg.optimum_budget  # no verdict: not withheld
    assert cost_gap_from_dict(d, signal=v).withheld


def _flat(value: float, sigma_seed: float = 0.0) -> SyntheticLandscape:
    """A landscape on which no configuration differs from another."""
    return SyntheticLandscape(
        seed=0,
        n_beneficial=0,
        n_detrimental=0,
        n_overlap_pairs=0,
        n_random_pairs=0,
        sigma_seed=sigma_seed,
        sigma_epoch=0.0,
        info_bonus={"A92": 0.0, "A62": 0.0, "A39": 0.0, "A29": 0.0},
        rho=0.0,
        task_profiles={"block": TaskProfile(floor=value, cap=0.3)},
    )


def run(capsys, *args):
    rc = main([str(a) for a in args])
    cap = capsys.readouterr()
    return rc, cap.out, cap.err


KW = dict(budget="smoke", seeds=(0, 1), max_evals=14, verify_tasks=("block",), n_bootstrap=20)


@pytest.mark.parametrize("value", [0.0, 0.5])
def test_no_recommendation_from_all_zero_or_all_equal_results(capsys, tmp_path, value):
    from tactopt.report import build_report
    from tactopt.store import SQLiteStore

    db = tmp_path / "flat.db"
    st = SQLiteStore(db)
    r = run_pipeline(st, evaluator="synthetic", landscape=_flat(value), **KW)
    assert r.data["signal"]["separable"] is False
    assert r.data["cost_gap"]["recommended_budget"] is None
    assert r.data["cost_gap"]["recommended_config"] is None

    # what `tactopt pipeline` prints at its end
    from tactopt.report.text import print_pipeline_summary as _print_pipeline_summary

    capsys.readouterr()
    _print_pipeline_summary(r.result, str(db))
    out = capsys.readouterr().out
    assert "NO SIGNAL" in out and "no recommendation" in out and "cost-gap optimum" not in out
    flat = " ".join(out.replace("│", " ").split())  # the panel's border, out of the words
    assert "What would help:" in flat and "--method paper --task block --budget paper" in flat
    assert ("train longer" in flat) == (value == 0.0)  # only where nothing learned

    rc, out, err = run(capsys, "guide", "--store", db, "--sensors", "5")
    assert rc == 0, err
    assert "NO SIGNAL" in out and "no recommendation" in out
    assert "cost-effective optimum" not in out and "best within" not in out and " *" not in out
    rc, out, _ = run(capsys, "guide", "--store", db, "--format", "json", "--sensors", "5")
    d = json.loads(out)
    assert d["recommendation"] is None and d["cost_gap"]["recommended_budget"] is None
    assert d["signal"]["separable"] is False and d["signal"]["checks"]

    index = build_report(st, tmp_path / "rep")
    page = index.read_text()
    assert 'id="no-signal-banner"' in page and 'data-separable="false"' in page
    assert 'id="no-recommendation"' in page and "none: the data cannot separate configurations" in page
    assert 'class="rec"' not in page and "fig6c_hand_recommended" not in page
    assert "peaks at the recommended budget" not in page
    assert 'id="next-steps"' in page and "--budget paper --seeds 0,1,2" in page


def test_next_steps_follow_from_what_failed():
    zero = assess_signal({"A92": [0.0], "A21": [0.0], "A0": [0.0]}, importance_ci=ZERO_CI)
    steps = next_steps(zero, "rl", "quick", (0,))
    assert len(steps) == 3 and "train longer" in steps[0] and "budget 'quick'" in steps[0]
    assert "--seeds 0,1,2" in steps[1] and steps[2].endswith(PAPER_COMMAND)
    # several seeds, the paper's budget, a learned but flat landscape: nothing left to suggest
    flat = assess_signal({c: [0.5, 0.5, 0.5] for c in ("A92", "A21", "A0", "B1")}, importance_ci=ZERO_CI)
    assert not flat.separable and next_steps(flat, "rl", "paper", (0, 1, 2)) == ()
    # amortized: more episodes per configuration, a longer conditioned run
    (amort,) = [s for s in next_steps(flat, "amortized", "paper", (0, 1, 2))]
    assert "--amortized-episodes" in amort and "1/sqrt(episodes)" in amort
    clear = assess_signal({"A21": [0.6, 0.62, 0.61], "A0": [0.2, 0.21, 0.19]})
    assert clear.separable and next_steps(clear, "rl", "quick", (0,)) == ()


def test_importance_cli_says_so_on_an_all_zero_csv(capsys, tmp_path):
    p = tmp_path / "runs.csv"
    rows = ["config,success,seed", "A21,0.0,0", "A21,0.0,1", "A0,0.0,0", "A0,0.0,1"]
    rows += [f'"A21[{c}]",0.0,0' for c in A21_CHANNELS[:8]]
    p.write_text("\n".join(rows) + "\n")
    rc, out, err = run(capsys, "importance", "--runs", p, "--format", "table", "--n-bootstrap", "20")
    assert rc == 0, err
    assert "NO SIGNAL" in out and "NOT SEPARABLE FROM NOISE" in out
    rc, out, _ = run(capsys, "importance", "--runs", p, "--n-bootstrap", "20")
    assert json.loads(out)["signal"]["separable"] is False


def test_a_clear_signal_still_recommends(capsys, tmp_path):
    from tactopt.report import build_report
    from tactopt.store import SQLiteStore

    db = tmp_path / "clear.db"
    st = SQLiteStore(db)
    r = run_pipeline(st, evaluator="synthetic", landscape=0, **KW)
    sig = r.data["signal"]
    assert sig["separable"] is True, sig["summary"]
    rb = r.data["cost_gap"]["recommended_budget"]
    assert isinstance(rb, int) and r.data["cost_gap"]["gap"][rb] == max(r.data["cost_gap"]["gap"])
    rc, out, _ = run(capsys, "guide", "--store", db)
    assert rc == 0 and "cost-effective optimum" in out and "NO SIGNAL" not in out
    page = build_report(st, tmp_path / "rep").read_text()
    assert 'id="no-signal-banner"' not in page and 'class="rec"' in page and 'data-separable="true"' in page
    # Fig. 6b says how its classes were decided (issue 14 item 4)
    assert "bootstrap interval (seeds resampled, design kept): redundant when it contains 0" in page


def test_an_old_result_without_a_verdict_is_assessed_from_its_numbers():
    per_seed = [{"seed": 0, "final_success": 0.0}, {"seed": 1, "final_success": 0.0}]
    data = {
        "stage1": {"configs": [{"config": c, "per_seed": per_seed} for c in ("A92", "A21", "A0")]},
        "design": [{"config": "A21[Thumb1]", "per_seed": [0.0, 0.0]}],
        "importance": {"channels": [{"name": n, "ci": [0.0, 0.0]} for n in A21_CHANNELS]},
    }
    v = signal_from_result(data)
    assert not v.separable and checks(v)["anchors"] is False
    assert signal_from_result({"signal": v.to_dict()}) == v
