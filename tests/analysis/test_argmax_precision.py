"""The argmax over all subsets is exact (issue 11 item 6): enumeration vs a float64 brute force.

The hard regime is a long length scale with the noise at its floor: every candidate is
correlated > 0.98 with every training point, the posterior variances are tiny against
``sigma_f^2``, and a float32 quadratic form picked subsets holding 5-20 % of the true
maximum variance there.
"""

import numpy as np
import pytest

from tactopt.analysis import surrogate
from tactopt.analysis.surrogate import gp_posterior_variance_all

NOISE_FLOOR = 1e-6  # GPSurrogate's lower bound on sigma_n^2 (normalized units)


def bits(z, n_bits):
    return ((np.asarray(z, dtype=np.int64)[:, None] >> np.arange(n_bits)) & 1).astype(np.int8)


def brute_force_variance(train_ints, cand_ints, sf2, ell, sn2, n_bits):
    """Eq. (3) from explicit bit vectors and a dense float64 solve, nothing shared."""
    X, Z = bits(train_ints, n_bits), bits(cand_ints, n_bits)

    def k(a, b):
        h = (a[:, None, :] != b[None, :, :]).sum(-1)
        return sf2 * np.exp(-h / (2.0 * ell * ell))

    K = k(X, X) + sn2 * np.eye(len(X))
    kz = k(Z, X)
    return sf2 - np.einsum("ij,ji->i", kz, np.linalg.solve(K, kz.T))


def train_set(rng, n_train, n_bits):
    return rng.choice(2**n_bits, n_train, replace=False)


@pytest.mark.parametrize("ell", [0.7, 3.0, 20.0, 30.0])
@pytest.mark.parametrize("sn2", [NOISE_FLOOR, 0.05])
@pytest.mark.parametrize("seed", [0, 1])
@pytest.mark.parametrize("recheck", ["window", "every candidate"])
def test_enumeration_matches_brute_force_on_all_subsets(ell, sn2, seed, recheck, monkeypatch):
    if recheck == "every candidate":  # the exact path taken when the uncertain window is large
        monkeypatch.setattr(surrogate, "MAX_RECHECK", 0)
    n_bits, sf2 = 12, 1.3
    rng = np.random.default_rng(seed)
    t = train_set(rng, 14, n_bits)
    v = gp_posterior_variance_all(t, sf2, ell, sn2, n_bits=n_bits)
    ref = brute_force_variance(t, np.arange(2**n_bits), sf2, ell, sn2, n_bits)
    assert v.shape == (2**n_bits,) and v.dtype == np.float64
    top = ref.max()
    # the values agree to a small fraction of the largest variance, everywhere
    np.testing.assert_allclose(v, np.maximum(ref, 0.0), rtol=0, atol=1e-6 * top + 1e-12)
    # and the chosen subset holds the maximum variance (ties within rounding allowed)
    assert ref[int(np.argmax(v))] >= top * (1 - 1e-6)


def test_a21_choice_has_the_largest_float64_variance_among_the_top_candidates():
    n_bits, sf2, ell, sn2 = 21, 1.0, 25.0, NOISE_FLOOR
    rng = np.random.default_rng(5)
    t = train_set(rng, 24, n_bits)
    v = gp_posterior_variance_all(t, sf2, ell, sn2)
    chosen = int(np.argmax(v))
    top = np.argpartition(-v, 300)[:300]
    cands = np.unique(np.concatenate([top, rng.integers(0, 2**n_bits, 300), [chosen]]))
    ref = brute_force_variance(t, cands, sf2, ell, sn2, n_bits)
    np.testing.assert_allclose(v[cands], np.maximum(ref, 0.0), rtol=0, atol=1e-6 * ref.max())
    assert ref[np.searchsorted(cands, chosen)] >= ref.max() * (1 - 1e-6)
