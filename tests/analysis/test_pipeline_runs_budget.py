"""Stage 2 with a budget in training runs (issue 14 item 1): ``run_pipeline(runs_budget=N)``."""

from __future__ import annotations

import numpy as np
import pytest

from tactopt.analysis.asktell import suggest_from_csv
from tactopt.analysis.evaluators import SyntheticEvaluator
from tactopt.analysis.importance import LassoImportance
from tactopt.analysis.landscape import SyntheticLandscape
from tactopt.analysis.pipeline import PipelineConfig, PipelineConfigError, run_pipeline

KW = dict(budget="smoke", n_bootstrap=10, verify_tasks=("block",), seeds=(0, 1))


class _Counter:
    """Store runs when stage 2 starts and when it ends (the progress callback's stage events)."""

    def __init__(self, store):
        self.store, self.at = store, {}

    def __call__(self, event, info):
        if event == "stage":
            self.at[info["name"]] = len(self.store.runs())

    @property
    def stage2_runs(self) -> int:
        return self.at["importance"] - self.at["design"]


@pytest.mark.parametrize(
    ("strategy", "budget", "seeds_each"), [("budget", 12, 1), ("plackett_burman", 12, 3)]
)
def test_stage2_trains_exactly_the_runs_budget(store, strategy, budget, seeds_each):
    count = _Counter(store)
    run = run_pipeline(store, strategy=strategy, runs_budget=budget, progress=count, **KW)
    res = run.result
    assert count.stage2_runs == budget  # new training runs in the store, not what the code says
    assert sum(len(r.per_seed) for r in res.design) == budget
    assert {len(r.per_seed) for r in res.design} == {seeds_each}
    assert res.runs_budget == budget and res.max_evals == budget // seeds_each
    assert res.active_learning.stop_detail.startswith(f"{budget} of {budget} training runs")
    # stage 1's A21 and A0 were told as measured, not re-asked (they would cost no new run)
    assert not {"A21", "A0"} & {r.config for r in res.design}
    assert run.strategy.name == strategy


def test_runs_budget_resumes_where_it_stopped(store, store_factory):
    land = SyntheticLandscape(seed=0)
    ref_store = store_factory("ref")
    ref = run_pipeline(
        ref_store, evaluator=SyntheticEvaluator(ref_store, land), runs_budget=10, strategy="budget", **KW
    ).result
    computed = []

    def boom(spec):
        computed.append(spec.key)
        if len(computed) == 6 * 2 + 4:  # stage 1 (6 configs x 2 seeds), then 4 runs into stage 2
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_pipeline(
            store,
            evaluator=SyntheticEvaluator(store, land, on_evaluate=boom),
            runs_budget=10,
            strategy="budget",
            **KW,
        )
    assert store.meta_keys("pipeline") == []
    again = SyntheticEvaluator(store, land)
    res = run_pipeline(store, evaluator=again, runs_budget=10, strategy="budget", **KW).result
    assert [r.config for r in res.design] == [r.config for r in ref.design]
    assert sum(len(r.per_seed) for r in res.design) == 10
    # nothing trained twice or beyond the budget: the same runs as the uninterrupted study
    assert sorted(r.key for r in store.runs(state="complete")) == sorted(r.key for r in ref_store.runs())


def test_runs_budget_enters_the_id_only_when_given():
    ev = SyntheticEvaluator(None, SyntheticLandscape(seed=0))
    plain = PipelineConfig(budget="smoke").pipeline_id(ev)
    assert PipelineConfig(budget="smoke", runs_budget=None).pipeline_id(ev) == plain
    a = PipelineConfig(budget="smoke", runs_budget=12).pipeline_id(ev)
    b = PipelineConfig(budget="smoke", runs_budget=13).pipeline_id(ev)
    assert len({plain, a, b}) == 3
    cfg = PipelineConfig(budget="smoke", runs_budget=12, strategy="budget")
    assert PipelineConfig.from_dict(cfg.to_dict()) == cfg


@pytest.mark.parametrize(
    "kw",
    [
        dict(runs_budget=12, method="paper"),
        dict(runs_budget=12, max_evals=10),
        dict(runs_budget=0),
        dict(runs_budget=2, strategy="plackett_burman"),  # buys no configuration at 3 seeds
        dict(runs_budget="12"),
    ],
)
def test_bad_runs_budgets_name_the_field_before_the_store_is_touched(store, kw):
    with pytest.raises(PipelineConfigError) as e:
        run_pipeline(store, budget="smoke", **kw)
    assert e.value.field == "runs_budget"
    assert store.runs() == [] and store.meta_keys("pipeline_state") == []


def test_suggest_from_csv_takes_a_runs_budget(tmp_path):
    empty = tmp_path / "runs.csv"
    empty.write_text("config,seed,success\n")
    res = suggest_from_csv(empty, runs_budget=12)
    assert res["strategy"] == "budget" and res["runs_budget"] == 12
    assert res["suggestions"] and all(s["seeds"] == [0] for s in res["suggestions"])
    with pytest.raises(ValueError, match="runs_budget"):
        suggest_from_csv(empty, runs_budget=12, max_evals=4)


def test_one_seed_per_configuration_classifies_from_least_squares(store):
    # issue 14 item 4: with one seed a configuration the bootstrap could only resample
    # configurations (which classifies badly); the stage classifies from least squares
    land = SyntheticLandscape(seed=0)
    ev = SyntheticEvaluator(store, land)
    res = run_pipeline(store, evaluator=ev, strategy="budget", runs_budget=24, **KW).result
    imp = res.importance
    assert imp.classify == "posterior"
    # the stage's data: stage 1's A21 and A0 (all their seeds) and the design's one-seed runs
    anchors = [c for c in res.stage1.configs if c.config in ("A21", "A0")]
    X = [[c.config == "A21"] * 21 for c in anchors for _ in c.per_seed]
    y = [p.final_success for c in anchors for p in c.per_seed]
    for r in res.design:
        X += [[b == "1" for b in r.mask]] * len(r.per_seed)
        y += list(r.per_seed)
    X, y = np.array(X, float), np.array(y)
    got = np.array([c.cls for c in imp.channels], dtype=object)
    ref = LassoImportance(classify="posterior", n_bootstrap=0).fit(X, y)
    assert list(got) == list(ref.partition_)
    old = LassoImportance(n_bootstrap=200, random_state=0).fit(X, y)  # the rule it replaced
    truth = land.true_classes("block")
    assert np.mean(got == truth) > np.mean(old.partition_ == truth)
