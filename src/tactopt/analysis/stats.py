"""Statistical validation (Sec. IV-D): paired t-tests over post-convergence evaluation epochs.

For each configuration the sample is its success rates in the 50 evaluation epochs after
convergence for each of the 3 seeds (150 values). Two configurations are paired by
``(seed, evaluation epoch)`` and compared with :func:`scipy.stats.ttest_rel`.
"""

from __future__ import annotations

import numpy as np
from scipy import stats as _st

#: The paper's comparisons (Table I).
DEFAULT_COMPARISONS = (("A92", "A21"), ("A21", "D1"), ("D1", "D6"))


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
        Columns ``task, a, b, comparison, mean_a, mean_b, diff, t, p, stars, n``; pairs
        with a missing label are skipped.
    """
    import pandas as pd

    rows = []
    for task, by_label in samples.items():
        for a, b in comparisons:
            if a not in by_label or b not in by_label:
                continue
            r = paired_ttest(by_label[a], by_label[b])
            rows.append({"task": task, "a": a, "b": b, "comparison": f"{a} vs {b}", **r})
    cols = ["task", "a", "b", "comparison", "mean_a", "mean_b", "diff", "t", "p", "stars", "n"]
    return pd.DataFrame(rows, columns=cols), rows
