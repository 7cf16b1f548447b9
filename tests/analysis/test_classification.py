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
