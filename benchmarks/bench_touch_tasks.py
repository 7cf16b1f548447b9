"""Does hiding the block's state give touch something to say? Tasks side by side (issue 13).

Run from the repository root, after each task's conditioned run and its evaluation::

    # per task: one conditioned run (A21 base, keep-p), then the demo's pipeline on it
    .venv/bin/python benchmarks/bench_conditioned.py train --task block-rotate-z-pose-only --seed 0 --store S
    .venv/bin/python benchmarks/bench_conditioned.py evaluate --task block-rotate-z-pose-only --seeds 0 --store S
    # then, the demo's task (block-rotate-z, its runs in store R) as the baseline beside them
    .venv/bin/python benchmarks/bench_touch_tasks.py --task block-rotate-z=R \\
        --task block-rotate-z-pose-only=S --task block-rotate-z-orientation-only=S
    # writes benchmarks/results/touch_tasks.json

This script trains and evaluates nothing: it reads the stores. Per task and conditioned source
run (seed): the conditioned run's final success; the amortized successes of A21 and A0 and their
difference paired on the same episodes (its standard error from the per-episode differences);
and the between-configuration signal of ``bench_amortized_validation.between_config_signal``
(two-way ANOVA over every configuration evaluated on those episodes: F, p for "all equal", an
upper bound of the true spread). The block-rotate-z rows are the baseline: its observation
holds the block's full pose and velocity.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import _meta  # noqa: E402  (benchmarks/ is not a package)
from bench_amortized_validation import between_config_signal  # noqa: E402

from tactopt.store import RunState, open_store  # noqa: E402


def paired_difference(store, source_key: str, a: str, b: str) -> dict | None:
    """``a`` minus ``b``, amortized on ``source_key`` over the same episodes (``None``: not both)."""
    found: dict[str, dict] = {}
    for r in store.runs():
        p = r.spec.params or {}
        if (
            r.spec.evaluator == "amortized"
            and r.state == RunState.COMPLETE
            and p.get("source_key") == source_key
            and r.spec.config in (a, b)
        ):
            found.setdefault(r.spec.config, {})[(r.result["episode_seed"], r.result["episodes"])] = r.result
    common = set(found.get(a, {})) & set(found.get(b, {}))
    if not common:
        return None
    ep = max(common, key=lambda k: k[1])
    sa = np.asarray(found[a][ep]["successes"], float)
    sb = np.asarray(found[b][ep]["successes"], float)
    d = sa - sb
    se = float(d.std(ddof=1) / math.sqrt(len(d)))
    return {
        a: float(sa.mean()),
        b: float(sb.mean()),
        "difference": float(d.mean()),
        "se_paired": se,
        "z": float(d.mean() / se) if se > 0 else None,
        "episodes": len(d),
        "episode_seed": ep[0],
    }


def task_rows(store, task: str, budget: str) -> dict:
    signal = between_config_signal(store, task, budget)["per_source"]
    out = {}
    for r in store.runs(task=task, budget=budget):
        if r.spec.evaluator != "rl" or "conditioning" not in (r.spec.params or {}):
            continue
        row = {
            "seed": r.spec.seed,
            "state": r.state.value,
            "final_success": (r.result or {}).get("final_success"),
        }
        if r.state == RunState.COMPLETE:
            row["A21_minus_A0"] = paired_difference(store, r.key, "A21", "A0")
            row["between_config_signal"] = signal.get(r.key)
        out[r.key] = row
    return out


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--task", action="append", required=True, metavar="TASK=STORE")
    ap.add_argument("--budget", default="quick")
    ap.add_argument("--out", default="benchmarks/results/touch_tasks.json")
    a = ap.parse_args(argv)
    pairs = []
    for t in a.task:
        task, sep, path = t.partition("=")
        if not sep or not task or not path:
            ap.exit(2, f"error: --task {t!r}: expected TASK=STORE\n")
        if not Path(path).is_file():
            ap.exit(2, f"error: --task {t!r}: store {path!r} does not exist\n")
        pairs.append((task, path))
    res = {"benchmark": __doc__.split("\n")[0], **_meta.header(), "budget": a.budget, "tasks": {}}
    for task, path in pairs:
        res["tasks"][task] = {
            "store": path,
            "sources": task_rows(open_store(path, readonly=True), task, a.budget),
        }
    res["loadavg_after"] = _meta.loadavg()
    _meta.write_json(a.out, res)
    for task, t in res["tasks"].items():
        for row in t["sources"].values():
            d, s = row.get("A21_minus_A0"), row.get("between_config_signal") or {}
            line = f"{task} seed {row['seed']} ({row['state']}): final {row['final_success']}"
            if d:
                line += f"; A21 {d['A21']:.3f} - A0 {d['A0']:.3f} = {d['difference']:+.3f} (SE {d['se_paired']:.3f})"
            if "f_statistic" in s:
                line += (
                    f"; {s['n_configs']} configs: F = {s['f_statistic']:.2f}, p = {s['p_value_all_equal']:.3g}, "
                    f"true SD {s['estimated_true_sd']:.3f} (<= {s['true_sd_upper_95']:.3f})"
                )
            print(line)
    print(f"wrote {a.out}")


if __name__ == "__main__":
    main()
