"""Large ask/tell inputs (issue 8 item 10): the fast paths give what the plain ones give.

Speed itself is measured by ``benchmarks/bench_scale.py``, not asserted here.
"""

import numpy as np
import pytest
from sklearn.linear_model import Lasso

from tactopt.analysis import csvio
from tactopt.analysis.asktell import _observations
from tactopt.analysis.importance import LassoImportance, _BinaryMoments, group_rows
from tactopt.analysis.strategies import STRATEGIES, make_strategy
from tactopt.analysis.surrogate import masks_to_ints
from tactopt.configs import A21_CHANNELS, config_to_mask, mask_to_config, mask_to_string, resolve
from tactopt.errors import InputError


def _rows(seed, n=60, n_distinct=25):
    """Masks with repeats (a configuration told again) and values."""
    rng = np.random.default_rng(seed)
    pool = rng.integers(0, 2, (n_distinct, 21)).astype(bool)
    X = pool[rng.integers(0, n_distinct, n)]
    return X, rng.random(n)


def _state(s):
    return list(s._told.items()), dict(s._labels), list(s._pending), s._n_acquired


@pytest.mark.parametrize("name", sorted(STRATEGIES))
def test_tell_many_equals_tell_row_by_row(name):
    if name == "uncertainty":
        kw = {"max_evals": 70, "gp_params": {"n_restarts_optimizer": 0}}
    else:
        kw = {"max_evals": 70}
    a, b = make_strategy(name, random_state=3, **kw), make_strategy(name, random_state=3, **kw)
    # some asked (pending) first, some initial-design masks among the told ones
    asked_a, asked_b = a.ask(3), b.ask(3)
    X, y = _rows(1)
    X = np.vstack([X, asked_a[:2]])
    y = np.r_[y, 0.1, 0.2]
    for m, v in zip(X, y):
        a.tell(m, v)
    b.tell_many(X, y)
    assert _state(a) == _state(b)
    np.testing.assert_array_equal(a.observations[0], b.observations[0])
    np.testing.assert_array_equal(a.observations[1], b.observations[1])
    # and they go on to propose the same, with the same labels
    na, nb = a.ask(2), b.ask(2)
    np.testing.assert_array_equal(np.array(na), np.array(nb))
    assert [a.label(m) for m in na] == [b.label(m) for m in nb]
    assert [a.label(m) for m in asked_a] == [b.label(m) for m in asked_b]


def test_tell_again_replaces_and_moves_to_the_end():
    s = make_strategy("random", random_state=0)
    m1, m2 = np.eye(21, dtype=bool)[:2]
    s.tell_many([m1, m2, m1], [0.1, 0.2, 0.3])
    X, y = s.observations
    np.testing.assert_array_equal(X, [m2, m1])
    np.testing.assert_array_equal(y, [0.2, 0.3])
    assert s.n_told == 2 and s.label(m1) == "R1" and s.label(m2) == "R2"


def test_tell_many_rejects_bad_rows_and_changes_nothing():
    s = make_strategy("random", random_state=0)
    X, y = _rows(2, n=5)
    y_bad = y.copy()
    y_bad[3] = np.nan
    with pytest.raises(InputError, match="row 3"):
        s.tell_many(X, y_bad)
    with pytest.raises(InputError, match="shape"):
        s.tell_many(X[:, :20], y)
    with pytest.raises(InputError, match="0/1"):
        s.tell_many(X * 2, y)
    with pytest.raises(InputError, match="5 masks but 4 values"):
        s.tell_many(X, y[:4])
    assert s.n_told == 0 and s._labels == {}


@pytest.mark.parametrize("name", ["random", "d_optimal"])
def test_one_batch_asks_what_single_asks_do(name):
    a, b = (make_strategy(name, max_evals=100, random_state=5) for _ in range(2))
    X, y = _rows(3)
    a.tell_many(X, y)
    b.tell_many(X, y)
    batch = a.ask(8)  # past the initial design: acquisitions with a growing taken set
    singles = [b.ask(1)[0] for _ in range(8)]
    np.testing.assert_array_equal(np.array(batch), np.array(singles))
    assert [a.label(m) for m in batch] == [b.label(m) for m in singles]


def test_observations_are_config_means_in_order_of_first_appearance():
    X, y = _rows(4, n=200, n_distinct=30)
    table = csvio.RunsTable(X, y, (None,) * len(y), (None,) * len(y), tuple(range(1, 201)), ())
    masks, means = _observations(table)
    # the plain definition
    order, vals = [], {}
    for m, v in zip(X, y):
        z = int(masks_to_ints(m)[0])
        if z not in vals:
            order.append(m)
            vals[z] = []
        vals[z].append(v)
    np.testing.assert_array_equal(masks, np.array(order))
    np.testing.assert_allclose(means, [np.mean(vals[int(masks_to_ints(m)[0])]) for m in order], rtol=1e-14)


def test_csv_fast_path_reads_what_resolve_reads(tmp_path):
    rng = np.random.default_rng(5)
    cfgs = []
    for m in rng.integers(0, 2, (40, 21)).astype(bool):
        cfgs += [mask_to_config(m).name, mask_to_string(m)]
    names = [A21_CHANNELS[j] for j in (9, 0, 20)]
    cfgs += ["A21", "A0", f"A21[{','.join(names)}]", f"A21[{', '.join(names)}]", "A92"]
    p = tmp_path / "runs.csv"
    p.write_text("config,success\n" + "".join(f'"{c}",0.5\n' for c in cfgs))
    t = csvio.read_runs_csv(p)
    np.testing.assert_array_equal(t.masks, np.array([config_to_mask(resolve(c)) for c in cfgs[:-1]]))
    assert [d["config"] for d in t.ignored] == ["A92"]


@pytest.mark.parametrize("cfg", ["A21[Thumb2,,Ring2]", "A21[Palm,Palm]", "A21[ Palm]", "A21[]", "A21[Foo]"])
def test_csv_fast_path_leaves_the_unusual_to_resolve(tmp_path, cfg):
    assert csvio._plain_a21_code(cfg) is None
    p = tmp_path / "runs.csv"
    p.write_text(f'config,success\n"{cfg}",0.5\n')
    try:
        want = config_to_mask(resolve(cfg))
    except ValueError as e:  # resolve refuses it: read_runs_csv says so, in resolve's words
        with pytest.raises(csvio.RunsCSVError) as err:
            csvio.read_runs_csv(p)
        assert str(e) in str(err.value)
    else:
        np.testing.assert_array_equal(csvio.read_runs_csv(p).masks, [want])


def test_group_rows_numbers_configurations_as_unique_rows_does():
    X, _ = _rows(6, n=300, n_distinct=80)
    ref = np.unique(X.astype(np.int8), axis=0, return_inverse=True)[1].ravel()
    np.testing.assert_array_equal(group_rows(X.astype(float)), ref)


def test_point_estimate_is_the_plain_config_mean_fit():
    rng = np.random.default_rng(7)
    X, _ = _rows(7, n=400, n_distinct=90)
    y = X @ np.linspace(0.08, -0.04, 21) + 0.3 + rng.normal(0, 0.05, len(X))
    imp = LassoImportance(n_bootstrap=0).fit(X.astype(float), y)
    g = np.unique(X.astype(np.int8), axis=0, return_inverse=True)[1].ravel()
    rows = [np.flatnonzero(g == i) for i in np.unique(g)]
    ref = Lasso(alpha=0.001, max_iter=1000, tol=1e-4).fit(
        np.array([X[r[0]] for r in rows], float), np.array([y[r].mean() for r in rows])
    )
    np.testing.assert_array_equal(imp.coef_, ref.coef_)  # bit for bit
    assert imp.n_configs_ == len(rows)


def test_fit_refuses_non_binary_masks():
    with pytest.raises(ValueError, match="0/1"):
        LassoImportance().fit(np.full((3, 21), 0.5), np.ones(3))


def test_binary_moments_are_exact():
    rng = np.random.default_rng(8)
    X = rng.integers(0, 2, (500, 21))
    w, v = rng.integers(0, 5, 500).astype(float), rng.random(500)
    xx, xs, xv = _BinaryMoments(X)(w, v)
    Xf = X.astype(float)
    np.testing.assert_array_equal(xx, Xf.T @ (w[:, None] * Xf))
    np.testing.assert_array_equal(xs, w @ Xf)
    np.testing.assert_allclose(xv, v @ Xf, rtol=1e-12)


def test_lasso_from_moments_solves_the_same_problem():
    rng = np.random.default_rng(9)
    X = rng.integers(0, 2, (3000, 21)).astype(float)
    y = X @ np.r_[np.linspace(0.1, 0.0, 11), -np.linspace(0.0, 0.05, 10)] + rng.normal(0, 0.1, 3000)
    imp = LassoImportance(alpha=0.002, tol=1e-12, max_iter=100000)
    Z = np.column_stack([X, y])
    mean, cov = Z.mean(axis=0), np.cov(Z, rowvar=False, bias=True)
    got = imp._lasso_from_moments(mean, cov)
    ref = Lasso(alpha=0.002, tol=1e-12, max_iter=100000).fit(X, y)
    np.testing.assert_allclose(got.coef_, ref.coef_, atol=1e-9)
    assert (got.coef_ == 0).sum() == (ref.coef_ == 0).sum() > 0  # the same sparsity


def _loop_bootstrap(X, y, n_bootstrap, seed):
    """The bootstrap as written before vectorising: configurations, then seeds within."""
    g = np.unique(X.astype(np.int8), axis=0, return_inverse=True)[1].ravel()
    rows = [np.flatnonzero(g == i) for i in np.unique(g)]
    Xc = np.array([X[r[0]] for r in rows])
    rng = np.random.default_rng(seed)
    out = np.empty((n_bootstrap, 21))
    for b in range(n_bootstrap):
        pick = rng.integers(0, len(rows), len(rows))
        yb = np.array([y[rng.choice(rows[i], len(rows[i]))].mean() for i in pick])
        out[b] = Lasso(alpha=0.001, max_iter=1000, tol=1e-4).fit(Xc[pick], yb).coef_
    return out


def test_vectorised_bootstrap_has_the_loops_distribution():
    # Seeds noisy against the effects, and 1..6 seeds per configuration, so that dropping
    # the within-configuration resampling narrows the intervals by about a quarter.
    rng = np.random.default_rng(0)
    G = 60
    Xc = rng.integers(0, 2, (G, 21))
    beta = rng.normal(0, 0.05, 21)
    beta[:6] = [0.1, 0.08, 0.06, 0.05, 0.04, 0.03]
    X = np.repeat(Xc, rng.integers(1, 7, G), axis=0).astype(float)
    y = X @ beta + 0.3 + rng.normal(0, 0.15, len(X))
    B = 400
    new = LassoImportance(n_bootstrap=B, random_state=1).fit(X, y)
    old = _loop_bootstrap(X, y, B, seed=2)
    sd_ratio = new.bootstrap_coef_.std(axis=0).mean() / old.std(axis=0).mean()
    assert 0.9 < sd_ratio < 1.1
    ci_old = np.quantile(old, [0.025, 0.975], axis=0).T
    width = (ci_old[:, 1] - ci_old[:, 0]).mean()
    assert 0.9 < (new.ci_[:, 1] - new.ci_[:, 0]).mean() / width < 1.1
    assert np.abs(new.ci_ - ci_old).max() < 0.3 * width
    np.testing.assert_allclose(new.bootstrap_coef_.mean(axis=0), old.mean(axis=0), atol=0.15 * width)
    again = LassoImportance(n_bootstrap=B, random_state=1).fit(X, y)
    np.testing.assert_array_equal(again.ci_, new.ci_)  # a fixed random_state: the same intervals


def test_uncertainty_refuses_a_gp_budget_beyond_its_cap():
    from tactopt.analysis.strategies import MAX_GP_EVALS

    make_strategy("uncertainty", max_evals=MAX_GP_EVALS)
    with pytest.raises(InputError, match=f"at most {MAX_GP_EVALS}.*random"):
        make_strategy("uncertainty", max_evals=MAX_GP_EVALS + 1)
    # the other strategies have no GP and no such cap
    assert make_strategy("random", max_evals=10 * MAX_GP_EVALS).max_evals == 10 * MAX_GP_EVALS


def test_seed_bootstrap_through_moments_equals_plain_fits():
    # resample="seeds" keeps the design: its fits through the moments are the plain Lasso fits
    rng = np.random.default_rng(10)
    G = 120
    X = np.repeat(rng.integers(0, 2, (G, 21)), 3, axis=0).astype(float)
    y = X @ np.linspace(0.06, -0.03, 21) + 0.3 + rng.normal(0, 0.05, len(X))
    imp = LassoImportance(n_bootstrap=20, random_state=3, resample="seeds").fit(X, y)
    g = np.unique(X.astype(np.int8), axis=0, return_inverse=True)[1].ravel()
    order = np.argsort(g, kind="stable")
    sizes = np.bincount(g)
    starts = np.r_[0, np.cumsum(sizes)[:-1]]
    Xc, ys, slot = X[order[starts]], y[order], np.repeat(np.arange(G), sizes)
    draws = np.random.default_rng(3)
    for b in range(20):  # the same draws, each fitted on the G configuration rows
        rows = starts[slot] + draws.integers(0, sizes[slot])
        yb = np.bincount(slot, weights=ys[rows], minlength=G) / sizes
        ref = Lasso(alpha=0.001, max_iter=1000, tol=1e-4).fit(Xc, yb).coef_
        np.testing.assert_allclose(imp.bootstrap_coef_[b], ref, atol=1e-9)


def test_array_anova_and_means_are_scipys():
    from scipy.stats import f_oneway

    from tactopt.analysis.signal import _group_means, _one_way_anova

    rng = np.random.default_rng(11)
    vals = [rng.normal(rng.random(), 0.1, rng.integers(2, 9)) for _ in range(40)]
    f, p, means = _one_way_anova(vals)
    ref = f_oneway(*vals)
    assert f == pytest.approx(ref.statistic, rel=1e-9) and p == pytest.approx(
        ref.pvalue, rel=1e-6, abs=1e-300
    )
    np.testing.assert_allclose(means, [v.mean() for v in vals], rtol=1e-12)
    got = _group_means({"a": [0.1, 0.3], "b": [], "c": np.array([0.5])})
    assert got == pytest.approx({"a": 0.2, "c": 0.5})
    assert _one_way_anova([np.array([1.0, 1.0]), np.array([1.0, 1.0])])[:2] == (0.0, 1.0)
    assert _one_way_anova([np.array([1.0, 1.0]), np.array([2.0, 2.0])])[:2] == (np.inf, 0.0)
