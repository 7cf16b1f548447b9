"""Per-sensor importance by Lasso (Sec. IV-C, Eq. 4) and the verification groups (Sec. V-A).

Eq. (4) is ``argmin_b 1/(2n) sum_i (y_i - b0 - x_i'b)^2 + lambda ||b||_1``, which is
exactly the objective of :class:`sklearn.linear_model.Lasso` with ``alpha = lambda``.

Verification groups
-------------------
With coefficients ``b`` and the ranking ``r`` (channels by ``b`` descending, ties by
channel order):

* ``D1 = {j : b_j > 0}`` (beneficial), ``D2 = {b_j > 0.001}``, ``D3 = {b_j > 0.005}``;
* ``D5`` = the ``min(5, |D3|)`` top-ranked channels of ``D3``;
* ``D4`` = the ``ceil((|D3| + |D5|) / 2)`` top-ranked channels of ``D3``: the paper's
  "progressively remove the lowest-ranked sensor until five remain", sampled at its
  midpoint (the paper's D3 = 9, D4 = 7, D5 = 5 sensors follow this rule). When
  ``|D3| <= 5`` the groups D3, D4, D5 coincide.
* ``D6 = {j : b_j <= 0}`` (the detrimental and redundant set).

So ``D1 ⊇ D2 ⊇ D3 ⊇ D4 ⊇ D5`` and ``D1 ∪ D6`` is every channel. An empty group is the
configuration ``A0``.
"""

from __future__ import annotations

import math

import numpy as np
from sklearn.base import BaseEstimator
from sklearn.linear_model import Lasso
from sklearn.utils.validation import check_is_fitted

from tactopt.configs import A21_CHANNELS, N_A21, mask_to_config, mask_to_string

BENEFICIAL, DETRIMENTAL, REDUNDANT = "beneficial", "detrimental", "redundant"
GROUP_NAMES = ("D1", "D2", "D3", "D4", "D5", "D6")


def _group_rows(X: np.ndarray) -> np.ndarray:
    """Group id per row: identical masks share a configuration."""
    _, inv = np.unique(np.asarray(X, dtype=np.int8), axis=0, return_inverse=True)
    return inv.ravel()


class LassoImportance(BaseEstimator):
    """Sensor importance from Lasso coefficients (Eq. 4) with bootstrap confidence intervals.

    Parameters
    ----------
    alpha : float
        ``lambda`` of Eq. (4) (0.001 in the paper).
    max_iter, tol : int, float
        Coordinate-descent settings (1000, 1e-4 in the paper).
    n_bootstrap : int
        Bootstrap replicates for the confidence intervals (0 disables them).
    ci : float
        Confidence level of the percentile intervals.
    random_state : int, Generator or None

    Attributes
    ----------
    coef_ : ndarray (21,)
        ``beta_hat`` of Eq. (4), fitted on the per-configuration mean success.
    intercept_ : float
    normalized_ : ndarray (21,)
        ``coef_`` divided by the largest positive coefficient (the paper's ±%; by the
        largest ``|coef|`` when none is positive; zeros when all are zero).
    partition_ : ndarray of str (21,)
        beneficial (> 0), detrimental (< 0), redundant (== 0).
    ranking_ : ndarray of int (21,)
        Channel indices by ``coef_`` descending (stable).
    ci_ : ndarray (21, 2)
        Percentile bootstrap interval of each coefficient, resampling configurations and,
        within each, seeds (NaN without bootstrap).
    bootstrap_coef_ : ndarray (n_bootstrap, 21)
    n_configs_, n_observations_ : int
    """

    def __init__(
        self,
        alpha: float = 0.001,
        max_iter: int = 1000,
        tol: float = 1e-4,
        n_bootstrap: int = 200,
        ci: float = 0.95,
        random_state=None,
    ):
        self.alpha = alpha
        self.max_iter = max_iter
        self.tol = tol
        self.n_bootstrap = n_bootstrap
        self.ci = ci
        self.random_state = random_state

    def _lasso(self, X, y, record: bool = False) -> Lasso:
        # Eq. (4): sklearn's Lasso minimizes 1/(2n)||y - b0 - Xb||^2 + alpha ||b||_1
        import warnings

        from sklearn.exceptions import ConvergenceWarning

        # The paper's max_iter=1000 sometimes stops short of tol on ~20 rows; that is a
        # property of the protocol, recorded in ``converged_`` rather than printed.
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always", ConvergenceWarning)
            model = Lasso(alpha=self.alpha, max_iter=self.max_iter, tol=self.tol).fit(X, y)
        if record:
            self.converged_ = not any(issubclass(w.category, ConvergenceWarning) for w in caught)
        return model

    def fit(self, X, y, groups=None):
        """Fit on observations.

        Parameters
        ----------
        X : array (n_obs, 21) of 0/1
            One row per observation (e.g. per (configuration, seed)).
        y : array (n_obs,)
            Success rate of each observation.
        groups : array (n_obs,), optional
            Configuration id of each row; by default identical rows are one configuration.
            The point estimate uses one mean per configuration, as in the paper.
        """
        X = np.asarray(X, dtype=float)
        y = np.asarray(y, dtype=float)
        if X.ndim != 2 or X.shape[1] != N_A21:
            raise ValueError(f"X must have shape (n, {N_A21}), got {X.shape}")
        if len(y) != len(X):
            raise ValueError(f"X has {len(X)} rows but y has {len(y)}")
        if len(X) == 0:
            raise ValueError("no observations to fit")
        g = (
            _group_rows(X)
            if groups is None
            else np.unique(np.asarray(groups), return_inverse=True)[1].ravel()
        )
        ids = np.unique(g)
        rows = [np.flatnonzero(g == i) for i in ids]
        Xc = np.array([X[r[0]] for r in rows])
        yc = np.array([y[r].mean() for r in rows])
        model = self._lasso(Xc, yc, record=True)
        self.coef_ = model.coef_.copy()
        self.intercept_ = float(model.intercept_)
        self.n_configs_, self.n_observations_ = len(rows), len(X)
        self.normalized_ = normalize_coefficients(self.coef_)
        self.partition_ = partition(self.coef_)
        self.ranking_ = ranking(self.coef_)
        rng = np.random.default_rng(self.random_state)
        boot = np.empty((self.n_bootstrap, N_A21))
        for b in range(self.n_bootstrap):
            pick = rng.integers(0, len(rows), len(rows))
            yb = np.array([y[rng.choice(rows[i], len(rows[i]))].mean() for i in pick])
            boot[b] = self._lasso(Xc[pick], yb).coef_
        self.bootstrap_coef_ = boot
        if self.n_bootstrap:
            q = (1 - self.ci) / 2
            self.ci_ = np.quantile(boot, [q, 1 - q], axis=0).T
        else:
            self.ci_ = np.full((N_A21, 2), np.nan)
        return self

    def predict(self, X) -> np.ndarray:
        """Linear prediction ``b0 + x'b``."""
        check_is_fitted(self, "coef_")
        return self.intercept_ + np.asarray(X, dtype=float) @ self.coef_

    def channels(self, names=A21_CHANNELS) -> list[dict]:
        """``[{"name", "coef", "normalized", "class", "ci": [lo, hi]}]`` in channel order."""
        check_is_fitted(self, "coef_")
        return [
            {"name": n, "coef": float(c), "normalized": float(z), "class": str(k), "ci": [_f(lo), _f(hi)]}
            for n, c, z, k, (lo, hi) in zip(names, self.coef_, self.normalized_, self.partition_, self.ci_)
        ]


def _f(v):
    return None if not np.isfinite(v) else float(v)


def normalize_coefficients(coef) -> np.ndarray:
    """``coef / max positive coef`` (the paper's ±% with the top sensor at +100 %)."""
    coef = np.asarray(coef, dtype=float)
    top = coef.max(initial=0.0)
    if top <= 0:
        top = np.abs(coef).max(initial=0.0)
    return coef / top if top > 0 else np.zeros_like(coef)


def partition(coef) -> np.ndarray:
    """Three-way partition (Sec. IV-C): beneficial > 0, detrimental < 0, redundant == 0."""
    coef = np.asarray(coef, dtype=float)
    return np.where(coef > 0, BENEFICIAL, np.where(coef < 0, DETRIMENTAL, REDUNDANT)).astype(object)


def ranking(coef) -> np.ndarray:
    """Channel indices by coefficient, largest first (ties keep channel order)."""
    return np.argsort(-np.asarray(coef, dtype=float), kind="stable")


def verification_groups(coef, thresholds=(0.0, 0.001, 0.005), n_final: int = 5) -> dict[str, np.ndarray]:
    """The ablation groups D1..D6 of Sec. V-A as boolean masks (see the module docstring)."""
    coef = np.asarray(coef, dtype=float)
    if coef.shape != (N_A21,):
        raise ValueError(f"coef must have shape ({N_A21},), got {coef.shape}")
    order = ranking(coef)
    groups = {}
    for name, thr in zip(("D1", "D2", "D3"), thresholds):
        groups[name] = coef > thr

    def top(k):
        m = np.zeros(N_A21, bool)
        m[[j for j in order if groups["D3"][j]][:k]] = True
        return m

    m3 = int(groups["D3"].sum())
    n5 = min(n_final, m3)
    groups["D4"] = top(math.ceil((m3 + n5) / 2))
    groups["D5"] = top(n5)
    groups["D6"] = coef <= 0
    return groups


def groups_to_dict(groups: dict[str, np.ndarray]) -> dict[str, dict]:
    """``{"D1": {"config", "mask", "channels", "n"}}`` for JSON."""
    return {
        k: {
            "config": mask_to_config(m).name,
            "mask": mask_to_string(m),
            "channels": [A21_CHANNELS[j] for j in np.flatnonzero(m)],
            "n": int(m.sum()),
        }
        for k, m in groups.items()
    }
