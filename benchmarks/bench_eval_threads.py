"""Torch threads of an amortized evaluation: one against torch's default, in the same call.

Run from the repository root::

    .venv/bin/python benchmarks/bench_eval_threads.py            # -> benchmarks/results/eval_threads.json

An amortized evaluation (:func:`tactopt.training.evaluate.evaluate_policy`) steps 10 envs of
``block-rotate-z`` with the A21-conditioned observation and, at every step, passes their
observations through the actor (Baselines' 3 x 256 MLP). This script times 100 such episodes
(one configuration's evaluation in the demo) with torch's default thread count and with one
thread, alternating the two (A, B, A, B) so drift in the machine's load falls on both. The
actor is freshly initialised: its forward pass costs what a trained one's does, and no
training is needed to rerun this. Recorded per setting: CPU and wall time of the whole
evaluation and the time inside the actor's forward passes; between the settings, whether the
actions were bit-identical and the largest difference of the first step's actions (float32
sums split over threads round differently, so a result evaluated with torch's default, which
is the machine's core count, depends on the machine).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import _meta  # noqa: E402  (benchmarks/ is not a package)


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--episodes", type=int, default=100)
    ap.add_argument("--repeats", type=int, default=2, help="rounds of (default, one thread)")
    ap.add_argument("--out", default="benchmarks/results/eval_threads.json")
    a = ap.parse_args(argv)
    if a.episodes < 10 or a.repeats < 1:
        ap.exit(2, "error: --episodes must be >= 10 and --repeats >= 1\n")

    import torch

    from tactopt.conditioning import ConditionedConfig
    from tactopt.configs import resolve
    from tactopt.training.ddpg_her import DDPGHer, DDPGHerArgs
    from tactopt.training.evaluate import evaluate_policy, make_vec_env

    res = {"benchmark": __doc__.split("\n")[0], **_meta.header()}
    default_threads = torch.get_num_threads()
    base = resolve("A21")
    pool = make_vec_env("block-rotate-z", ConditionedConfig.fixed(base, base), n_envs=10, procs=1)
    agent = DDPGHer(
        pool.obs_dim,
        pool.goal_dim,
        pool.act_dim,
        100,
        DDPGHerArgs(),
        batch_size=256,
        buffer_size=1000,
        reward_fn=lambda *x: 0.0,
        seed=0,
        masked_channels=base.n_channels,
    )
    settings = {"torch_default": None, "one_thread": 1}
    runs: dict[str, list[dict]] = {k: [] for k in settings}
    actions: dict[str, list[np.ndarray]] = {}
    try:
        for _rep in range(a.repeats):
            for name, threads in settings.items():
                forward, acts = [0.0], []

                def policy(o, g, _f=forward, _a=acts):
                    t = time.perf_counter()
                    u = agent.act(o, g, explore=False)
                    _f[0] += time.perf_counter() - t
                    _a.append(u)
                    return u

                c0, w0 = time.process_time(), time.perf_counter()
                evaluate_policy(policy, episodes=a.episodes, seed=1000, pool=pool, threads=threads)
                runs[name].append(
                    {
                        "cpu_s": time.process_time() - c0,
                        "wall_s": time.perf_counter() - w0,
                        "forward_s": forward[0],
                        "forward_calls": len(acts),
                        "torch_threads_during": threads or default_threads,
                    }
                )
                actions.setdefault(name, acts)
    finally:
        pool.close()
    first = (actions["torch_default"][0], actions["one_thread"][0])
    identical = len(actions["torch_default"]) == len(actions["one_thread"]) and all(
        np.array_equal(x, y) for x, y in zip(actions["torch_default"], actions["one_thread"])
    )
    summary = {}
    for name, rows in runs.items():
        summary[name] = {
            "median_cpu_s": float(np.median([r["cpu_s"] for r in rows])),
            "median_wall_s": float(np.median([r["wall_s"] for r in rows])),
            "median_forward_ms_per_call": float(
                np.median([1e3 * r["forward_s"] / r["forward_calls"] for r in rows])
            ),
            "configs_per_cpu_hour": float(3600.0 / np.median([r["cpu_s"] for r in rows])),
        }
    res.update(
        episodes=a.episodes,
        n_envs=10,
        torch_default_threads=default_threads,
        runs=runs,
        summary=summary,
        actions_bit_identical=bool(identical),
        first_step_max_abs_action_difference=float(np.abs(first[0] - first[1]).max()),
        note="measured while other jobs shared the cores when loadavg_before exceeds the core count; "
        "configs_per_cpu_hour counts the evaluation only (no pipeline bookkeeping)",
        loadavg_after=_meta.loadavg(),
    )
    _meta.write_json(a.out, res)
    for name, s in summary.items():
        print(
            f"{name}: cpu {s['median_cpu_s']:.1f} s, wall {s['median_wall_s']:.1f} s, "
            f"forward {s['median_forward_ms_per_call']:.2f} ms/call"
        )
    print(
        f"actions bit-identical: {identical} (first step differs by up to "
        f"{res['first_step_max_abs_action_difference']:.2g}); wrote {a.out}"
    )


if __name__ == "__main__":
    main()
