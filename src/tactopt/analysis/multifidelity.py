"""Multi-fidelity selection: amortized estimates (cheap, biased) and retrained runs together (issue 13 item 4).

Two fidelities of "the success of configuration ``x``":

* **low** (amortized, :mod:`tactopt.analysis.evaluators.amortized`): one configuration-conditioned
  policy evaluated with exactly ``x``'s channels. A few evaluation episodes per
  configuration, so hundreds of configurations are affordable, but biased: it measures how
  much a policy trained on every subset gains from ``x``'s channels, not what a policy
  trained with ``x`` alone reaches. The paper's "detrimental" sensors are a learning effect
  that it cannot show.
* **high** (retrained): a full training run per configuration (the paper's protocol),
  ~20 h each at the paper's budget.

Model (:class:`BiasCorrectedLinearModel`)
-----------------------------------------
The amortized data are summarised by a linear model over the 21 channels,
``f_low(x) = a0 + x'a`` (least squares; with hundreds of random configurations it is well
determined). The retrained successes are then modelled as the low fidelity, rescaled, plus
a per-channel bias correction (an autoregressive two-fidelity model in the spirit of
Kennedy & O'Hagan's co-kriging, with a linear discrepancy)::

    y_high(x) = c0 + rho f_low(x) + x'd + e,     e ~ N(0, sigma^2)
    c0 ~ N(0, 1),  rho ~ N(1, 1),  d_j ~ N(0, tau^2)

a Bayesian linear model, so its posterior is closed form. ``tau`` (how far the fidelities
disagree per channel) and ``sigma`` are chosen by maximizing the marginal likelihood over a
log-spaced grid (empirical Bayes). The channel effects are ``coef_ = rho a + d``; with no
retrain they are the amortized ones, and as retrains accumulate the data overrule the prior.
In the ``[1, x]`` parametrisation ``beta = [c0 + rho a0, rho a + d]`` is linear in the
parameters, so its posterior covariance ``coef_cov_`` (22 x 22) is exact.

Acquisition (:class:`MultiFidelityStrategy`)
--------------------------------------------
Which configurations deserve a full retrain: ``A21`` and ``A0`` (the anchors every stage 1
measures), then greedily the subset that most reduces the trace of the posterior covariance
of the bias correction ``d`` (``target="bias"``, the default: what the amortized data cannot
tell) or of the channel effects ``coef_`` (``target="effects"``), A-optimality scored
exactly over all 2^21 subsets (:meth:`BiasCorrectedLinearModel.acquisition_scores`). The
criterion does not depend on the retrained values except through ``tau`` and ``sigma``, so
pending (asked, not told) configurations enter it exactly, as in
:mod:`tactopt.analysis.strategies`. ``"bias"`` is the default because ``"effects"`` spends
early retrains pinning down ``rho`` (the direction ``a`` dominates the effects' covariance);
the committed benchmark measures ``"bias"`` only.

The strategy follows the ask/tell interface of :class:`tactopt.analysis.strategies.Strategy`
(``max_evals`` counts retrained configurations); amortized estimates are given to it with
:meth:`MultiFidelityStrategy.tell_amortized`. ``benchmarks/bench_multifidelity.py`` measures
it on synthetic two-fidelity landscapes (``benchmarks/results/multifidelity.json``).

Registry (:data:`RETRAIN_STRATEGIES`)
-------------------------------------
The pipeline's retrain stage (``tactopt pipeline --evaluator amortized --retrains K``,
:mod:`tactopt.analysis.stages.retrain`) builds its strategy by name with
:func:`make_retrain_strategy`. It is deliberately not in
:data:`tactopt.analysis.strategies.STRATEGIES`: that registry holds the strategies that run
on told values alone (stage 2's ``--strategy``, ``suggest`` on a runs CSV, the protocol tests
and ``bench_analysis`` run every entry), while this one cannot ask past its anchors without
amortized estimates, which a runs CSV does not hold. Keeping the two registries apart is
also what keeps the imports one-way (this module imports ``strategies``, never the reverse);
``strategies.UNREGISTERED`` names it so that ``suggest --strategy multifidelity`` says why
it is refused.
"""

from __future__ import annotations

import logging

import numpy as np
from sklearn.base import BaseEstimator
from sklearn.linear_model import LinearRegression
from sklearn.utils.validation import check_is_fitted

from tactopt.analysis.designs import anchors, plackett_burman
from tactopt.analysis.strategies import Strategy, _argmax_with_ties, _exclude
from tactopt.analysis.surrogate import ints_to_masks, linear_scores, masks_to_ints
from tactopt.configs import N_A21, parse_mask
from tactopt.errors import InputError

log = logging.getLogger(__name__)

#: Grids of the empirical-Bayes search (success-rate units). ``tau``: per-channel prior sd of
#: the bias correction; ``sigma``: noise sd of one retrained configuration's mean success.
TAU_GRID = tuple(np.geomspace(1e-3, 0.3, 16))
SIGMA_GRID = tuple(np.geomspace(0.01, 0.2, 10))
#: What the A-optimal acquisition reduces the uncertainty of (see :meth:`BiasCorrectedLinearModel.acquisition_scores`).
ACQUISITION_TARGETS = ("effects", "bias")
#: Initial designs of :class:`MultiFidelityStrategy`: ``A21, A0`` or the default strategy's
#: Plackett-Burman rows (PB24 and its fold-over; the retrains are then shared with it).
INITIAL_DESIGNS = ("anchors", "plackett_burman")
#: Retrains below which the bias-corrected estimates are not used: with fewer than the two
#: anchors (A21, A0) the scale ``rho`` and offset ``c0`` between the fidelities are not both
#: determined by data, so the "correction" would be the prior's.
MIN_RETRAINS = 2
#: Distinct amortized configurations the model's amortized summary needs (an intercept and
#: one effect per A21 channel).
MIN_LOW_CONFIGS = N_A21 + 1


def _check_xy(X, y, what: str) -> tuple[np.ndarray, np.ndarray]:
    X = np.asarray(X, dtype=float).reshape(-1, N_A21) if np.size(X) else np.zeros((0, N_A21))
    y = np.asarray(y, dtype=float).reshape(-1)
    if len(X) != len(y):
        raise ValueError(f"{what}: {len(X)} masks but {len(y)} values")
    if not np.isin(X, (0.0, 1.0)).all():
        raise ValueError(f"{what}: masks must hold 0/1 entries (one column per A21 channel)")
    if not np.isfinite(y).all():
        raise ValueError(f"{what}: values must be finite")
    return X, y


class BiasCorrectedLinearModel(BaseEstimator):
    """Two-fidelity linear model ``y_high = c0 + rho f_low(x) + x'd`` (see the module docstring).

    Parameters
    ----------
    rho_prior : tuple of float
        Prior mean and sd of ``rho``, the scale between the fidelities.
    intercept_prior_sd : float
        Prior sd of ``c0``.
    tau_grid, sigma_grid : sequence of float
        Candidate values of ``tau`` and ``sigma`` (empirical Bayes picks one of each).

    Attributes
    ----------
    low_intercept_, low_coef_ : float, ndarray (21,)
        ``a0`` and ``a`` of the amortized fit.
    rho_, bias_coef_ : float, ndarray (21,)
        Posterior means of ``rho`` and ``d``.
    coef_ : ndarray (21,)
        Channel effects on the retrained scale, ``rho a + d`` (posterior mean).
    intercept_ : float
    coef_cov_ : ndarray (22, 22)
        Posterior covariance of ``[intercept_, coef_]``.
    tau_, sigma_ : float
        The chosen hyperparameters (``sigma_`` is the smallest grid value without retrains).
    n_low_, n_high_ : int
    """

    def __init__(
        self,
        rho_prior: tuple[float, float] = (1.0, 1.0),
        intercept_prior_sd: float = 1.0,
        tau_grid=TAU_GRID,
        sigma_grid=SIGMA_GRID,
    ):
        self.rho_prior = rho_prior
        self.intercept_prior_sd = intercept_prior_sd
        self.tau_grid = tau_grid
        self.sigma_grid = sigma_grid

    def _design(self, X: np.ndarray) -> np.ndarray:
        """Rows ``[1, f_low(x), x]`` of the high-fidelity model."""
        return np.c_[np.ones(len(X)), self.low_intercept_ + X @ self.low_coef_, X]

    def _prior(self, tau: float) -> tuple[np.ndarray, np.ndarray]:
        m0 = np.zeros(N_A21 + 2)
        m0[1] = self.rho_prior[0]
        s0 = np.r_[self.intercept_prior_sd**2, self.rho_prior[1] ** 2, np.full(N_A21, tau**2)]
        return m0, s0

    def _posterior(self, Phi, y, tau, sigma) -> tuple[np.ndarray, np.ndarray]:
        m0, s0 = self._prior(tau)
        P = np.diag(1.0 / s0) + Phi.T @ Phi / sigma**2
        cov = np.linalg.inv(P)
        cov = (cov + cov.T) / 2
        return cov @ (m0 / s0 + Phi.T @ y / sigma**2), cov

    def _log_evidence(self, Phi, y, tau, sigma) -> float:
        m0, s0 = self._prior(tau)
        C = (Phi * s0) @ Phi.T + sigma**2 * np.eye(len(y))
        L = np.linalg.cholesky(C)
        r = np.linalg.solve(L, y - Phi @ m0)
        return float(-0.5 * r @ r - np.log(np.diag(L)).sum())

    def fit(self, X_low, y_low, X_high=None, y_high=None):
        """Fit the amortized summary on ``(X_low, y_low)``, then the correction on the retrains.

        Parameters
        ----------
        X_low : array (n_low, 21) of 0/1
            Configurations with an amortized estimate (at least 22 distinct ones).
        y_low : array (n_low,)
        X_high : array (n_high, 21) of 0/1, optional
            Retrained configurations (none: the effects are the amortized ones).
        y_high : array (n_high,), optional
            Their mean success over seeds.
        """
        X_low, y_low = _check_xy(X_low, y_low, "amortized data")
        if len(np.unique(X_low, axis=0)) < MIN_LOW_CONFIGS:
            raise ValueError(
                f"amortized data hold {len(np.unique(X_low, axis=0))} distinct configurations; "
                f"the channel summary needs at least {MIN_LOW_CONFIGS}"
            )
        X_high, y_high = _check_xy(
            np.zeros((0, N_A21)) if X_high is None else X_high,
            np.zeros(0) if y_high is None else y_high,
            "retrained data",
        )
        low = LinearRegression().fit(X_low, y_low)
        self.low_intercept_, self.low_coef_ = float(low.intercept_), low.coef_.copy()
        self.n_low_, self.n_high_ = len(X_low), len(X_high)
        Phi = self._design(X_high)
        if len(y_high):
            # empirical Bayes: the (tau, sigma) of largest marginal likelihood on the retrains
            scores = [
                (self._log_evidence(Phi, y_high, t, s), t, s) for t in self.tau_grid for s in self.sigma_grid
            ]
            _, self.tau_, self.sigma_ = max(scores)
        else:
            self.tau_, self.sigma_ = float(min(self.tau_grid)), float(min(self.sigma_grid))
        mean, cov = self._posterior(Phi, y_high, self.tau_, self.sigma_)
        self.rho_, self.bias_coef_ = float(mean[1]), mean[2:].copy()
        M = self._to_linear()
        self.intercept_ = float(M[0] @ mean)
        self.coef_ = M[1:] @ mean
        self.coef_cov_ = M @ cov @ M.T
        self._param_cov = cov
        log.debug(
            "two-fidelity fit: n_low=%d n_high=%d rho=%.3g tau=%.3g sigma=%.3g",
            self.n_low_,
            self.n_high_,
            self.rho_,
            self.tau_,
            self.sigma_,
        )
        return self

    def _to_linear(self) -> np.ndarray:
        """``M`` (22 x 23) with ``[intercept, coef] = M [c0, rho, d]``."""
        M = np.zeros((N_A21 + 1, N_A21 + 2))
        M[0, 0], M[0, 1] = 1.0, self.low_intercept_
        M[1:, 1] = self.low_coef_
        M[1:, 2:] = np.eye(N_A21)
        return M

    def predict(self, X, return_std: bool = False):
        """Predicted retrained success ``intercept_ + x'coef_`` (and its latent sd)."""
        check_is_fitted(self, "coef_")
        X = np.atleast_2d(np.asarray(X, dtype=float))
        mu = self.intercept_ + X @ self.coef_
        if not return_std:
            return mu
        Phi = np.c_[np.ones(len(X)), X]
        return mu, np.sqrt(np.einsum("ij,jk,ik->i", Phi, self.coef_cov_, Phi))

    def parameter_covariance_with(self, X_extra=()) -> np.ndarray:
        """Posterior covariance (23 x 23) of ``[c0, rho, d]`` if ``X_extra`` were also retrained.

        The covariance of a linear-Gaussian model does not depend on the values, so it is
        exact for configurations asked but not yet told.
        """
        check_is_fitted(self, "coef_")
        X_extra = np.asarray(X_extra, dtype=float).reshape(-1, N_A21)
        cov = self._param_cov
        if len(X_extra):
            Phi = self._design(X_extra)
            cov = np.linalg.inv(np.linalg.inv(cov) + Phi.T @ Phi / self.sigma_**2)
        return (cov + cov.T) / 2

    def covariance_with(self, X_extra=()) -> np.ndarray:
        """Posterior covariance of ``[intercept_, coef_]`` if ``X_extra`` were also retrained."""
        M = self._to_linear()
        return M @ self.parameter_covariance_with(X_extra) @ M.T

    def acquisition_scores(self, X_pending=(), target: str = "effects", candidates=None) -> np.ndarray:
        """A-optimality score of every subset (index = integer code) for one more retrain.

        With ``candidates`` (masks, n x 21) only those are scored, in their order.

        The score of ``x`` is the reduction of ``trace`` of the posterior covariance of
        ``coef_`` (``target="effects"``) or of the bias correction ``d`` (``"bias"``) when
        ``x`` is retrained: ``||C phi||^2 / (sigma^2 + phi' Sigma phi)`` with
        ``phi = [1, f_low(x), x]`` and ``C`` the rows of the target. Both quadratic forms
        are in ``[1, x]``, so each is one exact enumeration of all 2^21 subsets
        (:func:`tactopt.analysis.surrogate.linear_scores`).
        """
        if target not in ACQUISITION_TARGETS:
            raise ValueError(f"unknown target {target!r}; choose one of {list(ACQUISITION_TARGETS)}")
        cov = self.parameter_covariance_with(X_pending)
        M = self._to_linear()
        # phi(x) = M' [1, x]: quadratic forms in [1, x] of the denominator and the numerator
        den = M @ cov @ M.T
        # the covariance of the target with y(x) is B [1, x]: (M cov M')[1:] for the effects,
        # cov[2:] M' for the bias correction d
        B = den[1:] if target == "effects" else cov[2:] @ M.T
        if candidates is not None:
            P = np.c_[np.ones(len(candidates)), np.asarray(candidates, dtype=float)]
            return ((P @ B.T) ** 2).sum(axis=1) / (self.sigma_**2 + np.einsum("ij,jk,ik->i", P, den, P))
        num = B.T @ B
        return linear_scores(num, 0.0, "d") / (self.sigma_**2 + linear_scores(den, 0.0, "d"))


class MultiFidelityStrategy(Strategy):
    """Choose which configurations to retrain from amortized estimates plus retrains so far.

    ``A21, A0`` (or the Plackett-Burman rows), then the A-optimal subset for
    :class:`BiasCorrectedLinearModel` (see the module docstring). Told values are retrained
    successes (mean over seeds); amortized estimates come in through :meth:`tell_amortized`.

    Parameters
    ----------
    max_evals : int
        Retrained configurations to propose.
    initial : {"anchors", "plackett_burman"}
        Initial design (:data:`INITIAL_DESIGNS`).
    target : {"bias", "effects"}
        What the acquisition reduces the uncertainty of (:data:`ACQUISITION_TARGETS`).
    model_params : dict, optional
        Keyword arguments of :class:`BiasCorrectedLinearModel`.
    n_candidates : int, optional
        Score a random pool of this many subsets per step instead of all 2^21 (exact).
    random_state : int, Generator or None
        Seeds tie-breaking (and the candidate pool).
    """

    name = "multifidelity"
    acquisition_prefix = "M"

    def __init__(
        self,
        max_evals: int = 12,
        initial: str = "anchors",
        target: str = "bias",
        model_params: dict | None = None,
        n_candidates: int | None = None,
        random_state=None,
    ):
        if n_candidates is not None and n_candidates < 1:
            raise InputError(f"n_candidates must be at least 1, got {n_candidates}")
        self.n_candidates = n_candidates
        if initial not in INITIAL_DESIGNS:
            raise InputError(f"unknown initial design {initial!r}; choose one of {list(INITIAL_DESIGNS)}")
        if target not in ACQUISITION_TARGETS:
            raise InputError(
                f"unknown acquisition target {target!r}; choose one of {list(ACQUISITION_TARGETS)}"
            )
        self.initial = initial
        self.target = target
        self.model_params = model_params
        self._low: dict[int, float] = {}
        self._model = None
        self._model_key = None
        super().__init__(max_evals, random_state)

    def initial_design(self):
        if self.initial == "plackett_burman":
            X = plackett_burman()
            return [f"PB{i + 1}" for i in range(len(X))], X
        return anchors()

    def tell_amortized(self, masks, values) -> None:
        """Record amortized (low-fidelity) estimates; a configuration told again is replaced.

        Raises
        ------
        InputError
            On a mask that is not 21 entries of 0/1 or a non-finite value (nothing recorded).
        """
        X = np.atleast_2d(np.asarray([parse_mask(m) for m in np.atleast_2d(np.asarray(masks))]))
        v = np.asarray(values, dtype=float).reshape(-1)
        if len(X) != len(v):
            raise InputError(f"tell_amortized: {len(X)} masks but {len(v)} values")
        bad = np.flatnonzero(~np.isfinite(v))
        if len(bad):
            raise InputError(f"tell_amortized: the value of row {bad[0]} must be finite, got {v[bad[0]]}")
        for z, val in zip(masks_to_ints(X).tolist(), v.tolist()):
            self._low[z] = val

    @property
    def amortized_observations(self) -> tuple[np.ndarray, np.ndarray]:
        """Masks (n x 21, bool) and values of the amortized estimates told."""
        if not self._low:
            return np.zeros((0, N_A21), bool), np.zeros(0)
        return ints_to_masks(list(self._low)), np.array(list(self._low.values()))

    def model(self) -> BiasCorrectedLinearModel:
        """The two-fidelity model fitted on everything told (refitted when new data arrive)."""
        key = (len(self._low), tuple(self._low.values())[-1:], self.n_told, tuple(self._told.values())[-1:])
        if self._model is None or self._model_key != key:
            Xl, yl = self.amortized_observations
            Xh, yh = self.observations
            self._model = BiasCorrectedLinearModel(**(self.model_params or {})).fit(Xl, yl, Xh, yh)
            self._model_key = key
        return self._model

    def _acquire(self, taken):
        if len(np.unique(list(self._low))) < MIN_LOW_CONFIGS:
            raise InputError(
                f"multifidelity: {len(self._low)} amortized estimates told; tell_amortized at least "
                f"{MIN_LOW_CONFIGS} distinct configurations before asking past the anchors"
            )
        m = self.model()
        pending = [z for z in taken.tolist() if z not in self._told]
        # A-optimality: the largest reduction of the trace of the importance estimate's own
        # covariance (or of its bias correction's), over all 2^21 subsets
        if self.n_candidates is None:
            scores = m.acquisition_scores(ints_to_masks(pending), self.target)
            return _argmax_with_ties(_exclude(scores, taken), self._rng)
        # a random pool of candidates (drawn per step from the step's seed): cheaper than the
        # exact 2^21 enumeration, at the price of the pool's best instead of the best
        pool = np.setdiff1d(self._rng.integers(0, 2**N_A21, self.n_candidates), taken)
        scores = m.acquisition_scores(ints_to_masks(pending), self.target, candidates=ints_to_masks(pool))
        return int(pool[_argmax_with_ties(scores, self._rng)])


#: Retrain strategies by name (see the module docstring, "Registry").
RETRAIN_STRATEGIES: dict[str, type[MultiFidelityStrategy]] = {"multifidelity": MultiFidelityStrategy}


def make_retrain_strategy(name: str = "multifidelity", **kwargs) -> MultiFidelityStrategy:
    """Build the retrain strategy registered as ``name`` (keyword arguments go to its class).

    Raises
    ------
    InputError
        An unknown name (the message lists the registered ones).
    """
    try:
        cls = RETRAIN_STRATEGIES[name]
    except KeyError:
        raise InputError(
            f"unknown retrain strategy {name!r}; choose one of {sorted(RETRAIN_STRATEGIES)}"
        ) from None
    return cls(**kwargs)
