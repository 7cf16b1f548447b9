"""Classification from uncertainty (issue 14 item 4): redundant = interval contains 0."""

import numpy as np
import pytest

from tactopt.analysis.designs import plackett_burman
from tactopt.analysis.importance import LassoImportance, partition, partition_from_interval


def test_partition_from_interval_by_hand():
    ci = np.array([[0.01, 0.05], [-0.04, -0.001], [-0.01, 0.02], [0.0, 0.03], [-0.02, 0.0]])
    assert list(partition_from_interval(ci)) == [
        "beneficial",
        "detrimental",
        "redundant",
        "redundant",  # an interval touching 0 contains it
        "redundant",
    ]


def designed_runs(n_seeds: int, noise: float = 0.01, seed: int = 0):
    """PB-24 design; channel 0 helps (+0.05), channel 1 hurts (-0.04), the rest do nothing."""
    D = plackett_burman(24).astype(float)
    rng = np.random.default_rng(seed)
    X = np.repeat(D, n_seeds, axis=0)
    g = np.repeat(np.arange(len(D)), n_seeds)
    y = 0.3 + 0.05 * X[:, 0] - 0.04 * X[:, 1] + noise * rng.standard_normal(len(X))
    return X, y, g


def test_interval_rule_finds_the_redundant_channels_the_sign_rule_misses():
    X, y, g = designed_runs(3)
    kw = dict(n_bootstrap=200, random_state=0)
    by_interval = LassoImportance(**kw).fit(X, y, groups=g)
    by_sign = LassoImportance(classify="sign", **kw).fit(X, y, groups=g)
    assert by_interval.resample_ == "seeds"  # 3 seeds per configuration: the design is kept
    p = by_interval.partition_
    assert p[0] == "beneficial" and p[1] == "detrimental"
    assert (p[2:] == "redundant").sum() >= 16  # of 19 channels without an effect
    assert list(by_sign.partition_) == list(partition(by_sign.coef_))
    assert (by_sign.partition_[2:] == "redundant").sum() < (p[2:] == "redundant").sum()
    # the point estimate and the ranking do not depend on the rule
    np.testing.assert_array_equal(by_interval.coef_, by_sign.coef_)


def test_one_seed_resamples_configurations_and_no_bootstrap_falls_back_on_the_sign():
    X, y, g = designed_runs(1)
    imp = LassoImportance(n_bootstrap=50, random_state=0).fit(X, y, groups=g)
    assert imp.resample_ == "configurations"
    assert list(imp.partition_) == list(partition_from_interval(imp.ci_))
    none = LassoImportance(n_bootstrap=0).fit(X, y, groups=g)
    assert list(none.partition_) == list(partition(none.coef_))


@pytest.mark.parametrize("kw, word", [({"classify": "vote"}, "classify"), ({"resample": "rows"}, "resample")])
def test_unknown_rule_names_the_allowed_ones(kw, word):
    X, y, g = designed_runs(2)
    with pytest.raises(ValueError, match=word):
        LassoImportance(n_bootstrap=5, **kw).fit(X, y, groups=g)


def moderate_effects_one_seed(seed: int):
    """36 configurations (orthogonal), one seed each: 8 channels help and 4 hurt by 0.02-0.03."""
    from tactopt.analysis.designs import orthogonal_design

    D = orthogonal_design(36).astype(float)
    beta = np.zeros(21)
    beta[:8], beta[8:12] = np.linspace(0.02, 0.03, 8), -np.linspace(0.02, 0.03, 4)
    truth = np.where(beta > 0, "beneficial", np.where(beta < 0, "detrimental", "redundant"))
    y = 0.3 + D @ beta + 0.01 * np.random.default_rng(seed).standard_normal(len(D))
    return D, y, truth


@pytest.mark.parametrize("seed", [1, 2, 3, 4])
def test_posterior_rule_classifies_one_seed_designs_the_old_rules_do_not(seed):
    X, y, truth = moderate_effects_one_seed(seed)
    kw = dict(n_bootstrap=200, random_state=0)
    new = LassoImportance(classify="posterior", **kw).fit(X, y)
    assert new.partition_rule_ == "posterior"
    assert list(new.partition_) == list(truth)
    # the old default (configuration bootstrap: one seed each) calls real effects redundant
    old = LassoImportance(**kw).fit(X, y)
    assert old.resample_ == "configurations" and np.mean(old.partition_ == truth) < 0.8
    # the paper's sign rule: the Lasso leaves redundant channels small non-zero coefficients
    sign = LassoImportance(classify="sign", **kw).fit(X, y)
    assert (sign.coef_[12:] != 0).any() and np.mean(sign.partition_ == truth) < 1.0
    # the ranking and the D-groups' coefficients stay the Lasso's
    np.testing.assert_array_equal(new.coef_, sign.coef_)


def test_posterior_rule_falls_back_on_the_interval_when_least_squares_is_not_identified():
    X, y, _ = moderate_effects_one_seed(0)
    imp = LassoImportance(classify="posterior", n_bootstrap=50, random_state=0).fit(X[:20], y[:20])
    assert imp.partition_rule_ == "interval"
    assert list(imp.partition_) == list(partition_from_interval(imp.ci_))


def _write_csv(path, X, y, rows_per_config=1):
    lines = ["config,seed,success"]
    for i, (x, v) in enumerate(zip(X, y)):
        lines.append(f"{''.join(str(int(b)) for b in x)},{i % rows_per_config},{v}")
    path.write_text("\n".join(lines) + "\n")
    return path


def test_importance_from_csv_classifies_one_seed_rows_by_the_posterior(tmp_path):
    # the CLI's `tactopt importance` path: one row per configuration -> the pipeline's rule
    from tactopt.analysis.asktell import importance_from_csv

    X, y, truth = moderate_effects_one_seed(1)
    out = importance_from_csv(_write_csv(tmp_path / "runs.csv", X, y), n_bootstrap=200)
    assert out["classify"] == "posterior"
    assert [c["class"] for c in out["channels"]] == list(truth)
    paper = importance_from_csv(tmp_path / "runs.csv", n_bootstrap=200, method="paper")
    assert paper["classify"] == "sign"


def test_importance_from_csv_keeps_the_seed_interval_with_repeats(tmp_path):
    from tactopt.analysis.asktell import importance_from_csv

    X, y, g = designed_runs(3)
    out = importance_from_csv(_write_csv(tmp_path / "runs.csv", X, y, rows_per_config=3), n_bootstrap=100)
    assert out["classify"] == "interval" and out["resample"] == "seeds"
