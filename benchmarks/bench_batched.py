"""A batched study against its runs trained apart, on the CPU: the learner's speed, and how long
the two stay equal (issue 27, part 1).

Run from the repository root::

    .venv/bin/python benchmarks/bench_batched.py speed --out benchmarks/results/batched.json
    .venv/bin/python benchmarks/bench_batched.py drift --epochs 4 --out benchmarks/results/batched.json
    .venv/bin/python benchmarks/bench_batched.py drift-learner --steps 1000 --out benchmarks/results/batched.json
    .venv/bin/python benchmarks/bench_batched.py collect --out benchmarks/results/batched.json

``speed``: K learners (``--configs``, default A92, A62, A21, A0 of ``block-rotate-z``: four
observation widths) with filled replay buffers; one cycle's learning (40 optimisation steps)
of the K runs one after the other (:meth:`DDPGHer.train_batch`, as separate runs on one
machine would take turns) against the same 40 steps of all K at once
(:class:`~tactopt.training.batched.BatchedLearner`, then its ``sync``), alternating,
``--reps`` each, medians; at the ``quick`` preset's batch (512) and the paper's (3,072), on
all cores. Collection is the same either way (each run steps its own envs) and is not timed.

``drift``: the ``--configs`` trained apart (:func:`~tactopt.training.train_spec`) and as one
batched job (:func:`~tactopt.training.batched.train_specs_batched`) at the ``quick`` shape
for ``--epochs`` epochs; per epoch, whether the test successes are still equal and the root
mean square and largest difference of the final policies' weights. The runs are the same
computation except for the summation order of batched matrix products, so they agree to
float32's last bits at first; a difference in one action changes an episode, after which
they are two runs of the same distribution.

``drift-learner``: the learner without envs, on fixed buffers of random-action episodes: the
runs' updates apart on 1 torch thread against batched, and, as the reference for what float
reassociation alone does, apart on 1 thread against apart on 2; the actors' root mean square
weight difference at steps 1, 10, 100, 300 and ``--steps``.

``collect``: a cycle's exploring episodes of the ``--configs``, each run's pool in turn
against one joint stepper for all of them (:class:`~tactopt.training.collect.JointCollector`),
at ``--n-envs`` envs a run; ``--stepper warp`` writes ``collect-warp``.

Every part records the command line, commit and load average (:mod:`benchmarks._meta`).
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parent))
import _meta  # noqa: E402  (benchmarks/ is not a package)
from _systems import pool_agent  # noqa: E402

from tactopt.training import DDPGHerArgs, get_budget  # noqa: E402
from tactopt.training.batched import BatchedLearner  # noqa: E402
from tactopt.training.evaluate import make_vec_env, torch_threads  # noqa: E402

TASK = "block-rotate-z"


def filled_agents(pools, batch: int) -> list:
    """A learner per pool (seed = its index) holding 3 cycles' episodes of random actions."""
    agents = [
        pool_agent(p, DDPGHerArgs(), batch_size=batch, buffer_size=100_000, seed=i)
        for i, p in enumerate(pools)
    ]
    rng = np.random.default_rng(0)
    for p, ag in zip(pools, agents):
        for _ in range(3):
            eps = p.rollout(
                lambda o, g, n=p.act_dim, r=rng: r.uniform(-1, 1, (len(o), n)).astype(np.float32),
                rng.integers(2**31, size=4),
            )
            ag.store_episodes(eps.o, eps.ag, eps.g, eps.u)
    return agents


def speed(a, log) -> dict:
    import os

    cores = os.cpu_count() or 1
    rows = []
    pools = [make_vec_env(TASK, c, n_envs=4, procs=1) for c in a.configs]
    try:
        for batch in (512, 3072):
            agents = filled_agents(pools, batch)
            learner = BatchedLearner(agents)
            sep, bat = [], []
            with torch_threads(cores):
                for ag in agents:
                    ag.train_batch()
                learner.train_batch()  # warm-up
                for _ in range(a.reps):
                    t = time.perf_counter()
                    for ag in agents:
                        for _ in range(a.batches):
                            ag.train_batch()
                    sep.append(time.perf_counter() - t)
                    t = time.perf_counter()
                    for _ in range(a.batches):
                        learner.train_batch()
                    learner.update_targets()
                    learner.sync()
                    bat.append(time.perf_counter() - t)
            s, b = statistics.median(sep), statistics.median(bat)
            rows.append(
                {
                    "batch": batch,
                    "runs": len(agents),
                    "obs_widths": [p.obs_dim for p in pools],
                    "torch_threads": cores,
                    "separate_s_per_cycle": s,
                    "batched_s_per_cycle": b,
                    "separate_over_batched": s / b,
                    "separate_s_all": sep,
                    "batched_s_all": bat,
                    "loadavg": _meta.loadavg(),
                }
            )
            log(
                f"batch {batch}: {len(agents)} runs apart {s:.2f} s a cycle's learning, batched {b:.2f} s ({s / b:.2f}x)"
            )
    finally:
        for p in pools:
            p.close()
    return {"speed": rows, "batches_per_cycle": a.batches, "reps": a.reps}


def drift(a, log) -> dict:
    from tactopt.runner import make_spec
    from tactopt.store import open_store
    from tactopt.training import train_spec
    from tactopt.training.batched import train_specs_batched

    bud = get_budget("quick").with_(
        name=f"quick-{a.epochs}ep", epochs=a.epochs, eval_epochs=1, eval_episodes=1
    )
    specs = [make_spec(TASK, c, 0, bud) for c in a.configs]
    with tempfile.TemporaryDirectory() as d:
        d = Path(d)
        apart, together = open_store(d / "a.db"), open_store(d / "b.db")
        t0 = time.time()
        recs_a = [
            train_spec(s, apart, d / "a" / s.key, env_procs=1, torch_threads=1, tensorboard=False)
            for s in specs
        ]
        t_apart = time.time() - t0
        t0 = time.time()
        recs_b = train_specs_batched(
            specs, together, d / "b", env_procs=1, torch_threads=1, tensorboard=False
        )
        t_batched = time.time() - t0
        runs = {}
        for s, ra, rb in zip(specs, recs_a, recs_b):
            ea, eb = apart.epochs(s.key), together.epochs(s.key)
            pa = torch.load(ra.artifacts["policy"], weights_only=True)["actor"]
            pb = torch.load(rb.artifacts["policy"], weights_only=True)["actor"]
            diffs = torch.cat([(pa[k] - pb[k]).flatten() for k in pa])
            same = [x["test_success"] == y["test_success"] for x, y in zip(ea, eb)]
            runs[s.config] = {
                "test_success_apart": [x["test_success"] for x in ea],
                "test_success_batched": [y["test_success"] for y in eb],
                "epochs_equal": same,
                "first_unequal_epoch": same.index(False) if False in same else None,
                "critic_loss_apart": [x["critic_loss"] for x in ea],
                "critic_loss_batched": [y["critic_loss"] for y in eb],
                "final_actor_rms_diff": float(diffs.square().mean().sqrt()),
                "final_actor_max_diff": float(diffs.abs().max()),
            }
            log(
                f"{s.config}: epochs equal {same}, final actor weights rms diff {runs[s.config]['final_actor_rms_diff']:.2e}"
            )
    return {
        "drift": {
            "budget": bud.to_dict(),
            "wall_s_apart": t_apart,
            "wall_s_batched": t_batched,
            "threads": "env_procs 1, torch_threads 1, runs apart one after the other",
            "runs": runs,
        }
    }


def _rms(a, b) -> float:
    d = torch.cat([(p - q).flatten() for p, q in zip(a.actor.parameters(), b.actor.parameters())])
    return float(d.square().mean().sqrt())


def drift_learner(a, log) -> dict:
    """The learner alone, no envs: K runs' updates on fixed buffers, apart (1 thread) against
    batched, and, as the reference for float reassociation, apart on 1 thread against apart
    on 2; the actors' root-mean-square weight difference after each checkpoint step."""
    import copy

    pools = [make_vec_env(TASK, c, n_envs=4, procs=1) for c in a.configs]
    try:
        base = filled_agents(pools, 512)
    finally:
        for p in pools:
            p.close()
    one, two, bat = ([copy.deepcopy(x) for x in base] for _ in range(3))
    learner = BatchedLearner(bat)
    marks, rows, step = sorted({1, 10, 100, 300, a.steps}), [], 0
    for m in marks:
        while step < m:
            with torch_threads(1):
                for x in one:
                    x.train_batch()
                learner.train_batch()
            with torch_threads(2):
                for x in two:
                    x.train_batch()
            step += 1
        learner.sync()
        row = {
            "step": m,
            "batched_vs_apart_rms": [_rms(x, y) for x, y in zip(one, bat)],
            "threads2_vs_threads1_rms": [_rms(x, y) for x, y in zip(one, two)],
        }
        rows.append(row)
        log(
            f"step {m}: batched vs apart {row['batched_vs_apart_rms']}, 2 vs 1 threads {row['threads2_vs_threads1_rms']}"
        )
    return {"drift_learner": {"batch": 512, "no_target_updates": True, "rows": rows}}


def collect(a, log) -> dict:
    """A cycle's exploring episodes of K runs: each run's own pool in turn (as separate runs,
    and a batched study without a shared stepper, step them) against one
    :class:`~tactopt.training.collect.JointCollector` for all K; ``--n-envs`` episodes a run
    (the quick preset's 4; the paper's 24), the runs' own DDPG actors with exploration noise,
    ``--procs`` stepper threads, alternating, ``--reps`` each, medians."""
    from tactopt.training.collect import JointCollector

    rows = []
    for n in a.n_envs:
        pools = [make_vec_env(TASK, c, n_envs=n, procs=a.procs, stepper=a.stepper) for c in a.configs]
        try:
            agents = [
                pool_agent(p, DDPGHerArgs(), batch_size=256, buffer_size=1000, seed=i)
                for i, p in enumerate(pools)
            ]
            policies = [lambda o, g, ag=ag: ag.act(o, g, explore=True) for ag in agents]
            rng = np.random.default_rng(0)
            sep, joint_s = [], []
            with JointCollector(pools, n) as joint, torch_threads(1):
                seeds = [rng.integers(2**31, size=n) for _ in pools]
                joint.rollout(policies, seeds)  # warm-up (and Warp's compilation)
                for p, pi, sd in zip(pools, policies, seeds):
                    p.rollout(pi, sd)
                for _ in range(a.reps):
                    seeds = [rng.integers(2**31, size=n) for _ in pools]
                    t = time.perf_counter()
                    for p, pi, sd in zip(pools, policies, seeds):
                        p.rollout(pi, sd)
                    sep.append(time.perf_counter() - t)
                    t = time.perf_counter()
                    joint.rollout(policies, seeds)
                    joint_s.append(time.perf_counter() - t)
            s, j = statistics.median(sep), statistics.median(joint_s)
            steps = len(pools) * n * pools[0].horizon
            rows.append(
                {
                    "n_envs_per_run": n,
                    "runs": len(pools),
                    "env_steps_per_cycle": steps,
                    "separate_s_per_cycle": s,
                    "joint_s_per_cycle": j,
                    "separate_over_joint": s / j,
                    "separate_env_steps_per_s": steps / s,
                    "joint_env_steps_per_s": steps / j,
                    "separate_s_all": sep,
                    "joint_s_all": joint_s,
                    "loadavg": _meta.loadavg(),
                }
            )
            log(
                f"{n} envs a run: {len(pools)} runs apart {s:.2f} s a cycle's collection, one stepper {j:.2f} s ({s / j:.2f}x)"
            )
        finally:
            for p in pools:
                p.close()
    return {"collect": rows, "stepper": a.stepper, "procs": a.procs, "reps": a.reps}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("what", choices=["speed", "drift", "drift-learner", "collect"])
    ap.add_argument("--configs", nargs="+", default=["A92", "A62", "A21", "A0"])
    ap.add_argument("--reps", type=int, default=5, help="speed: timed cycles of each")
    ap.add_argument("--batches", type=int, default=40, help="speed: optimisation steps a cycle")
    ap.add_argument("--epochs", type=int, default=4, help="drift: quick-shape epochs")
    ap.add_argument("--steps", type=int, default=1000, help="drift-learner: optimisation steps")
    ap.add_argument("--n-envs", type=int, nargs="+", default=[4, 24], help="collect: envs a run")
    ap.add_argument("--procs", type=int, default=2, help="collect: stepper threads")
    ap.add_argument("--stepper", default="batched", choices=["batched", "warp"], help="collect: stepper")
    ap.add_argument("--out", default="benchmarks/results/batched.json")
    a = ap.parse_args(argv)
    for name in ("reps", "batches", "epochs", "steps", "procs"):
        if getattr(a, name) < 1:
            ap.exit(2, f"error: --{name} must be >= 1, got {getattr(a, name)}\n")
    log = lambda msg: print(msg, flush=True)  # noqa: E731  (a script: printing is its job)
    out = Path(a.out)
    res = json.loads(out.read_text()) if out.exists() else {"benchmark": __doc__.splitlines()[0]}
    head = _meta.header()  # before the part: its load average is the start's
    part = {"speed": speed, "drift": drift, "drift-learner": drift_learner, "collect": collect}[a.what](
        a, log
    )
    key = a.what if a.what != "collect" or a.stepper == "batched" else f"collect-{a.stepper}"
    res[key] = {**head, "configs": a.configs, **part, "loadavg_end": _meta.loadavg()}
    _meta.write_json(out, res)
    log(f"wrote {out}")


if __name__ == "__main__":
    main()
