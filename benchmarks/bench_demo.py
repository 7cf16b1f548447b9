"""`make demo` in a fresh clone, timed (issue 13 item 6: "within 60 minutes on 2 cores").

Run from the repository root::

    .venv/bin/python benchmarks/bench_demo.py [--workdir DIR] [--seed S]
    # writes benchmarks/results/demo_time.json (demo_time_seed<S>.json for S != 0)

Clones this repository's committed ``HEAD`` into a new folder (what CI does; uncommitted
changes are not in it), then times two steps there, each with its output lines kept with
their time since the step began:

1. ``make .venv/.installed``: the bootstrap ``make demo`` does first on a fresh machine (a
   virtual environment, the pinned CPU torch wheel and ``requirements.lock`` from PyPI; so
   this step depends on the network);
2. ``make demo`` (``--seed 0``, the default), or ``.venv/bin/tactopt demo --seed S``: the
   conditioned run, the pipeline on amortized estimates and the report.

Afterwards the demo's store (``results/demo.db`` in the clone) gives the conditioned run's
wall time and final success, the amortized evaluations (count and summed wall time), the
pipeline's own wall time, A21's and A0's amortized success and the signal verdict with each
check's summary. The file records the command line, commit, cores and the load average
before and after, so a run that shared the machine says so; ``within_60_min`` compares the
two steps' sum with the hour. Nothing here is extrapolated: every time is measured.
"""

from __future__ import annotations

import argparse
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import _meta  # noqa: E402  (benchmarks/ is not a package)

ROOT = Path(__file__).resolve().parent.parent
#: How many of a step's last output lines the result keeps.
TAIL = 40
#: A pipeline stage starting, as `tactopt demo` prints it when its output is not a terminal.
STAGE_RE = re.compile(r"pipeline stage:\s*(\S+)")


def run_step(cmd: list[str], cwd: Path, log_path: Path) -> dict:
    """Run ``cmd`` in ``cwd``; its seconds, exit status and output lines with their times.

    stdout and stderr go, merged and line by line, to ``log_path`` (each line prefixed with
    its seconds since the step began) and into the returned ``lines``.
    """
    t0 = time.monotonic()
    lines = []
    with open(log_path, "w") as log:
        proc = subprocess.Popen(cmd, cwd=cwd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        for line in proc.stdout:
            t = time.monotonic() - t0
            lines.append((round(t, 1), line.rstrip("\n")))
            log.write(f"{t:9.1f} {line}")
            log.flush()
        rc = proc.wait()
    return {"command": " ".join(cmd), "seconds": round(time.monotonic() - t0, 1), "rc": rc, "lines": lines}


def stage_times(lines) -> dict[str, float]:
    """Seconds since the step began at which each pipeline stage started (first time seen)."""
    out: dict[str, float] = {}
    for t, text in lines:
        m = STAGE_RE.search(text)
        if m and m.group(1) not in out:
            out[m.group(1)] = t
    return out


def summarize(store_path: Path) -> dict:
    """What the demo's store holds: the conditioned run, the evaluations, the pipeline result."""
    from tactopt.analysis.result import PipelineResult
    from tactopt.store import RunState, open_store

    if not store_path.exists():
        return {"store": str(store_path), "missing": True}
    store = open_store(store_path)
    sources, evals = [], []
    for r in store.runs(state=RunState.COMPLETE):
        wall = (r.finished_at - r.started_at) if r.finished_at and r.started_at else None
        if r.spec.evaluator == "rl" and "conditioning" in (r.spec.params or {}):
            sources.append(
                {
                    "key": r.key,
                    "task": r.spec.task,
                    "seed": r.spec.seed,
                    "final_success": r.result.get("final_success"),
                    "wall_time_s": r.result.get("wall_time_s", wall),
                }
            )
        elif r.spec.evaluator == "amortized":
            evals.append(wall or 0.0)
    out = {
        "conditioned_runs": sources,
        "amortized_evaluations": len(evals),
        "amortized_wall_time_s": round(sum(evals), 1),
        "pipelines": [],
    }
    for pid in store.meta_keys("pipeline"):
        res = PipelineResult.from_dict(store.get_meta("pipeline", pid))
        s1 = {c.config: c.mean_success for c in res.stage1.configs}
        signal = res.signal or {}
        out["pipelines"].append(
            {
                "id": pid,
                "task": res.task,
                "evaluator": res.evaluator,
                "wall_time_s": res.provenance.wall_time_s,
                "stage1": s1,
                "separable": signal.get("separable"),
                "checks": {
                    c["name"]: {
                        "passed": c.get("passed"),
                        "advisory": c.get("advisory"),
                        "detail": c.get("detail"),
                    }
                    for c in signal.get("checks", [])
                },
                "recommended_config": res.cost_gap.recommended_config,
            }
        )
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--workdir", default=None, help="Folder to clone into (default: a new temporary one).")
    ap.add_argument("--seed", type=int, default=0, help="The demo's seed (0: `make demo` itself).")
    ap.add_argument(
        "--out", default=None, help="Result file (default benchmarks/results/demo_time[_seedS].json)."
    )
    args = ap.parse_args(argv)
    load_before = _meta.loadavg()
    started = time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())
    work = Path(args.workdir or tempfile.mkdtemp(prefix="tactopt-demo-"))
    work.mkdir(parents=True, exist_ok=True)
    clone = work / "clone"
    subprocess.run(["git", "clone", "-q", str(ROOT), str(clone)], check=True)
    commit = subprocess.check_output(["git", "rev-parse", "HEAD"], cwd=clone, text=True).strip()
    boot = run_step(["make", ".venv/.installed"], clone, work / "bootstrap.log")
    demo_cmd = ["make", "demo"] if args.seed == 0 else [".venv/bin/tactopt", "demo", "--seed", str(args.seed)]
    demo = run_step(demo_cmd, clone, work / "demo.log") if boot["rc"] == 0 else None
    total = boot["seconds"] + (demo["seconds"] if demo else 0.0)
    steps = {}
    for name, step in (("bootstrap", boot), ("demo", demo)):
        if step is not None:
            steps[name] = {k: v for k, v in step.items() if k != "lines"}
            steps[name]["tail"] = [text for _, text in step["lines"][-TAIL:]]
    if demo is not None:
        steps["demo"]["stage_started_s"] = stage_times(demo["lines"])
    ok = demo is not None and demo["rc"] == 0
    result = {
        "command": _meta.command(),
        "commit": commit,
        "started": started,
        "machine": {**_meta.machine(), "loadavg_before": load_before, "loadavg_after": _meta.loadavg()},
        "workdir": str(work),
        "seed": args.seed,
        "steps": steps,
        "total_seconds": round(total, 1),
        "completed": ok,
        "within_60_min": bool(ok and total <= 3600),
        "store": summarize(clone / "results" / "demo.db") if ok else None,
    }
    out = args.out or f"benchmarks/results/demo_time{'' if args.seed == 0 else f'_seed{args.seed}'}.json"
    _meta.write_json(out, result)
    print(
        f"{'completed' if ok else 'FAILED'} in {total / 60:.1f} min (bootstrap {boot['seconds'] / 60:.1f}); {out}"
    )
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
