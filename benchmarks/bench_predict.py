"""Held-out accuracy of ``tactopt predict`` (issue 14 item 6).

On each synthetic landscape (6, with different class sizes and interaction counts), the
24-configuration Plackett-Burman design (the default strategy's) is "trained" with 3 seeds
through :meth:`SyntheticLandscape.simulate` (seed and evaluation-epoch noise), each model
of :func:`tactopt.analysis.predict.predict_configs` is fitted on those 72 runs, and it
predicts 200 uniformly random configurations not in the design, against the landscape's
noise-free success. Baseline, measured in the same run: the constant predictor (the mean
training success, interval the 2.5-97.5 % range of the training means).

Metrics per landscape and model: mean absolute error, Spearman correlation, coverage of
the 95 % intervals, and "accuracy" = 1 - mean relative error ``|pred - truth| / truth``
(the metric the issue quotes; note the constant baseline's value of it).

Usage: ``python benchmarks/bench_predict.py [--held-out 200]``; writes
``benchmarks/results/predict.json``.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
from scipy.stats import spearmanr

from tactopt.analysis.csvio import RunsTable
from tactopt.analysis.designs import plackett_burman
from tactopt.analysis.landscape import SyntheticLandscape
from tactopt.analysis.predict import predict_configs
from tactopt.configs import mask_to_config

SEEDS = (0, 1, 2)
N_TRAIN = 24
TASK = "block"
#: Six landscapes: the family's default, sparse and dense effects, strong interactions.
LANDSCAPES = [
    {"seed": 0},
    {"seed": 1, "n_beneficial": 6, "n_detrimental": 2},
    {"seed": 2, "n_beneficial": 15, "n_detrimental": 5},
    {"seed": 3, "n_overlap_pairs": 10, "n_random_pairs": 12},
    {"seed": 4, "n_beneficial": 4, "n_detrimental": 6, "n_random_pairs": 8},
    {"seed": 5, "sigma_seed": 0.03},
]


def metrics(mean, lo, hi, truth) -> dict:
    return {
        "mae": float(np.abs(mean - truth).mean()),
        "spearman": float(spearmanr(mean, truth)[0]) if np.ptp(mean) > 0 else 0.0,
        "coverage": float(((lo <= truth) & (truth <= hi)).mean()),
        "accuracy": float(1.0 - np.mean(np.abs(mean - truth) / truth)),
        "mean_interval_width": float((hi - lo).mean()),
    }


def one_landscape(params: dict, n_held_out: int) -> dict:
    land = SyntheticLandscape(**params)
    Xd = plackett_burman(N_TRAIN)
    names = [mask_to_config(m).name for m in Xd]
    X = np.repeat(Xd, len(SEEDS), axis=0)
    y = np.array(
        [
            land.simulate(n, m, int(m.sum()), TASK, s, n_epochs=100)["final_success"]
            for n, m in zip(names, Xd)
            for s in SEEDS
        ]
    )
    table = RunsTable(X, y, (TASK,) * len(y), SEEDS * N_TRAIN, tuple(range(1, len(y) + 1)), ())
    rng = np.random.default_rng(1000 + params["seed"])
    train = {m.tobytes() for m in Xd}
    held = []
    while len(held) < n_held_out:
        m = rng.integers(0, 2, 21).astype(bool)
        if m.tobytes() not in train:
            held.append(m)
    Xh = np.array(held)
    truth = land.success(Xh, TASK)
    out = {"landscape": params, "truth_range": [float(truth.min()), float(truth.max())]}
    configs = [mask_to_config(m) for m in Xh]
    for model in ("gp", "lasso"):
        t0 = time.perf_counter()
        p = predict_configs(table, configs, model=model, task=TASK)
        sec = time.perf_counter() - t0
        mean, lo, hi = (np.array([getattr(q, k) for q in p]) for k in ("mean", "lo", "hi"))
        out[model] = metrics(mean, lo, hi, truth) | {"seconds": sec}
    cm = y.reshape(N_TRAIN, len(SEEDS)).mean(axis=1)
    const = np.full(len(truth), y.mean())
    out["constant"] = metrics(
        const, np.full_like(const, np.quantile(cm, 0.025)), np.full_like(const, np.quantile(cm, 0.975)), truth
    )
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--held-out", type=int, default=200)
    ap.add_argument("--out", default=str(Path(__file__).parent / "results" / "predict.json"))
    a = ap.parse_args()
    t0 = time.perf_counter()
    load0 = os.getloadavg()
    rows = [one_landscape(p, a.held_out) for p in LANDSCAPES]
    summary = {
        m: {
            k: {"mean": float(np.mean([r[m][k] for r in rows])), "worst": float(min(r[m][k] for r in rows))}
            if k in ("spearman", "coverage", "accuracy")
            else {"mean": float(np.mean([r[m][k] for r in rows])), "worst": float(max(r[m][k] for r in rows))}
            for k in ("mae", "spearman", "coverage", "accuracy")
        }
        for m in ("gp", "lasso", "constant")
    }
    commit = subprocess.run(["git", "rev-parse", "HEAD"], capture_output=True, text=True).stdout.strip()
    res = {
        "command": " ".join([Path(sys.executable).name, *sys.argv]),
        "git_commit": commit,
        "machine": {"platform": platform.platform(), "cpus": os.cpu_count()},
        "loadavg_start": load0,
        "loadavg_end": os.getloadavg(),
        "seconds": time.perf_counter() - t0,
        "design": f"Plackett-Burman {N_TRAIN} configurations x {len(SEEDS)} seeds (task {TASK})",
        "held_out": f"{a.held_out} uniformly random configurations not in the design, noise-free truth",
        "interval_level": 0.95,
        "baseline": "constant: mean training success; interval = 2.5-97.5 % of the training means",
        "summary": summary,
        "landscapes": rows,
    }
    Path(a.out).parent.mkdir(parents=True, exist_ok=True)
    Path(a.out).write_text(json.dumps(res, indent=2) + "\n")
    print(json.dumps(summary, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
