"""Which two-fidelity model repairs a learning-effect bias with fewer retrains? (issue 13 item 4)

``bench_multifidelity.py`` found the multi-fidelity strategy short of its target (the
default strategy's ranking quality at 24 retrains, from at most 12) where the amortized data
miss a learning effect (``no_detrimental``, ``combined``) or carry a dense per-channel bias
(``per_channel``), and that its model on the default strategy's retrains does better than
its own acquisition. This script holds the retrains fixed (the default strategy's design, as
``multifidelity_pb`` there) and varies only the model of the correction, to tell whether a
different prior reaches the target:

* ``evidence``: :class:`BiasCorrectedLinearModel` as shipped (``tau``, ``sigma`` by the
  marginal likelihood on a grid);
* ``tau=<v>``: the same model with the per-channel prior sd ``tau`` fixed at ``v`` (is the
  empirical-Bayes choice of ``tau`` what holds it back?);
* ``lasso_residual``: scale and offset by least squares on ``[1, f_low(x)]``, then a sparse
  correction, ``sklearn.linear_model.LassoCV`` on the residual (a learning effect touches a
  few channels);
* ``ard_residual``: the same with ``sklearn.linear_model.ARDRegression`` (a prior sd per
  channel);
* ``default``: the Lasso of Eq. (4) on the retrains alone (the baseline).

Landscapes, fidelities, truth and metric are ``bench_multifidelity.py``'s (imported from it).
Writes ``benchmarks/results/multifidelity_models.json``: mean and worst Spearman per model,
bias kind and number of retrains, and the retrains each model needs to reach the target.

Usage: ``python benchmarks/bench_multifidelity_models.py [--landscapes 6] [--n-low 1024]``
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
import warnings
from pathlib import Path

import numpy as np
from sklearn.exceptions import ConvergenceWarning
from sklearn.linear_model import ARDRegression, LassoCV, LinearRegression

sys.path.insert(0, str(Path(__file__).resolve().parent))
import _meta  # noqa: E402  (benchmarks/ is not a package)
import bench_multifidelity as mf  # noqa: E402

from tactopt.analysis.importance import LassoImportance  # noqa: E402
from tactopt.analysis.multifidelity import BiasCorrectedLinearModel  # noqa: E402

KINDS = ("no_detrimental", "per_channel", "combined")
FIXED_TAUS = (0.005, 0.01, 0.02, 0.04)
N_GRID = tuple(range(6, 25, 2))


def residual_effects(Xl, yl, Xh, yh, estimator) -> np.ndarray:
    """``rho a + d``: ``rho`` by least squares of ``yh`` on ``f_low``, ``d`` by ``estimator`` on the rest."""
    low = LinearRegression().fit(Xl, yl)
    f = low.predict(Xh)[:, None]
    scale = LinearRegression().fit(f, yh)
    d = estimator.fit(Xh, yh - scale.predict(f)).coef_
    return scale.coef_[0] * low.coef_ + d


def model_effects(name: str, Xl, yl, Xh, yh) -> np.ndarray:
    """Channel effects of model ``name`` (see the module docstring) from both fidelities."""
    if name == "default":
        return LassoImportance(n_bootstrap=0).fit(Xh, yh).coef_
    if name == "evidence":
        return BiasCorrectedLinearModel().fit(Xl, yl, Xh, yh).coef_
    if name.startswith("tau="):
        return BiasCorrectedLinearModel(tau_grid=(float(name[4:]),)).fit(Xl, yl, Xh, yh).coef_
    if name == "lasso_residual":
        return residual_effects(Xl, yl, Xh, yh, LassoCV(cv=min(len(yh), 5)))
    if name == "ard_residual":
        return residual_effects(Xl, yl, Xh, yh, ARDRegression())
    raise ValueError(f"unknown model {name!r}")


MODELS = ("default", "evidence", *(f"tau={t:g}" for t in FIXED_TAUS), "lasso_residual", "ard_residual")


def curves(land, kind: str, n_low: int, n_grid=N_GRID, models=MODELS) -> dict:
    """Spearman per model and ``n`` on one landscape and bias kind, the default's retrains.

    Returns ``{"curves": {model: {n: Spearman}}, "detrimental_truth": [...],
    "noise_sd": {"retrains": n, "sigma": s}}``: besides the curves, the detrimental channels'
    true effects and the shipped model's fitted noise sd from the first 12 retrains (for
    scale: how large a learning effect is against the retrains' noise).
    """
    truth = mf.exact_main_effects(lambda X: land.success(X, mf.TASK))
    _, Xh, yh = mf.default_curve(land, truth, max(n_grid))
    Xl, yl = mf.amortized_data(land, kind, n_low)
    det = np.array([c == "detrimental" for c in land.classes])
    n_mid = 12 if 12 in n_grid else n_grid[len(n_grid) // 2]
    sigma = BiasCorrectedLinearModel().fit(Xl, yl, Xh[:n_mid], yh[:n_mid]).sigma_
    with warnings.catch_warnings():
        # LassoCV on a handful of rows may stop before its tolerance; its estimate still counts
        warnings.simplefilter("ignore", ConvergenceWarning)
        out = {
            m: {n: mf.spearman(model_effects(m, Xl, yl, Xh[:n], yh[:n]), truth) for n in n_grid}
            for m in models
        }
    return {
        "curves": out,
        "detrimental_truth": truth[det].round(4).tolist(),
        "noise_sd": {"retrains": n_mid, "sigma": round(float(sigma), 4)},
    }


def summarize(per_land: list[dict], n_grid=N_GRID) -> dict:
    """Mean / worst over landscapes per kind and model, and the retrains to reach the target.

    The target is the ``default`` model's mean Spearman at the largest ``n`` (its quality
    with every retrain), as in ``bench_multifidelity.py``.
    """
    summary = {}
    n_ref = max(n_grid)
    for kind in per_land[0]["kinds"]:
        rows = [r["kinds"][kind] for r in per_land]
        s = {}
        for m in rows[0]["curves"]:
            A = np.array([[r["curves"][m][n] for n in n_grid] for r in rows])
            s[m] = {
                "mean": dict(zip(n_grid, A.mean(0).round(4).tolist())),
                "worst": dict(zip(n_grid, A.min(0).round(4).tolist())),
            }
        target = s["default"]["mean"][n_ref]
        need = {m: next((n for n in n_grid if s[m]["mean"][n] >= target - 1e-12), None) for m in s}
        summary[kind] = {"target": target, "models": s, "retrains_to_reach_target": need}
        det = [v for r in rows for v in r.get("detrimental_truth", [])]
        sig = [r["noise_sd"]["sigma"] for r in rows if "noise_sd" in r]
        if det and sig:
            summary[kind]["detrimental_truth"] = {
                "median": round(float(np.median(det)), 4),
                "min": min(det),
                "max": max(det),
            }
            summary[kind]["noise_sd"] = {
                "retrains": rows[0]["noise_sd"]["retrains"],
                "median": round(float(np.median(sig)), 4),
            }
    return summary


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--landscapes", type=int, default=6)
    ap.add_argument("--n-low", type=int, default=1024, help="amortized configurations per landscape")
    ap.add_argument("--out", default=str(Path(__file__).parent / "results" / "multifidelity_models.json"))
    args = ap.parse_args(argv)
    t0, load0, commit = time.perf_counter(), _meta.loadavg(), _meta.commit()
    per_land = []
    for i in range(args.landscapes):
        land = mf.make_landscape(i)
        per_land.append({"landscape": i, "kinds": {k: curves(land, k, args.n_low) for k in KINDS}})
        print(f"landscape {i} done ({time.perf_counter() - t0:.0f} s)", file=sys.stderr)
    summary = summarize(per_land)
    out = {
        "command": _meta.command(),
        "commit": commit,
        "loadavg_start": load0,
        "loadavg_end": _meta.loadavg(),
        "cpu_count": os.cpu_count(),
        "wall_s": round(time.perf_counter() - t0, 1),
        "protocol": {
            "retrains": "the default strategy's design (as multifidelity_pb in multifidelity.json), first n rows",
            "amortized": f"{args.n_low} uniformly random configurations per landscape (bench_multifidelity.py)",
            "truth": "exact main effects of the high fidelity (bench_multifidelity.py)",
            "metric": "Spearman(channel effects, truth)",
            "target": f"the default model's mean Spearman at {max(N_GRID)} retrains, per kind",
            "models": list(MODELS),
        },
        "n_grid": list(N_GRID),
        "summary": summary,
        "per_landscape": per_land,
    }
    Path(args.out).write_text(json.dumps(out, indent=1))
    for kind, s in summary.items():
        at12 = {m: s["models"][m]["mean"][12] for m in MODELS}
        print(f"{kind}: target {s['target']:.3f}; at 12: {at12}; need {s['retrains_to_reach_target']}")
    return out


if __name__ == "__main__":
    main()
