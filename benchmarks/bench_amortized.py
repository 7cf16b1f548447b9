"""Cost of one evaluated configuration: amortized evaluation vs retraining (issue 13, item 8).

Run from the repository root::

    .venv/bin/python benchmarks/bench_amortized.py [--configs 10] [--episodes 100] [--baseline-budget demo] [--baseline-epochs N]

1. Trains a tiny configuration-conditioned source run (1 epoch, 1 cycle, 100-step episodes):
   the cost of an amortized evaluation does not depend on how well the policy has learned,
   only on the episode length, the episodes and the network, which are those of every
   budget.
2. Evaluates ``--configs`` random subsets of A21 on it with ``--episodes`` episodes each
   (:class:`tactopt.analysis.evaluators.amortized.AmortizedEvaluator`, one env process), timing this
   process's CPU time and wall time.
3. Baseline, in the same run: one retraining of one configuration at ``--baseline-budget``
   (the ``rl`` evaluator's cost of one configuration and seed), CPU time of this process.

Writes ``benchmarks/results/amortized.json``: configurations per CPU-hour for both (measured),
with the command line, the git commit and ``os.getloadavg()`` before and after.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import _meta  # noqa: E402  (benchmarks/ is not a package)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--task", default="block-rotate-z")
    ap.add_argument("--configs", type=int, default=10)
    ap.add_argument("--episodes", type=int, default=100)
    ap.add_argument(
        "--baseline-budget", default="demo", help="budget of the retraining baseline ('' skips it)"
    )
    ap.add_argument(
        "--baseline-epochs", type=int, default=None, help="train only this many of its epochs (a lower bound)"
    )
    ap.add_argument("--out", default="benchmarks/results/amortized.json")
    a = ap.parse_args(argv)

    import torch

    from tactopt.analysis.evaluators.amortized import AmortizedEvaluator
    from tactopt.configs import mask_to_config
    from tactopt.runner import train_one
    from tactopt.store import open_store
    from tactopt.training import get_budget

    torch.set_num_threads(1)
    load_before = os.getloadavg()
    tmp = Path(tempfile.mkdtemp(prefix="bench-amortized-"))
    st = open_store(tmp / "s.db")
    tiny = get_budget("demo").with_(name="bench-tiny", epochs=1, cycles=1, eval_epochs=1)
    src = train_one(a.task, "A21", 0, tiny, st, env_procs=1, tensorboard=False, conditioning="keep-p")
    if src.error:
        raise SystemExit(src.error)

    rng = np.random.default_rng(0)
    configs = [mask_to_config(rng.uniform(size=21) < rng.uniform()).name for _ in range(a.configs)]
    c0, w0 = time.process_time(), time.perf_counter()
    with AmortizedEvaluator(st, source=src.key, episodes=a.episodes, procs=1) as ev:
        # the pool is built once for all configurations: its cost is part of the measurement
        recs = [ev.evaluate_one(src, c) for c in configs]
    cpu_amortized, wall_amortized = time.process_time() - c0, time.perf_counter() - w0
    out = {
        "command": " ".join([sys.executable, *sys.argv]),
        "commit": _meta.commit(mark_dirty=False),
        "cpus": os.cpu_count(),
        "load_avg_before": load_before,
        "task": a.task,
        "episode_steps": int(src.result["horizon"]),
        "amortized": {
            "configs": len(configs),
            "episodes_per_config": a.episodes,
            "env_procs": 1,
            "cpu_s": cpu_amortized,
            "wall_s": wall_amortized,
            "cpu_s_per_config": cpu_amortized / len(configs),
            "configs_per_cpu_hour": 3600.0 * len(configs) / cpu_amortized,
            "mean_stderr": float(np.mean([r.result["stderr"] for r in recs])),
            "measured": True,
        },
        "source_run_training_cpu_excluded": "the conditioned run is trained once before (not timed here)",
    }
    out["load_avg_after"] = os.getloadavg()
    _write(out, a.out)  # the amortized figure survives a baseline cut short
    if a.baseline_budget:
        bb = get_budget(a.baseline_budget)
        if a.baseline_epochs:
            bb = bb.with_(name=f"{bb.name}-{a.baseline_epochs}ep", epochs=a.baseline_epochs)
        c0, w0 = time.process_time(), time.perf_counter()
        base = train_one(a.task, "A21", 0, bb, st, env_procs=1, tensorboard=False, torch_threads=1)
        cpu_b, wall_b = time.process_time() - c0, time.perf_counter() - w0
        out["retrain_baseline"] = {
            "budget": bb.to_dict(),
            "note": "one retrained configuration and seed at this budget (the rl evaluator's unit of work)"
            + (
                f"; only {a.baseline_epochs} of the preset's {get_budget(a.baseline_budget).epochs} epochs, "
                "so a lower bound on the cost of one retrained configuration"
                if a.baseline_epochs
                else ""
            ),
            "state": base.state.value,
            "cpu_s": cpu_b,
            "wall_s": wall_b,
            "configs_per_cpu_hour": 3600.0 / cpu_b,
            "measured": True,
        }
        out["speedup_cpu"] = cpu_b / out["amortized"]["cpu_s_per_config"]
        out["load_avg_after"] = os.getloadavg()
        _write(out, a.out)
    print(json.dumps(out, indent=2))


def _write(out: dict, path: str) -> None:
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    Path(path).write_text(json.dumps(out, indent=2) + "\n")


if __name__ == "__main__":
    main()
