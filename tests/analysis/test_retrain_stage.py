"""The pipeline's retrain stage (``retrains=K``) on two synthetic fidelities: no training.

A stand-in for the amortized evaluator answers every A21 subset from one synthetic landscape
(the cheap fidelity) and hands retrains to its ``fallback``, a second landscape (the
expensive one), as the real evaluator hands them to the RL evaluator.
"""

from __future__ import annotations

import numpy as np
import pytest

from tactopt.analysis.evaluators import SyntheticEvaluator
from tactopt.analysis.landscape import SyntheticLandscape
from tactopt.analysis.multifidelity import MIN_RETRAINS
from tactopt.analysis.pipeline import Pipeline, PipelineConfig, PipelineConfigError, run_pipeline
from tactopt.analysis.result import PipelineResult
from tactopt.analysis.stages.base import subset_mask
from tactopt.store import open_store


class TwoFidelities:
    """Amortized-evaluator shape: A21 subsets from ``low``, the rest and retrains from ``fallback``."""

    name = "amortized"
    synthetic = False

    def __init__(self, store, on_retrain=None):
        self.low = SyntheticEvaluator(store, SyntheticLandscape(seed=1), log_epochs=False)
        self.fallback = SyntheticEvaluator(
            store, SyntheticLandscape(seed=2), log_epochs=False, on_evaluate=on_retrain
        )

    def amortizable(self, config, source_task=None):
        return source_task is None and subset_mask(config) is not None

    def evaluate(self, requests):
        return self.low.evaluate(requests)


def _config(retrains, **kw):
    return PipelineConfig(
        task="block",
        budget="smoke",
        evaluator="amortized",
        seeds=(0,),
        stage1_configs=("A21", "A0"),
        verify_baselines=("A21", "A0"),
        verify_tasks=("block",),
        n_bootstrap=10,
        retrains=retrains,
        **kw,
    )


def _retrained_runs(store):
    land = SyntheticLandscape(seed=2).id
    return [r for r in store.runs(state="complete") if (r.spec.params or {}).get("landscape") == land]


def test_retrains_are_chosen_trained_told_and_stored(tmp_path):
    st = open_store(tmp_path / "s.db")
    run = Pipeline(st, _config(3), TwoFidelities(st)).run()
    mf = run.result.retrain
    assert [r.label for r in mf.retrained] == ["A21", "A0", "M1"]
    assert mf.retrained[2].config not in ("A21", "A0") and mf.retrains == 3
    assert mf.used and mf.min_retrains == MIN_RETRAINS and mf.fidelity == "amortized+retrained"
    assert all(r.fidelity == "retrained" for r in mf.retrained)
    # each retrained value is the expensive fidelity's run; its amortized value the cheap one's
    runs = {r.spec.config: r.result["final_success"] for r in _retrained_runs(st)}
    assert len(runs) == 3
    for r in mf.retrained:
        assert r.mean_success == pytest.approx(runs[r.config]) and len(r.keys) == 1
    amort = {d.config: d.mean_success for d in run.result.design}
    amort.update({c.config: c.mean_success for c in run.result.stage1.configs})
    assert mf.retrained[0].amortized == pytest.approx(amort["A21"])
    # the bias-corrected effects are the model's, beside the amortized Lasso's
    assert len(mf.channels) == 21 and sorted(c.rank for c in mf.channels) == list(range(1, 22))
    assert mf.ranking[0] == min(mf.channels, key=lambda c: c.rank).name
    for c in mf.channels:
        assert c.ci[0] < c.coef < c.ci[1]
    assert {p.config for p in mf.predictions} == set(amort) and mf.n_amortized == len(amort)
    # the stored JSON reads back as the same typed section; a result without it stays readable
    back = PipelineResult.from_dict(run.data)
    assert back.retrain == mf
    d = dict(run.data)
    d.pop("retrain")
    assert PipelineResult.from_dict(d).retrain is None
    # a version-2 result, whose section had the strategy's name, reads as the stage's
    v2 = {**d, "schema": "tactopt.pipeline/2", "schema_version": 2, "multifidelity": run.data["retrain"]}
    assert (
        PipelineResult.from_dict(v2).retrain == mf and "multifidelity" in v2
    )  # the stored dict left as it is
    # the report says which fidelity each number shows
    from tactopt.report import build_report

    page = (build_report(st, tmp_path / "rep", pipeline_id=run.id)).read_text()
    assert "Retrained configurations (3, multi-fidelity strategy)" in page
    assert "Fidelity: amortized + retrained." in page and "fidelity retrained" in page
    assert "<b>Used for the ranking</b>" in page and mf.retrained[2].config in page


def test_below_the_minimum_the_result_says_why_not(tmp_path):
    st = open_store(tmp_path / "s.db")
    # through the Python API's run_pipeline, which passes retrains to the config
    kw = {k: getattr(_config(1), k) for k in ("stage1_configs", "verify_baselines", "verify_tasks")}
    run = run_pipeline(st, "block", "smoke", TwoFidelities(st), seeds=(0,), n_bootstrap=10, retrains=1, **kw)
    mf = run.result.retrain
    assert [r.label for r in mf.retrained] == ["A21"] and not mf.used
    assert f"below the {MIN_RETRAINS}" in mf.reason


def test_without_retrains_nothing_changes(tmp_path):
    st = open_store(tmp_path / "s.db")
    cfg = _config(0)
    run = Pipeline(st, cfg, TwoFidelities(st)).run()
    assert run.result.retrain is None and "retrain" not in run.data
    assert _retrained_runs(st) == []
    # the id of a study without retrains is what it was before the option existed
    assert "retrains" not in str(cfg.pipeline_id(TwoFidelities(st)))
    assert cfg.pipeline_id(TwoFidelities(st)) != _config(2).pipeline_id(TwoFidelities(st))


def test_an_interrupted_retrain_stage_resumes_without_redoing_finished_retrains(tmp_path):
    st = open_store(tmp_path / "s.db")
    computed = []

    def stop_at_third(spec):
        computed.append(spec.config)
        if len(computed) == 3:
            raise KeyboardInterrupt  # killed while training the third retrain

    with pytest.raises(KeyboardInterrupt):
        Pipeline(st, _config(4), TwoFidelities(st, on_retrain=stop_at_third)).run()
    first = list(computed)
    computed.clear()
    mf = (
        Pipeline(st, _config(4), TwoFidelities(st, on_retrain=lambda s: computed.append(s.config)))
        .run()
        .result.retrain
    )
    assert [r.label for r in mf.retrained] == ["A21", "A0", "M1", "M2"]
    # the two finished retrains are read back; the interrupted one and the last are trained
    assert first[:2] == [mf.retrained[0].config, mf.retrained[1].config]
    assert computed == [mf.retrained[2].config, mf.retrained[3].config]
    # and the same result as an uninterrupted study
    st2 = open_store(tmp_path / "t.db")
    ref = Pipeline(st2, _config(4), TwoFidelities(st2)).run().result.retrain
    assert [r.config for r in ref.retrained] == [r.config for r in mf.retrained]
    np.testing.assert_allclose([c.coef for c in ref.channels], [c.coef for c in mf.channels])


@pytest.mark.parametrize(
    "kw, needle",
    [
        ({"retrains": 2, "evaluator": "synthetic"}, "needs --evaluator amortized"),
        ({"retrains": 2, "evaluator": "rl"}, "needs --evaluator amortized"),
        ({"retrains": -1}, "non-negative"),
        ({"retrains": 25}, "more than the 24 stage-2 configurations"),
        ({"retrains": 2, "max_evals": 12}, "at least 22 amortized configurations"),
    ],
)
def test_config_refuses_retrains_it_cannot_run(kw, needle):
    base = dict(task="block", budget="smoke", evaluator="amortized", seeds=(0,))
    with pytest.raises(PipelineConfigError, match=needle) as e:
        PipelineConfig(**{**base, **kw})
    assert e.value.field == "retrains"


def test_used_bias_corrected_effects_choose_the_d_groups_and_draw_the_cost_gap(tmp_path):
    from tactopt.analysis.importance import groups_to_dict, ranking, verification_groups
    from tactopt.analysis.surrogate import masks_to_ints
    from tactopt.configs import A21_CHANNELS, config_to_mask, mask_to_config, resolve

    st = open_store(tmp_path / "s.db")
    run = Pipeline(st, _config(3), TwoFidelities(st)).run()
    res, mf = run.result, run.result.retrain
    assert mf.used
    coef = np.array([{c.name: c.coef for c in mf.channels}[n] for n in A21_CHANNELS])
    # D1..D6 are the bias-corrected effects' groups, not the amortized Lasso's (which differ here)
    assert res.importance.groups_from == "bias-corrected"
    want = {k: v["config"] for k, v in groups_to_dict(verification_groups(coef)).items()}
    assert {k: g.config for k, g in res.importance.groups.items()} == want
    lasso = {k: v["config"] for k, v in groups_to_dict(verification_groups(run.importance.coef_)).items()}
    assert lasso != want
    # and verification evaluated exactly those groups
    assert {lab: r.config for lab, r in res.verification["block"].items() if lab in want} == want
    # the cost gap follows the bias-corrected ranking; only retrained budgets count as measured
    cg = res.cost_gap
    assert cg.scale == "bias-corrected" and cg.fidelity == "amortized+retrained"
    order = ranking(coef)
    for k in range(22):
        m = np.zeros(21, bool)
        m[order[:k]] = True
        assert cg.configs[k] == mask_to_config(m).name
    retrained = {
        int(masks_to_ints(config_to_mask(resolve(r.config)))[0]): r.mean_success for r in mf.retrained
    }
    for config, source, success in zip(cg.configs, cg.source, cg.success):
        z = int(masks_to_ints(config_to_mask(resolve(config)))[0])
        if z in retrained:
            assert source == "measured" and success == pytest.approx(retrained[z])
        else:
            m = config_to_mask(resolve(config)).astype(float)
            assert source == "predicted"
            assert success == pytest.approx(np.clip(mf.intercept + m @ coef, 0, 1), abs=1e-9)
    assert cg.source[0] == cg.source[21] == "measured"  # A0 and A21, the anchors, were retrained
    # the four-fingered hands' groups are mapped from the same effects (Sec. V-C)
    from tactopt.analysis.crossrobot import four_finger_importance

    assert res.cross_robot.ranking_from == "bias-corrected"
    ff = four_finger_importance(coef)["groups"]
    assert {k: tuple(v) for k, v in ff.items()} == dict(res.cross_robot.groups)
    assert ff != four_finger_importance(run.importance.coef_)["groups"]
    back = PipelineResult.from_dict(run.data)
    assert back.importance.groups_from == "bias-corrected" and back.cost_gap.scale == "bias-corrected"
    assert back.cross_robot.ranking_from == "bias-corrected"
    # the report and the CLI say where the groups and the guide come from
    from tactopt.report import build_report

    page = (build_report(st, tmp_path / "rep", pipeline_id=run.id)).read_text()
    assert "Chosen by the bias-corrected channel effects" in page
    assert "they chose D1..D6 and draw the cost gap" in page
    assert "the bias-corrected model (retrained scale)" in page
    assert "mapped from the bias-corrected channel effects" in page


@pytest.mark.parametrize("retrains", [0, 1])
def test_without_used_retrains_the_groups_and_cost_gap_are_the_lassos(tmp_path, retrains):
    from tactopt.analysis.importance import groups_to_dict, verification_groups
    from tactopt.configs import mask_to_config

    st = open_store(tmp_path / "s.db")
    run = Pipeline(st, _config(retrains), TwoFidelities(st)).run()
    res = run.result
    assert res.importance.groups_from is None and res.cost_gap.scale is None
    assert "groups_from" not in run.data["importance"] and "scale" not in run.data["cost_gap"]
    from tactopt.analysis.crossrobot import four_finger_importance

    assert res.cross_robot.ranking_from is None and "ranking_from" not in run.data["cross_robot"]
    ff = four_finger_importance(run.importance.coef_)["groups"]
    assert {k: tuple(v) for k, v in ff.items()} == dict(res.cross_robot.groups)
    want = {k: v["config"] for k, v in groups_to_dict(verification_groups(run.importance.coef_)).items()}
    assert {k: g.config for k, g in res.importance.groups.items()} == want
    order = run.importance.ranking_
    for k in range(22):
        m = np.zeros(21, bool)
        m[order[:k]] = True
        assert res.cost_gap.configs[k] == mask_to_config(m).name
