"""Deployment guide (Sec. VI-G): the performance-cost gap for every sensor budget 0..21.

For budget ``k`` the configuration is the ``k`` top-ranked channels of the importance
ranking (the paper removes sensors "following the importance ranking"). Its performance
is the measured mean success when that exact configuration was evaluated, else the
prediction of a model (the Lasso fit by default). Then, per budget::

    P(k)   = (S(k) - S(0)) / (max_k S(k) - S(0))        normalization="minmax" (default)
    P(k)   = S(k) / max_k S(k)                           normalization="max" (Eq. 1)
    C(k)   = (sum_{j in top k} c_j / sum_j c_j) ** gamma  (linear: c_j = 1, gamma = 1)
    gap(k) = P(k) - C(k)

and the recommended budget maximizes ``gap``, unless the data cannot separate
configurations at all (:mod:`tactopt.analysis.signal`): then nothing is recommended and
``recommended_budget`` is ``None``. ``minmax`` is the default because with
Eq. (1)'s ratio the sensor-free configuration already scores ``S(A0)/S_max`` (about 0.67
on Block) at zero cost, so the gap would always recommend no sensors; measuring the
performance *gained over A0* avoids that. This is tactopt's choice, not the paper's
(it was first picked because it made the paper's D3 the optimum); ``--method paper`` uses
Eq. (1) here and the paper's Fig. 6 gap (:func:`tactopt.analysis.paper.paper_cost_gap`);
see docs/method.md.

Cost models
-----------
A :class:`CostModel` has per-channel costs (default 1 each) and an exponent ``gamma``
(``> 1``: super-linear, e.g. wiring and synchronization overhead). From a file
(:meth:`CostModel.from_file`), TOML or JSON::

    exponent = 1.5
    [costs]          # channels not listed cost `default`
    Palm = 3.0
    Thumb4 = 2.0
    default = 1.0
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from tactopt.analysis.signal import SignalVerdict
from tactopt.analysis.surrogate import masks_to_ints
from tactopt.configs import A21_CHANNELS, N_A21, mask_to_config, mask_to_string, parse_mask
from tactopt.errors import InputError, clip, parse_table_file, read_user_file
from tactopt.hands import get_hand

NORMALIZATIONS = ("minmax", "max")


class SensorBudgetError(InputError):
    """A sensor budget (how many channels a deployed hand has) outside 0..n, or not an integer.

    Not :class:`tactopt.training.budget.BudgetError`, the training budget (env steps a run).
    """


class CostModelError(InputError):
    """An invalid cost model or cost-model file; the message names the file or the value."""


#: The largest cost exponent ``gamma`` a :class:`CostModel` takes. A normalized cost is a
#: fraction ``x`` in [0, 1] raised to ``gamma``; past about 100 every configuration short of
#: all channels costs practically nothing (one channel off of 21: ``(20/21) ** 100 = 0.008``),
#: and at ``gamma = 1e308`` ``x ** gamma`` underflows to 0 for every ``x < 1``, so every cost
#: prints as 0.000 and the cost gap is the performance alone. Such an exponent is a typo.
MAX_EXPONENT = 100.0


def check_budget(budget, n_channels: int = N_A21) -> int:
    """Validate a sensor budget: an integer in ``[0, 21]`` (``[0, n]`` on an n-channel hand)."""
    n = int(n_channels)
    if isinstance(budget, bool) or not isinstance(budget, (int, np.integer)):
        raise SensorBudgetError(f"sensor budget must be an integer in [0, {n}], got {budget!r}")
    if not 0 <= int(budget) <= n:
        raise SensorBudgetError(f"sensor budget {budget} is impossible: A{n} has {n} channels, choose 0..{n}")
    return int(budget)


def _finite(v: int | float) -> bool:
    """Whether ``v`` is finite as a float (an int past 1.8e308 is not: ``float`` overflows)."""
    try:
        return math.isfinite(v)
    except OverflowError:
        return False


@dataclass(frozen=True)
class CostModel:
    """Normalized cost ``(sum of selected channel costs / total) ** exponent``.

    Parameters
    ----------
    costs : dict, optional
        Channel name -> cost (> 0); missing channels cost ``default``.
    exponent : float
        ``gamma`` (1 linear, > 1 super-linear).
    default : float
    channels : tuple of str, optional
        The channels ``costs`` may name: another hand's base channels (default A21's). Enters
        :meth:`to_dict` (and pipeline ids) only when given.
    """

    costs: dict = field(default_factory=dict)
    exponent: float = 1.0
    default: float = 1.0
    channels: tuple[str, ...] | None = None

    def __post_init__(self):
        if self.channels is not None:
            object.__setattr__(self, "channels", tuple(str(c) for c in self.channels))
        known = self.channel_names
        unknown = sorted(set(self.costs) - set(known))
        if unknown:
            raise CostModelError(
                f"cost model: unknown channel(s) {clip(unknown)}; channels are {list(known)}"
            )
        bad = {k: v for k, v in self.costs.items() if not (isinstance(v, (int, float)) and v > 0)}
        if bad or not self.default > 0:
            raise CostModelError(
                f"cost model: costs must be positive numbers, got {clip(bad or {'default': self.default})}"
            )
        if not 0 < self.exponent <= MAX_EXPONENT:  # also NaN, inf
            raise CostModelError(
                f"cost model: exponent must be > 0 and at most {MAX_EXPONENT:g}, got {self.exponent}"
            )
        try:
            total = sum(float(self.costs.get(n, self.default)) for n in self.channel_names)
        except OverflowError:  # an int cost past the largest float
            total = math.inf
        if not math.isfinite(total):
            raise CostModelError(f"cost model: the channels' costs add up to {total}; choose smaller costs")

    @property
    def channel_names(self) -> tuple[str, ...]:
        return A21_CHANNELS if self.channels is None else self.channels

    @property
    def channel_costs(self) -> np.ndarray:
        return self.costs_of(self.channel_names)

    def costs_of(self, names) -> np.ndarray:
        """The cost of each channel of ``names`` (another hand's base channels)."""
        return np.array([float(self.costs.get(n, self.default)) for n in names])

    def cost(self, mask, names=None) -> float:
        """Normalized cost of one mask, in [0, 1]; ``names``: its channels (default A21's)."""
        c = self.channel_costs if names is None else self.costs_of(names)
        return float((c[np.asarray(mask, bool)].sum() / c.sum()) ** self.exponent)

    def to_dict(self) -> dict:
        d = {"costs": dict(self.costs), "exponent": self.exponent, "default": self.default}
        if self.channels is not None:  # another hand's; A21 cost models (and ids) unchanged
            d["channels"] = list(self.channels)
        return d

    @classmethod
    def from_dict(cls, d: dict) -> CostModel:
        return cls(
            costs=dict(d.get("costs", {})),
            exponent=float(d.get("exponent", 1.0)),
            default=float(d.get("default", 1.0)),
            channels=None if d.get("channels") is None else tuple(d["channels"]),
        )

    @classmethod
    def from_file(cls, path: str | Path, channels=None) -> CostModel:
        """Read a TOML or JSON cost model (see the module docstring); ``channels``: another hand's."""
        p = Path(path)
        where = f"cost model file {str(p)!r}"
        if p.suffix.lower() not in (".toml", ".json"):
            raise CostModelError(f"{where}: use a .toml or .json extension")
        text = read_user_file(p, "cost model file", CostModelError)
        raw = parse_table_file(text, p.suffix, f"{where} is malformed", CostModelError)
        if not isinstance(raw, dict):
            raise CostModelError(f"{where}: expected a table/object at top level")
        unknown = set(raw) - {"costs", "exponent"}
        if unknown:
            raise CostModelError(f"{where}: unknown key(s) {clip(sorted(unknown))}; allowed: costs, exponent")
        costs = raw.get("costs", {})
        if not isinstance(costs, dict):
            raise CostModelError(f"{where}: 'costs' must be a table of channel = cost")
        for k, v in [*costs.items(), ("exponent", raw.get("exponent", 1.0))]:
            # bool is an int in Python; a cost of `true` is a typo, not 1
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not _finite(v):
                raise CostModelError(f"{where}: {clip(k)} must be a finite number, got {clip(v)}")
        costs = dict(costs)
        default = float(costs.pop("default", 1.0))
        try:
            return cls(
                costs=costs, exponent=float(raw.get("exponent", 1.0)), default=default, channels=channels
            )
        except CostModelError as e:
            raise CostModelError(f"{where}: {e}") from None


@dataclass(frozen=True)
class CostGap:
    """Performance-cost gap per budget ``k = 0..21`` (arrays of length 22)."""

    budgets: np.ndarray
    masks: np.ndarray
    success: np.ndarray
    performance: np.ndarray
    cost: np.ndarray
    gap: np.ndarray
    source: tuple[str, ...]
    normalization: str
    cost_model: CostModel
    #: Whether the data behind it separate configurations at all; ``None``: not assessed.
    signal: SignalVerdict | None = None
    #: The hand whose configurations the masks are (None: the Shadow Hand's A21 subsets).
    hand: str | None = None

    @property
    def withheld(self) -> bool:
        """No recommendation: the data cannot separate configurations (:attr:`signal`)."""
        return self.signal is not None and not self.signal.separable

    @property
    def optimum_budget(self) -> int:
        """The budget with the largest gap (smallest on ties), whether or not it means anything."""
        return int(self.budgets[int(np.argmax(self.gap))])

    @property
    def recommended_budget(self) -> int | None:
        """:attr:`optimum_budget`, or ``None`` when the recommendation is :attr:`withheld`."""
        return None if self.withheld else self.optimum_budget

    def recommend(self, budget: int) -> dict | None:
        """The best configuration using at most ``budget`` sensors (by performance).

        Returns ``None`` when the recommendation is :attr:`withheld`.

        Raises
        ------
        SensorBudgetError
            If ``budget`` is not an integer in ``[0, 21]``.
        """
        b = check_budget(budget, len(self.budgets) - 1)
        if self.withheld:
            return None
        k = int(np.argmax(self.performance[: b + 1]))
        return self._row(k)

    def _row(self, k: int) -> dict:
        m = self.masks[k]
        return {
            "budget": int(k),
            "config": mask_to_config(m, self.hand).name,
            "mask": mask_to_string(m, self.hand),
            "success": float(self.success[k]),
            "performance": float(self.performance[k]),
            "cost": float(self.cost[k]),
            "gap": float(self.gap[k]),
            "source": self.source[k],
        }

    def to_dict(self) -> dict:
        """JSON form: per-budget lists, the recommended budget and configuration.

        ``recommended_budget`` and ``recommended_config`` are ``None`` when withheld (the
        verdict itself is stored once, beside the cost gap, not in it).
        """
        rows = [self._row(k) for k in range(len(self.budgets))]
        rb = self.recommended_budget
        return {
            "budgets": [int(b) for b in self.budgets],
            "success": [float(v) for v in self.success],
            "performance": [float(v) for v in self.performance],
            "cost": [float(v) for v in self.cost],
            "gap": [float(v) for v in self.gap],
            "source": list(self.source),
            "configs": [r["config"] for r in rows],
            "masks": [r["mask"] for r in rows],
            "recommended_budget": rb,
            "recommended_config": None if rb is None else rows[rb]["config"],
            "normalization": self.normalization,
            "cost_model": self.cost_model.to_dict(),
        }


def cost_gap(
    ranking,
    predict: Callable[[np.ndarray], np.ndarray],
    measured: dict | None = None,
    cost_model: CostModel | None = None,
    normalization: str = "minmax",
    signal: SignalVerdict | None = None,
    hand: str | None = None,
) -> CostGap:
    """Compute the performance-cost gap along an importance ranking.

    Parameters
    ----------
    ranking : sequence of int
        All 21 channel indices, most important first.
    predict : callable
        Masks (n x 21) -> predicted success (used where nothing was measured).
    measured : dict, optional
        Mask integer code (:func:`~tactopt.analysis.surrogate.masks_to_ints`) -> measured
        mean success; preferred over predictions.
    cost_model : CostModel, optional
        Linear, unit costs by default.
    normalization : {"minmax", "max"}
    signal : SignalVerdict, optional
        :func:`~tactopt.analysis.signal.assess_signal` of the data behind ``ranking`` and
        ``measured``; when it says "not separable" no budget is recommended.
    hand : str, optional
        Whose base channels ``ranking`` orders (default the Shadow Hand's 21; an n-channel
        hand gives budgets ``0..n``).
    """
    if normalization not in NORMALIZATIONS:
        raise ValueError(f"unknown normalization {normalization!r}; choose one of {list(NORMALIZATIONS)}")
    ranking = [int(j) for j in ranking]
    names = A21_CHANNELS if hand is None else get_hand(hand).channel_names
    n = len(names)
    if sorted(ranking) != list(range(n)):
        raise ValueError(f"ranking must be a permutation of the {n} channel indices")
    cm = cost_model or CostModel()
    masks = np.zeros((n + 1, n), bool)
    for k in range(1, n + 1):
        masks[k, ranking[:k]] = True
    pred = np.asarray(predict(masks.astype(float)), dtype=float)
    measured = measured or {}
    codes = masks_to_ints(masks)
    success = np.array([measured.get(int(z), p) for z, p in zip(codes, pred)])
    source = tuple("measured" if int(z) in measured else "predicted" for z in codes)
    smax = success.max()
    if normalization == "max":
        perf = success / smax if smax > 0 else np.zeros_like(success)
    else:
        span = smax - success[0]
        perf = (success - success[0]) / span if span > 0 else np.zeros_like(success)
    cost = np.array([cm.cost(m, names) for m in masks])
    return CostGap(
        budgets=np.arange(n + 1),
        masks=masks,
        success=success,
        performance=perf,
        cost=cost,
        gap=perf - cost,
        source=source,
        normalization=normalization,
        cost_model=cm,
        signal=signal,
        hand=hand,
    )


def cost_gap_from_dict(
    d: dict, cost_model: CostModel | None = None, signal: SignalVerdict | None = None, hand: str | None = None
) -> CostGap:
    """Rebuild a stored :meth:`CostGap.to_dict`, optionally under another cost model.

    Performance per budget does not depend on cost, so a user's cost model (per-channel
    costs, a super-linear exponent) re-ranks the stored configurations without retraining.
    ``signal`` is the stored result's verdict
    (:func:`~tactopt.analysis.signal.signal_from_result`); without it nothing is withheld.
    """
    cm = cost_model or CostModel.from_dict(d.get("cost_model") or {})
    masks = np.array([parse_mask(m, hand) for m in d["masks"]])
    perf = np.array(d["performance"], dtype=float)
    names = None if hand is None else get_hand(hand).channel_names
    cost = np.array([cm.cost(m, names) for m in masks])
    return CostGap(
        budgets=np.array(d["budgets"]),
        masks=masks,
        success=np.array(d["success"], dtype=float),
        performance=perf,
        cost=cost,
        gap=perf - cost,
        source=tuple(d["source"]),
        normalization=d.get("normalization", "minmax"),
        cost_model=cm,
        signal=signal,
        hand=hand,
    )
