import json

import numpy as np
import pytest

from tactopt.analysis.evaluators import (
    EvalRequest,
    EvaluationError,
    RLEvaluator,
    SyntheticEvaluator,
    make_evaluator,
)
from tactopt.analysis.landscape import SyntheticLandscape, TaskProfile
from tactopt.configs import A21_CHANNELS
from tactopt.store import RunRecord, RunSpec, RunState


def test_landscape_is_seeded_and_partitions_channels():
    a, b, c = SyntheticLandscape(seed=3), SyntheticLandscape(seed=3), SyntheticLandscape(seed=4)
    assert a.id == b.id and a.id != c.id
    np.testing.assert_array_equal(a.main_effects, b.main_effects)
    cls = np.array(a.classes)
    assert (cls == "beneficial").sum() == 11 and (cls == "detrimental").sum() == 4
    be = a.main_effects
    assert (be[cls == "beneficial"] > 0).all() and (be[cls == "detrimental"] < 0).all()
    assert (be[cls == "redundant"] == 0).all()
    red = set(np.flatnonzero(cls == "redundant"))
    assert all(j not in red and k not in red for j, k, _ in a.interactions)


def test_true_importance_of_linear_landscape_is_the_main_effect():
    # no interactions and a huge cap: tanh is ~linear, so the Banzhaf value is b_j
    land = SyntheticLandscape(
        seed=1, n_overlap_pairs=0, n_random_pairs=0, task_profiles={"block": TaskProfile(floor=0.3, cap=50.0)}
    )
    b = land.task_beta("block")
    np.testing.assert_allclose(land.true_importance("block"), b, atol=1e-4)
    x = np.zeros(21)
    x[[0, 5]] = 1
    assert land.success(x[None])[0] == pytest.approx(0.3 + 50 * np.tanh((b[0] + b[5]) / 50))


def test_landscape_export_roundtrip(tmp_path):
    land = SyntheticLandscape(seed=2)
    p = tmp_path / "land.json"
    land.export_json(p)
    d = json.loads(p.read_text())
    assert [c["name"] for c in d["truth"]["channels"]] == list(A21_CHANNELS)
    assert SyntheticLandscape.from_dict(d).id == land.id


def test_simulated_run_has_curve_and_50_eval_epochs():
    land = SyntheticLandscape(seed=0)
    out = land.simulate("A21", np.ones(21), 21, "block", seed=1, n_epochs=100)
    assert len(out["curve"]) == 100 and len(out["eval_successes"]) == 50
    assert out["final_success"] == pytest.approx(np.mean(out["eval_successes"]))
    assert np.mean(out["curve"][:5]) < np.mean(out["curve"][-50:])  # it learns
    again = land.simulate("A21", np.ones(21), 21, "block", seed=1, n_epochs=100)
    assert again == out
    assert land.simulate("A21", np.ones(21), 21, "block", seed=2, n_epochs=100) != out


def test_synthetic_evaluator_stores_labelled_runs_and_does_not_redo(store):
    ev = SyntheticEvaluator(store, SyntheticLandscape(seed=0))
    req = [
        EvalRequest("A21[Thumb2,Ring2]", "block", (0, 1), "smoke"),
        EvalRequest("A92", "egg", (0,), "smoke"),
    ]
    res = ev.evaluate(req)
    assert ev.n_computed == 3
    assert [len(r.per_seed) for r in res] == [2, 1]
    runs = store.runs(state="complete")
    assert len(runs) == 3 and all(
        r.spec.evaluator == "synthetic" and r.spec.params["synthetic"] for r in runs
    )
    key = res[0].per_seed[0].key
    eps = store.epochs(key)
    assert len(eps) == 60 and "test_success" in eps[0]
    assert res[0].eval_matrix.shape == (2, 50)
    assert store.get_meta("landscape", ev.landscape.id)["seed"] == 0
    res2 = SyntheticEvaluator(store, SyntheticLandscape(seed=0)).evaluate(req)
    assert res2[0].mean == res[0].mean
    with pytest.raises(ValueError, match="budget"):
        ev.evaluate([EvalRequest("A21", "block", (0,), "huge")])
    with pytest.raises(ValueError, match="unknown task 'nosuchtask'"):  # read where it is asked
        ev.evaluate([EvalRequest("A21", "nosuchtask", (0,), "smoke")])


def test_evaluate_config_accepts_masks(store):
    from tactopt.analysis.evaluators import evaluate_config

    ev = SyntheticEvaluator(store, SyntheticLandscape(seed=0))
    m = np.zeros(21, bool)
    m[[1, 13]] = True
    r = evaluate_config(ev, m, "block", [0, 1, 2], "smoke")
    assert r.config == "A21[Thumb2,Ring2]" and r.successes.shape == (3,)
    assert evaluate_config(ev, "A21[Thumb2,Ring2]", "block", [0, 1, 2], "smoke").mean == r.mean


def test_one_canonical_name_of_a_name_or_mask_of_a_hand():
    """One function names a configuration for every evaluator: of ``hand``, else ``task``'s hand."""
    from tactopt.analysis.evaluators import config_name as _canonical
    from tactopt.configs import config_to_mask, resolve

    m17 = config_to_mask(resolve("A17[Thumb1,Palm]", "allegro"))
    assert _canonical(m17, hand="allegro") == "A17[Thumb1,Palm]"
    # a mask on another hand's task is that hand's (it was read as an A21 mask and refused)
    assert _canonical(m17, task="allegro-cube") == "A17[Thumb1,Palm]"
    assert _canonical("A17[Palm,Thumb1]", task="allegro-cube") == "A17[Thumb1,Palm]"
    m21 = np.zeros(21, bool)
    m21[[1, 13]] = True
    assert _canonical(m21) == _canonical(m21, task="block") == "A21[Thumb2,Ring2]"
    with pytest.raises(ValueError, match="A21"):
        _canonical("A21[Thumb1]", hand="allegro")


def test_make_evaluator_unknown_name(store):
    with pytest.raises(ValueError, match="synthetic"):
        make_evaluator("nope", store)


def test_rl_evaluator_uses_runner_api(store, monkeypatch):
    """The rl backend calls tactopt.runner.make_spec/run_specs and reads results back."""
    calls = []

    def make_spec(task, config, seed, budget):  # the request's Config and Budget, as the real one takes them
        return RunSpec(task=task, config=config.name, seed=seed, budget=budget.name, evaluator="rl")

    def run_specs(
        specs, st, executor="pool", jobs=None, address=None, progress=True, device="auto", runs_per_gpu=1
    ):
        calls.append(len(specs))
        out = []
        for sp in specs:
            st.submit(sp)
            if st.get(sp.key).state is not RunState.COMPLETE:
                st.claim(sp.key, "w")
                st.complete(sp.key, {"final_success": 0.4, "eval_successes": [0.4] * 50})
            out.append(st.get(sp.key))
        return out

    import tactopt.runner

    monkeypatch.setattr(tactopt.runner, "make_spec", make_spec)
    monkeypatch.setattr(tactopt.runner, "run_specs", run_specs)
    ev = RLEvaluator(store, executor="inline")
    (r,) = ev.evaluate([EvalRequest("A21", "block", (0, 1, 2), "quick")])
    assert calls == [3] and r.mean == pytest.approx(0.4)

    def failing(specs, st, **kw):
        return [RunRecord(key=s.key, spec=s, state=RunState.FAILED, error="boom") for s in specs]

    monkeypatch.setattr(tactopt.runner, "run_specs", failing)
    with pytest.raises(EvaluationError, match="boom"):
        ev.evaluate([EvalRequest("A0", "block", (0,), "quick")])
