import json

import numpy as np
import pytest
from scipy import stats as st
from scipy.stats import spearmanr
from sklearn.linear_model import Lasso

from tactopt.analysis.costgap import CostModel, SensorBudgetError, check_budget, cost_gap
from tactopt.analysis.designs import plackett_burman
from tactopt.analysis.importance import (
    LassoImportance,
    normalize_coefficients,
    partition,
    verification_groups,
)
from tactopt.analysis.landscape import SyntheticLandscape
from tactopt.analysis.stats import paired_ttest, significance_table, stars
from tactopt.configs import A21_CHANNELS


def _data(seed=0, n=30):
    rng = np.random.default_rng(seed)
    X = rng.integers(0, 2, (n, 21)).astype(float)
    beta = np.r_[np.linspace(0.05, 0.01, 10), np.zeros(6), -np.linspace(0.01, 0.04, 5)]
    y = 0.3 + X @ beta + rng.normal(0, 0.005, n)
    return X, y, beta


def test_lasso_is_eq4_kkt_and_matches_sklearn():
    X, y, _ = _data()
    imp = LassoImportance(n_bootstrap=0).fit(X, y)
    ref = Lasso(alpha=0.001, max_iter=1000, tol=1e-4).fit(X, y)
    np.testing.assert_allclose(imp.coef_, ref.coef_)
    # Eq. (4) optimality (subgradient of 1/(2n)||r||^2 + alpha|b|_1), by hand
    n, a = len(y), 0.001
    r = y - imp.intercept_ - X @ imp.coef_
    g = X.T @ r / n
    nz = imp.coef_ != 0
    np.testing.assert_allclose(g[nz], a * np.sign(imp.coef_[nz]), atol=2e-4)
    assert (np.abs(g[~nz]) <= a + 2e-4).all()
    assert abs(r.mean()) < 1e-8  # unpenalized intercept


def test_point_estimate_uses_config_means_and_bootstrap_is_seeded():
    X, y, _ = _data(n=12)
    Xr, yr = np.repeat(X, 3, axis=0), np.repeat(y, 3) + np.tile([-0.01, 0.0, 0.01], 12)
    a = LassoImportance(n_bootstrap=30, random_state=1).fit(Xr, yr)
    b = LassoImportance(n_bootstrap=0).fit(X, y)
    np.testing.assert_allclose(a.coef_, b.coef_, atol=1e-10)
    a2 = LassoImportance(n_bootstrap=30, random_state=1).fit(Xr, yr)
    np.testing.assert_array_equal(a.ci_, a2.ci_)
    assert a.ci_.shape == (21, 2) and (a.ci_[:, 0] <= a.ci_[:, 1]).all()
    assert a.get_params()["alpha"] == 0.001  # sklearn conventions
    with pytest.raises(ValueError, match="shape"):
        LassoImportance().fit(np.ones((3, 5)), np.ones(3))


def test_normalization_and_partition_by_hand():
    c = np.array([0.02, -0.01, 0.0, 0.04] + [0.0] * 17)
    np.testing.assert_allclose(normalize_coefficients(c)[:4], [0.5, -0.25, 0.0, 1.0])
    np.testing.assert_allclose(normalize_coefficients(-np.abs(c))[:4], [-0.5, -0.25, 0.0, -1.0])
    assert list(partition(c)[:4]) == ["beneficial", "detrimental", "redundant", "beneficial"]


def test_verification_groups_from_known_coefficients():
    # 12 positive (3 of them <= 0.005, 1 <= 0.001), 4 negative, 5 zero
    coef = np.zeros(21)
    pos = {
        0: 0.05,
        1: 0.04,
        2: 0.035,
        4: 0.03,
        5: 0.025,
        8: 0.02,
        9: 0.015,
        12: 0.01,
        13: 0.006,
        14: 0.004,
        16: 0.002,
        17: 0.0005,
    }
    for j, v in pos.items():
        coef[j] = v
    coef[[3, 6, 7, 10]] = [-0.02, -0.01, -0.001, -0.03]
    g = verification_groups(coef)

    def names(m):
        return {A21_CHANNELS[j] for j in np.flatnonzero(m)}

    assert g["D1"].sum() == 12 and g["D2"].sum() == 11 and g["D3"].sum() == 9
    assert g["D5"].sum() == 5 and names(g["D5"]) == {A21_CHANNELS[j] for j in (0, 1, 2, 4, 5)}
    assert g["D4"].sum() == 7 and names(g["D4"]) == {A21_CHANNELS[j] for j in (0, 1, 2, 4, 5, 8, 9)}
    assert g["D6"].sum() == 9 and not (g["D6"] & g["D1"]).any() and (g["D6"] | g["D1"]).all()
    for a, b in [("D1", "D2"), ("D2", "D3"), ("D3", "D4"), ("D4", "D5")]:
        assert (g[b] <= g[a]).all()
    small = np.zeros(21)
    small[[0, 1, 2]] = 0.01
    gs = verification_groups(small)
    assert gs["D3"].sum() == gs["D4"].sum() == gs["D5"].sum() == 3


def test_recovery_on_synthetic_landscape_with_pb24():
    land = SyntheticLandscape(seed=0)
    X = plackett_burman(24)
    y = np.array(
        [
            np.mean(
                [
                    land.simulate("x", m.astype(float), int(m.sum()), "block", s, 100)["final_success"]
                    for s in (0, 1, 2)
                ]
            )
            for m in X
        ]
    )
    imp = LassoImportance(n_bootstrap=0).fit(X.astype(float), y)
    rho = spearmanr(imp.coef_, land.true_importance())[0]
    assert rho >= 0.85
    # the strongest detrimental channel is found detrimental
    det = [j for j, c in enumerate(land.classes) if c == "detrimental"]
    worst = min(det, key=lambda j: land.main_effects[j])
    assert imp.coef_[worst] < 0


def test_stars_thresholds():
    assert [stars(p) for p in (0.0009, 0.001, 0.009, 0.04, 0.05, 0.5, float("nan"))] == [
        "***",
        "**",
        "**",
        "*",
        "n.s.",
        "n.s.",
        "n.s.",
    ]


def test_paired_ttest_by_hand_and_scipy():
    rng = np.random.default_rng(0)
    a = rng.normal(0.5, 0.05, (3, 50))
    b = a - 0.01 + rng.normal(0, 0.02, (3, 50))
    r = paired_ttest(a, b)
    d = (a - b).ravel()
    t = d.mean() / (d.std(ddof=1) / np.sqrt(len(d)))
    p = 2 * st.t.sf(abs(t), len(d) - 1)
    assert r["t"] == pytest.approx(t) and r["p"] == pytest.approx(p) and r["n"] == 150
    assert r["p"] == pytest.approx(st.ttest_rel(a.ravel(), b.ravel()).pvalue)
    assert paired_ttest(a, a)["p"] == 1.0 and paired_ttest(a, a)["stars"] == "n.s."
    with pytest.raises(ValueError):
        paired_ttest(a, b[:2])


def test_significance_table():
    rng = np.random.default_rng(1)
    s = {
        lab: rng.normal(mu, 0.05, (3, 50))
        for lab, mu in [("A92", 0.5), ("A21", 0.45), ("D1", 0.45), ("D6", 0.3)]
    }
    df, rows = significance_table({"block": s, "egg": {"A21": s["A21"], "D1": s["D1"]}})
    assert list(df["comparison"]) == ["A92 vs A21", "A21 vs D1", "D1 vs D6", "A21 vs D1"]
    assert df.loc[2, "stars"] == "***" and rows[0]["task"] == "block"


def test_cost_model_and_gap_by_hand(tmp_path):
    cm = CostModel()
    m = np.zeros(21, bool)
    m[:7] = True
    assert cm.cost(m) == pytest.approx(7 / 21)
    assert CostModel(exponent=2.0).cost(m) == pytest.approx((7 / 21) ** 2)
    cp = CostModel(costs={"Palm": 11.0})
    pm = np.zeros(21, bool)
    pm[20] = True
    assert cp.cost(pm) == pytest.approx(11 / 31)
    # performance: +0.1 for each of the first 3 ranked channels, then flat
    ranking = list(range(21))

    def pred(M):
        return 0.3 + 0.1 * M[:, :3].sum(1)

    cg = cost_gap(ranking, pred)
    assert cg.performance[3] == pytest.approx(1.0) and cg.performance[0] == 0.0
    assert cg.gap[3] == pytest.approx(1 - 3 / 21) and cg.recommended_budget == 3
    cgm = cost_gap(ranking, pred, normalization="max")
    assert cgm.performance[0] == pytest.approx(0.3 / 0.6)
    meas = cost_gap(ranking, pred, measured={0: 0.35})
    assert meas.success[0] == 0.35 and meas.source[0] == "measured" and meas.source[1] == "predicted"
    assert cg.recommend(2)["budget"] == 2 and cg.recommend(21)["budget"] == 3
    assert cg.recommend(3)["config"] == "A21[Thumb1,Thumb2,Thumb3]"
    json.dumps(cg.to_dict())
    for bad in (-1, 22, 2.5, True, "3"):
        with pytest.raises(SensorBudgetError):
            cg.recommend(bad)
    assert check_budget(0) == 0
    (tmp_path / "c.toml").write_text("exponent = 1.5\n[costs]\nPalm = 3.0\ndefault = 2.0\n")
    c = CostModel.from_file(tmp_path / "c.toml")
    assert c.exponent == 1.5 and c.channel_costs[20] == 3.0 and c.channel_costs[0] == 2.0
    (tmp_path / "c.json").write_text(json.dumps({"costs": {"Pinky": 1.0}}))
    with pytest.raises(ValueError, match="unknown channel"):
        CostModel.from_file(tmp_path / "c.json")
    with pytest.raises(ValueError, match="does not exist"):
        CostModel.from_file(tmp_path / "missing.toml")
