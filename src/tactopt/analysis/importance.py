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

Three-way partition (issue 14 item 4)
-------------------------------------
``classify="interval"`` (default): a channel is *beneficial* when the lower end of its
bootstrap interval at level ``ci`` (95 % by default) is above 0, *detrimental* when the
upper end is below 0, and *redundant* when the interval contains 0, i.e. its effect is
indistinguishable from zero at that level. ``classify="sign"`` is the paper's rule (the
sign of the point estimate; at ``lambda = 0.001`` redundant channels keep small non-zero
coefficients, so almost none is redundant). Without bootstrap the sign rule is used.
``classify="posterior"`` (no bootstrap): least-squares effects on the configurations' mean
success with their t standard errors (:func:`~tactopt.analysis.strategies.ols_effects`),
each channel in its most probable region under the flat-prior posterior
(:func:`~tactopt.analysis.strategies.classify_posterior`): *redundant* when
``|b| < POSTERIOR_BAND`` (0.01) is more probable than either sign. It is the rule for one
seed per configuration, where the configuration bootstrap fails: measured at 36 runs on 8
synthetic landscapes (``benchmarks/bench_recovery.py``), worst-case three-way accuracy
0.10 with that bootstrap, 0.57 with band 0.005 and 0.67 with band 0.01
(``benchmarks/results/recovery.json``: ``budget/lasso``, ``budget/posterior``,
``budget/posterior_wide``). The band is twice the benchmark's negligible effect because the
least-squares estimate also carries aliasing error its standard error does not count.
When the design does not identify all effects (fewer configurations than channels + 2,
or rank deficient) it falls back to ``"interval"``; ``partition_rule_`` says which ran.

Which resampling the interval comes from (``resample``):

* ``"seeds"``: the design is kept, and within each configuration its seeds are drawn with
  replacement; the interval is the spread due to training-seed noise, given the
  configurations that were evaluated. Needs 2+ seeds per configuration.
* ``"configurations"``: configurations drawn with replacement, then seeds within each.
  In a saturated design (24 configurations, 22 coefficients) a resample holds ~15
  distinct rows, the Lasso zeroes coefficients arbitrarily and nearly every interval
  reaches 0. Measured on 6 synthetic landscapes, Plackett-Burman 24 x 3 seeds, 95 %
  intervals: three-way accuracy 0.29 with it, 0.84 with ``"seeds"``, 0.76 with the sign
  rule (``benchmarks/bench_classification.py``).
* ``"auto"`` (default): ``"seeds"`` when every configuration has 2+ seeds, else
  ``"configurations"`` (with one seed, within-configuration resampling has nothing to
  draw and would give zero-width intervals).

Multi-task importance (issue 14 item 5)
---------------------------------------
:class:`MultiTaskImportance` fits several tasks' runs in one model: ``mode="shared"`` (one
set of channel effects, an unpenalized offset per task) or ``mode="per-task"`` (Eq. 4 per
task, ranked by the mean normalized coefficient). ``tactopt importance --multi-task
shared|per-task``; without it the analysis is the paper's single-task one. Its rule is
chosen as the single-task one's: ``"posterior"`` (of the multi-task model's least-squares
effects) when a (task, configuration) has one seed, else ``"interval"``.
"""

from __future__ import annotations

import math

import numpy as np
from sklearn.base import BaseEstimator
from sklearn.linear_model import Lasso
from sklearn.utils.validation import check_is_fitted

from tactopt.analysis.strategies import classify_posterior, ols_effects
from tactopt.configs import A21_CHANNELS, N_A21, mask_to_config, mask_to_string
from tactopt.hands import Hand, get_hand

BENEFICIAL, DETRIMENTAL, REDUNDANT = "beneficial", "detrimental", "redundant"
GROUP_NAMES = ("D1", "D2", "D3", "D4", "D5", "D6")
#: Three-way partition rules and bootstrap resampling schemes (see the module docstring).
CLASSIFY_RULES = ("interval", "sign")
#: :class:`LassoImportance` and :class:`MultiTaskImportance` also classify from least-squares uncertainty.
LASSO_CLASSIFY_RULES = (*CLASSIFY_RULES, "posterior")
#: Half-width of the "redundant" region of ``classify="posterior"`` (success-rate units).
POSTERIOR_BAND = 0.01
RESAMPLING = ("auto", "seeds", "configurations")


def group_rows(X: np.ndarray) -> np.ndarray:
    """Group id per row: identical masks share a configuration.

    Ids follow the rows' lexicographic order (column 0 first), as ``np.unique(X, axis=0)``
    numbers them, computed from integer codes (column 0 the highest bit) because sorting
    the rows themselves takes seconds at 100k rows.
    """
    X = np.asarray(X)
    codes = X.astype(np.int64) @ (1 << np.arange(X.shape[1] - 1, -1, -1, dtype=np.int64))
    return np.unique(codes, return_inverse=True)[1].ravel()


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
        Confidence level of the percentile intervals (and of the interval classification).
    random_state : int, Generator or None
    classify : {"interval", "sign", "posterior"}
        Three-way partition from the bootstrap interval (default), the paper's sign rule or
        the least-squares posterior (see the module docstring).
    resample : {"auto", "seeds", "configurations"}
        What the bootstrap draws (see the module docstring).
    n_channels : int
        Columns of ``X``: the hand's base channels (21 on A21, 17 on a four-fingered hand).

    Attributes
    ----------
    coef_ : ndarray (21,)
        ``beta_hat`` of Eq. (4), fitted on the per-configuration mean success.
    intercept_ : float
    normalized_ : ndarray (21,)
        ``coef_`` divided by the largest positive coefficient (the paper's ±%; by the
        largest ``|coef|`` when none is positive; zeros when all are zero).
    partition_ : ndarray of str (21,)
        beneficial, detrimental or redundant by ``classify`` (see the module docstring).
    resample_ : str
        The resampling the intervals came from (``"seeds"`` or ``"configurations"``).
    partition_rule_ : str
        The rule ``partition_`` came from: ``classify``, or its fallback (``"interval"``
        for an unidentified ``"posterior"``, ``"sign"`` without bootstrap).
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
        classify: str = "interval",
        resample: str = "auto",
        n_channels: int = N_A21,
    ):
        self.alpha = alpha
        self.max_iter = max_iter
        self.tol = tol
        self.n_bootstrap = n_bootstrap
        self.ci = ci
        self.random_state = random_state
        self.classify = classify
        self.resample = resample
        self.n_channels = n_channels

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
        # one column per base channel of the hand: 21 on A21, 17 on a four-fingered hand
        if X.ndim != 2 or X.shape[1] != self.n_channels:
            raise ValueError(f"X must have shape (n, {self.n_channels}), got {X.shape}")
        if len(y) != len(X):
            raise ValueError(f"X has {len(X)} rows but y has {len(y)}")
        if len(X) == 0:
            raise ValueError("no observations to fit")
        if not np.isin(X, (0.0, 1.0)).all():
            raise ValueError("X must hold 0/1 masks (one column per A21 channel)")
        if self.classify not in LASSO_CLASSIFY_RULES:
            rules = list(LASSO_CLASSIFY_RULES)
            raise ValueError(f"unknown classify {self.classify!r}; choose one of {rules}")
        if self.resample not in RESAMPLING:
            raise ValueError(f"unknown resample {self.resample!r}; choose one of {list(RESAMPLING)}")
        g = group_rows(X) if groups is None else np.unique(np.asarray(groups), return_inverse=True)[1].ravel()
        # Rows sorted by configuration: configuration i holds ys[starts[i] : starts[i] + sizes[i]].
        # Array operations over all rows, not a scan of all rows per configuration.
        order = np.argsort(g, kind="stable")
        sizes = np.bincount(g)
        starts = np.concatenate([[0], np.cumsum(sizes)[:-1]])
        ys = y[order]
        Xc = X[order[starts]]
        yc = _segment_means(ys, starts, sizes)
        model = self._lasso(Xc, yc, record=True)
        self.coef_ = model.coef_.copy()
        self.intercept_ = float(model.intercept_)
        self.n_configs_, self.n_observations_ = len(sizes), len(X)
        self.normalized_ = normalize_coefficients(self.coef_)
        self.ranking_ = ranking(self.coef_)
        mode = self.resample
        if mode == "auto":
            mode = "seeds" if (sizes >= 2).all() else "configurations"
        self.resample_ = mode
        if mode == "seeds":
            self.bootstrap_coef_ = self._bootstrap_seeds(Xc, ys, starts, sizes)
        else:
            self.bootstrap_coef_ = self._bootstrap(Xc, ys, starts, sizes)
        if self.n_bootstrap:
            q = (1 - self.ci) / 2
            self.ci_ = np.quantile(self.bootstrap_coef_, [q, 1 - q], axis=0).T
        else:
            self.ci_ = np.full((X.shape[1], 2), np.nan)
        self.partition_rule_ = self.classify
        if self.classify == "posterior":
            self.partition_ = self._partition_posterior(Xc, yc)
        if self.partition_rule_ == "interval" and self.n_bootstrap:
            self.partition_ = partition_from_interval(self.ci_)
        elif self.partition_rule_ != "posterior":
            self.partition_rule_ = "sign"
            self.partition_ = partition(self.coef_)
        return self

    def _partition_posterior(self, Xc, yc) -> np.ndarray | None:
        """``classify="posterior"`` on the configurations' means (module docstring), or None.

        Sets ``partition_rule_`` to ``"interval"`` (the fallback) when least squares leaves
        no residual degree of freedom.
        """
        out = partition_posterior(Xc, yc, Xc.shape[1])
        if out is None:
            self.partition_rule_ = "interval"
        return out

    def _bootstrap_seeds(self, Xc, ys, starts, sizes) -> np.ndarray:
        """Bootstrap coefficients with the design kept: seeds drawn within each configuration."""
        rng = np.random.default_rng(self.random_state)
        G = len(sizes)
        slot = np.repeat(np.arange(G), sizes)  # the configuration of each drawn row
        # The design is kept, so its moments are the same in every replicate: computed once,
        # and each replicate's fit goes through the moments (O(rows), not a Lasso over G rows).
        ones = np.ones(G)
        xx, x_sum, _ = _BinaryMoments(Xc)(ones, ones)
        boot = np.empty((self.n_bootstrap, Xc.shape[1]))
        for b in range(self.n_bootstrap):
            rows = starts[slot] + rng.integers(0, sizes[slot])
            yb = np.bincount(slot, weights=ys[rows], minlength=G) / sizes
            boot[b] = self._fit_moments(G, xx, x_sum, Xc.T @ yb, yb).coef_
        return boot

    def _bootstrap(self, Xc, ys, starts, sizes) -> np.ndarray:
        """Bootstrap coefficients: configurations resampled, then seeds within each.

        Each replicate draws ``G`` configurations with replacement, then for each drawn
        configuration as many of its rows as it has, with replacement, and fits Eq. (4) on
        the drawn configurations' resampled means. The draws are vectorised, and the fit
        goes through the replicate's means and covariance (:class:`_BinaryMoments`,
        :meth:`_lasso_from_moments`), so a replicate costs a few passes over the rows
        instead of a Python loop over configurations and a Lasso over ``G`` rows. The
        scheme is the one of the loop this replaced; the random stream differs, so the
        intervals for a given ``random_state`` differ from that loop's by Monte-Carlo error
        only (``tests/analysis/test_importance_stats_costgap.py`` compares the two).
        """
        rng = np.random.default_rng(self.random_state)
        G = len(sizes)
        moments = _BinaryMoments(Xc)
        single = bool((sizes == 1).all())
        boot = np.empty((self.n_bootstrap, Xc.shape[1]))
        for b in range(self.n_bootstrap):
            pick = rng.integers(0, G, G)
            if single:  # one row per configuration: nothing to draw within
                yb = ys[pick]
            else:
                k = sizes[pick]
                slot = np.repeat(np.arange(G), k)  # the drawn configuration each row draw is for
                rows = starts[pick][slot]
                multi = np.flatnonzero(k[slot] > 1)  # a configuration of one row needs no draw
                rows[multi] += rng.integers(0, k[slot][multi])
                yb = np.bincount(slot, weights=ys[rows], minlength=G) / k
            counts = np.bincount(pick, minlength=G).astype(float)
            y_sums = np.bincount(pick, weights=yb, minlength=G)
            xx, x_sum, xy = moments(counts, y_sums)
            boot[b] = self._fit_moments(G, xx, x_sum, xy, yb).coef_
        return boot

    def _fit_moments(self, n, xx, x_sum, xy, y) -> Lasso:
        """Eq. (4) on ``n`` rows with sums ``X'X = xx``, ``X'1 = x_sum``, ``X'y = xy`` and targets ``y``."""
        mx, my = x_sum / n, y.mean()
        k = len(x_sum)  # channels
        cov = np.empty((k + 1, k + 1))
        cov[:-1, :-1] = xx / n - np.outer(mx, mx)
        cov[:-1, -1] = cov[-1, :-1] = xy / n - mx * my
        cov[-1, -1] = y.var()
        return self._lasso_from_moments(np.append(mx, my), cov)

    def _lasso_from_moments(self, mean, cov) -> Lasso:
        """Eq. (4) for data with column means ``mean`` and covariance ``cov`` of ``[X, y]``.

        With an intercept, the Lasso objective depends on the data only through these:
        ``1/2 (b'C_xx b - 2 b'C_xy + C_yy) + lambda ||b||_1``. The 44 rows
        ``mean +- sqrt(22) sqrt(Lambda) V'`` (``C = V Lambda V'``) have exactly this mean
        and covariance, so fitting on them solves the same problem (the same solution up
        to rounding) at a cost independent of the number of rows.
        """
        lam, V = np.linalg.eigh(cov)
        R = np.sqrt(np.clip(lam, 0.0, None))[:, None] * V.T
        Zr = mean + np.sqrt(len(mean)) * np.vstack([R, -R])
        return self._lasso(Zr[:, :-1], Zr[:, -1])

    def predict(self, X) -> np.ndarray:
        """Linear prediction ``b0 + x'b``."""
        check_is_fitted(self, "coef_")
        return self.intercept_ + np.asarray(X, dtype=float) @ self.coef_

    def channels(self, names=None) -> list[dict]:
        """``[{"name", "coef", "normalized", "class", "ci": [lo, hi]}]`` in channel order.

        ``names``: the channels' names (default A21's; another hand's
        :attr:`~tactopt.hands.Hand.channel_names`, one per column fitted).
        """
        check_is_fitted(self, "coef_")
        names = _channel_names(names, len(self.coef_))
        return [
            {"name": n, "coef": float(c), "normalized": float(z), "class": str(k), "ci": [_f(lo), _f(hi)]}
            for n, c, z, k, (lo, hi) in zip(names, self.coef_, self.normalized_, self.partition_, self.ci_)
        ]


def partition_posterior(design, y, n_effects: int) -> np.ndarray | None:
    """``classify="posterior"`` (module docstring) of the first ``n_effects`` columns' effects.

    Parameters
    ----------
    design : array (n, k)
        One row per configuration; its first ``n_effects`` columns are the channels, the
        others nuisance terms fitted alongside (e.g. the per-task offsets of
        :class:`MultiTaskImportance`).
    y : array (n,)
        The configurations' mean success.
    n_effects : int

    Returns
    -------
    ndarray of str (n_effects,) or None
        None when least squares identifies no residual degree of freedom (the caller falls
        back to ``"interval"``).
    """
    eff = ols_effects(design, y)
    if eff["df"] < 1:
        return None
    k = n_effects
    return classify_posterior(eff["coef"][:k], eff["se"][:k], eff["df"], POSTERIOR_BAND)


def _channel_names(names, n: int) -> tuple[str, ...]:
    """``names`` (default A21's when ``n`` is 21), checked to be one per fitted column."""
    names = tuple(A21_CHANNELS if names is None and n == N_A21 else (names or ()))
    if len(names) != n:
        raise ValueError(f"{n} coefficients need {n} channel names, got {len(names)}")
    return names


# A configuration's 21 bits as three 7-bit chunks: the number of drawn rows with channels i and
# j both on is a sum over a 128 x 128 histogram of two chunks' values, so the moments of a
# resample cost two bincounts over its configurations instead of a (21 x G) @ (G x 21) product.
# Another number of channels is zero-padded to whole chunks (two or more; the padded columns
# add nothing) and the moments cut back to its channels.
_CHUNK = 7
_CHUNK_BITS = ((np.arange(2**_CHUNK)[:, None] >> np.arange(_CHUNK)) & 1).astype(float)  # (128, 7)


class _BinaryMoments:
    """Weighted moments ``X'WX``, ``X'w``, ``X'v`` of fixed 0/1 rows, exactly.

    Parameters
    ----------
    X : array (G, 21) of 0/1 (any number of channels)
    """

    def __init__(self, X):
        n = 2**_CHUNK
        Xi = np.asarray(X).astype(np.int64)
        self._k = Xi.shape[1]
        self._n_chunks = k = max(-(-self._k // _CHUNK), 2)
        Xi = np.pad(Xi, ((0, 0), (0, k * _CHUNK - self._k)))
        self._pairs = [(a, b) for a in range(k) for b in range(a + 1, k)]
        c = [Xi[:, a * _CHUNK : (a + 1) * _CHUNK] @ (1 << np.arange(_CHUNK)) for a in range(k)]
        # one bincount for all chunk pairs: pair p's values are offset by p * 128^2
        self._pair_codes = np.concatenate(
            [c[a] * n + c[b] + p * n * n for p, (a, b) in enumerate(self._pairs)]
        )
        self._chunk_codes = np.concatenate([c[a] + a * n for a in range(k)])

    def __call__(self, w, v):
        """``(X' diag(w) X, X'w, X'v)`` for per-row weights ``w`` and values ``v``."""
        n, B, K, pairs = 2**_CHUNK, _CHUNK_BITS, self._n_chunks, self._pairs
        H = np.bincount(self._pair_codes, np.tile(w, len(pairs)), len(pairs) * n * n)
        H = H.reshape(len(pairs), n, n)
        hv = np.bincount(self._chunk_codes, np.tile(v, K), K * n).reshape(K, n)
        # each chunk's own histogram is a margin of a pair histogram it is part of (pair
        # (0, a) for a >= 1 is pair a - 1)
        h = [H[0].sum(axis=1), *(H[a - 1].sum(axis=0) for a in range(1, K))]
        xx = np.empty((K * _CHUNK, K * _CHUNK))
        blk = [slice(a * _CHUNK, (a + 1) * _CHUNK) for a in range(K)]
        for a in range(K):
            xx[blk[a], blk[a]] = B.T @ (h[a][:, None] * B)
        for p, (a, b) in enumerate(pairs):
            xx[blk[a], blk[b]] = B.T @ H[p] @ B
            xx[blk[b], blk[a]] = xx[blk[a], blk[b]].T
        k = self._k
        return xx[:k, :k], np.concatenate([B.T @ ha for ha in h])[:k], (hv @ B).ravel()[:k]


def _segment_means(values, starts, sizes) -> np.ndarray:
    """Mean of each segment ``values[starts[i] : starts[i] + sizes[i]]``.

    Segments of one length are averaged together as rows of a matrix, which sums each in
    the same order as ``values[segment].mean()`` does (bit-identical means).
    """
    out = np.empty(len(sizes))
    for n in np.unique(sizes):
        sel = np.flatnonzero(sizes == n)
        out[sel] = values[starts[sel][:, None] + np.arange(n)].mean(axis=1)
    return out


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


def partition_from_interval(ci) -> np.ndarray:
    """Three-way partition from intervals (n, 2): beneficial lo > 0, detrimental hi < 0, else redundant."""
    ci = np.asarray(ci, dtype=float)
    lo, hi = ci[:, 0], ci[:, 1]
    return np.where(lo > 0, BENEFICIAL, np.where(hi < 0, DETRIMENTAL, REDUNDANT)).astype(object)


def ranking(coef) -> np.ndarray:
    """Channel indices by coefficient, largest first (ties keep channel order)."""
    return np.argsort(-np.asarray(coef, dtype=float), kind="stable")


def verification_groups(coef, thresholds=(0.0, 0.001, 0.005), n_final: int = 5) -> dict[str, np.ndarray]:
    """The ablation groups D1..D6 of Sec. V-A as boolean masks (see the module docstring)."""
    coef = np.asarray(coef, dtype=float)
    if coef.ndim != 1 or not len(coef):  # one per base channel: 21 on A21, 17 on four fingers
        raise ValueError(f"coef must have shape ({N_A21},) (one per channel), got {coef.shape}")
    order = ranking(coef)
    groups = {}
    for name, thr in zip(("D1", "D2", "D3"), thresholds):
        groups[name] = coef > thr

    def top(k):
        m = np.zeros(len(coef), bool)
        m[[j for j in order if groups["D3"][j]][:k]] = True
        return m

    m3 = int(groups["D3"].sum())
    n5 = min(n_final, m3)
    groups["D4"] = top(math.ceil((m3 + n5) / 2))
    groups["D5"] = top(n5)
    groups["D6"] = coef <= 0
    return groups


def groups_to_dict(groups: dict[str, np.ndarray], hand: str | Hand | None = None) -> dict[str, dict]:
    """``{"D1": {"config", "mask", "channels", "n"}}`` for JSON (masks of ``hand``, default Shadow)."""
    names = get_hand(hand).channel_names
    return {
        k: {
            "config": mask_to_config(m, hand).name,
            "mask": mask_to_string(m, hand),
            "channels": [names[j] for j in np.flatnonzero(m)],
            "n": int(m.sum()),
        }
        for k, m in groups.items()
    }


# -- multi-task importance (issue 14 item 5) ------------------------------------------------

#: Multi-task models (see :class:`MultiTaskImportance`); the single-task Lasso is the default.
MULTI_TASK_MODES = ("shared", "per-task")


def _task_centered(Xc: np.ndarray, yc: np.ndarray, tc: np.ndarray, n_tasks: int):
    """Rows and targets minus their task's mean, and the task means."""
    counts = np.bincount(tc, minlength=n_tasks).astype(float)
    mx = np.stack([np.bincount(tc, weights=Xc[:, j], minlength=n_tasks) for j in range(Xc.shape[1])], 1)
    mx /= counts[:, None]
    my = np.bincount(tc, weights=yc, minlength=n_tasks) / counts
    return Xc - mx[tc], yc - my[tc], mx, my


class MultiTaskImportance(BaseEstimator):
    """Sensor importance from several tasks' runs in one model (issue 14 item 5).

    ``mode="shared"``: one set of channel effects for every task, plus a free offset per
    task (its base success)::

        argmin_{b, b0_t} 1/(2n) sum_i (y_i - b0_{t(i)} - x_i'b)^2 + alpha ||b||_1

    over the per-(task, configuration) mean successes. The offsets are not penalized: for a
    fixed ``b`` the best ``b0_t`` is ``mean_t(y) - mean_t(x)'b``, so the problem is exactly
    the Lasso without intercept on data centered within each task. A task that is easier
    everywhere (a larger offset) therefore moves no effect.

    ``mode="per-task"``: the single-task Lasso of Eq. (4) per task, and a pooled ranking by
    the mean over tasks of each task's normalized coefficient (``coef / max positive coef``,
    the paper's ±%), so a hard task with small effects counts as much as an easy one.

    Parameters
    ----------
    mode : {"shared", "per-task"}
    alpha, max_iter, tol : float, int, float
        As in :class:`LassoImportance`.
    n_bootstrap : int
        Bootstrap replicates (0 disables the intervals).
    ci : float
    random_state : int, Generator or None
    classify : {"interval", "sign", "posterior"}
        As in :class:`LassoImportance`, applied to ``coef_``; ``"posterior"`` classifies the
        least-squares effects of the same model (``shared``: the shared effects with a free
        offset per task; ``per-task``: the mean over tasks of each task's effects, in
        success units, which the pooled normalized ``coef_`` is not), with the residual
        degrees of freedom that model leaves (see :meth:`_posterior_design`).
    n_channels : int
        Columns of ``X``: the hand's base channels (21 on A21, 17 on a four-fingered hand).

    Attributes
    ----------
    tasks_ : list of str
        Task names, sorted; rows of ``task_coef_`` and keys of ``offsets_`` follow them.
    coef_ : ndarray (21,)
        Shared effects (``shared``) or pooled normalized effects (``per-task``).
    offsets_ : dict
        Task -> intercept (the per-task offset ``b0_t``).
    task_coef_ : ndarray (n_tasks, 21)
        Per-task coefficients (``per-task``; in ``shared`` every row is ``coef_``).
    ci_, bootstrap_coef_, partition_, ranking_, normalized_ :
        As in :class:`LassoImportance`, for ``coef_``. The bootstrap draws seeds within each
        (task, configuration) when every one has 2+ seeds, else configurations within each
        task (then seeds within each).
    partition_rule_ : str
        As in :class:`LassoImportance`.
    n_configs_, n_observations_ : int
    """

    def __init__(
        self,
        mode: str = "shared",
        alpha: float = 0.001,
        max_iter: int = 1000,
        tol: float = 1e-4,
        n_bootstrap: int = 200,
        ci: float = 0.95,
        random_state=None,
        classify: str = "interval",
        n_channels: int = N_A21,
    ):
        self.n_channels = n_channels
        self.mode = mode
        self.alpha = alpha
        self.max_iter = max_iter
        self.tol = tol
        self.n_bootstrap = n_bootstrap
        self.ci = ci
        self.random_state = random_state
        self.classify = classify

    def _lasso(self, X, y, intercept: bool) -> Lasso:
        import warnings

        from sklearn.exceptions import ConvergenceWarning

        with warnings.catch_warnings():
            warnings.simplefilter("ignore", ConvergenceWarning)
            return Lasso(alpha=self.alpha, max_iter=self.max_iter, tol=self.tol, fit_intercept=intercept).fit(
                X, y
            )

    def _fit_means(self, Xc, yc, tc) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(coef, task_coef, offsets)`` from per-(task, configuration) means."""
        T = len(self.tasks_)
        if self.mode == "shared":
            Xr, yr, mx, my = _task_centered(Xc, yc, tc, T)
            b = self._lasso(Xr, yr, intercept=False).coef_
            return b, np.tile(b, (T, 1)), my - mx @ b
        task_coef, offsets = np.zeros((T, Xc.shape[1])), np.zeros(T)
        for t in range(T):
            sel = tc == t
            m = self._lasso(Xc[sel], yc[sel], intercept=True)
            task_coef[t], offsets[t] = m.coef_, m.intercept_
        pooled = np.mean([normalize_coefficients(c) for c in task_coef], axis=0)
        return pooled, task_coef, offsets

    def fit(self, X, y, tasks, groups=None):
        """Fit on observations of several tasks.

        Parameters
        ----------
        X : array (n_obs, 21) of 0/1
        y : array (n_obs,)
        tasks : sequence (n_obs,) of str
            The task of each row.
        groups : array (n_obs,), optional
            Configuration id of each row within its task (default: identical rows).
        """
        X = np.asarray(X, dtype=float)
        y = np.asarray(y, dtype=float)
        tasks = np.asarray(tasks, dtype=object)
        if X.ndim != 2 or X.shape[1] != self.n_channels:
            raise ValueError(f"X must have shape (n, {self.n_channels}), got {X.shape}")
        if len(y) != len(X) or len(tasks) != len(X):
            raise ValueError(f"X has {len(X)} rows, y {len(y)} and tasks {len(tasks)}")
        if len(X) == 0:
            raise ValueError("no observations to fit")
        if not np.isin(X, (0.0, 1.0)).all():
            raise ValueError("X must hold 0/1 masks (one column per A21 channel)")
        if any(t is None or t == "" for t in tasks):
            raise ValueError("every row needs a task for a multi-task fit")
        if self.mode not in MULTI_TASK_MODES:
            raise ValueError(f"unknown mode {self.mode!r}; choose one of {list(MULTI_TASK_MODES)}")
        if self.classify not in LASSO_CLASSIFY_RULES:
            rules = list(LASSO_CLASSIFY_RULES)
            raise ValueError(f"unknown classify {self.classify!r}; choose one of {rules}")
        self.tasks_, t_of_row = (list(v) for v in np.unique(tasks.astype(str), return_inverse=True))
        t_of_row = np.asarray(t_of_row).ravel()
        cfg = (
            group_rows(X) if groups is None else np.unique(np.asarray(groups), return_inverse=True)[1].ravel()
        )
        # a configuration is one (task, configuration) pair: its rows are that task's seeds
        g = np.unique(np.c_[t_of_row, cfg], axis=0, return_inverse=True)[1].ravel()
        order = np.argsort(g, kind="stable")
        sizes = np.bincount(g)
        starts = np.concatenate([[0], np.cumsum(sizes)[:-1]])
        ys = y[order]
        Xc, tc = X[order[starts]], t_of_row[order[starts]]
        for t, name in enumerate(self.tasks_):
            if self.mode == "per-task" and (tc == t).sum() < 2:
                raise ValueError(f"task {name!r} has {(tc == t).sum()} configuration(s); per-task needs 2+")
        yc = _segment_means(ys, starts, sizes)
        self.coef_, self.task_coef_, off = self._fit_means(Xc, yc, tc)
        self.offsets_ = {name: float(o) for name, o in zip(self.tasks_, off)}
        self.n_configs_, self.n_observations_ = len(sizes), len(X)
        self.normalized_ = normalize_coefficients(self.coef_)
        self.ranking_ = ranking(self.coef_)
        self.bootstrap_coef_ = self._bootstrap(Xc, tc, ys, starts, sizes)
        if self.n_bootstrap:
            q = (1 - self.ci) / 2
            self.ci_ = np.quantile(self.bootstrap_coef_, [q, 1 - q], axis=0).T
        else:
            self.ci_ = np.full((X.shape[1], 2), np.nan)
        # the rule and its fallbacks as in LassoImportance.fit
        self.partition_rule_ = self.classify
        if self.classify == "posterior":
            self.partition_ = partition_posterior(self._posterior_design(Xc, tc), yc, Xc.shape[1])
            if self.partition_ is None:
                self.partition_rule_ = "interval"
        if self.partition_rule_ == "interval" and self.n_bootstrap:
            self.partition_ = partition_from_interval(self.ci_)
        elif self.partition_rule_ != "posterior":
            self.partition_rule_ = "sign"
            self.partition_ = partition(self.coef_)
        return self

    def _posterior_design(self, Xc, tc) -> np.ndarray:
        """Columns of the least-squares model ``classify="posterior"`` reads, channels first.

        ``shared``: the channels, then a dummy per task but the first (the offsets
        ``b0_t``; :func:`~tactopt.analysis.strategies.ols_effects` adds the intercept).
        ``per-task``: each task's effects written ``b_t = b + d_t`` with ``sum_t d_t = 0``,
        so the channels' coefficient ``b`` is the mean over tasks of ``b_t``: columns ``x``
        (for ``b``), ``x (1[t = s] - 1[t = 0])`` for each task ``s >= 1`` (for ``d_s``) and
        the task dummies.
        """
        onehot = (tc[:, None] == np.arange(len(self.tasks_))).astype(float)
        cols = [Xc]
        if self.mode == "per-task":
            cols += [Xc * (onehot[:, [s]] - onehot[:, [0]]) for s in range(1, len(self.tasks_))]
        return np.hstack([*cols, onehot[:, 1:]])

    def _bootstrap(self, Xc, tc, ys, starts, sizes) -> np.ndarray:
        rng = np.random.default_rng(self.random_state)
        G = len(sizes)
        within = bool((sizes >= 2).all())
        by_task = [np.flatnonzero(tc == t) for t in range(len(self.tasks_))]
        boot = np.empty((self.n_bootstrap, Xc.shape[1]))
        for b in range(self.n_bootstrap):
            # configurations drawn within each task (each task keeps its number of them),
            # or all kept when every configuration has seeds to draw from
            pick = np.arange(G) if within else np.concatenate([rng.choice(ix, len(ix)) for ix in by_task])
            k = sizes[pick]
            rows = np.repeat(starts[pick], k) + (rng.random(k.sum()) * np.repeat(k, k)).astype(np.int64)
            yb = np.bincount(np.repeat(np.arange(len(pick)), k), weights=ys[rows]) / k
            boot[b] = self._fit_means(Xc[pick], yb, tc[pick])[0]
        return boot

    def predict(self, X, tasks) -> np.ndarray:
        """``b0_t + x'b_t`` for each row and its task."""
        check_is_fitted(self, "coef_")
        X = np.atleast_2d(np.asarray(X, dtype=float))
        idx = {n: i for i, n in enumerate(self.tasks_)}
        unknown = sorted({str(t) for t in tasks} - set(idx))
        if unknown:
            raise ValueError(f"unknown task(s) {unknown}; fitted on {self.tasks_}")
        ti = np.array([idx[str(t)] for t in tasks])
        off = np.array([self.offsets_[n] for n in self.tasks_])
        return off[ti] + np.einsum("ij,ij->i", X, self.task_coef_[ti])

    def channels(self, names=None) -> list[dict]:
        """As :meth:`LassoImportance.channels`, plus ``per_task`` coefficients in ``per-task`` mode."""
        check_is_fitted(self, "coef_")
        names = _channel_names(names, len(self.coef_))
        out = [
            {"name": n, "coef": float(c), "normalized": float(z), "class": str(k), "ci": [_f(lo), _f(hi)]}
            for n, c, z, k, (lo, hi) in zip(names, self.coef_, self.normalized_, self.partition_, self.ci_)
        ]
        if self.mode == "per-task":
            for j, c in enumerate(out):
                c["per_task"] = {t: float(self.task_coef_[i, j]) for i, t in enumerate(self.tasks_)}
        return out
