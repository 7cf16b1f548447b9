"""Fig. 7 from real runs (issue 29): a pipeline's Shadow Hand ranking carried to Allegro and LEAP.

Run from the repository root, in resumable parts::

    # the pipeline: stages 1-3 by the configuration-conditioned (amortized) evaluator on
    # block-rotate-z, then the cross-robot stage trains A17, D1, D6 and A0 of both hands for
    # real at `quick` with seeds 0 and 1. Killed, it resumes where it stopped (rerun it).
    .venv/bin/python benchmarks/bench_cross_robot.py part
    # what the store holds now, into benchmarks/results/cross_robot.json
    .venv/bin/python benchmarks/bench_cross_robot.py summary

``part`` runs exactly ``tactopt pipeline`` with :data:`PIPELINE`'s options (printed first), so the
runs are ordinary store runs the report reads (``tactopt report --store S`` draws Fig. 7 from
them). Why this pipeline: a real-RL stage 2 at `quick` is ~25 training runs a seed; the amortized
evaluator gives the ranking from two conditioned runs, and Fig. 7's runs are trained for real
either way (the amortized evaluator hands them to its retraining fallback). The ranking it
carries is the pipeline's own, at `quick`, where the Shadow Hand pipeline itself reports NO SIGNAL
(README, "Where we stand"): D1 and D6 are the groups its coefficients give, not the paper's.

``summary`` writes per hand and label (A17, D1, D6, A0) the configuration, every seed's final
success (the mean of the run's 500 evaluation episodes), the mean, the seed sd, the episode
se, the success normalised to the hand's A17 as Fig. 7 does, and the paper's normalised value
beside it (Sec. V-C: D1 94.35 % Allegro, 96.59 % LEAP; D6 82.94 % / 65.56 %; A0 82.31 % /
88.03 %); the paired differences A17-D1, D1-D6, D6-A0 over the seeds with their t-test; and a
statement of the ordering seen against the paper's A17 >= D1 > A0 > D6 and whether any step
of it is separated at 95 %. Labels come from the pipeline's result once it has finished (before
that, runs are listed by configuration only).
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import _meta  # noqa: E402  (benchmarks/ is not a package)

OUT = Path("benchmarks/results/cross_robot.json")
STORE = Path("results/cross_robot.db")
#: The pipeline: `tactopt pipeline` options (the store is added by `part`).
PIPELINE = (
    "--evaluator amortized --budget quick --seeds 0,1 --task block-rotate-z "
    "--verify-tasks block-rotate-z --stage1 A21,A0 --cross-robot allegro,leap"
).split()
#: Fig. 7's numbers (Sec. V-C), % of the hand's all-sensor configuration.
PAPER = {
    "allegro": {"D1": 94.35, "D6": 82.94, "A0": 82.31},
    "leap": {"D1": 96.59, "D6": 65.56, "A0": 88.03},
}
PAPER_ORDER = "A17 >= D1 > A0 > D6"
LABELS = ("A17", "D1", "D6", "A0")
PAIRS = (("A17", "D1"), ("D1", "D6"), ("D6", "A0"), ("D1", "A0"))


def part(a) -> None:
    cmd = [sys.executable, "-m", "tactopt.cli", "pipeline", *PIPELINE, "--store", str(a.store)]
    print("$", " ".join(cmd), flush=True)
    t0 = time.time()
    rc = subprocess.call(cmd)
    print(f"pipeline exited {rc} after {time.time() - t0:.0f} s", flush=True)
    sys.exit(rc)


def _runs(st) -> dict:
    """``{(hand, task, config): {seed: (final_success, key, n_eval_episodes)}}`` at quick."""
    out: dict = {}
    for r in st.runs(state="complete"):
        hand = (r.spec.params or {}).get("hand")
        if hand in (None, "shadow") or r.spec.budget != "quick" or "final_success" not in (r.result or {}):
            continue
        b = (r.spec.params or {}).get("budget") or {}
        n_eval = int(b.get("eval_epochs", 0)) * int(b.get("eval_episodes", 0))
        out.setdefault((hand, r.spec.task, r.spec.config), {})[int(r.spec.seed)] = (
            float(r.result["final_success"]),
            r.key,
            n_eval,
        )
    return out


def _labels(st) -> tuple[dict, str | None]:
    """hand -> label -> configuration from the pipeline's finished result, and its id."""
    from tactopt.report.data import load_pipeline_result

    try:
        pid, res = load_pipeline_result(st)
    except ValueError:
        return {}, None
    return {h: dict(v) for h, v in (res.cross_robot.labels or {}).items()}, pid


def _entry(seeds: dict) -> dict:
    vals = np.array([seeds[s][0] for s in sorted(seeds)])
    n = max(1, min(seeds[s][2] for s in seeds))
    return {
        "seeds": sorted(seeds),
        "per_seed": [round(float(v), 4) for v in vals],
        "keys": [seeds[s][1] for s in sorted(seeds)],
        "mean": round(float(vals.mean()), 4),
        "seed_sd": round(float(vals.std(ddof=1)), 4) if len(vals) > 1 else None,
        "se_episodes": round(float(np.sqrt(np.mean(vals * (1 - vals) / n) / len(vals))), 4),
        "eval_episodes_per_run": n,
    }


def _pair(x: dict, y: dict) -> dict:
    """x - y over the seeds both have: the mean, its seed-level t-test (paired)."""
    from scipy import stats

    common = sorted(set(x["seeds"]) & set(y["seeds"]))
    dx = {s: v for s, v in zip(x["seeds"], x["per_seed"])}
    dy = {s: v for s, v in zip(y["seeds"], y["per_seed"])}
    d = np.array([dx[s] - dy[s] for s in common])
    out = {"seeds": common, "per_seed": [round(float(v), 4) for v in d]}
    if len(d):
        out["diff"] = round(float(d.mean()), 4)
    if len(d) > 1 and np.std(d) > 0:
        t = stats.ttest_rel([dx[s] for s in common], [dy[s] for s in common])
        out.update(t=round(float(t.statistic), 3), p=round(float(t.pvalue), 4), df=len(d) - 1)
        out["separated_95"] = bool(t.pvalue < 0.05)
    else:
        out["separated_95"] = False
    return out


def summary(a) -> None:
    from tactopt.store import open_store

    st = open_store(a.store)
    load0 = _meta.loadavg()
    runs = _runs(st)
    labels, pid = _labels(st)
    hands: dict = {}
    for (hand, task, cfg), seeds in sorted(runs.items()):
        h = hands.setdefault(hand, {"task": task, "by_config": {}})
        h["by_config"][cfg] = _entry(seeds)
    statements = []
    for hand, h in hands.items():
        lab = labels.get(hand)
        if not lab:
            h["labels"] = None
            statements.append(f"{hand}: the pipeline has not finished; runs by configuration only")
            continue
        h["labels"] = lab
        got = {k: h["by_config"][c] for k, c in lab.items() if c in h["by_config"]}
        ref = got.get("A17")
        h["by_label"] = {}
        for k in LABELS:
            if k not in got:
                continue
            e = {"config": lab[k], **got[k]}
            if ref and ref["mean"] > 0:
                e["normalised_pct"] = round(100 * got[k]["mean"] / ref["mean"], 2)
            if k in PAPER.get(hand, {}):
                e["paper_normalised_pct"] = PAPER[hand][k]
            h["by_label"][k] = e
        h["pairs"] = {f"{x}-{y}": _pair(got[x], got[y]) for x, y in PAIRS if x in got and y in got}
        if len(got) < len(LABELS):
            statements.append(f"{hand}: {len(got)} of {len(LABELS)} labels trained so far")
            continue
        order = " > ".join(sorted(got, key=lambda k: -got[k]["mean"]))
        sep = [p for p, v in h["pairs"].items() if v.get("separated_95")]
        h["order"] = order
        means = ", ".join(f"{k} {got[k]['mean']:.3f}" for k in LABELS)
        statements.append(
            f"{hand}: {order} (means {means}); "
            + (
                f"separated at 95%: {', '.join(sep)}"
                if sep
                else "no step separated at 95% (seed-level t-tests)"
            )
            + f"; paper: {PAPER_ORDER}"
        )
    d = {
        "benchmark": __doc__.splitlines()[0],
        **_meta.header(),
        "store": str(a.store),
        "pipeline_command": "tactopt pipeline " + " ".join(PIPELINE),
        "pipeline_id": pid,
        "paper": {"normalised_pct": PAPER, "order": PAPER_ORDER, "budget_env_steps": "48M (Sec. IV)"},
        "hands": hands,
        "statement": statements,
    }
    d["machine"]["loadavg_after"] = _meta.loadavg()
    d["machine"]["loadavg_before"] = load0
    _meta.write_json(a.out, d)
    print("\n".join(statements))


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument(
        "part", choices=("part", "summary"), help="part: run (or resume) the pipeline; summary: the JSON"
    )
    p.add_argument("--store", type=Path, default=STORE)
    p.add_argument("--out", type=Path, default=OUT)
    a = p.parse_args(argv)
    if a.part == "summary" and not a.store.exists():
        print(f"error: --store {a.store}: no such store; run `part` first", file=sys.stderr)
        sys.exit(2)
    (part if a.part == "part" else summary)(a)


if __name__ == "__main__":
    main()
