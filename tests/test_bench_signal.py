"""The between-configuration signal test of benchmarks/bench_amortized_validation.py.

The benchmark decides, from a configurations x episodes table of 0/1 successes on common
episodes, whether the configurations differ at all; its two-way analysis of variance is written
by hand, so it is checked here against tables whose truth is known.
"""

import numpy as np
import pytest
from scipy import stats


@pytest.fixture(scope="module")
def bench(load_benchmark):
    return load_benchmark("bench_amortized_validation")


def _table(rng, means, n, shared=0.3):
    """0/1 successes: a shared per-episode difficulty (common random numbers) plus each
    configuration's own mean."""
    difficulty = rng.normal(0.0, shared, size=n)
    p = np.clip(np.asarray(means)[:, None] + difficulty[None, :], 0.0, 1.0)
    return (rng.random(p.shape) < p).astype(float)


def test_the_residual_variance_is_the_two_way_anova_s(bench):
    rng = np.random.default_rng(0)
    s = rng.random((5, 40))
    row = bench.two_way_signal(s)
    # the residual mean square computed the long way: configuration and episode means removed
    fitted = s.mean(1)[:, None] + s.mean(0)[None, :] - s.mean()
    ms_resid = ((s - fitted) ** 2).sum() / (4 * 39)
    assert row["noise_variance_sigma2_over_n"] == pytest.approx(ms_resid / 40)
    ms_conf = 40 * s.mean(1).var(ddof=1)
    assert row["f_statistic"] == pytest.approx(ms_conf / ms_resid)
    assert row["p_value_all_equal"] == pytest.approx(stats.f.sf(ms_conf / ms_resid, 4, 4 * 39))


def test_configurations_that_differ_are_detected_and_their_spread_estimated(bench):
    rng = np.random.default_rng(1)
    means = np.linspace(0.2, 0.6, 12)  # true SD 0.13
    row = bench.two_way_signal(_table(rng, means, 400))
    assert row["p_value_all_equal"] < 1e-6
    assert row["estimated_true_sd"] == pytest.approx(means.std(ddof=1), rel=0.15)
    assert row["true_sd_upper_95"] >= row["estimated_true_sd"]
    assert row["episodes_for_noise_equal_to_signal_extrapolated"] is not None


def test_identical_configurations_give_no_signal_and_a_small_upper_bound(bench):
    rng = np.random.default_rng(2)
    rows = [bench.two_way_signal(_table(rng, np.full(20, 0.35), 200)) for _ in range(20)]
    # under "all equal" the p-value is about uniform: rarely below 0.01
    assert sum(r["p_value_all_equal"] < 0.01 for r in rows) <= 2
    assert all(r["true_sd_upper_95"] < 0.05 for r in rows)
    assert any(r["note"] for r in rows if "note" in r)


def test_seed_noise_is_the_seeds_spread_against_their_own_errors(bench):
    rows = {
        "A21": [
            {"seed": 0, "success": 0.4, "se": 0.02},
            {"seed": 1, "success": 0.5, "se": 0.02},
            {"seed": 2, "success": 0.3, "se": 0.02},
        ],
        "A0": [{"seed": 0, "success": 0.45, "se": 0.02}],  # one seed: no spread to report
    }
    out = bench.seed_noise(rows)
    assert list(out) == ["A21"]
    a = out["A21"]
    assert a["seeds"] == [0, 1, 2] and a["mean"] == pytest.approx(0.4)
    assert a["sd_between_seeds"] == pytest.approx(0.1)  # ddof 1
    assert a["rms_within_run_se"] == pytest.approx(0.02)
    assert a["ratio_between_over_within"] == pytest.approx(5.0)


def test_compare_pairs_fidelities_and_lists_retrained_only_configurations_apart(bench):
    def r(x):
        return {"seed": 0, "success": x, "se": 0.02}

    def a(x):
        return {"source_key": "s", "episodes": 100, "success": x, "se": 0.04}

    data = {
        "retrained": {"A21": [r(0.4), r(0.5)], "A0": [r(0.45)], "T": [r(0.3)], "A92": [r(0.6)]},
        "amortized": {"A21": [a(0.3), a(0.4)], "A0": [a(0.25)], "T": [a(0.2)]},
    }
    out = bench.compare(data)
    assert sorted(out["per_config"]) == ["A0", "A21", "T"] and out["n_configs"] == 3
    assert out["per_config"]["A21"]["gap_amortized_minus_retrained"] == pytest.approx(0.35 - 0.45)
    assert out["mean_absolute_gap"] == pytest.approx((0.1 + 0.2 + 0.1) / 3)
    assert out["spearman"] == pytest.approx(stats.spearmanr([0.45, 0.45, 0.3], [0.25, 0.35, 0.2]).statistic)
    # A92 is not a subset of the conditioned base: in no figure, listed with its mean
    assert out["retrained_only"] == {"A92": {"retrained": [r(0.6)], "retrained_mean": pytest.approx(0.6)}}
