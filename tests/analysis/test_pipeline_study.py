"""The typed pipeline study: PipelineConfig, stage state for resume, PipelineResult's JSON."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from tactopt.analysis.evaluators import SyntheticEvaluator
from tactopt.analysis.landscape import SyntheticLandscape
from tactopt.analysis.pipeline import Pipeline, PipelineConfig, PipelineConfigError, run_pipeline
from tactopt.analysis.result import SCHEMA, PipelineResult, ResultSchemaError, migrate
from tactopt.analysis.strategies import make_strategy
from tactopt.errors import InputError
from tactopt.method import Method

#: A result written by the code before the typed result (tactopt.pipeline/1), as stored:
#: run_pipeline(budget="smoke", seeds=(0, 1), verify_tasks=("block",), transfer=[("block",
#: "egg")], max_evals=14, n_bootstrap=10) on the synthetic evaluator, landscape seed 0.
V1 = Path(__file__).parent / "data" / "pipeline_v1.json"
V1_CONFIG = dict(
    budget="smoke",
    seeds=(0, 1),
    verify_tasks=("block",),
    transfer=(("block", "egg"),),
    max_evals=14,
    n_bootstrap=10,
)
KW = dict(budget="smoke", n_bootstrap=10, verify_tasks=("block",), seeds=(0, 1))


def _v1() -> dict:
    return json.loads(V1.read_text())


# -- PipelineConfig ----------------------------------------------------------------------------


@pytest.mark.parametrize(
    "bad, field",
    [
        (dict(batch_size=0), "batch_size"),
        (dict(budget="nope"), "budget"),
        (dict(seeds=()), "seeds"),
        (dict(seeds=("a",)), "seeds"),
        (dict(transfer=(("block",),)), "transfer"),
        (dict(strategy="nope"), "strategy"),
        (dict(method="nope"), "method"),
        (dict(max_evals=0), "max_evals"),
        (dict(n_bootstrap=-1), "n_bootstrap"),
        (dict(stage1_configs=("A999",)), "stage1_configs"),
        (dict(method="paper", verify_baselines=("A21",)), "method"),
    ],
)
def test_config_errors_name_the_field(bad, field):
    with pytest.raises(PipelineConfigError) as e:
        PipelineConfig(**bad)
    assert e.value.field == field and str(e.value).startswith(f"{field}:")
    assert isinstance(e.value, InputError)


def test_a_budget_the_evaluator_cannot_run_is_refused_before_the_store_is_touched(store, monkeypatch):
    import tactopt.analysis.evaluators as E

    monkeypatch.setattr(E, "SYNTHETIC_EPOCHS", {"smoke": 60})  # a preset without a synthetic twin
    monkeypatch.setattr("tactopt.analysis.pipeline.SYNTHETIC_EPOCHS", E.SYNTHETIC_EPOCHS)
    with pytest.raises(PipelineConfigError, match="^budget: 'quick' has no synthetic counterpart"):
        run_pipeline(store, budget="quick", evaluator="synthetic")
    assert store.meta_keys("pipeline_state") == [] and store.runs() == []
    PipelineConfig(budget="quick", evaluator="rl")  # a preset the rl evaluator trains


def test_config_round_trips_and_paper_fixes_its_settings():
    from tactopt.analysis.costgap import CostModel

    cfg = PipelineConfig(
        task="egg", seeds=[3, 4], transfer=[["block", "pen"]], cost_model=CostModel(exponent=2.0)
    )
    assert cfg.seeds == (3, 4) and cfg.transfer == (("block", "pen"),)
    assert PipelineConfig.from_dict(json.loads(json.dumps(cfg.to_dict()))) == cfg
    with pytest.raises(PipelineConfigError, match="^nope:"):
        PipelineConfig.from_dict({"nope": 1})
    paper = PipelineConfig(method="paper")
    assert paper.method is Method.paper and paper.strategy == "paper" and paper.alpha == 0.001


#: Hard-coded regression values: the ids these configurations had with the code before the
#: hand defaults became None (commit af2930f, where the fields' defaults were the Shadow's
#: values and another hand's were swapped in by comparing against them), computed with it.
OLD_IDS = {"shadow": "p-4f0827db840d", "paper": "p-4c3b0345f60d", "allegro-rl": "p-17fad178f0e8"}


def test_hand_defaults_fill_in_the_fields_left_at_none_and_keep_the_ids():
    from tactopt.analysis.pipeline import STAGE1_CONFIGS, VERIFY_BASELINES, make_pipeline_evaluator

    ev = SyntheticEvaluator(None, SyntheticLandscape(seed=0))
    cfg = PipelineConfig()
    assert (cfg.stage1_configs, cfg.verify_baselines, cfg.verify_tasks) == (
        STAGE1_CONFIGS,
        VERIFY_BASELINES,
        ("block", "egg", "pen"),
    )
    assert cfg.pipeline_id(ev) == OLD_IDS["shadow"]
    explicit = dict(
        stage1_configs=STAGE1_CONFIGS, verify_baselines=VERIFY_BASELINES, verify_tasks=cfg.verify_tasks
    )
    assert PipelineConfig(**explicit) == cfg  # the Shadow's defaults typed out: the same study
    assert PipelineConfig(method="paper").pipeline_id(ev) == OLD_IDS["paper"]
    assert PipelineConfig(method="paper", **explicit).pipeline_id(ev) == OLD_IDS["paper"]
    allegro = PipelineConfig(hand="allegro", task="allegro-cube", evaluator="rl")
    assert (allegro.stage1_configs, allegro.verify_baselines, allegro.verify_tasks) == (
        ("A17", "A0"),
        ("A17", "A0"),
        ("allegro-cube",),
    )
    assert allegro.pipeline_id(make_pipeline_evaluator(allegro, None)) == OLD_IDS["allegro-rl"]
    assert PipelineConfig.from_dict(allegro.to_dict()) == allegro


@pytest.mark.parametrize(
    "given, field, offender",
    [
        (dict(stage1_configs=("A92", "A62", "A39", "A29", "A21", "A0")), "stage1_configs", "A92"),
        (dict(verify_baselines=("A92", "A21", "A0")), "verify_baselines", "A92"),
        (dict(verify_tasks=("block", "egg", "pen")), "verify_tasks", "block"),
    ],
)
def test_the_shadow_defaults_given_for_another_hand_are_refused_not_replaced(given, field, offender):
    with pytest.raises(PipelineConfigError, match=f"^{field}:.*'{offender}'") as e:
        PipelineConfig(hand="allegro", task="allegro-cube", **given)
    assert e.value.field == field


def test_config_keeps_the_ids_of_stored_results():
    cfg = PipelineConfig(**V1_CONFIG)
    ev = SyntheticEvaluator(None, SyntheticLandscape(seed=0))
    assert cfg.pipeline_id(ev) == _v1()["id"]


# -- PipelineResult ----------------------------------------------------------------------------


def test_a_stored_v1_result_reads_with_fidelity_and_datetimes():
    raw = _v1()
    r = PipelineResult.from_dict(raw)
    assert raw["schema"] == "tactopt.pipeline/1"  # the stored dict is left as it was
    assert r.schema == SCHEMA and r.schema_version == 3 and r.id == raw["id"]
    assert r.stage1.fidelity == r.importance.fidelity == r.cost_gap.fidelity == "synthetic"
    assert {row.fidelity for by in r.verification.values() for row in by.values()} == {"synthetic"}
    assert (
        r.verification["egg"]["D1"].source_task == "block"
        and r.verification["block"]["D1"].source_task is None
    )
    assert r.provenance.finished_at.timestamp() == pytest.approx(raw["provenance"]["finished_at"])
    assert r.provenance.finished_at >= r.provenance.started_at and r.provenance.finished_at.tzinfo
    assert [c.config for c in r.stage1.configs] == [c["config"] for c in raw["stage1"]["configs"]]
    assert [c.cls for c in r.importance.channels] == [c["class"] for c in raw["importance"]["channels"]]
    # every v1 field survives: the v2 dict minus what v2 added is the v1 dict
    d = r.to_dict()
    for k in ("id", "stage1", "design", "importance", "stats", "cost_gap"):
        assert _strip(d[k]) == raw[k], k


def _strip(o):
    if isinstance(o, dict):
        return {k: _strip(v) for k, v in o.items() if k != "fidelity"}
    if isinstance(o, list):
        return [_strip(v) for v in o]
    return o


def test_json_round_trip():
    r = PipelineResult.from_dict(_v1())
    back = PipelineResult.from_json(r.to_json())
    assert back == r and back.to_dict() == r.to_dict()
    assert json.loads(r.to_json())["schema"] == SCHEMA


def test_v1_amortized_result_says_which_rows_were_retrained():
    raw = {**_v1(), "evaluator": "amortized"}
    r = PipelineResult.from_dict(raw)
    fid = {c.config: c.fidelity for c in r.stage1.configs}
    assert fid["A92"] == fid["A29"] == "retrained" and fid["A21"] == fid["A0"] == "amortized"
    assert r.stage1.fidelity == "amortized+retrained"
    assert r.verification["egg"]["D1"].fidelity == "retrained"  # a transfer: retrained on block
    assert r.verification["block"]["D1"].fidelity == "amortized"


def test_unreadable_results_name_what_is_wrong():
    with pytest.raises(ResultSchemaError, match="tactopt.pipeline/9"):
        PipelineResult.from_dict({**_v1(), "schema": "tactopt.pipeline/9"})
    raw = migrate(_v1())
    del raw["stage1"]["configs"][0]["mean_success"]
    with pytest.raises(ResultSchemaError, match=r"stage1\.configs\[0\]\.mean_success is missing"):
        PipelineResult.from_dict(raw)


def test_the_pipeline_writes_what_the_type_reads(store):
    run = run_pipeline(store, max_evals=13, **KW)
    stored = store.get_meta("pipeline", run.id)
    assert stored == run.data and PipelineResult.from_dict(stored) == run.result
    assert run.result.cross_robot.groups["D1"] and len(run.result.cross_robot.channels) == 17
    assert {s.fidelity for s in run.result.stats} == {"synthetic"}


# -- stage state (resume) ------------------------------------------------------------------------


def test_strategy_state_dict_continues_the_same_proposals():
    a = make_strategy("d_optimal", max_evals=10, random_state=3)
    for m in a.ask(4):
        a.tell(m, float(m.sum()) / 21)
    a.ask(1)  # pending
    b = make_strategy("d_optimal", max_evals=10, random_state=3)
    b.load_state_dict(json.loads(json.dumps(a.state_dict())))
    assert b.n_told == a.n_told and b.state_dict() == a.state_dict()
    np.testing.assert_array_equal(np.array(a.ask(2)), np.array(b.ask(2)))


class Interrupted(Exception):
    pass


def test_resume_from_a_state_written_before_stage_state_dicts(store, store_factory):
    """A ``pipeline_state`` of the old layout (design at top level) resumes as before."""
    land = SyntheticLandscape(seed=4)
    count = {"n": 0}

    def boom(spec):
        count["n"] += 1
        if count["n"] > 12 + 10 * 2 + 1:  # stage 1, B1..B10 (A21, A0 read back), then verification
            raise Interrupted

    kw = dict(strategy="uncertainty", max_evals=15, batch_size=2, **KW)
    with pytest.raises(Interrupted):
        run_pipeline(store, evaluator=SyntheticEvaluator(store, land, on_evaluate=boom), **kw)
    cfg = PipelineConfig(**kw)
    pid = Pipeline(store, cfg, SyntheticEvaluator(store, land)).id
    new = store.get_meta("pipeline_state", pid)
    sampling = new["stages"]["design"]
    old = {
        "design": sampling["design"],
        "stage": new["stage"],
        "started_at": new["started_at"],
        "active_learning": {
            k: sampling["strategy"][k]
            for k in ("max_std_history", "mean_std_history", "length_scale_history")
        },
    }
    store.put_meta("pipeline_state", pid, old)
    r = run_pipeline(store, evaluator=SyntheticEvaluator(store, land), **kw)
    clean = store_factory("clean")
    c = run_pipeline(clean, evaluator=SyntheticEvaluator(clean, land), **kw)
    assert [x["label"] for x in r.data["design"]] == [x["label"] for x in c.data["design"]]
    assert [x["config"] for x in r.data["design"]] == [x["config"] for x in c.data["design"]]
    assert r.data["active_learning"] == c.data["active_learning"]
    assert r.data["provenance"]["started_at"] == pytest.approx(old["started_at"], abs=1e-5)  # datetime: µs
    assert store.get_meta("pipeline_state", pid)["version"] == 2


class _HalfAmortized(SyntheticEvaluator):
    """Answers like the amortized evaluator would label: A21 subsets amortized, the rest retrained."""

    name, synthetic = "amortized-like", False

    def amortizable(self, config, source_task=None):
        return source_task is None and config not in ("A92", "A62", "A39", "A29")


def test_each_row_says_its_fidelity(store):
    ev = _HalfAmortized(store, SyntheticLandscape(seed=0))
    r = run_pipeline(store, evaluator=ev, max_evals=13, transfer=[("block", "egg")], **KW).result
    fid = {c.config: c.fidelity for c in r.stage1.configs}
    assert (
        fid["A92"] == "retrained" and fid["A21"] == "amortized" and r.stage1.fidelity == "amortized+retrained"
    )
    assert {d.fidelity for d in r.design} == {"amortized"} and r.importance.fidelity == "amortized"
    block, egg = r.verification["block"], r.verification["egg"]
    assert block["A92"].fidelity == "retrained" and block["D1"].fidelity == "amortized"
    assert {row.fidelity for row in egg.values()} == {"retrained"}  # zero-shot transfer: trained on block
    by = {(s.task, s.comparison): s.fidelity for s in r.stats}
    assert by["block", "A92 vs A21"] == "amortized+retrained" and by["block", "D1 vs D6"] == "amortized"
    assert r.cost_gap.fidelity == "amortized"


def test_the_python_api_builds_and_checks_the_evaluators_as_the_cli_does(tmp_path):
    """An amortized study from Python gets the rl retraining fallback with the same run
    options, and a bad option is refused by the library, naming its field, as on the CLI."""
    from tactopt.analysis.evaluators import AmortizedEvaluator, RLEvaluator
    from tactopt.analysis.pipeline import PipelineConfig, PipelineConfigError, make_pipeline_evaluator
    from tactopt.store import open_store

    st = open_store(tmp_path / "s.db")
    params = {"executor": "inline", "jobs": 1, "episodes": 50, "transfer_episodes": 100}
    cfg = PipelineConfig(
        task="block-rotate-z", budget="smoke", evaluator="amortized", evaluator_params=params
    )
    ev = make_pipeline_evaluator(cfg, st)
    assert isinstance(ev, AmortizedEvaluator) and ev.episodes == 50
    assert isinstance(ev.fallback, RLEvaluator) and ev.fallback.executor == "inline"
    assert ev.fallback.transfer_episodes == 100
    for bad, field in [
        ({"transfer_episodes": 75}, "transfer_episodes"),
        ({"episodes": 60}, "amortized_episodes"),
    ]:
        cfg = PipelineConfig(
            task="block-rotate-z", budget="smoke", evaluator="amortized", evaluator_params=bad
        )
        with pytest.raises(PipelineConfigError) as e:
            make_pipeline_evaluator(cfg, st)
        assert e.value.field == field and "multiple of 50" in str(e.value)
    assert list(st.runs()) == []  # nothing written


@pytest.mark.parametrize(
    "kwargs, field, words",
    [
        ({"seeds": (0, 0)}, "seeds", "[0] listed twice"),
        ({"seeds": (-1,)}, "seeds", "non-negative"),
        ({"verify_tasks": ()}, "verify_tasks", "names no task"),
        ({"verify_tasks": ("block", "block")}, "verify_tasks", "listed twice"),
        ({"stage1_configs": ("A62", "A39")}, "stage1_configs", "the baselines"),
        ({"stage1_configs": ("A21", "A21")}, "stage1_configs", "each configuration once"),
        ({"method": "paper", "strategy": "random"}, "strategy", "does not apply to method 'paper'"),
        ({"method": "paper", "max_evals": 5}, "max_evals", "does not apply to method 'paper'"),
        ({"method": "paper", "runs_budget": 12}, "runs_budget", "does not apply to method 'paper'"),
        ({"strategy": "uncertainty", "max_evals": 500}, "max_evals", "max_evals 500"),
        ({"task": "blok"}, "task", "unknown task 'blok'"),
        ({"verify_tasks": ("block", "eg")}, "verify_tasks", "unknown task 'eg'"),
        ({"transfer": (("block", "capsul"),)}, "transfer", "unknown task 'capsul'"),
    ],
)
def test_the_python_api_refuses_what_the_cli_refuses(kwargs, field, words):
    """The rules the CLI once kept beside PipelineConfig (issue 25) are the library's: the
    same refusal from Python, naming the field (the CLI turns it into the option)."""
    with pytest.raises(PipelineConfigError) as e:
        PipelineConfig(**kwargs)
    assert e.value.field == field and words in str(e.value), str(e.value)


def test_stage1_given_brings_its_baselines_and_stored_configs_load_unchanged():
    cfg = PipelineConfig(stage1_configs=("A92", "A21", "A39"))
    assert cfg.verify_baselines == ("A92", "A21")  # the hand's baselines among stage 1's
    assert PipelineConfig(runs_budget=12).strategy == "budget"
    assert PipelineConfig().strategy == "plackett_burman" and PipelineConfig().max_evals == 24
    for c in (PipelineConfig(method="paper"), PipelineConfig(runs_budget=12), cfg):
        # a stored config holds its filled-in values (paper's own strategy and max_evals, the
        # default max_evals beside a runs budget): it loads back equal
        assert PipelineConfig.from_dict(c.to_dict()) == c
