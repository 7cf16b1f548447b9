"""Is there a finding at all? Decide from the data whether configurations are separable.

A ranking, a set of D-groups and a cost-gap optimum can always be computed, even from
runs that all failed: the Lasso then fits noise and the gap's ``argmax`` picks one of
many equal budgets. Measured: a demo whose 21 runs all reached 0.000 success (a few
0.02-0.04) still recommended "3 sensors, 92.6 % performance (predicted)". This module
gives the verdict that the guide, the CLI and the report consult before they recommend
anything.

Checks (each passes, fails, or cannot be assessed from the data given):

``success_floor``
    Some configuration's mean success exceeds ``floor`` (default 0.05). Below it no policy
    learned the task, and differences are differences between failures.
``spread``
    The configurations' mean successes are not all equal: their range exceeds
    ``min_effect`` (default 0.01, one percentage point of success: a success rate measured
    on a few hundred episodes cannot resolve less, and a difference below it is no finding
    even where it is "significant", e.g. between noise-free synthetic runs).
``anchors``
    With touch versus without: ``A92`` vs ``A0`` and ``A21`` vs ``A0`` (the pairs present),
    Welch's two-sample t-test at ``level`` and a difference of at least ``min_effect``. The unit is the **independent training seed**
    when both sides have at least 2 seeds; otherwise the evaluation epochs of the single
    runs (pseudo-replicates: the test then only says the two trained policies differ, and
    the evidence says so). Passes when at least one pair differs.
``configurations``
    The measured configurations differ at all: one-way ANOVA (F-test) of their successes,
    between configurations against within, at ``level``, with a range of means of at least
    ``min_effect``; units as for ``anchors`` (seeds
    of the configurations with at least 2, else evaluation epochs).
``importance``
    At least one channel's bootstrap interval of its Lasso coefficient excludes 0
    (intervals at the level the importance was fitted with, 95 % by default). It decides
    when the intervals resampled seeds with the design kept (``importance_resample="seeds"``,
    the default of :class:`~tactopt.analysis.importance.LassoImportance` with 2+ seeds) or
    when ``require_importance=True``; otherwise it is **advisory** (shown, not deciding): with one
    seed per configuration :class:`~tactopt.analysis.importance.LassoImportance` can only
    resample configurations, and in a saturated design (24 configurations, 22
    coefficients) a resample holds ~15 distinct rows, so the Lasso zeroes coefficients
    arbitrarily and the intervals reach 0 whatever the signal. Measured with that
    resampling: Plackett-Burman 24 x 3 seeds on synthetic landscape 0, whose true effects
    are 0.015-0.06 against a seed noise of 0.015, gave 0 of 21 intervals excluding 0 (12
    lower bounds exactly 0), while its ranking is recovered.

The data separate configurations (:attr:`SignalVerdict.separable`) when every deciding
check that could be assessed passes. A check that cannot be assessed (no A0 run, one seed
and no evaluation epochs) does not count either way; with none assessable the verdict is
"not separable".
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np
from scipy import stats as _st

from tactopt.analysis.stats import welch_test

#: Mean success at or below which a configuration counts as "not learned".
DEFAULT_FLOOR = 0.05
#: Significance level of the anchor tests.
DEFAULT_LEVEL = 0.05
#: Smallest difference in mean success that counts as a finding.
DEFAULT_MIN_EFFECT = 0.01
#: With touch vs without (Sec. IV-A's anchors): the pairs the ``anchors`` check tests.
ANCHOR_PAIRS = (("A92", "A0"), ("A21", "A0"))


def anchor_pairs(base: str = "A21") -> tuple[tuple[str, str], ...]:
    """The touch-vs-no-touch pairs of a hand whose all-channel base is ``base``.

    :data:`ANCHOR_PAIRS` on the Shadow Hand (``A21``); ``(base, "A0")`` on another hand
    (``A17`` on the four-fingered ones), which has no coarse configurations.
    """
    return ANCHOR_PAIRS if base == "A21" else ((base, "A0"),)


SEEDS_UNIT = "independent training seeds"
EPOCHS_UNIT = "evaluation epochs of single training runs (pseudo-replicates, not independent seeds)"


@dataclass(frozen=True)
class SignalCheck:
    """One piece of evidence.

    Attributes
    ----------
    name : str
        ``success_floor``, ``spread``, ``anchors`` or ``importance``.
    passed : bool or None
        ``None`` when the data cannot assess it.
    detail : str
        One sentence with the numbers.
    values : dict
        The numbers themselves (JSON-safe).
    """

    name: str
    passed: bool | None
    detail: str
    values: dict = field(default_factory=dict)
    #: shown as evidence, but not deciding the verdict
    advisory: bool = False

    def to_dict(self) -> dict:
        return {
            "name": self.name,
            "passed": self.passed,
            "detail": self.detail,
            "values": self.values,
            "advisory": self.advisory,
        }


@dataclass(frozen=True)
class SignalVerdict:
    """Whether the data separate configurations, with the evidence.

    Attributes
    ----------
    separable : bool
        ``False``: the guide, the CLI and the report make no recommendation.
    checks : tuple of SignalCheck
    floor, level, min_effect : float
        The thresholds used.
    """

    separable: bool
    checks: tuple[SignalCheck, ...]
    floor: float = DEFAULT_FLOOR
    level: float = DEFAULT_LEVEL
    min_effect: float = DEFAULT_MIN_EFFECT

    @property
    def failed(self) -> tuple[SignalCheck, ...]:
        """The deciding checks that failed (the reasons for "not separable")."""
        return tuple(c for c in self.checks if c.passed is False and not c.advisory)

    @property
    def summary(self) -> str:
        """One line: the verdict and its reasons."""
        if self.separable:
            return "the data separate configurations: " + "; ".join(
                c.detail for c in self.checks if c.passed and not c.advisory
            )
        reasons = [c.detail for c in self.failed] or ["no check could be assessed from these data"]
        reasons += [f"(advisory) {c.detail}" for c in self.checks if c.advisory and c.passed is False]
        return "NO SIGNAL: the data cannot separate configurations, so nothing is recommended. " + "; ".join(
            reasons
        )

    def to_dict(self) -> dict:
        return {
            "separable": self.separable,
            "summary": self.summary,
            "floor": self.floor,
            "level": self.level,
            "min_effect": self.min_effect,
            "checks": [c.to_dict() for c in self.checks],
        }

    @classmethod
    def from_dict(cls, d: Mapping) -> SignalVerdict:
        checks = tuple(
            SignalCheck(
                c["name"],
                c.get("passed"),
                c.get("detail", ""),
                dict(c.get("values") or {}),
                bool(c.get("advisory", False)),
            )
            for c in d.get("checks", [])
        )
        return cls(
            separable=bool(d["separable"]),
            checks=checks,
            floor=float(d.get("floor", DEFAULT_FLOOR)),
            level=float(d.get("level", DEFAULT_LEVEL)),
            min_effect=float(d.get("min_effect", DEFAULT_MIN_EFFECT)),
        )


def _num(v) -> float | None:
    v = float(v)
    return v if math.isfinite(v) else None


def compare_configs(a_seeds, b_seeds, a_epochs=None, b_epochs=None) -> dict | None:
    """Test two configurations at the most independent level the data allow.

    Parameters
    ----------
    a_seeds, b_seeds : array-like
        Final success of each training seed.
    a_epochs, b_epochs : array-like, optional
        Seeds x evaluation epochs; used only when a side has fewer than 2 seeds.

    Returns
    -------
    dict or None
        ``{"t", "p", "unit", "n_a", "n_b", "mean_a", "mean_b"}``; ``None`` when neither level
        has 2 values on both sides.
    """
    a = np.asarray(a_seeds, dtype=float).ravel()
    b = np.asarray(b_seeds, dtype=float).ravel()
    unit = SEEDS_UNIT
    if min(len(a), len(b)) < 2:
        if a_epochs is None or b_epochs is None:
            return None
        a = np.asarray(a_epochs, dtype=float).ravel()
        b = np.asarray(b_epochs, dtype=float).ravel()
        unit = EPOCHS_UNIT
        if min(len(a), len(b)) < 2:
            return None
    t, p = welch_test(a, b)
    return {
        "t": _num(t),
        "p": float(p),
        "unit": unit,
        "n_a": len(a),
        "n_b": len(b),
        "mean_a": float(a.mean()),
        "mean_b": float(b.mean()),
    }


def assess_signal(
    successes: Mapping[str, Sequence[float]],
    *,
    eval_epochs: Mapping[str, np.ndarray] | None = None,
    importance_ci=None,
    channel_names: Sequence[str] | None = None,
    ci_level: float = 0.95,
    floor: float = DEFAULT_FLOOR,
    level: float = DEFAULT_LEVEL,
    min_effect: float = DEFAULT_MIN_EFFECT,
    anchors: Sequence[tuple[str, str]] = ANCHOR_PAIRS,
    importance_resample: str | None = None,
    require_importance: bool = False,
) -> SignalVerdict:
    """Decide whether the data separate configurations (see the module docstring).

    Parameters
    ----------
    successes : mapping
        Canonical configuration name -> final success per training seed.
    eval_epochs : mapping, optional
        Name -> (seeds x evaluation epochs); the anchors' fallback with a single seed.
    importance_ci : array (n_channels, 2), optional
        Bootstrap interval of each Lasso coefficient (NaN rows: no bootstrap).
    channel_names : sequence of str, optional
        Names of the ``importance_ci`` rows, for the evidence.
    ci_level : float
        The level of ``importance_ci``, for the evidence.
    floor : float
        The ``success_floor`` threshold.
    level : float
        Significance level of the anchor tests.
    min_effect : float
        Smallest difference in mean success that counts.
    anchors : sequence of (str, str)
    importance_resample : str, optional
        What the importance bootstrap resampled (``LassoImportance.resample_``); with
        ``"seeds"`` the ``importance`` check decides.
    require_importance : bool
        Let the ``importance`` check decide whatever the resampling (see the module docstring).

    Returns
    -------
    SignalVerdict
    """
    means = _group_means(successes)
    checks = []
    if means:
        best = max(means, key=means.get)
        ok = means[best] > floor
        checks.append(
            SignalCheck(
                "success_floor",
                ok,
                f"best mean success {means[best]:.3f} ({best}) "
                + ("exceeds" if ok else "is at or below")
                + f" the floor {floor:g} over {len(means)} configurations",
                {"max_mean_success": means[best], "best": best, "floor": floor, "n_configs": len(means)},
            )
        )
        vals = np.array(list(means.values()))
        spread = float(vals.max() - vals.min())
        ok = len(vals) > 1 and spread >= min_effect
        checks.append(
            SignalCheck(
                "spread",
                ok,
                f"mean successes range over {spread:.3f} across {len(vals)} configurations"
                + ("" if ok else f" (all equal to within {min_effect:g})"),
                {"range": spread, "n_configs": len(vals)},
            )
        )
    else:
        checks.append(SignalCheck("success_floor", None, "no measured configurations"))
    tests = {}
    for a, b in anchors:
        if a in successes and b in successes:
            r = compare_configs(
                successes[a],
                successes[b],
                (eval_epochs or {}).get(a),
                (eval_epochs or {}).get(b),
            )
            if r is not None:
                tests[f"{a} vs {b}"] = r
    if tests:
        ok = any(r["p"] < level and abs(r["mean_a"] - r["mean_b"]) >= min_effect for r in tests.values())
        parts = [
            f"{k}: {r['mean_a']:.3f} vs {r['mean_b']:.3f}, p = {r['p']:.3g} "
            f"(Welch, n = {r['n_a']}/{r['n_b']} {r['unit']})"
            for k, r in tests.items()
        ]
        verb = "touch vs no touch differs" if ok else "no anchor pair differs"
        checks.append(
            SignalCheck(
                "anchors",
                ok,
                f"{verb} at level {level:g} by at least {min_effect:g}: " + "; ".join(parts),
                {"tests": tests},
            )
        )
    else:
        checks.append(
            SignalCheck("anchors", None, "touch vs no touch (A92/A21 vs A0) not testable from these data")
        )
    checks.append(_configurations_check(successes, eval_epochs or {}, level, min_effect))
    deciding = require_importance or importance_resample == "seeds"
    ci = None if importance_ci is None else np.asarray(importance_ci, dtype=float)
    if ci is not None and ci.size and np.isfinite(ci).all():
        names = list(channel_names) if channel_names is not None else [str(j) for j in range(len(ci))]
        excl = [names[j] for j in range(len(ci)) if ci[j, 0] > 0 or ci[j, 1] < 0]
        ok = bool(excl)
        checks.append(
            SignalCheck(
                "importance",
                ok,
                f"{len(excl)} of {len(ci)} channels have a {100 * ci_level:g}% bootstrap interval "
                "excluding 0" + (f" ({', '.join(excl)})" if excl else ": every interval contains 0"),
                {"excluding_zero": excl, "n_channels": len(ci), "ci_level": ci_level},
                advisory=not deciding,
            )
        )
    else:
        checks.append(
            SignalCheck(
                "importance",
                None,
                "no bootstrap intervals of the importance",
                advisory=not deciding,
            )
        )
    assessed = [c for c in checks if c.passed is not None and not c.advisory]
    separable = bool(assessed) and all(c.passed for c in assessed)
    return SignalVerdict(separable, tuple(checks), floor=floor, level=level, min_effect=min_effect)


def _group_means(successes: Mapping) -> dict:
    """Mean of each non-empty group, by one pass over all values (100k groups: not 100k np.mean calls)."""
    arrs = {k: np.ravel(np.asarray(v, dtype=float)) for k, v in successes.items()}
    arrs = {k: a for k, a in arrs.items() if len(a)}
    if not arrs:
        return {}
    sizes = np.array([len(a) for a in arrs.values()])
    sums = np.add.reduceat(np.concatenate(list(arrs.values())), np.r_[0, np.cumsum(sizes)[:-1]])
    return dict(zip(arrs, (sums / sizes).tolist()))


def _one_way_anova(vals: Sequence[np.ndarray]) -> tuple[float, float, np.ndarray]:
    """F, p and the group means of a one-way ANOVA over groups of 2+ values.

    The F and p of :func:`scipy.stats.f_oneway` in array form (that loops over the groups
    in Python: seconds at 20k configurations). Every value equal to its group's mean makes
    F 0/0 or infinite: F = 0, p = 1 when the means are equal too, else F = inf, p = 0.
    """
    sizes = np.array([len(v) for v in vals])
    allv = np.concatenate(vals)
    gid = np.repeat(np.arange(len(vals)), sizes)
    means = np.bincount(gid, weights=allv) / sizes
    within = float(((allv - means[gid]) ** 2).sum())
    if within == 0:
        return (0.0, 1.0, means) if np.ptp(means) == 0 else (np.inf, 0.0, means)
    k, n = len(vals), len(allv)
    between = float((sizes * (means - allv.mean()) ** 2).sum())
    f = (between / (k - 1)) / (within / (n - k))
    return float(f), float(_st.f.sf(f, k - 1, n - k)), means


def _configurations_check(
    successes: Mapping, eval_epochs: Mapping, level: float, min_effect: float
) -> SignalCheck:
    """One-way ANOVA over configurations: seeds where there are 2+, else evaluation epochs."""
    groups = {k: np.ravel(np.asarray(v, dtype=float)) for k, v in successes.items()}
    groups = {k: v for k, v in groups.items() if len(v) >= 2}
    unit = SEEDS_UNIT
    if len(groups) < 2:
        groups = {k: np.ravel(np.asarray(v, dtype=float)) for k, v in eval_epochs.items()}
        groups = {k: v for k, v in groups.items() if len(v) >= 2}
        unit = EPOCHS_UNIT
    if len(groups) < 2:
        return SignalCheck("configurations", None, "no configuration has 2 replicates to test between/within")
    vals = list(groups.values())
    f, p, means = _one_way_anova(vals)
    spread = float(np.ptp(means))
    ok = bool(p < level and spread >= min_effect)
    n = sum(len(v) for v in vals)
    return SignalCheck(
        "configurations",
        ok,
        f"{len(vals)} configurations {'differ' if ok else 'do not differ'} at level {level:g} by at "
        f"least {min_effect:g}: one-way ANOVA F = {f:.3g}, p = {p:.3g}, range of means {spread:.3f} "
        f"(n = {n} {unit})",
        {"F": _num(f), "p": p, "range": spread, "n_configs": len(vals), "n": n, "unit": unit},
    )


#: The paper's protocol (Sec. III-C), for when one machine's data cannot separate configurations.
PAPER_COMMAND = (
    "tactopt pipeline --method paper --task block --budget paper --seeds 0,1,2 --executor ray --address auto"
)


def next_steps(verdict: SignalVerdict, evaluator: str, budget: str, seeds: Sequence[int]) -> tuple[str, ...]:
    """What would give the data a chance to separate configurations, from what failed.

    Empty when the data separate them. Each step names the option to change and why it
    helps: a floor failure asks for a longer training budget; with one seed per
    configuration the tests can only compare evaluation epochs of single runs, so more
    seeds help; an amortized estimate's paired standard error falls as one over the square
    root of its episodes, and a conditioned policy that barely uses touch at a short budget
    (measured on block-rotate-z at ``quick``, README) needs a longer one; the last step is
    the paper's protocol.

    Parameters
    ----------
    verdict : SignalVerdict
    evaluator : str
        The pipeline's evaluator (``rl``, ``amortized``, ``synthetic``).
    budget : str
        Its training budget.
    seeds : sequence of int
        Its training seeds.
    """
    if verdict.separable:
        return ()
    failed = {c.name for c in verdict.failed}
    steps = []
    if "success_floor" in failed:
        steps.append(
            f"no configuration learned the task at budget {budget!r}: train longer (a larger "
            "--budget; `quick` is calibrated to learn block-rotate-z on 2 cores)"
        )
    if len(seeds) < 2 and evaluator != "synthetic":
        steps.append(
            "one training seed: the tests can only compare evaluation epochs of single runs; "
            "`tactopt pipeline --seeds 0,1,2` tests independent runs"
        )
    if evaluator == "amortized":
        steps.append(
            "amortized: a paired difference's standard error falls as 1/sqrt(episodes), so four "
            "times the episodes (`tactopt pipeline --evaluator amortized --amortized-episodes`) "
            "halve it; a longer --budget for the conditioned run lets the policy come to rely on touch"
        )
    if budget != "paper":
        steps.append(f"the paper's protocol, on a cluster: {PAPER_COMMAND}")
    return tuple(steps)


def signal_from_result(data: Mapping) -> SignalVerdict:
    """The verdict of a stored pipeline result (``tactopt.pipeline/1``).

    The stored ``signal`` when present; for a result written before it existed, assessed
    from the stored per-seed successes and importance intervals (stage 1, the design).
    """
    if isinstance(data.get("signal"), Mapping):
        return SignalVerdict.from_dict(data["signal"])
    successes: dict[str, list[float]] = {}
    stage1 = data.get("stage1") or {}
    for c in stage1.get("configs", []) if isinstance(stage1, Mapping) else []:
        seeds = [p.get("final_success") for p in c.get("per_seed", []) if isinstance(p, Mapping)]
        successes[c["config"]] = [float(v) for v in seeds if v is not None]
    for d in data.get("design") or []:
        successes.setdefault(d["config"], [float(v) for v in d.get("per_seed", []) if v is not None])
    chans = (data.get("importance") or {}).get("channels") or []
    ci = [c.get("ci") or [None, None] for c in chans]
    ci = np.array([[np.nan if v is None else v for v in row] for row in ci], dtype=float) if ci else None
    return assess_signal(
        {k: v for k, v in successes.items() if v},
        importance_ci=ci,
        channel_names=[c["name"] for c in chans],
    )
