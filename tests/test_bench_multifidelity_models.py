"""benchmarks/bench_multifidelity_models.py: the correction models and the summary it commits."""

import numpy as np
import pytest

from tactopt.configs import N_A21


@pytest.fixture(scope="module")
def bench(load_benchmark):
    return load_benchmark("bench_multifidelity_models")


def _fidelities(rng, d):
    a = rng.normal(0.0, 0.03, N_A21)
    Xl = rng.integers(0, 2, (400, N_A21)).astype(float)
    Xh = rng.integers(0, 2, (24, N_A21)).astype(float)
    yl = 0.2 + Xl @ a
    yh = 0.1 + 1.5 * (0.2 + Xh @ a) + Xh @ d
    return a, Xl, yl, Xh, yh


def test_a_sparse_correction_on_the_residual_is_found(bench):
    rng = np.random.default_rng(0)
    d = np.zeros(N_A21)
    d[[3, 11]] = -0.15
    a, Xl, yl, Xh, yh = _fidelities(rng, d)
    for est in ("lasso_residual", "ard_residual"):
        eff = bench.model_effects(est, Xl, yl, Xh, yh)
        assert set(np.argsort(eff)[:2]) == {3, 11}, est
        np.testing.assert_allclose(eff, 1.5 * a + d, atol=0.02)


def test_a_fixed_tau_is_the_only_value_the_model_may_choose(bench):
    rng = np.random.default_rng(1)
    _, Xl, yl, Xh, yh = _fidelities(rng, np.zeros(N_A21))
    m = bench.BiasCorrectedLinearModel(tau_grid=(0.02,)).fit(Xl, yl, Xh, yh)
    assert m.tau_ == 0.02
    np.testing.assert_allclose(bench.model_effects("tau=0.02", Xl, yl, Xh, yh), m.coef_)
    with pytest.raises(ValueError, match="unknown model"):
        bench.model_effects("gp", Xl, yl, Xh, yh)


def test_summary_targets_the_default_at_its_largest_n_and_counts_retrains(bench):
    grid = (6, 12, 24)

    def land(default, other):
        return {
            "kinds": {"k": {"curves": {"default": dict(zip(grid, default)), "m": dict(zip(grid, other))}}}
        }

    s = bench.summarize(
        [land((0.2, 0.5, 0.9), (0.8, 0.92, 0.95)), land((0.4, 0.7, 0.9), (0.6, 0.86, 0.93))], grid
    )
    k = s["k"]
    assert k["target"] == pytest.approx(0.9)
    assert k["models"]["m"]["mean"][12] == pytest.approx(0.89)
    assert k["models"]["m"]["worst"][6] == pytest.approx(0.6)
    assert k["retrains_to_reach_target"] == {"default": 24, "m": 24}
    one = land((0.2, 0.5, 0.9), (0.8, 0.92, 0.95))
    one["kinds"]["k"].update(
        detrimental_truth=[-0.03, -0.01, -0.02], noise_sd={"retrains": 12, "sigma": 0.025}
    )
    s = bench.summarize([one], grid)
    assert s["k"]["retrains_to_reach_target"] == {"default": 24, "m": 12}
    assert s["k"]["detrimental_truth"] == {"median": -0.02, "min": -0.03, "max": -0.01}
    assert s["k"]["noise_sd"] == {"retrains": 12, "median": 0.025}
