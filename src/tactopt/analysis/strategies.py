"""Stage-2 sampling strategies with an Optuna-style ask/tell interface (Sec. IV-B and beyond).

Every strategy proposes A21 masks (boolean arrays of 21) in two phases: an *initial
design*, then an *acquisition* rule. The loop is::

    s = make_strategy("uncertainty", max_evals=22, random_state=0)
    while not s.should_stop():
        for mask in s.ask(2):               # a batch of q = 2
            s.tell(mask, evaluate(mask))    # mean success over seeds

Masks asked but not yet told are *pending*: batch selection treats them as already
evaluated, which is exact for every criterion here because none depends on ``y`` (GP
variance, D- and A-optimality). A configuration is never proposed twice (re-training the
same configuration with the same seeds gives the same numbers).

Registry (:data:`STRATEGIES`)
-----------------------------
``uncertainty``
    The paper's method: ``A21, A0, B1..B10``, then ``argmax`` GP posterior variance
    (Eq. 3) over all 2^21 subsets; stops when the largest latent predictive std < 0.05
    or at ``max_evals``.
``random``
    ``A21, A0, B1..B10``, then uniformly random subsets (the control).
``plackett_burman``
    The 24-run Plackett-Burman orthogonal array, then its fold-over, then random.
``d_optimal``
    ``A21, A0``, then greedy D-optimal points for the linear model of Eq. (4) (the
    ``argmax`` of ``phi' Sigma phi`` over all 2^21 subsets).
``a_optimal``
    ``A21, A0``, then the subset that most reduces ``trace`` of the posterior covariance
    of the 21 sensor coefficients: it targets the uncertainty of the importance estimate
    itself.
"""

from __future__ import annotations

import abc
import logging

import numpy as np

from tactopt.analysis.designs import anchors, paper_initial_design, plackett_burman
from tactopt.analysis.surrogate import (
    GPSurrogate,
    _argmax_with_ties,
    ints_to_masks,
    linear_scores,
    masks_to_ints,
)
from tactopt.configs import N_A21, parse_mask
from tactopt.errors import InputError

log = logging.getLogger(__name__)


class Strategy(abc.ABC):
    """Base class: initial design, then :meth:`_acquire`; bookkeeping of asked/told masks.

    Parameters
    ----------
    max_evals : int
        Stop after this many told evaluations.
    random_state : int, Generator or None
        Seeds tie-breaking and random proposals.
    """

    name = "base"
    acquisition_prefix = "C"

    def __init__(self, max_evals: int = 24, random_state=None):
        if max_evals < 1:
            raise InputError(f"max_evals must be at least 1, got {max_evals}")
        self.max_evals = int(max_evals)
        self.random_state = random_state
        # Each step's randomness is derived from (base seed, number of points taken), not
        # from one running stream, so a replayed (resumed) loop proposes exactly the same.
        if isinstance(random_state, np.random.Generator):
            self._base_seed = int(random_state.integers(2**63))
        elif random_state is None:
            self._base_seed = int(np.random.SeedSequence().entropy % 2**63)
        else:
            self._base_seed = int(random_state)
        self._rng = np.random.default_rng(self._base_seed)
        # told code -> value, in order of the last tell (a dict: telling n rows is O(n), not O(n^2))
        self._told: dict[int, float] = {}
        self._pending: list[int] = []
        self._labels: dict[int, str] = {}
        self._n_acquired = 0
        init_labels, init_X = self.initial_design()
        self._initial = (
            [(int(z), lab) for z, lab in zip(masks_to_ints(init_X), init_labels)] if len(init_X) else []
        )
        self._initial_label = dict(self._initial)

    # -- to implement ----------------------------------------------------------------------

    @abc.abstractmethod
    def initial_design(self) -> tuple[list[str], np.ndarray]:
        """Labels and masks (n x 21) proposed before any acquisition."""

    @abc.abstractmethod
    def _acquire(self, taken: np.ndarray) -> int:
        """The next candidate (integer code), given all codes told or pending (``taken``)."""

    # -- ask / tell ------------------------------------------------------------------------

    @property
    def n_told(self) -> int:
        return len(self._told)

    def _taken(self) -> list[int]:
        return [*self._told, *self._pending]

    def ask(self, n: int = 1) -> list[np.ndarray]:
        """Up to ``n`` new masks (fewer when ``max_evals`` would be exceeded)."""
        if n < 1:
            raise InputError(f"ask(n) needs n >= 1, got {n}")
        out = []
        room = self.max_evals - self.n_told - len(self._pending)
        # ``taken`` is kept as a set and a sorted array, updated per point rather than rebuilt
        # from all told rows, so a batch sorts the told rows once, not once per point.
        taken = set(self._taken())
        taken_sorted = np.array(sorted(taken), dtype=np.int64)
        for _ in range(min(n, max(room, 0))):
            z = next((z for z, _ in self._initial if z not in taken), None)
            if z is None:
                self._rng = np.random.default_rng((self._base_seed, len(taken)))
                z = int(self._acquire(taken_sorted))
                self._n_acquired += 1
                self._labels.setdefault(z, f"{self.acquisition_prefix}{self._n_acquired}")
            else:
                self._labels.setdefault(z, self._initial_label[z])
            self._pending.append(z)
            taken.add(z)
            taken_sorted = np.insert(taken_sorted, np.searchsorted(taken_sorted, z), z)
            out.append(ints_to_masks([z])[0])
        return out

    def tell(self, mask, value: float) -> None:
        """Record the measured performance (mean success over seeds) of ``mask``."""
        z = int(masks_to_ints(parse_mask(mask))[0])
        if not np.isfinite(value):
            raise InputError(f"tell: value must be finite, got {value}")
        self._record(z, float(value))

    def tell_many(self, masks, values) -> None:
        """Record many evaluations at once: the same state as :meth:`tell` row by row.

        Parameters
        ----------
        masks : array (n, 21) of 0/1 or bool
        values : array (n,)
            Finite values; a mask told again replaces its earlier value, as in :meth:`tell`.

        All rows are checked before any is recorded, so a bad row changes nothing
        (row-by-row :meth:`tell` would have kept the rows before it).
        """
        X = np.asarray(masks)
        v = np.asarray(values, dtype=float).reshape(-1)
        if X.size == 0 and len(v) == 0:
            return
        if X.ndim != 2 or X.shape[1] != N_A21:
            raise InputError(f"tell_many: masks must have shape (n, {N_A21}), got {X.shape}")
        if len(X) != len(v):
            raise InputError(f"tell_many: {len(X)} masks but {len(v)} values")
        if not np.isin(X, (0, 1)).all():
            raise InputError("tell_many: mask entries must be 0/1 or booleans")
        bad = np.flatnonzero(~np.isfinite(v))
        if len(bad):
            raise InputError(f"tell_many: the value of row {bad[0]} must be finite, got {v[bad[0]]}")
        for z, val in zip(masks_to_ints(X).tolist(), v.tolist()):
            self._record(z, val)

    def _record(self, z: int, value: float) -> None:
        if z in self._pending:
            self._pending.remove(z)
        elif z not in self._labels:
            # told without being asked (a replay, or data from a file): label it as if asked
            if z in self._initial_label:
                self._labels[z] = self._initial_label[z]
            else:
                self._n_acquired += 1
                self._labels[z] = f"{self.acquisition_prefix}{self._n_acquired}"
        # a configuration told again moves to the end, as its latest observation
        self._told.pop(z, None)
        self._told[z] = value

    def should_stop(self) -> bool:
        """True when ``max_evals`` evaluations have been told."""
        return self.n_told >= self.max_evals

    def label(self, mask) -> str:
        """The design label of a proposed mask (``B3``, ``C2``, ``PB7`` ...)."""
        z = int(masks_to_ints(parse_mask(mask))[0])
        return self._labels.get(z, "")

    @property
    def observations(self) -> tuple[np.ndarray, np.ndarray]:
        """Told masks (n x 21, bool) and values."""
        if not self._told:
            return np.zeros((0, N_A21), bool), np.zeros(0)
        return ints_to_masks(list(self._told)), np.array(list(self._told.values()))


def _exclude(scores: np.ndarray, taken: np.ndarray) -> np.ndarray:
    scores = scores.copy()
    if len(taken):
        scores[taken] = -np.inf
    return scores


#: Largest ``max_evals`` of :class:`UncertaintyStrategy` (see its docstring).
MAX_GP_EVALS = 200


class UncertaintyStrategy(Strategy):
    """The paper's GPR uncertainty sampling (Eqs. 2-3).

    Parameters
    ----------
    max_evals : int
        At most :data:`MAX_GP_EVALS`: the GP is fitted on up to ``max_evals``
        configurations and each acquisition scores all 2^21 subsets at a cost of
        ``O(n^2 2^21)`` (about 40 s per proposal at n = 200 on a loaded 2-core machine).
        Rows of one configuration count once (their mean is the observation), so a file
        of many seeds per configuration does not grow ``n``.
    std_threshold : float
        Stop when the largest latent predictive std over all subsets is below this (0.05).
    gp_params : dict, optional
        Keyword arguments of :class:`GPSurrogate`.
    random_state : int, Generator or None
    """

    name = "uncertainty"

    def __init__(
        self,
        max_evals: int = 22,
        std_threshold: float = 0.05,
        gp_params: dict | None = None,
        random_state=None,
    ):
        self.std_threshold = std_threshold
        self.gp_params = gp_params
        self.max_std_history: list[tuple[int, float]] = []
        self.length_scale_history: list[tuple[int, float]] = []
        self.mean_std_history: list[tuple[int, float]] = []
        self._gp = None
        self._gp_n = -1
        if max_evals > MAX_GP_EVALS:
            raise InputError(
                f"max_evals {max_evals} is too large for the uncertainty strategy (at most "
                f"{MAX_GP_EVALS}: its GP scores all 2^21 subsets at O(n^2) per proposal); "
                "use random, plackett_burman, d_optimal or a_optimal for larger budgets"
            )
        super().__init__(max_evals, random_state)

    def initial_design(self):
        return paper_initial_design()

    def surrogate(self) -> GPSurrogate:
        """The GP fitted on all told observations (refitted when new ones arrive)."""
        if self._gp is None or self._gp_n != self.n_told:
            X, y = self.observations
            self._gp = GPSurrogate(
                random_state=(self._base_seed + self.n_told) % 2**31, **(self.gp_params or {})
            ).fit(X, y)
            self._gp_n = self.n_told
            self.length_scale_history.append((self.n_told, self._gp.length_scale_))
            log.debug(
                "GP fit on %d points: l=%.3g sf2=%.3g sn2=%.3g",
                self.n_told,
                self._gp.length_scale_,
                self._gp.sigma_f2_,
                self._gp.sigma_n2_,
            )
        return self._gp

    def _acquire(self, taken):
        gp = self.surrogate()
        extra = [z for z in taken.tolist() if z not in self._told]
        # Eq. (3): z_next = argmax posterior variance; pending points join Z (variance ignores y)
        var = gp.variance_all(extra)
        return _argmax_with_ties(_exclude(var, taken), self._rng)

    def should_stop(self) -> bool:
        if super().should_stop():
            return True
        if self.n_told < len(self._initial) or self.n_told < 3:
            return False
        gp = self.surrogate()
        var = gp.variance_all()
        ms = float(np.sqrt(var.max()))
        if not self.max_std_history or self.max_std_history[-1][0] != self.n_told:
            self.max_std_history.append((self.n_told, ms))
            # the paper reports the mean predictive std (0.0392 after B, 0.0302 after C)
            self.mean_std_history.append((self.n_told, float(np.sqrt(var).mean())))
        return ms < self.std_threshold


class RandomStrategy(Strategy):
    """``A21, A0, B1..B10``, then uniformly random unseen subsets."""

    name = "random"
    acquisition_prefix = "R"

    def initial_design(self):
        return paper_initial_design()

    def _acquire(self, taken):
        # ``taken`` is sorted: membership by binary search, not a set rebuilt from every row
        while True:
            z = int(self._rng.integers(0, 2**N_A21))
            i = int(np.searchsorted(taken, z))
            if i == len(taken) or taken[i] != z:
                return z


class PlackettBurmanStrategy(Strategy):
    """PB24 rows, then the fold-over rows, then random subsets (labels ``PB1..PB48``)."""

    name = "plackett_burman"
    acquisition_prefix = "R"

    def initial_design(self):
        X = plackett_burman()
        return [f"PB{i + 1}" for i in range(len(X))], X

    _acquire = RandomStrategy._acquire


class _LinearOptimalStrategy(Strategy):
    """Greedy optimal design for the linear model ``y = b0 + x'b + e`` of Eq. (4).

    The posterior covariance is ``Sigma = (Phi'Phi + ridge I)^{-1}`` (units of the noise
    variance; the criteria are scale free), ``Phi = [1, X]`` over told and pending masks.
    """

    criterion = "d"

    def __init__(self, max_evals: int = 24, ridge: float = 1e-2, random_state=None):
        self.ridge = ridge
        super().__init__(max_evals, random_state)

    def initial_design(self):
        return anchors()

    def _acquire(self, taken):
        Phi = (
            np.c_[np.ones(len(taken)), ints_to_masks(taken).astype(float)]
            if len(taken)
            else np.zeros((0, N_A21 + 1))
        )
        Sigma = np.linalg.inv(Phi.T @ Phi + self.ridge * np.eye(N_A21 + 1))
        scores = linear_scores(Sigma, 1.0, self.criterion)
        return _argmax_with_ties(_exclude(scores, taken), self._rng)


class DOptimalStrategy(_LinearOptimalStrategy):
    """``A21, A0``, then greedy D-optimal subsets (max ``det`` of the information matrix)."""

    name = "d_optimal"
    criterion = "d"


class AOptimalStrategy(_LinearOptimalStrategy):
    """``A21, A0``, then the subset minimizing ``trace`` of the sensor coefficients' covariance."""

    name = "a_optimal"
    criterion = "a"


#: Strategy name -> class.
STRATEGIES: dict[str, type[Strategy]] = {
    "uncertainty": UncertaintyStrategy,
    "random": RandomStrategy,
    "plackett_burman": PlackettBurmanStrategy,
    "d_optimal": DOptimalStrategy,
    "a_optimal": AOptimalStrategy,
}

#: The default, chosen by ``benchmarks/bench_analysis.py`` (see benchmarks/results/analysis.json).
DEFAULT_STRATEGY = "plackett_burman"


def make_strategy(name: str, **kwargs) -> Strategy:
    """Build the strategy registered as ``name``; an unknown name raises ``ValueError``."""
    try:
        cls = STRATEGIES[name]
    except KeyError:
        raise InputError(f"unknown strategy {name!r}; choose one of {sorted(STRATEGIES)}") from None
    return cls(**kwargs)
