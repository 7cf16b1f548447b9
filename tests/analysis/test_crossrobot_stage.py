"""The pipeline's cross-robot stage on its own, training real smoke runs (issue 12 item 4).

The Allegro case through the whole pipeline is in tests/cli/test_cli_cross_robot.py (about
two minutes); here the stage gets a Shadow ranking directly, so only the hand's runs train.
The ranking is all positive, so D1 = A17 and D6 = A0 (:func:`cross_robot_configs`): the
fewest configurations the stage allows, two trained runs per seed (about 10 s each at the
smoke budget on a loaded 2-core machine).
"""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from tactopt.analysis.evaluators import RLEvaluator
from tactopt.analysis.stages import CrossRobotStage, PipelineContext, hand_runs
from tactopt.analysis.stats import paired_ttest
from tactopt.report import builders as B
from tactopt.store import open_store

RANKING = np.full(21, 0.01)  # every channel helps: D1 = all 17, D6 = none


def _stage(tmp_path, hand: str, seeds: tuple[int, ...]):
    store = open_store(tmp_path / "xr.db")
    ctx = PipelineContext(
        store=store,
        evaluator=RLEvaluator(store, executor="inline"),
        seeds=seeds,
        budget="smoke",
        pipeline_id="test",
    )
    lasso = SimpleNamespace(coef_=RANKING)  # the ImportanceOutput fields the stage reads
    imp = SimpleNamespace(model=lasso, effects=lasso, section=SimpleNamespace(groups_from=None))
    return store, CrossRobotStage(hands=(hand,)).run(ctx, imp, {})


def _runs(store, hand):
    return {
        (r.spec.config, r.spec.seed): r
        for r in store.runs(state="complete")
        if (r.spec.params or {}).get("hand") == hand
    }


@pytest.fixture
def in_tmp(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # MuJoCo would write MUJOCO_LOG.TXT into the cwd
    return tmp_path


def test_cross_robot_stage_trains_leap_and_fig7_reads_its_runs(in_tmp):
    store, cross = _stage(in_tmp, "leap", (0,))
    assert cross.tasks == {"leap": "leap-cube"} and cross.references == {"leap": "A17"}
    assert cross.labels["leap"] == {"A17": "A17", "A0": "A0", "D1": "A17", "D6": "A0"}
    runs = _runs(store, "leap")
    assert set(runs) == {("A17", 0), ("A0", 0)}  # D1 and D6 name those: each trained once
    assert all(r.spec.task == "leap-cube" and r.spec.budget == "smoke" for r in runs.values())
    assert all(len(r.result["eval_successes"]) == 50 for r in runs.values())
    by_label = {r.config: r for r in cross.runs}
    for label, cfg in cross.labels["leap"].items():
        assert by_label[label].robot == "leap"
        assert by_label[label].successes == (runs[cfg, 0].result["final_success"],)
    assert [s.comparison for s in cross.stats] == ["A17 vs D1", "D1 vs D6", "D6 vs A0"]
    assert {s.task for s in cross.stats} == {"leap-cube"}
    # the report's reading: the same runs from the store, normalized to the hand's A17
    read = hand_runs(store.runs(state="complete"), cross, "smoke", (0,))
    assert sorted((r.config, r.successes) for r in read) == sorted(
        (r.config, r.successes) for r in cross.runs
    )
    rows = [{"robot": r.robot, "config": r.config, "successes": list(r.successes)} for r in read]
    fig = B.cross_robot_data(rows, reference=cross.references, configs=("A17", "A0", "D1", "D6"))
    a17 = runs["A17", 0].result["final_success"]
    if a17 > 0:
        assert fig.robots == ("leap",)
        np.testing.assert_allclose(fig.mean[0, 0], 100.0)
    else:  # a smoke policy that never succeeds: the figure says so
        assert fig.empty and "never succeeded" in fig.note


def test_cross_robot_t_tests_pair_both_seeds(in_tmp):
    store, cross = _stage(in_tmp, "allegro", (0, 1))
    runs = _runs(store, "allegro")
    assert set(runs) == {(c, s) for c in ("A17", "A0") for s in (0, 1)}
    by_label = {r.config: r for r in cross.runs}
    assert by_label["A17"].successes == tuple(runs["A17", s].result["final_success"] for s in (0, 1))
    stats = {s.comparison: s for s in cross.stats}
    assert list(stats) == ["A17 vs D1", "D1 vs D6", "D6 vs A0"]

    def matrix(cfg):  # seeds x 50 evaluation epochs, as the stage pairs them
        return np.array([runs[cfg, s].result["eval_successes"] for s in (0, 1)], dtype=float)

    for comparison, (a, b) in {"D1 vs D6": ("A17", "A0"), "D6 vs A0": ("A0", "A0")}.items():
        row, want = stats[comparison], paired_ttest(matrix(a), matrix(b))
        assert row.n == 2 * 50 == want["n"]  # every epoch of both seeds
        assert row.n_seeds_a == row.n_seeds_b == 2
        assert row.mean_a == pytest.approx(want["mean_a"]) and row.mean_b == pytest.approx(want["mean_b"])
        np.testing.assert_equal((row.t, row.p), (want["t"], want["p"]))  # NaN where both are constant
