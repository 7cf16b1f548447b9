"""The paper-protocol cycle on every device present: the CPU, and each CUDA device torch sees.

Run from the repository root::

    .venv/bin/python benchmarks/bench_device.py --out benchmarks/results/device.json

For each device: the learner (networks, Adam, each batch) on it, collection on the CPU's
batched stepper with the default per-phase threads (:class:`~tactopt.training.loop.PhaseThreads`),
through the loop's :meth:`~tactopt.training.loop.TrainingLoop.collect` and
:meth:`~tactopt.training.loop.TrainingLoop.learn_cycle`: one warm-up cycle, then ``--cycles``
timed ones (24 episodes of 100 steps, 40 batches of 3,072, the target update), medians. Also
one update's median time at batch 3,072 (CUDA timed after ``torch.cuda.synchronize``).

On a machine without CUDA only the CPU row is written, and the file says
``"cuda": "none: torch sees no CUDA device"``: no GPU figure exists until this script has
run where one is. ``benchmarks/device_check.sh`` runs it with the CUDA tests.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from pathlib import Path

import torch

sys.path.insert(0, str(Path(__file__).resolve().parent))
import _meta  # noqa: E402  (benchmarks/ is not a package)
from _systems import paper_agent  # noqa: E402

from tactopt.training import get_budget  # noqa: E402
from tactopt.training.evaluate import make_vec_env, torch_threads  # noqa: E402
from tactopt.training.loop import PhaseThreads, Streams, TrainingLoop  # noqa: E402


def sync(device: torch.device) -> None:
    if device.type == "cuda":
        torch.cuda.synchronize(device)


def bench(device: torch.device, pool, cores: int, cycles: int, reps: int, log) -> dict:
    paper = get_budget("paper")
    agent = paper_agent(pool, device=device)
    loop = TrainingLoop(None, paper, pool, agent, Streams.from_seed(0), threads=PhaseThreads.for_cores(cores))
    loop.collect(), loop.learn_cycle()  # warm-up (CUDA context, allocator, kernels)
    sync(device)
    rows = []
    for i in range(cycles):
        t0 = time.perf_counter()
        loop.collect()
        t1 = time.perf_counter()
        loop.learn_cycle()
        sync(device)
        t2 = time.perf_counter()
        rows.append(
            {"collect_s": t1 - t0, "learn_s": t2 - t1, "cycle_s": t2 - t0, "loadavg": _meta.loadavg()}
        )
        log(f"{device}: cycle {i}: collect {t1 - t0:.2f} s, learn {t2 - t1:.2f} s")
    upd = []
    with torch_threads(cores):  # as the learner phase runs it
        for _ in range(reps):
            sync(device)
            t = time.perf_counter()
            agent.train_batch()
            sync(device)
            upd.append((time.perf_counter() - t) * 1e3)
    name = torch.cuda.get_device_name(device) if device.type == "cuda" else _meta.cpu_model()
    return {
        "device": str(device),
        "name": name,
        **{k: statistics.median(r[k] for r in rows) for k in ("collect_s", "learn_s", "cycle_s")},
        "update_ms_3072": statistics.median(upd),
        "cycles": rows,
    }


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--task", default="block-rotate-z")
    ap.add_argument("--config", default="A92")
    ap.add_argument("--cycles", type=int, default=3, help="timed paper cycles per device")
    ap.add_argument("--reps", type=int, default=20, help="timed single updates per device")
    ap.add_argument("--out", default="benchmarks/results/device.json")
    a = ap.parse_args(argv)
    for name in ("cycles", "reps"):
        if getattr(a, name) < 1:
            ap.exit(2, f"error: --{name} must be >= 1, got {getattr(a, name)}\n")
    cores = os.cpu_count() or 1
    log = lambda msg: print(msg, flush=True)  # noqa: E731  (a script: printing is its job)
    n_cuda = torch.cuda.device_count() if torch.cuda.is_available() else 0
    devices = [torch.device("cpu"), *(torch.device(f"cuda:{i}") for i in range(n_cuda))]
    res = {
        "benchmark": "paper-protocol cycle on every device present (learner on it, collection on CPU)",
        **_meta.header(),
        "task": a.task,
        "config": a.config,
        "cuda": f"{n_cuda} device(s)" if n_cuda else "none: torch sees no CUDA device",
        "devices": [],
    }
    if n_cuda:  # what tactopt estimate looks for (analysis.estimate.gpu_measurement)
        res["measured_on_gpu"] = ", ".join(torch.cuda.get_device_name(i) for i in range(n_cuda))
    pool = make_vec_env(a.task, a.config, n_envs=get_budget("paper").episodes_per_cycle, procs=cores)
    try:
        for d in devices:
            res["devices"].append(bench(d, pool, cores, a.cycles, a.reps, log))
            _meta.write_json(a.out, {**res, "partial": d != devices[-1]})
    finally:
        pool.close()
    res["machine"]["loadavg_after"] = _meta.loadavg()
    _meta.write_json(a.out, res)
    for r in res["devices"]:
        log(
            f"{r['device']:7s} {r['name'][:30]:30s} cycle {r['cycle_s']:.2f} s (learn {r['learn_s']:.2f}), update {r['update_ms_3072']:.1f} ms"
        )
    log(f"wrote {a.out}")


if __name__ == "__main__":
    main()
