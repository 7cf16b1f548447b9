"""Statistical validation (Sec. IV-D): the paper's paired t-test, and one at the level of seeds.

The paper's test (:func:`paired_ttest`): for each configuration the sample is its success
rates in the 50 evaluation epochs after convergence for each of the 3 seeds (150 values).
Two configurations are paired by ``(seed, evaluation epoch)`` and compared with
:func:`scipy.stats.ttest_rel`. Its ``n`` counts evaluation epochs, but the 50 epochs of one
run share that run's policy: they are pseudo-replicates, so the test asks whether these
particular trained policies differ, and its p-values are optimistic about configurations.

Beside it (:func:`seed_level_ttest`): each training run is reduced to one number, the mean
of its evaluation epochs, and the configurations are compared by Welch's two-sample t-test
over their independent training seeds (``n`` = runs, 3 vs 3 in the paper's protocol; not
paired, because seed ``s`` of two configurations are two unrelated training runs). With
fewer than 2 seeds on a side it is not computed. Table I shows both, with their ``n``.
"""

from __future__ import annotations

import numpy as np
from scipy import stats as _st

#: The paper's comparisons (Table I).
DEFAULT_COMPARISONS = (("A92", "A21"), ("A21", "D1"), ("D1", "D6"))

#: What ``n`` counts in each test (Table I states it).
PAPER_UNIT = "evaluation epochs x seeds, paired (pseudo-replicates)"
SEED_UNIT = "independent training seeds (mean of each run's evaluation epochs)"


def stars(p: float) -> str:
    """``***`` p < 0.001, ``**`` p < 0.01, ``*`` p < 0.05, else ``n.s.``."""
    if p is None or not np.isfinite(p):
        return "n.s."
    if p < 0.001:
        return "***"
    if p < 0.01:
        return "**"
    if p < 0.05:
        return "*"
    return "n.s."


def paired_ttest(a, b) -> dict:
    """Paired t-test of two (seeds x epochs) arrays, paired element-wise.

    Returns
    -------
    dict
        ``t``, ``p``, ``stars``, ``n`` (pairs), ``mean_a``, ``mean_b``, ``diff`` (mean a - b).
        Identical samples give ``t = 0, p = 1`` (SciPy returns NaN there).
    """
    a = np.asarray(a, dtype=float).ravel()
    b = np.asarray(b, dtype=float).ravel()
    if a.shape != b.shape:
        raise ValueError(f"paired samples must have the same shape, got {a.shape} and {b.shape}")
    if len(a) < 2:
        raise ValueError("a paired t-test needs at least 2 pairs")
    d = a - b
    if np.allclose(d, d[0]) and np.isclose(d[0], 0.0):
        t, p = 0.0, 1.0
    else:
        res = _st.ttest_rel(a, b)
        t, p = float(res.statistic), float(res.pvalue)
        if not np.isfinite(p):  # constant non-zero difference: certain
            t, p = float(np.sign(d[0]) * np.inf), 0.0
    return {
        "t": t,
        "p": p,
        "stars": stars(p),
        "n": int(len(a)),
        "mean_a": float(a.mean()),
        "mean_b": float(b.mean()),
        "diff": float(d.mean()),
    }


def welch_test(a, b) -> tuple[float, float]:
    """Welch's two-sample t-test ``(t, p)``, defined where SciPy returns NaN.

    Two constant samples: ``p = 1`` when their values are equal, ``p = 0`` otherwise.
    """
    a = np.asarray(a, dtype=float).ravel()
    b = np.asarray(b, dtype=float).ravel()
    if a.var() == 0 and b.var() == 0:
        if np.isclose(a.mean(), b.mean()):
            return 0.0, 1.0
        return float(np.sign(a.mean() - b.mean()) * np.inf), 0.0
    res = _st.ttest_ind(a, b, equal_var=False)
    return float(res.statistic), float(res.pvalue)


def seed_level_ttest(a, b) -> dict:
    """Welch's t-test between two configurations at the level of independent training seeds.

    Parameters
    ----------
    a, b : array-like
        (seeds x evaluation epochs) success arrays (or one value per seed); each seed is
        reduced to the mean of its epochs. The two may have different numbers of seeds.

    Returns
    -------
    dict
        ``t``, ``p``, ``stars`` (``"n/a"`` and ``None`` values with fewer than 2 seeds on a
        side), ``n_a``, ``n_b`` (seeds), ``mean_a``, ``mean_b``, ``diff``, ``unit``.
    """
    ma = _per_seed_means(a)
    mb = _per_seed_means(b)
    out = {
        "n_a": len(ma),
        "n_b": len(mb),
        "mean_a": float(ma.mean()) if len(ma) else None,
        "mean_b": float(mb.mean()) if len(mb) else None,
        "unit": SEED_UNIT,
    }
    out["diff"] = None if not (len(ma) and len(mb)) else out["mean_a"] - out["mean_b"]
    if min(len(ma), len(mb)) < 2:
        return {"t": None, "p": None, "stars": "n/a", **out}
    t, p = welch_test(ma, mb)
    return {"t": t, "p": p, "stars": stars(p), **out}


def _per_seed_means(x) -> np.ndarray:
    x = np.asarray(x, dtype=float)
    return x.reshape(len(x), -1).mean(axis=1) if x.ndim >= 2 else x.ravel()


def significance_table(samples: dict[str, dict[str, np.ndarray]], comparisons=DEFAULT_COMPARISONS):
    """Table I: one row per (task, comparison).

    Parameters
    ----------
    samples : dict
        ``samples[task][config_label]`` = (seeds x evaluation epochs) success array.
    comparisons : sequence of (label_a, label_b)

    Returns
    -------
    (pandas.DataFrame, list of dict)
        Columns ``task, a, b, comparison, mean_a, mean_b, diff, t, p, stars, n, unit``
        (the paper's paired test; ``n`` = epoch x seed pairs) and ``t_seeds, p_seeds,
        stars_seeds, n_seeds_a, n_seeds_b, unit_seeds`` (:func:`seed_level_ttest`); pairs
        with a missing label are skipped.
    """
    import pandas as pd

    rows = []
    for task, by_label in samples.items():
        for a, b in comparisons:
            if a not in by_label or b not in by_label:
                continue
            r = paired_ttest(by_label[a], by_label[b])
            sl = seed_level_ttest(by_label[a], by_label[b])
            rows.append(
                {
                    "task": task,
                    "a": a,
                    "b": b,
                    "comparison": f"{a} vs {b}",
                    **r,
                    "unit": PAPER_UNIT,
                    "t_seeds": sl["t"],
                    "p_seeds": sl["p"],
                    "stars_seeds": sl["stars"],
                    "n_seeds_a": sl["n_a"],
                    "n_seeds_b": sl["n_b"],
                    "unit_seeds": SEED_UNIT,
                }
            )
    cols = ["task", "a", "b", "comparison", "mean_a", "mean_b", "diff", "t", "p", "stars", "n", "unit"]
    cols += ["t_seeds", "p_seeds", "stars_seeds", "n_seeds_a", "n_seeds_b", "unit_seeds"]
    return pd.DataFrame(rows, columns=cols), rows
