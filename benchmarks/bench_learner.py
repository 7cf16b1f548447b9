"""The learner against its limit, and the paper-protocol cycle by thread policy, in one run.

Run from the repository root on idle cores::

    .venv/bin/python benchmarks/bench_learner.py --out benchmarks/results/learner.json

Part 1, **the learner against the bare computation** (``ratio_to_limit``). One
:meth:`DDPGHer.train_batch` (sample a HER batch from the replay, recompute its rewards,
normalise, the TD target, both gradients, both Adam steps) against the *bare* part of it: the
same networks' forward + backward + fused Adam on the same shapes from tensors made
beforehand (no sampling, no normalising, no reward). At batch 3,072 (the paper's 12 workers
x 256) and 512 (``quick``'s 2 x 256), on 1 torch thread and on all cores; the two are timed
alternately, ``--reps`` each, medians. ``ratio_to_limit = bare / update`` (1.0: nothing but
the arithmetic is left).

Part 2, **the paper-protocol cycle** (24 episodes of 100 steps on the batched stepper, then
40 batches of 3,072 and the target update) by the torch-thread policy of
:class:`~tactopt.training.loop.PhaseThreads`, through the loop's own
:meth:`TrainingLoop.collect` and :meth:`TrainingLoop.learn_cycle`:

* ``one``: one torch thread in every phase: what a run did before phases had their own
  (``RunOptions.torch_threads`` defaulted to 1 and was set for the whole process);
* ``all``: every core in every phase;
* ``phase`` (the default now): one thread while the stepper's threads collect, every core
  while learning.

The policies alternate cycle by cycle after a warm-up cycle each (so drift of the machine's
load falls on all of them alike). ``--sb3`` adds SB3 DDPG + HerReplayBuffer like-for-like
(``bench_sb3_fair.py``'s settings and caveats; its learner on all cores, its envs on
``SubprocVecEnv`` processes, one per core) to the same alternation.

``--baseline-commit REV`` adds the same cycle with the code of commit ``REV`` to the
alternation: a subprocess running from a temporary ``git worktree`` of ``REV`` times its
``bench_sb3_fair.Ours`` (the loop's cycle, on that commit's default of one torch thread for
the whole process) one cycle at a time, when asked, so old and new commits take turns on
the same cores in one run.

The machine may be shared: the load average is recorded before and after every part.
"""

from __future__ import annotations

import argparse
import copy
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parent))
import _meta  # noqa: E402  (benchmarks/ is not a package)
from _systems import paper_agent  # noqa: E402

from tactopt.training import DDPGHerArgs, get_budget  # noqa: E402
from tactopt.training.evaluate import make_vec_env, torch_threads  # noqa: E402
from tactopt.training.loop import PhaseThreads, Streams, TrainingLoop  # noqa: E402

POLICIES = ("one", "all", "phase")


def policy_threads(name: str, cores: int) -> PhaseThreads:
    return {
        "one": PhaseThreads(collect=1, learn=1),
        "all": PhaseThreads(collect=cores, learn=cores),
        "phase": PhaseThreads.for_cores(cores),
    }[name]


class Bare:
    """The arithmetic of one update on copies of ``agent``'s networks, from fixed tensors."""

    def __init__(self, agent, batch: int):
        b = agent.buffer.sample(batch, np.random.default_rng(1), agent.future_p, agent.reward_fn)
        self.og, self.og2 = agent._inputs(b["o"], b["g"]), agent._inputs(b["o2"], b["g"])
        self.u = torch.as_tensor(b["u"])
        self.r = torch.as_tensor(b["r"]).unsqueeze(-1)
        self.actor, self.critic = copy.deepcopy(agent.actor), copy.deepcopy(agent.critic)
        self.actor_t, self.critic_t = copy.deepcopy(agent.actor_target), copy.deepcopy(agent.critic_target)
        self.a_opt = torch.optim.Adam(self.actor.parameters(), lr=1e-3, fused=True)
        self.c_opt = torch.optim.Adam(self.critic.parameters(), lr=1e-3, fused=True)
        self.gamma, self.clip = agent.gamma, agent.clip_return

    def step(self) -> None:
        with torch.no_grad():
            y = torch.clamp(
                self.r + self.gamma * self.critic_t(self.og2, self.actor_t(self.og2)), -self.clip, 0.0
            )
        critic_loss = torch.mean((y - self.critic(self.og, self.u)) ** 2)
        self.c_opt.zero_grad(set_to_none=True)
        critic_loss.backward()
        self.critic.requires_grad_(False)
        pi = self.actor(self.og)
        actor_loss = -self.critic(self.og, pi).mean() + torch.mean(torch.square(pi))
        self.a_opt.zero_grad(set_to_none=True)
        actor_loss.backward()
        self.critic.requires_grad_(True)
        self.c_opt.step()
        self.a_opt.step()


def time_ms(fn, reps: int) -> list[float]:
    out = []
    for _ in range(reps):
        t = time.perf_counter()
        fn()
        out.append((time.perf_counter() - t) * 1e3)
    return out


def learner_part(loop: TrainingLoop, cores: int, reps: int, log) -> list[dict]:
    agent, rows = loop.agent, []
    for batch in (3072, 512):
        for threads in sorted({1, cores}):
            with torch_threads(threads):
                bare = Bare(agent, batch)
                saved = agent.batch_size
                agent.batch_size = batch
                try:
                    agent.train_batch(), bare.step()  # warm-up at this shape
                    upd, brs = [], []
                    for _ in range(reps):  # alternating, so the machine's drift falls on both
                        upd += time_ms(agent.train_batch, 1)
                        brs += time_ms(bare.step, 1)
                finally:
                    agent.batch_size = saved
            u, b = statistics.median(upd), statistics.median(brs)
            rows.append(
                {
                    "batch": batch,
                    "torch_threads": threads,
                    "update_ms": u,
                    "bare_ms": b,
                    "ratio_to_limit": b / u,
                    "update_ms_all": upd,
                    "bare_ms_all": brs,
                    "loadavg": _meta.loadavg(),
                }
            )
            log(
                f"batch {batch:5d}, {threads} thread(s): update {u:6.1f} ms, bare {b:6.1f} ms, ratio {b / u:.2f}"
            )
    return rows


BASELINE = """
import json, sys, torch
sys.path.insert(0, "benchmarks")
torch.set_num_threads(1)  # the old default: RunOptions.torch_threads = 1 for the whole process
from bench_sb3_fair import Ours
o = Ours(sys.argv[1], sys.argv[2], int(sys.argv[3]), 1_000_000)
o.cycle()  # warm-up
print("ready", flush=True)
for _ in sys.stdin:  # one cycle per line asked
    c, t = o.cycle()
    print(json.dumps({"collect_s": c, "learn_s": t}), flush=True)
"""


class Baseline:
    """Commit ``rev``'s paper cycle in a subprocess (from a temporary worktree), one per call."""

    def __init__(self, rev: str, task: str, config: str, cores: int):
        self.sha = subprocess.check_output(["git", "rev-parse", rev], text=True).strip()
        self.tmp = tempfile.TemporaryDirectory()
        self.wt = Path(self.tmp.name) / "baseline"
        subprocess.check_call(["git", "worktree", "add", "--detach", "-q", str(self.wt), self.sha])
        env = {**os.environ, "PYTHONPATH": str(self.wt / "src")}
        self.proc = subprocess.Popen(
            [sys.executable, "-c", BASELINE, task, config, str(cores)],
            cwd=self.wt,
            env=env,
            text=True,
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
        )
        if self.proc.stdout.readline().strip() != "ready":
            raise RuntimeError(f"the baseline at {self.sha[:8]} did not start")

    def cycle(self) -> tuple[float, float]:
        self.proc.stdin.write("\n")
        self.proc.stdin.flush()
        r = json.loads(self.proc.stdout.readline())
        return r["collect_s"], r["learn_s"]

    def close(self) -> None:
        self.proc.stdin.close()
        self.proc.wait(timeout=60)
        subprocess.call(["git", "worktree", "remove", "--force", str(self.wt)])
        self.tmp.cleanup()


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--task", default="block-rotate-z")
    ap.add_argument("--config", default="A92")
    ap.add_argument("--reps", type=int, default=15, help="timed updates (and bare steps) per shape")
    ap.add_argument("--cycles", type=int, default=3, help="timed paper cycles per thread policy")
    ap.add_argument("--sb3", action="store_true", help="also SB3 like-for-like in the alternation")
    ap.add_argument("--baseline-commit", metavar="REV", help="also time the cycle with this commit's code")
    ap.add_argument("--out", default="benchmarks/results/learner.json")
    a = ap.parse_args(argv)
    for name in ("reps", "cycles"):
        if getattr(a, name) < 1:
            ap.exit(2, f"error: --{name} must be >= 1, got {getattr(a, name)}\n")
    cores = os.cpu_count() or 1
    log = lambda msg: print(msg, flush=True)  # noqa: E731  (a script: printing is its job)
    paper = get_budget("paper")
    res = {
        "benchmark": "learner against the bare computation; paper-protocol cycle by thread policy",
        **_meta.header(),
        "task": a.task,
        "config": a.config,
        "cores": cores,
        "policies": {p: vars(policy_threads(p, cores)) for p in POLICIES},
        "protocol": {
            "episodes_per_cycle": paper.episodes_per_cycle,
            "batches_per_cycle": paper.batches,
            "batch": DDPGHerArgs().batch_size * paper.workers,
            "env_procs": cores,
        },
        "loadavg": {},
    }
    pool = make_vec_env(a.task, a.config, n_envs=paper.episodes_per_cycle, procs=cores)
    agent = paper_agent(pool)
    loops = {
        p: TrainingLoop(None, paper, pool, agent, Streams.from_seed(0), threads=policy_threads(p, cores))
        for p in POLICIES
    }
    for p in POLICIES:  # warm-up, and a filled buffer for part 1
        loops[p].collect(), loops[p].learn_cycle()
    res["loadavg"]["after_warmup"] = _meta.loadavg()
    res["learner"] = learner_part(loops["phase"], cores, a.reps, log)
    res["loadavg"]["after_learner"] = _meta.loadavg()

    sb3 = None
    if a.sb3:
        from bench_sb3_fair import SB3

        torch.set_num_threads(cores)
        sb3 = SB3(a.task, a.config, cores, agent.gamma, 1_000_000)
        sb3.cycle()  # warm-up
    base = Baseline(a.baseline_commit, a.task, a.config, cores) if a.baseline_commit else None
    rows = {p: [] for p in (*POLICIES, *(["sb3"] if sb3 else []), *(["baseline"] if base else []))}
    for i in range(a.cycles):
        for p in rows:
            if p == "sb3":
                with torch_threads(cores):
                    c, t = sb3.cycle()
            elif p == "baseline":
                c, t = base.cycle()
            else:
                t0 = time.perf_counter()
                loops[p].collect()
                t1 = time.perf_counter()
                loops[p].learn_cycle()
                c, t = t1 - t0, time.perf_counter() - t1
            rows[p].append({"collect_s": c, "learn_s": t, "cycle_s": c + t, "loadavg": _meta.loadavg()})
            log(f"cycle {i} {p:5s}: collect {c:.2f} s, learn {t:.2f} s, cycle {c + t:.2f} s")
    if sb3:
        sb3.close()
    if base:
        base.close()
        res["baseline_commit"] = base.sha
    pool.close()
    res["loadavg"]["end"] = _meta.loadavg()
    med = {
        p: {k: statistics.median(r[k] for r in rs) for k in ("collect_s", "learn_s", "cycle_s")}
        for p, rs in rows.items()
    }
    res["cycle"] = {p: {**med[p], "cycles": rows[p]} for p in rows}
    res["phase_speedup"] = {p: med[p]["cycle_s"] / med["phase"]["cycle_s"] for p in rows}
    res["phase_speedup_means"] = "median cycle of each policy / median cycle of `phase` (>1: phase is faster)"
    full = [r for r in res["learner"] if r["batch"] == 3072 and r["torch_threads"] == cores]
    res["ratio_to_limit_3072_all_threads"] = full[0]["ratio_to_limit"]
    res["machine"]["loadavg_after"] = res["loadavg"]["end"]
    _meta.write_json(a.out, res)
    log("\npolicy  collect s  learn s  cycle s  vs phase")
    for p in rows:
        m = med[p]
        log(
            f"{p:6s} {m['collect_s']:9.2f} {m['learn_s']:8.2f} {m['cycle_s']:8.2f} {res['phase_speedup'][p]:8.2f}x"
        )
    log(f"wrote {a.out}")


if __name__ == "__main__":
    main()
