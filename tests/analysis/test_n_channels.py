"""The analysis over a hand's n channels (issue 12 item 1): Allegro's 17, the Shadow's 21 unchanged.

Each check is against an independent computation (a brute-force enumeration, a dense solve, a
planted truth), not against numbers the implementation produced.
"""

from __future__ import annotations

import numpy as np
import pytest

from tactopt.analysis.designs import anchors, b_design, design_for_budget, plackett_burman
from tactopt.analysis.importance import LassoImportance, _BinaryMoments, groups_to_dict, verification_groups
from tactopt.analysis.landscape import SyntheticLandscape
from tactopt.analysis.pipeline import Pipeline, PipelineConfig, PipelineConfigError
from tactopt.analysis.strategies import STRATEGIES, make_strategy, ols_effects
from tactopt.analysis.surrogate import GPSurrogate, ints_to_masks, linear_scores, masks_to_ints
from tactopt.configs import A21_CHANNELS, config_to_mask, resolve
from tactopt.hands import get_hand
from tactopt.store import open_store

ALLEGRO = get_hand("allegro")
N = ALLEGRO.n_channels  # 17: Thumb1..4, Index1..4, Mid1..4, Ring1..4, Palm


def test_allegro_has_seventeen_named_channels():
    assert N == 17 and ALLEGRO.channel_names[4] == "Index1" and ALLEGRO.channel_names[-1] == "Palm"


# -- the GP's exact argmax over all 2^17 subsets ----------------------------------------------


def test_gp_variance_over_all_2_17_subsets_matches_brute_force():
    rng = np.random.default_rng(4)
    X = rng.integers(0, 2, (14, N)).astype(float)
    y = X @ rng.normal(0, 0.03, N) + 0.3 + rng.normal(0, 0.01, 14)
    gp = GPSurrogate(random_state=0).fit(X, y)
    var = gp.variance_all()
    assert var.shape == (2**N,)
    # brute force: sklearn's own posterior std of every subset, minus the fitted noise
    all_masks = ints_to_masks(np.arange(2**N), N).astype(float)
    _, std = gp.predict(all_masks, return_std=True)
    brute = std**2
    np.testing.assert_allclose(var, brute, rtol=1e-6, atol=1e-10 * brute.max())
    assert int(np.argmax(var)) == int(np.argmax(brute))


def test_uncertainty_strategy_asks_the_brute_force_argmax_on_allegro():
    s = make_strategy("uncertainty", max_evals=30, random_state=0, hand="allegro")
    rng = np.random.default_rng(1)
    while len(s.observations[0]) < 12:  # the initial design: A17, A0, B1..B9, then one pick
        for m in s.ask(1):
            s.tell(m, float(0.3 + 0.02 * m.sum() + rng.normal(0, 0.01)))
    (m,) = s.ask(1)
    assert m.shape == (N,)
    X, y = s.observations
    gp = s.surrogate()
    _, std = gp.predict(ints_to_masks(np.arange(2**N), N).astype(float), return_std=True)
    told = set(masks_to_ints(X).tolist())
    best = max((z for z in range(2**N) if z not in told), key=lambda z: std[z])
    assert np.isclose(std[int(masks_to_ints(m)[0])], std[best], rtol=1e-5)


def test_linear_scores_over_2_17_match_a_dense_quadratic_form():
    rng = np.random.default_rng(2)
    A = rng.normal(size=(N + 1, N + 1))
    Sigma = A @ A.T / (N + 1) + np.eye(N + 1)
    Phi = np.c_[np.ones(2**N), ints_to_masks(np.arange(2**N), N)]
    quad = np.einsum("ij,jk,ik->i", Phi, Sigma, Phi)
    np.testing.assert_allclose(linear_scores(Sigma, 1.0, "d"), quad, rtol=1e-4)
    a = np.sum((Phi @ Sigma[:, 1:]) ** 2, axis=1) / (1.0 + quad)
    np.testing.assert_allclose(linear_scores(Sigma, 1.0, "a"), a, rtol=1e-3)


# -- designs and strategies ------------------------------------------------------------------


def test_b_design_from_channel_names():
    labels, X = b_design(ALLEGRO.channel_names)
    names = np.array(ALLEGRO.channel_names)
    assert labels == [f"B{i}" for i in range(1, 10)]  # 4 fingers, 4 positions, palm + tips
    assert [list(names[r]) for r in X[:4]] == [
        [f"{f}{k}" for k in range(1, 5)] for f in ("Thumb", "Index", "Mid", "Ring")
    ]
    assert list(names[X[4]]) == ["Thumb1", "Index1", "Mid1", "Ring1"]
    assert list(names[X[8]]) == ["Thumb4", "Index4", "Mid4", "Ring4", "Palm"]
    # the Shadow Hand's stays the paper's B1..B10
    labels, X = b_design()
    shadow = np.array(A21_CHANNELS)
    assert len(labels) == 10 and list(shadow[X[1]]) == ["Fore1", "Fore2", "Fore3", "Fore4"]
    assert list(shadow[X[9]]) == ["Thumb4", "Fore4", "Mid4", "Ring4", "Little4", "Palm"]


@pytest.mark.parametrize("n", [12, 20, 24, 30])
def test_budget_designs_hold_n_channels_distinct(n):
    kind, X = design_for_budget(n, np.random.default_rng(0), n_channels=N)
    assert X.shape == (n, N) and len(np.unique(X, axis=0)) == n, kind
    if kind == "orthogonal":  # balanced, mutually orthogonal columns
        S = np.where(X, 1, -1)
        np.testing.assert_array_equal(S.T @ S, n * np.eye(N))
    assert plackett_burman(n_channels=N).shape == (48, N)
    assert anchors(N)[0] == ["A17", "A0"]


@pytest.mark.parametrize("name", sorted(STRATEGIES))
def test_every_strategy_proposes_distinct_allegro_masks(name):
    kw = {"runs_budget": 20} if name == "budget" else {"max_evals": 16}
    s = make_strategy(name, random_state=0, hand="allegro", **kw)
    rng = np.random.default_rng(0)
    seen = []
    while not s.should_stop():
        for m in s.ask(2):
            assert m.shape == (N,)
            seen.append(int(masks_to_ints(m)[0]))
            s.tell(m, float(0.3 + 0.01 * m[:8].sum() + rng.normal(0, 0.005)))
    assert len(seen) == len(set(seen)) >= 10
    with pytest.raises(Exception, match="17"):
        s.tell("1" * 21, 0.5)  # a Shadow mask is not an Allegro mask


# -- Lasso, moments, D-groups over 17 channels ------------------------------------------------


def test_binary_moments_exact_for_17_channels():
    rng = np.random.default_rng(3)
    X = rng.integers(0, 2, (50, N)).astype(float)
    w, v = rng.random(50), rng.random(50)
    xx, xs, xv = _BinaryMoments(X)(w, v)
    np.testing.assert_allclose(xx, X.T @ (w[:, None] * X))
    np.testing.assert_allclose(xs, X.T @ w)
    np.testing.assert_allclose(xv, X.T @ v)


def test_lasso_recovers_a_planted_17_channel_truth_and_d_groups():
    rng = np.random.default_rng(5)
    beta = np.zeros(N)
    beta[[0, 5, 9, 16]] = 0.05  # Thumb1, Index2, Mid2, Palm help
    beta[[3, 12]] = -0.04  # Thumb4, Ring1 hurt
    X = np.repeat(rng.integers(0, 2, (40, N)), 3, axis=0).astype(float)
    y = 0.3 + X @ beta + rng.normal(0, 0.005, len(X))
    with pytest.raises(ValueError, match="shape"):
        LassoImportance().fit(X, y)  # the default is A21's 21 columns
    imp = LassoImportance(n_channels=N, n_bootstrap=50, random_state=0).fit(X, y)
    cls = {c["name"]: c["class"] for c in imp.channels(ALLEGRO.channel_names)}
    assert {k for k, c in cls.items() if c == "beneficial"} == {"Thumb1", "Index2", "Mid2", "Palm"}
    assert {k for k, c in cls.items() if c == "detrimental"} == {"Thumb4", "Ring1"}
    np.testing.assert_allclose(imp.coef_, ols_effects(X, y)["coef"], atol=0.01)
    groups = verification_groups(imp.coef_)
    assert set(groups) == {"D1", "D2", "D3", "D4", "D5", "D6"}
    np.testing.assert_array_equal(groups["D1"], imp.coef_ > 0)
    np.testing.assert_array_equal(groups["D6"], imp.coef_ <= 0)
    d = groups_to_dict(groups, "allegro")
    d1 = resolve(d["D1"]["config"], "allegro")
    assert d1.hand == "allegro" and d["D1"]["channels"] == d1.channel_names
    np.testing.assert_array_equal(config_to_mask(d1), groups["D1"])
    assert {"Thumb1", "Palm"} <= set(d["D1"]["channels"])


# -- the synthetic landscape of another hand --------------------------------------------------


def test_synthetic_landscape_for_a_hand():
    land = SyntheticLandscape.for_hand("allegro", 2, ["allegro-cube"])
    assert land.n_channels == N and land.names == ALLEGRO.channel_names
    d = land.to_dict()
    assert d["channels"] == list(ALLEGRO.channel_names) and "SYNTHETIC" in d["synthetic_for_hand"]
    assert [c["name"] for c in d["truth"]["channels"]] == list(ALLEGRO.channel_names)
    assert SyntheticLandscape.from_dict(d).id == land.id
    # the exact main effects enumerate all 2^17 subsets: check them against sampling
    X = np.random.default_rng(0).integers(0, 2, (40000, N))
    S = land.success(X, "allegro-cube")
    sampled = np.array([S[X[:, j] == 1].mean() - S[X[:, j] == 0].mean() for j in range(N)])
    np.testing.assert_allclose(land.exact_main_effects("allegro-cube"), sampled, atol=0.004)
    # the Shadow Hand keeps its landscape (and its id, which is in every synthetic run key)
    assert SyntheticLandscape.for_hand("shadow", 2).to_dict() == SyntheticLandscape(seed=2).to_dict()


# -- the pipeline study of another hand --------------------------------------------------------


def test_pipeline_config_for_allegro():
    cfg = PipelineConfig(task="allegro-cube", budget="smoke", hand="allegro")
    assert cfg.stage1_configs == ("A17", "A0") and cfg.verify_baselines == ("A17", "A0")
    assert cfg.verify_tasks == ("allegro-cube",)
    shadow = PipelineConfig(budget="smoke")
    assert shadow.hand == "shadow" and shadow.stage1_configs[0] == "A92"


@pytest.mark.parametrize(
    "kw, field",
    [
        ({"task": "block"}, "task"),
        ({"task": "allegro-cube", "verify_tasks": ("block",)}, "verify_tasks"),
        ({"task": "allegro-cube", "stage1_configs": ("A21", "A0")}, "stage1_configs"),
        ({"task": "allegro-cube", "method": "paper"}, "method"),
        ({"task": "allegro-cube", "cross_robot": ("leap",), "evaluator": "rl"}, "cross_robot"),
        ({"task": "allegro-cube", "evaluator": "amortized"}, "evaluator"),
        ({"task": "allegro-cube", "hand": "nohand"}, "hand"),
    ],
)
def test_pipeline_config_refuses_what_is_not_the_hands(kw, field):
    with pytest.raises(PipelineConfigError) as e:
        PipelineConfig(**{"budget": "smoke", "hand": "allegro", **kw})
    assert e.value.field == field


def test_a_shadow_study_refuses_another_hands_task():
    with pytest.raises(PipelineConfigError, match="allegro"):
        PipelineConfig(task="allegro-cube", budget="smoke")


def test_rl_study_of_allegro_trains_a17_subsets_of_allegro_cube(tmp_path, monkeypatch):
    """The RL evaluator's path for a 17-channel hand, with training replaced by a recorder."""
    import tactopt.runner as runner

    land = SyntheticLandscape.for_hand("allegro", 0, ["allegro-cube"])
    specs = []

    def fake_run_specs(batch, store, **kw):  # completes each run from the landscape, trains nothing
        out = []
        for sp in batch:
            specs.append(sp)
            rec = store.get(sp.key) or store.submit(sp)
            if rec.state.value != "complete":
                store.claim(sp.key, "test")
                x = config_to_mask(resolve(sp.config, "allegro")).astype(float)
                r = land.simulate(sp.config, x, int(x.sum()), sp.task, sp.seed, 60)
                store.complete(sp.key, {k: r[k] for k in ("final_success", "eval_successes")}, {})
            out.append(store.get(sp.key))
        return out

    monkeypatch.setattr(runner, "run_specs", fake_run_specs)
    cfg = PipelineConfig(
        task="allegro-cube", budget="smoke", evaluator="rl", hand="allegro", seeds=(0,), max_evals=14,
        n_bootstrap=20,
    )  # fmt: skip
    run = Pipeline(open_store(tmp_path / "s.db"), cfg).run()
    assert specs and {sp.task for sp in specs} == {"allegro-cube"}
    assert {sp.params.get("hand") for sp in specs} == {"allegro"}
    for sp in specs:  # every configuration is A17, A0 or an A17 subset
        assert sp.config in ("A17", "A0") or sp.config.startswith("A17["), sp.config
        assert resolve(sp.config, "allegro").hand == "allegro"
    res = run.result
    assert res.hand == "allegro" and [c.config for c in res.stage1.configs] == ["A17", "A0"]
    assert all(len(d.mask) == N for d in res.design)
    assert set(res.importance.ranking) == set(ALLEGRO.channel_names)
    assert res.to_dict()["hand"] == "allegro"


def test_synthetic_evaluator_of_allegro(tmp_path):
    from tactopt.analysis.evaluators import SyntheticEvaluator, evaluate_config
    from tactopt.errors import InputError

    st = open_store(tmp_path / "e.db")
    ev = SyntheticEvaluator(st, hand="allegro")
    assert ev.landscape.n_channels == N and "allegro-cube" in ev.landscape.task_profiles
    r = evaluate_config(ev, np.ones(N, bool), "allegro-cube", [0, 1], "smoke")
    assert r.config == "A17" and len(r.per_seed) == 2
    (rec,) = [x for x in st.runs(state="complete") if x.spec.seed == 0]
    assert rec.spec.params["hand"] == "allegro" and rec.spec.params["synthetic"] is True
    with pytest.raises(InputError, match="shadow"):
        evaluate_config(ev, "A21[Thumb1]", "allegro-cube", [0], "smoke")
    with pytest.raises(InputError, match="17"):
        SyntheticEvaluator(st, landscape=SyntheticLandscape(seed=0), hand="allegro")


def test_multitask_importance_over_17_channels(tmp_path):
    from tactopt.analysis.asktell import multitask_importance_from_csv
    from tactopt.analysis.importance import MultiTaskImportance
    from tactopt.configs import mask_to_config

    rng = np.random.default_rng(6)
    beta = np.zeros(N)
    beta[[1, 7, 16]] = 0.05  # Thumb2, Index4, Palm help on both tasks
    lines = ["config,success,task,seed"]
    for t, off in (("allegro-cube", 0.3), ("other", 0.5)):
        for m in rng.integers(0, 2, (30, N)).astype(bool):
            for s in (0, 1):
                y = off + m @ beta + rng.normal(0, 0.004)
                lines.append(f'"{mask_to_config(m, "allegro").name}",{y:.5f},{t},{s}')
    f = tmp_path / "r.csv"
    f.write_text("\n".join(lines) + "\n")
    res = multitask_importance_from_csv(f, n_bootstrap=30, hand="allegro")
    cls = {c["name"]: c["class"] for c in res["channels"]}
    assert {k for k, c in cls.items() if c == "beneficial"} == {"Thumb2", "Index4", "Palm"}
    assert res["offsets"]["other"] - res["offsets"]["allegro-cube"] == pytest.approx(0.2, abs=0.01)
    assert resolve(res["group_configs"]["D1"], "allegro").channel_names == res["groups"]["D1"]
    with pytest.raises(ValueError, match="shape"):
        MultiTaskImportance().fit(np.zeros((2, N)), np.zeros(2), ["a", "b"])


@pytest.mark.parametrize(
    "function, kw",
    [
        ("suggest_from_csv", {"method": "paper"}),
        ("importance_from_csv", {"four_finger": True}),
        ("multitask_importance_from_csv", {"four_finger": True}),
    ],
)
def test_the_csv_api_refuses_the_shadow_only_settings_for_another_hand(tmp_path, function, kw):
    """The paper's loop and the four-finger map are the Shadow Hand's A21: the library refuses
    them for another hand with an error naming the setting (the CLI used to be the only one to)."""
    from tactopt.analysis import asktell
    from tactopt.errors import FieldError

    p = tmp_path / "r.csv"
    p.write_text("config,success,task,seed\nA17,0.5,allegro-cube,0\nA0,0.2,allegro-cube,0\n")
    with pytest.raises(FieldError, match="Shadow Hand's A21; not with hand 'allegro'") as e:
        getattr(asktell, function)(p, hand="allegro", **kw)
    assert e.value.field == next(iter(kw))
