"""Validation of the amortized evaluator on the real environment (issue 13, items 5, 6 and 8).

Run from the repository root, in resumable parts (each part reads what earlier parts stored)::

    # 1. one configuration-conditioned run per seed (A21 base, keep-p subsets), as `tactopt demo` trains it
    .venv/bin/python benchmarks/bench_conditioned.py train --seed 0 --store results/conditioned.db
    .venv/bin/python benchmarks/bench_conditioned.py train --seed 1 --store results/conditioned.db
    # 2. the demo's analysis on each seed's policy, then the comparison between seeds
    .venv/bin/python benchmarks/bench_conditioned.py evaluate --seeds 0,1 --store results/conditioned.db

``train`` is ``tactopt train --conditioned`` (the same spec, so the same run key: a run already
trained by the CLI into the store is read back, not redone). ``evaluate`` runs, for each seed,
exactly the demo's pipeline (:data:`tactopt.cli.DEMO`: the amortized evaluator on that seed's
conditioned run, stage 1 over A21 and A0, a Plackett-Burman design, Lasso, D-groups, t-tests,
cost gap), plus a few named subsets (palm only, fingertips only, one finger removed), and
writes ``benchmarks/results/conditioned.json``:

- ``per_seed``: each seed's training curve and wall time, the pipeline's signal verdict, the
  Lasso ranking with its intervals, the named subsets' amortized success ± standard error;
- ``stability``: Spearman between the seeds' Lasso coefficients (the demo's ranking from two
  independent conditioned runs) and between their design-point successes;
- ``noise``: common random numbers measured: the standard error of a difference between two
  configurations evaluated on the same episodes against the one it would have on
  independent episodes, and the episodes that would give a difference standard error of
  0.02;
- ``cost``: configurations evaluated per CPU-hour after the conditioned run (CPU time of
  this process over the amortized evaluations it computed).

Every number is measured on this machine; the file records the command line, the commit and
``os.getloadavg()`` before and after each part.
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
from scipy import stats

TASK = "block-rotate-z"  # the demo's task; --task picks another


def _out(task: str) -> Path:
    """``conditioned.json`` for the demo's task, ``conditioned_<task>.json`` for another."""
    return Path("benchmarks/results/" + ("conditioned.json" if task == TASK else f"conditioned_{task}.json"))


BASE = "A21"

#: Named subsets of A21 evaluated beside the design (issue 13 item 5: "one finger removed,
#: palm only, fingertips only"); channel k of a finger is its k-th segment, 4 the tip.
FINGERS = ("Thumb", "Fore", "Mid", "Ring", "Little")
NAMED = {
    "palm only": ["Palm"],
    "fingertips only": [f"{f}4" for f in FINGERS],
    "no thumb": [c for f in FINGERS[1:] for c in (f"{f}1", f"{f}2", f"{f}3", f"{f}4")] + ["Palm"],
    "no forefinger": [c for f in FINGERS if f != "Fore" for c in (f"{f}1", f"{f}2", f"{f}3", f"{f}4")]
    + ["Palm"],
    "no palm": [f"{f}{k}" for f in FINGERS for k in (1, 2, 3, 4)],
}


def _commit() -> str:
    try:
        out = subprocess.run(["git", "rev-parse", "HEAD"], capture_output=True, text=True, check=True)
        return out.stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def _machine() -> dict:
    return {"cpu": platform.processor() or platform.machine(), "cores": os.cpu_count()}


def _load() -> list[float]:
    return [round(x, 2) for x in os.getloadavg()]


def _read(out: Path) -> dict:
    return json.loads(out.read_text()) if out.exists() else {"benchmark": __doc__.splitlines()[0]}


def _write(out: Path, d: dict) -> None:
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(d, indent=1) + "\n")


def _spec(task: str, seed: int, budget: str):
    from tactopt.conditioning import MaskDistribution
    from tactopt.runner import make_spec

    return make_spec(task, BASE, seed, budget, conditioning=MaskDistribution("keep-p"))


def part_train(a) -> None:
    from tactopt.runner import train_one
    from tactopt.store import RunState, open_store

    st = open_store(a.store)
    spec = _spec(a.task, a.seed, a.budget)
    load0, t0 = _load(), time.time()
    rec = st.get(spec.key)
    if rec is None or rec.state is not RunState.COMPLETE:
        from tactopt.conditioning import MaskDistribution

        train_one(a.task, BASE, a.seed, a.budget, st, conditioning=MaskDistribution("keep-p"))
    rec = st.get(spec.key)
    d = _read(_out(a.task))
    d.setdefault("train", {})[str(a.seed)] = {
        "command": " ".join(sys.argv),
        "commit": _commit(),
        "key": spec.key,
        "budget": a.budget,
        "state": rec.state.value,
        "wall_s_this_call": time.time() - t0,
        "loadavg_before": load0,
        "loadavg_after": _load(),
    }
    _write(_out(a.task), d)


def _curve(st, spec) -> dict:
    """The run's logged curve, per field in epoch order, from the store's epochs table."""
    f = st.epochs_dataframe(
        task=spec.task, config=spec.config, seed=spec.seed, budget=spec.budget, evaluator=spec.evaluator
    )
    f = f[f["key"] == spec.key]  # same task, config and seed unconditioned: another run
    cols = {"test_success": "test_success", "epoch_time_s": "epoch_time", "wall_time_s": "wall_time"}
    # a metric an epoch did not log is NaN in the table, null (as before) in the JSON
    return {out: [None if np.isnan(v) else v for v in f[c].tolist()] for out, c in cols.items()}


def part_evaluate(a) -> None:
    from tactopt.analysis.evaluators import EvalRequest
    from tactopt.analysis.evaluators.amortized import AmortizedEvaluator
    from tactopt.analysis.pipeline import run_pipeline
    from tactopt.cli import DEMO
    from tactopt.configs import subset
    from tactopt.store import RunState, open_store

    st = open_store(a.store)
    seeds = [int(s) for s in a.seeds.split(",")]
    per_seed, coefs, designs = {}, {}, {}
    load0 = _load()
    for s in seeds:
        spec = _spec(a.task, s, a.budget)
        rec = st.get(spec.key)
        if rec is None or rec.state is not RunState.COMPLETE:
            raise SystemExit(
                f"error: seed {s}: conditioned run {spec.key} is not complete; run the train part"
            )
        ev = AmortizedEvaluator(st, source=spec.key, episodes=a.episodes)
        c0, w0 = time.process_time(), time.time()
        res = run_pipeline(
            st,
            task=a.task,
            budget=a.budget,
            evaluator=ev,
            seeds=[s],
            max_evals=a.max_evals,
            verify_tasks=(a.task,),
            stage1_configs=tuple(DEMO["stage1"].split(",")),
            verify_baselines=tuple(DEMO["stage1"].split(",")),  # A21, A0: the baselines of those
        )
        named = {}
        for label, chans in NAMED.items():
            (r,) = ev.evaluate([EvalRequest(subset(BASE, chans).name, a.task, (s,), a.budget)])
            rr = st.get(r.per_seed[0].key).result
            named[label] = {"config": r.config, "success": rr["final_success"], "stderr": rr.get("stderr")}
        cpu, wall = time.process_time() - c0, time.time() - w0
        imp = res.data["importance"]
        coefs[s] = np.array([c["coef"] for c in imp["channels"]])
        designs[s] = {row["config"]: row["mean_success"] for row in res.data["design"]}
        s1 = {c["config"]: c["mean_success"] for c in res.data["stage1"]["configs"]}
        per_seed[str(s)] = {
            "key": spec.key,
            "curve": _curve(st, spec),
            "pipeline": res.id,
            "signal": res.data["signal"],
            "A21": s1.get("A21"),
            "A0": s1.get("A0"),
            "ranking": imp["ranking"],
            "channels": [
                {k: c.get(k) for k in ("name", "coef", "ci", "class", "rank")} for c in imp["channels"]
            ],
            "ci_excluding_0": [
                c["name"] for c in imp["channels"] if c.get("ci") and (c["ci"][0] > 0 or c["ci"][1] < 0)
            ],
            "named_subsets": named,
            "cost_gap": {
                k: res.data["cost_gap"].get(k) for k in ("recommended_budget", "recommended_config")
            },
            "evaluations_computed": ev.n_computed,
            "cpu_s": cpu,
            "wall_s": wall,
        }
        per_seed[str(s)]["noise"] = _noise(st, ev, res, a.task, s, a.budget)
    for k, v in per_seed.items():
        v["design"] = designs[int(k)]
        v["command"], v["commit"], v["episodes"] = " ".join(sys.argv), _commit(), a.episodes
        v["loadavg_before"], v["loadavg_after"] = load0, _load()
    out = _out(a.task)
    with _locked(out):  # two seeds may be evaluated by two processes at once
        d = _read(out)
        ev_part = d.setdefault("evaluate", {"machine": _machine(), "per_seed": {}})
        for k, v in per_seed.items():
            old = ev_part["per_seed"].get(k)
            if old is not None and v["evaluations_computed"] == 0:
                v["cpu_s"], v["wall_s"] = old["cpu_s"], old["wall_s"]  # read back: keep the cost measured
                v["evaluations_computed"] = old["evaluations_computed"]
            ev_part["per_seed"][k] = v
        _summarize(ev_part)
        _write(out, d)
    print(json.dumps({k: ev_part.get(k) for k in ("stability", "cost")}, indent=1))


class _locked:
    def __init__(self, out: Path):
        self.out = out

    def __enter__(self):
        import fcntl

        self.out.parent.mkdir(parents=True, exist_ok=True)
        self.f = open(str(self.out) + ".lock", "w")
        fcntl.flock(self.f, fcntl.LOCK_EX)
        return self

    def __exit__(self, *exc):
        self.f.close()
        Path(str(self.out) + ".lock").unlink(missing_ok=True)


def _summarize(ev_part: dict) -> None:
    """Stability between the first two seeds evaluated, and the cost over every seed's part."""
    ps = ev_part["per_seed"]
    seeds = sorted(ps, key=int)
    if len(seeds) >= 2:
        s0, s1 = ps[seeds[0]], ps[seeds[1]]
        c0 = {c["name"]: c["coef"] for c in s0["channels"]}
        c1 = {c["name"]: c["coef"] for c in s1["channels"]}
        names = sorted(c0)
        common = sorted(set(s0["design"]) & set(s1["design"]))
        ev_part["stability"] = {
            "seeds": [int(seeds[0]), int(seeds[1])],
            "spearman_lasso_coef": float(
                stats.spearmanr([c0[n] for n in names], [c1[n] for n in names]).statistic
            ),
            "spearman_design_success": float(
                stats.spearmanr(
                    [s0["design"][c] for c in common], [s1["design"][c] for c in common]
                ).statistic
            )
            if len(common) > 2
            else None,
            "n_design_points": len(common),
            "A21_success": [s0["A21"], s1["A21"]],
            "A0_success": [s0["A0"], s1["A0"]],
        }
    n = sum(v["evaluations_computed"] for v in ps.values())
    cpu = sum(v["cpu_s"] for v in ps.values() if v["evaluations_computed"])
    ev_part["cost"] = {
        "amortized_evaluations": n,
        "cpu_s": cpu,
        "configs_per_cpu_hour": 3600.0 * n / cpu if cpu > 0 and n else None,
        "note": "CPU time of the evaluating process over the pipelines and named subsets above, "
        "episodes as stated (pipeline bookkeeping, Lasso and bootstrap included); the conditioned "
        "run's own training is not included (paid once per seed)",
    }


def _noise(st, ev, res, task: str, seed: int, budget: str) -> dict:
    """Common random numbers, measured: paired vs independent standard errors of differences."""
    from tactopt.analysis.evaluators import EvalRequest

    names = [row["config"] for row in res.data["design"]]
    # read back from the store (computed once by the pipeline above)
    results = ev.evaluate([EvalRequest(c, task, (seed,), budget) for c in names])
    succ = [np.asarray(st.get(r.per_seed[0].key).result["successes"], float) for r in results]
    if len(succ) < 2:
        return {}
    S = np.array(succ)  # configs x episodes, the same episodes
    n = S.shape[1]
    paired, indep = [], []
    for i in range(len(S)):
        for j in range(i + 1, len(S)):
            diff = S[i] - S[j]
            paired.append(diff.std(ddof=1) / np.sqrt(n))
            indep.append(np.sqrt(S[i].var(ddof=1) / n + S[j].var(ddof=1) / n))
    paired, indep = np.array(paired), np.array(indep)
    sd_diff = float(np.median(paired) * np.sqrt(n))
    return {
        "episodes": n,
        "median_se_difference_paired": float(np.median(paired)),
        "median_se_difference_independent": float(np.median(indep)),
        "variance_ratio_paired_over_independent": float(np.median(paired**2 / np.maximum(indep**2, 1e-12))),
        "episodes_for_se_0.02_paired": int(np.ceil((sd_diff / 0.02) ** 2)) if sd_diff > 0 else None,
    }


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="part", required=True)
    t = sub.add_parser("train", help="train (or read back) one seed's conditioned run")
    t.add_argument("--seed", type=int, required=True)
    e = sub.add_parser("evaluate", help="the demo's amortized pipeline on each seed, then compare")
    e.add_argument("--seeds", default="0,1")
    e.add_argument("--episodes", type=int, default=None, help="default: the demo's")
    e.add_argument("--max-evals", type=int, default=None, help="default: the demo's")
    for q in (t, e):
        q.add_argument("--store", default="results/conditioned.db")
        q.add_argument(
            "--task",
            default=TASK,
            help=f"default: the demo's ({TASK}); results in {_out('T').name} for another",
        )
        q.add_argument("--budget", default=None, help="default: the demo's")
    a = p.parse_args(argv)
    from tactopt.cli import DEMO

    a.budget = a.budget or DEMO["budget"]
    if a.part == "evaluate":
        a.episodes = a.episodes or DEMO["amortized"]["episodes"]
        a.max_evals = a.max_evals or DEMO["max_evals"]
        part_evaluate(a)
    else:
        part_train(a)


if __name__ == "__main__":
    main()
