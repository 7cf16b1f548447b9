"""Statistics without pseudo-replication (issue 11 item 7): a test over independent seeds beside
the paper's paired test over evaluation epochs x seeds, and Table I saying which is which."""

import numpy as np
import pytest
from scipy import stats

from tactopt.analysis.stats import PAPER_UNIT, SEED_UNIT, seed_level_ttest, significance_table
from tactopt.report import builders as B
from tactopt.report.html import significance_table_html


def runs(seed_means, n_epochs=50, noise=0.01, seed=0):
    """Seeds x epochs: each run its own level, small episode noise around it."""
    rng = np.random.default_rng(seed)
    return np.asarray(seed_means)[:, None] + noise * rng.standard_normal((len(seed_means), n_epochs))


def test_seed_level_test_is_welch_over_per_seed_means():
    a, b = runs([0.62, 0.55, 0.58]), runs([0.40, 0.47, 0.44, 0.41], seed=1)
    r = seed_level_ttest(a, b)
    ref = stats.ttest_ind(a.mean(1), b.mean(1), equal_var=False)
    assert r["p"] == pytest.approx(ref.pvalue) and r["t"] == pytest.approx(ref.statistic)
    assert (r["n_a"], r["n_b"]) == (3, 4) and r["unit"] == SEED_UNIT
    assert r["diff"] == pytest.approx(a.mean(1).mean() - b.mean(1).mean())


def test_epochs_of_three_runs_are_not_150_independent_samples():
    # the runs of a and b differ by a seed-to-seed spread larger than their difference:
    # the epoch-paired test is confident, the test of configurations is not
    a, b = runs([0.50, 0.56, 0.47]), runs([0.45, 0.52, 0.44], seed=1)
    df, rows = significance_table({"block": {"A92": a, "A21": b}}, comparisons=[("A92", "A21")])
    (row,) = rows
    assert row["n"] == 150 and row["unit"] == PAPER_UNIT and row["p"] < 1e-3
    assert (row["n_seeds_a"], row["n_seeds_b"]) == (3, 3) and row["p_seeds"] > 0.05
    assert row["stars"] == "***" and row["stars_seeds"] == "n.s."
    assert {"p_seeds", "n_seeds_a", "unit_seeds"} <= set(df.columns)


def test_one_seed_has_no_seed_level_test():
    a, b = runs([0.6]), runs([0.4], seed=1)
    (row,) = significance_table({"block": {"A92": a, "A21": b}}, comparisons=[("A92", "A21")])[1]
    assert row["p"] < 1e-3 and row["n"] == 50
    assert row["p_seeds"] is None and row["stars_seeds"] == "n/a" and row["n_seeds_a"] == 1


def test_table_one_shows_both_tests_with_their_n():
    a, b = runs([0.50, 0.56, 0.47]), runs([0.45, 0.52, 0.44], seed=1)
    samples = {"block": {"A92": a, "A21": b}, "egg": {"A92": runs([0.9]), "A21": runs([0.8], seed=2)}}
    _, rows = significance_table(samples, comparisons=[("A92", "A21")])
    t = B.significance_table_data(rows)
    cell = t.cells[("block", "A92 vs A21")]
    assert cell.n == 150 and cell.n_seeds == (3, 3) and cell.p_seeds == pytest.approx(rows[0]["p_seeds"])
    html = significance_table_html(t)
    assert "n = 150 epoch×seed pairs" in html and "n = 3 vs 3 runs" in html
    assert "pseudo-replicates" in html and "independent training runs" in html
    assert "not testable (n = 1 vs 1 runs" in html  # egg: one seed per configuration
