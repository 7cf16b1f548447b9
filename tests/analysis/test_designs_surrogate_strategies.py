import numpy as np
import pytest

from tactopt.analysis.designs import b_design, paper_initial_design, pb24_matrix, plackett_burman
from tactopt.analysis.strategies import STRATEGIES, UncertaintyStrategy, make_strategy
from tactopt.analysis.surrogate import (
    GPSurrogate,
    gp_posterior_variance_all,
    ints_to_masks,
    linear_scores,
    masks_to_ints,
    popcount_table,
)
from tactopt.configs import A21_CHANNELS, mask_to_config


def test_b_design_sets():
    labels, X = b_design()
    assert labels == [f"B{i}" for i in range(1, 11)]
    assert mask_to_config(X[0]).name == "A21[Thumb1,Thumb2,Thumb3,Thumb4]"
    assert mask_to_config(X[6]).name == "A21[Thumb2,Fore2,Mid2,Ring2,Little2]"
    assert mask_to_config(X[9]).name == "A21[Thumb4,Fore4,Mid4,Ring4,Little4,Palm]"
    # every channel is on in at least one B configuration (palm only through B10)
    assert X.any(0).all()
    assert paper_initial_design()[0][:2] == ["A21", "A0"]


def test_plackett_burman_is_orthogonal_and_balanced():
    M = pb24_matrix()
    assert M.shape == (24, 23)
    np.testing.assert_array_equal(M.T @ M, 24 * np.eye(23))
    P = plackett_burman(24).astype(int) * 2 - 1
    assert (P.sum(0) == 0).all()
    F = plackett_burman()
    assert len(F) == 48 and (F[24:] == ~F[:24]).all()
    with pytest.raises(ValueError):
        plackett_burman(49)


def test_popcount_and_codes():
    pc = popcount_table()
    z = np.array([0, 1, 3, 2**21 - 1, 0b1010101])
    assert pc[z].tolist() == [0, 1, 2, 21, 4]
    rng = np.random.default_rng(0)
    X = rng.integers(0, 2, (20, 21)).astype(bool)
    np.testing.assert_array_equal(ints_to_masks(masks_to_ints(X)), X)


def test_exact_variance_matches_sklearn_and_eq3():
    rng = np.random.default_rng(1)
    X = rng.integers(0, 2, (15, 21)).astype(bool)
    y = 0.3 + 0.1 * X[:, :5].mean(1) + rng.normal(0, 0.01, 15)
    gp = GPSurrogate(random_state=0).fit(X, y)
    var = gp.variance_all()
    Z = rng.integers(0, 2, (3000, 21))
    _, std = gp.predict(Z, return_std=True)  # sklearn's std, observation noise removed
    np.testing.assert_allclose(np.sqrt(var[masks_to_ints(Z)]), std, rtol=2e-3, atol=1e-6)
    # Eq. (3) by hand in kernel units for one candidate
    t = masks_to_ints(X)
    sf2, ell, sn2 = 0.7, 2.5, 0.05
    v = gp_posterior_variance_all(t, sf2, ell, sn2)

    def k(a, b):
        return sf2 * np.exp(-((a[:, None, :] != b[None, :, :]).sum(-1)) / (2 * ell * ell))

    z = Z[:5].astype(bool)
    K = k(X, X) + sn2 * np.eye(15)
    kz = k(z, X)
    ref = sf2 - np.einsum("ij,jk,ik->i", kz, np.linalg.inv(K), kz)
    np.testing.assert_allclose(v[masks_to_ints(z)], ref, rtol=1e-4, atol=1e-6)


@pytest.mark.parametrize("criterion", ["d", "a"])
def test_linear_scores_match_brute_force(criterion):
    rng = np.random.default_rng(2)
    A = rng.normal(size=(22, 22))
    S = A @ A.T / 22
    sc = linear_scores(S, 0.3, criterion)
    Z = rng.integers(0, 2**21, 4000)
    Phi = np.c_[np.ones(len(Z)), ints_to_masks(Z)]
    quad = np.einsum("ij,jk,ik->i", Phi, S, Phi)
    ref = quad if criterion == "d" else ((Phi @ S)[:, 1:] ** 2).sum(1) / (0.3 + quad)
    np.testing.assert_allclose(sc[Z], ref, rtol=1e-4)


def _oracle(mask):
    w = np.linspace(-0.03, 0.05, 21)
    return float(0.3 + np.asarray(mask, float) @ w)


@pytest.mark.parametrize("name", sorted(STRATEGIES))
def test_ask_tell_protocol(name):
    s = make_strategy(name, max_evals=14, random_state=0)
    seen = set()
    while not s.should_stop():
        batch = s.ask(3)
        assert 1 <= len(batch) <= 3
        for m in batch:
            assert m.shape == (21,) and m.dtype == bool
            z = int(masks_to_ints(m)[0])
            assert z not in seen
            seen.add(z)
            assert s.label(m)
            s.tell(m, _oracle(m))
    assert s.n_told == 14 and s.ask(1) == []
    X, y = s.observations
    assert X.shape == (14, 21)


def test_registry_unknown_name_lists_allowed():
    with pytest.raises(ValueError, match="plackett_burman"):
        make_strategy("simulated_annealing")


def test_uncertainty_picks_max_variance_and_batch_is_sequential():
    s = UncertaintyStrategy(max_evals=20, random_state=0)
    for m in s.ask(12):
        s.tell(m, _oracle(m))
    gp = s.surrogate()
    a, b = s.ask(2)
    var = gp.variance_all()
    za, zb = (int(masks_to_ints(m)[0]) for m in (a, b))
    assert var[za] == pytest.approx(var.max(), rel=1e-4)
    var2 = gp.variance_all([za])  # second pick: max variance with the first added (y-free)
    taken = masks_to_ints(s.observations[0]).tolist() + [za]
    var2[taken] = -1
    assert var2[zb] == pytest.approx(var2.max(), rel=1e-4)
    assert s.label(a) == "C1" and s.label(b) == "C2"


def test_uncertainty_stops_on_threshold():
    s = UncertaintyStrategy(max_evals=40, std_threshold=10.0, random_state=0)
    for m in s.ask(12):
        s.tell(m, _oracle(m))
    assert s.should_stop() and s.max_std_history[-1][0] == 12
    s2 = UncertaintyStrategy(max_evals=40, std_threshold=0.0, random_state=0)
    for m in s2.ask(12):
        s2.tell(m, _oracle(m))
    assert not s2.should_stop()


def test_d_optimal_first_pick_after_anchors_is_balanced():
    s = make_strategy("d_optimal", random_state=0)
    for m in s.ask(2):
        s.tell(m, _oracle(m))
    (m,) = s.ask(1)
    assert 8 <= m.sum() <= 13  # roughly half the channels: the most informative contrast
    assert len(A21_CHANNELS) == 21
