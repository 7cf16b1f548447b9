"""Does a continuous end-of-episode score separate configurations where success does not?

Issue 13 item 6 asks the demo's ranking to carry signal. On the conditioned runs the amortized
success rates of 33-34 configurations vary no more than their episode noise explains
(``amortized_validation.json``, ``between_config_signal``). Success is 0/1 per episode. A
continuous score of the same episodes, the final rotation angle between the object and its
goal (the quantity the task thresholds into success), carries more information per episode,
so if the configurations differ at all it should show them first.

For one conditioned source run in a store, this script re-evaluates every configuration that
has a stored amortized evaluation there (same episodes: the stored episode seed and count;
the same masked policy and env pool as :func:`tactopt.runner.jobs.evaluate_spec`), keeping
both the final success and the final angle of every episode. It then runs the same two-way
analysis of variance (``bench_amortized_validation.two_way_signal``, episodes as blocks:
common random numbers) on each table. It writes nothing into the store.

Usage::

    .venv/bin/python benchmarks/bench_continuous_signal.py --store /work/exp/cond.db \\
        --source 0b6c0aaa6107da8c964e [--source 087c174cc8f33d88004b]
    # writes benchmarks/results/continuous_signal.json
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import _meta  # noqa: E402  (benchmarks/ is not a package)
from bench_amortized_validation import amortized_tables, shared_spearman, two_way_signal  # noqa: E402

from tactopt.store import RunState, open_store  # noqa: E402


def quaternion_angle(q, g) -> np.ndarray:
    """Rotation angle (rad, in [0, pi]) between rows of unit-or-not quaternions ``q`` and ``g``."""
    q, g = np.asarray(q, float), np.asarray(g, float)
    c = np.abs((q * g).sum(-1)) / (np.linalg.norm(q, axis=-1) * np.linalg.norm(g, axis=-1))
    return 2.0 * np.arccos(np.clip(c, 0.0, 1.0))


def stored_evaluations(store, source) -> tuple[int, int, dict[str, float]]:
    """The stored amortized evaluations of ``source``: episode seed, count, config -> success.

    Where evaluations with several (seed, count) exist, the group with most configurations
    (:func:`bench_amortized_validation.amortized_tables`).
    """
    found = amortized_tables(store, source.spec.task, source.spec.budget).get(source.key)
    if found is None:
        raise SystemExit(f"error: no amortized evaluation of source {source.key} in the store")
    (seed, n), table = found
    return seed, n, {c: float(v.mean()) for c, v in table.items()}


def evaluate_source(store, source_key: str, progress=None) -> dict:
    """Success and final angle of every episode of every stored configuration of one source."""
    from tactopt.conditioning import presence
    from tactopt.runner.jobs import evaluation_pool, masked_policy
    from tactopt.training.evaluate import episode_seeds, torch_threads
    from tactopt.training.policy import load_policy
    from tactopt.training.spec import spec_config

    src = store.get(source_key)
    if src is None or src.state is not RunState.COMPLETE:
        raise SystemExit(f"error: source run {source_key} is missing or not complete")
    seed, n, stored = stored_evaluations(store, src)
    policy, base = load_policy(src.artifacts["checkpoint"]), spec_config(src.spec)
    seeds = episode_seeds(n, seed)
    success, angle = {}, {}
    with evaluation_pool(src, n) as pool, torch_threads(1):
        for c in sorted(stored):
            pol = masked_policy(policy, base, presence(base, c))
            s, a = [], []
            for i in range(0, n, pool.n_envs):
                ep = pool.rollout(pol, seeds[i : i + pool.n_envs])
                # the goal's orientation part: position (3) then quaternion (4)
                a.append(quaternion_angle(ep.ag[:, -1, 3:7], ep.g[:, -1, 3:7]))
                s.append(ep.success)
            success[c], angle[c] = np.concatenate(s), np.concatenate(a)
            if progress:
                progress(c, success[c].mean(), angle[c].mean())
    return {"episode_seed": seed, "episodes": n, "stored": stored, "success": success, "angle": angle}


def summarize(ev: dict) -> dict:
    """The two analyses of variance and how the re-evaluated success compares with the stored."""
    configs = sorted(ev["success"])
    S = np.stack([ev["success"][c] for c in configs])
    A = np.stack([ev["angle"][c] for c in configs])
    same = [abs(S[i].mean() - ev["stored"][c]) < 1e-9 for i, c in enumerate(configs)]
    return {
        "episode_seed": ev["episode_seed"],
        "episodes": ev["episodes"],
        "n_configs": len(configs),
        "success": two_way_signal(S),
        "final_angle_rad": two_way_signal(A),
        "reevaluated_equal_to_stored": int(sum(same)),
        "per_config": {
            c: {"success": float(S[i].mean()), "final_angle_rad": float(A[i].mean())}
            for i, c in enumerate(configs)
        },
    }


def between_sources(per: dict) -> dict:
    """Spearman, per score, of the configurations two sources share (ranking reproducibility)."""
    keys = sorted(per)
    if len(keys) < 2:
        return {}
    a, b = per[keys[0]]["per_config"], per[keys[1]]["per_config"]
    out = {"sources": keys[:2]}
    for m in ("success", "final_angle_rad"):
        n, r = shared_spearman({c: v[m] for c, v in a.items()}, {c: v[m] for c, v in b.items()})
        out["n_shared"] = n
        out[f"spearman_{m}"] = None if r is None or not np.isfinite(r) else round(r, 4)
    return out


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--store", required=True)
    ap.add_argument("--source", action="append", required=True, help="a conditioned run's key (repeatable)")
    ap.add_argument("--out", default=str(Path(__file__).parent / "results" / "continuous_signal.json"))
    args = ap.parse_args(argv)
    t0, load0, commit = time.perf_counter(), _meta.loadavg(), _meta.commit()
    store = open_store(args.store)
    per = {}
    for key in args.source:
        ev = evaluate_source(store, key, lambda c, s, a: print(f"{c}: {s:.2f} {a:.3f}", file=sys.stderr))
        per[key] = summarize(ev)
        for m in ("success", "final_angle_rad"):
            r = per[key][m]
            print(f"{key} {m}: F = {r['f_statistic']:.2f}, p = {r['p_value_all_equal']:.3f}")
    out = {
        "benchmark": "continuous end-of-episode score against success, between configurations (issue 13 item 6)",
        "command": _meta.command(),
        "commit": commit,
        "loadavg_start": load0,
        "loadavg_end": _meta.loadavg(),
        "wall_s": round(time.perf_counter() - t0, 1),
        "per_source": per,
        "between_sources": between_sources(per),
    }
    Path(args.out).write_text(json.dumps(out, indent=1))
    return out


if __name__ == "__main__":
    main()
