"""The touch effect against the budget: long resumable runs of A92 and A0, evaluated as they train.

Run from the repository root, in parts, as often as the machine allows (issue 24, item 1)::

    .venv/bin/python benchmarks/bench_touch_vs_budget.py part --epochs 10     # each run 10 more epochs
    .venv/bin/python benchmarks/bench_touch_vs_budget.py summary              # evaluate + write only
    .venv/bin/python benchmarks/bench_touch_vs_budget.py plot                 # docs/img/touch_vs_budget.png

Each ``part`` trains every run of ``--runs`` (default ``A92:0,A0:0,A92:1,A0:1``, in that
order, so the four stay within one part of each other) ``--epochs`` more epochs, one run at
a time on ``--cores`` (default 1, so the machine's other core stays free), then evaluates
the new snapshots and rewrites ``benchmarks/results/touch_vs_budget.json``. A part stopped
half-way loses nothing: a run resumes from its last epoch's checkpoint (the run is recorded
as failed with ``stopped after epoch N`` between parts, which is how a run is paused), a
snapshot not yet evaluated is evaluated by the next call. Parts over disjoint ``--runs`` may
run at once, one a core (``--runs A92:0,A0:0`` beside ``--runs A92:1,A0:1``): each merges
its runs into the file under a lock, keeping the other's runs and parts.

The runs: ``block-rotate-z`` (the demo's task: it learns fastest, so a gap, if one opens,
opens within this machine's reach first; the paper's main task ``block`` learns slower), the
``quick`` preset's loop (2 workers: 4 episodes of 100 steps a cycle, 25 cycles an epoch,
10,000 env steps an epoch, batch 512) made ``--until`` env steps long (default 1.6M: 160
epochs), replay 1M transitions (Baselines' per-worker default; below the run's length, so
from 1M steps on new episodes replace random old ones). Every ``--every`` env steps
(default 100k) the policy is copied out of the checkpoint (``snapshots/`` beside the store)
and later evaluated with the paper's deterministic protocol on the same ``--episodes``
(200) episode seeds ``0..199`` for every run (common random numbers).

The file holds, per snapshot's ``env_steps``: each configuration's success, the mean over
its seeds with the standard error over episodes; the paired A92 - A0 difference (episode by
episode on the same seeds, per training seed, averaged) with its standard error; and the
seed-level difference (A92 - A0 per training seed). The standard error over episodes says
how well each policy is measured; with 2 training seeds the seed-level spread is the only
honest measure of seed noise, and it is printed beside it. A difference counts as separated
only beyond both 1.96 x its episode se and t(0.975, seeds - 1) x its seed se, the latter
floored at the episode se (12.7 x with 2 seeds; the statement's first version used 1.96 for
both, which two seeds cannot support). Each snapshot is tested alone.
"""

from __future__ import annotations

import argparse
import fcntl
import json
import sys
import time
from pathlib import Path

import numpy as np
from scipy import stats

sys.path.insert(0, str(Path(__file__).resolve().parent))
import _meta  # noqa: E402  (benchmarks/ is not a package)

from tactopt.runner import RunOptions, artifacts_root_for, make_spec, train_one  # noqa: E402
from tactopt.store import RunState, open_store  # noqa: E402
from tactopt.training import StopAfterEpoch, TrainingCallback, get_budget  # noqa: E402
from tactopt.training.policy import Policy, evaluate, export_policy  # noqa: E402

TASK = "block-rotate-z"
OUT = "benchmarks/results/touch_vs_budget.json"
FIGURE = "docs/img/touch_vs_budget.png"


def budget(until: int):
    q = get_budget("quick")
    per_epoch = q.cycles * q.episodes_per_cycle * q.horizon()
    if until % per_epoch:
        raise SystemExit(f"error: --until {until} is not a multiple of an epoch's {per_epoch} env steps")
    return q.with_(name=f"quick-{until // 1000}k", epochs=until // per_epoch, buffer_size=1_000_000)


class Snapshot(TrainingCallback):
    """After each epoch whose env steps are a multiple of ``every``: the policy, out of the
    checkpoint just written, into ``folder/<key>-<env_steps>.pt``."""

    def __init__(self, run_dir: Path, folder: Path, every: int):
        self.run_dir, self.folder, self.every = run_dir, folder, every

    def on_epoch_end(self, key, epoch, metrics):
        steps = int(metrics["env_steps"])
        if steps % self.every == 0:
            self.folder.mkdir(parents=True, exist_ok=True)
            export_policy(self.run_dir / key / "checkpoint.pt", self.folder / f"{key}-{steps}.pt")


def parse_runs(text: str) -> list[tuple[str, int]]:
    out = []
    for item in text.split(","):
        cfg, _, seed = item.partition(":")
        if not cfg or not seed.isdigit():
            raise SystemExit(f"error: --runs item {item!r} is not CONFIG:SEED")
        out.append((cfg, int(seed)))
    return out


def train_part(store, runs, bud, epochs: int, every: int, cores: int, snaps: Path, log) -> None:
    root = Path(artifacts_root_for(store))
    for cfg, seed in runs:
        spec = make_spec(TASK, cfg, seed, bud)
        rec = store.get(spec.key)
        if rec is not None and rec.state is RunState.COMPLETE:
            continue
        done = len(store.epochs(spec.key)) if rec is not None else 0
        stop = min(done + epochs, bud.epochs) - 1
        t0 = time.time()
        cbs = [Snapshot(root, snaps, every)]
        if stop < bud.epochs - 1:
            cbs.append(StopAfterEpoch(stop))
        opts = RunOptions(env_procs=cores, torch_threads=cores, tensorboard=False, callbacks=cbs, steal=True)
        train_one(TASK, cfg, seed, bud, store, opts)
        log(f"{cfg} seed {seed}: epochs {done}..{stop} in {time.time() - t0:.0f} s")


def evaluate_snapshots(store, runs, bud, snaps: Path, episodes: int, old: dict, log) -> dict:
    """Per run, per snapshot's env steps: the successes of ``episodes`` episodes (seeds 0..)."""
    out = {}
    for cfg, seed in runs:
        key = make_spec(TASK, cfg, seed, bud).key
        name = f"{cfg}/{seed}"
        have = dict(old.get(name, {}).get("snapshots", {}))
        for f in sorted(snaps.glob(f"{key}-*.pt"), key=lambda p: int(p.stem.rsplit("-", 1)[1])):
            steps = f.stem.rsplit("-", 1)[1]
            if steps in have and len(have[steps]["successes"]) == episodes:
                continue
            t0 = time.time()
            r = evaluate(Policy.from_file(f), episodes=episodes, seed=0, procs=1)
            have[steps] = {
                "successes": [int(x) for x in r.successes],
                "success": r.success_rate,
                "se": r.standard_error,
                "eval_s": time.time() - t0,
            }
            log(f"{name} at {int(steps):,} env steps: {r.success_rate:.3f} +- {r.standard_error:.3f}")
        epochs = store.epochs(key)
        out[name] = {
            "config": cfg,
            "seed": seed,
            "key": key,
            "epochs_trained": len(epochs),
            "env_steps_trained": int(epochs[-1]["env_steps"]) if epochs else 0,
            "train_wall_s": float(epochs[-1]["wall_time"]) if epochs else 0.0,
            "test_success_per_epoch": [round(float(e["test_success"]), 4) for e in epochs],
            "snapshots": dict(sorted(have.items(), key=lambda kv: int(kv[0]))),
        }
    return out


def paired(a: np.ndarray, b: np.ndarray) -> tuple[float, float]:
    d = a.astype(float) - b.astype(float)
    return float(d.mean()), float(d.std(ddof=1) / np.sqrt(len(d))) if len(d) > 1 else 0.0


def curve(runs_out: dict, episodes: int) -> list[dict]:
    """Per env steps where every run of a configuration has a snapshot: the table's rows."""
    by_cfg: dict[str, dict[int, dict]] = {}
    for r in runs_out.values():
        for steps, s in r["snapshots"].items():
            by_cfg.setdefault(r["config"], {}).setdefault(int(steps), {})[r["seed"]] = np.array(
                s["successes"]
            )
    rows = []
    all_steps = sorted({s for d in by_cfg.values() for s in d})
    for steps in all_steps:
        row = {"env_steps": steps, "configs": {}}
        for cfg, d in by_cfg.items():
            if steps in d:
                per = d[steps]
                x = np.mean([v.mean() for v in per.values()])
                se = np.sqrt(sum(v.var(ddof=1) / len(v) for v in per.values())) / len(per)
                row["configs"][cfg] = {
                    "success": float(x),
                    "se_episodes": float(se),
                    "per_seed": {str(k): float(v.mean()) for k, v in sorted(per.items())},
                }
        for hi in ("A92", "A21"):
            if hi in by_cfg and "A0" in by_cfg and steps in by_cfg[hi] and steps in by_cfg["A0"]:
                seeds = sorted(set(by_cfg[hi][steps]) & set(by_cfg["A0"][steps]))
                if not seeds:
                    continue
                diffs = [paired(by_cfg[hi][steps][s], by_cfg["A0"][steps][s]) for s in seeds]
                d = float(np.mean([m for m, _ in diffs]))
                se = float(np.sqrt(sum(e**2 for _, e in diffs)) / len(diffs))
                seed_level = [m for m, _ in diffs]
                row[f"{hi}_minus_A0"] = {
                    "diff": d,
                    "se_paired_episodes": se,
                    "seeds": seeds,
                    "seed_level": seed_level,
                    "seed_level_se": float(np.std(seed_level, ddof=1) / np.sqrt(len(seed_level)))
                    if len(seed_level) > 1
                    else None,
                }
        rows.append(row)
    return rows


def margin(d: dict) -> float:
    """How far from 0 a difference must be to be separated at 95%: the larger of 1.96 x its
    standard error over episodes and t(0.975, seeds - 1) x its standard error over seeds
    (with 2 seeds, t = 12.7: two seeds barely measure seed noise, and the rule says so).

    The seed-level standard error is floored at the episode one: the seeds' mean difference
    carries at least the episodes' noise, and two seeds that happen to agree (measured: +0.075
    and +0.080 at 800k, a seed se of 0.003) must not make a difference look certain."""
    m = 1.96 * d["se_paired_episodes"]
    if d["seed_level_se"] is not None:
        se = max(d["seed_level_se"], d["se_paired_episodes"])
        m = max(m, float(stats.t.ppf(0.975, len(d["seeds"]) - 1)) * se)
    return m


def statement(rows: list[dict]) -> str:
    full = [r for r in rows if "A92_minus_A0" in r and len(r["A92_minus_A0"]["seeds"]) >= 2]
    if not full:
        return "not enough yet: no snapshot has two seeds of both A92 and A0"
    last = full[-1]
    d = last["A92_minus_A0"]
    sep = [r["env_steps"] for r in full if abs(r["A92_minus_A0"]["diff"]) > margin(r["A92_minus_A0"])]
    head = (
        f"up to {last['env_steps']:,} env steps ({len(d['seeds'])} seeds each): A92 - A0 = {d['diff']:+.3f}"
        f" (se {d['se_paired_episodes']:.3f} over episodes, {d['seed_level_se']:.3f} over seeds;"
        f" separated at 95% beyond +-{margin(d):.3f})"
    )
    signs = _sign_run(full)
    if not sep:
        return head + f"; no snapshot up to {last['env_steps']:,} env steps separates A92 from A0" + signs
    return head + f"; separated at {', '.join(f'{s:,}' for s in sep)} env steps" + signs


def _sign_run(full: list[dict]) -> str:
    """The run of last snapshots (two or more) where A92 > A0 on every seed, said with its range:
    a consistent sign the seed-level rule cannot yet call separated, not a test of its own
    (snapshots of one run are not independent)."""
    start = len(full)
    while start > 0 and min(full[start - 1]["A92_minus_A0"]["seed_level"]) > 0:
        start -= 1
    tail = full[start:]
    if len(tail) < 2:
        return ""
    d = [x for r in tail for x in r["A92_minus_A0"]["seed_level"]]
    return (
        f"; from {tail[0]['env_steps']:,} env steps on, every snapshot has A92 > A0 on every seed"
        f" (seed-level differences {min(d):+.3f} to {max(d):+.3f}; snapshots of one run are not"
        " independent, so this is a consistent sign, not a separate test)"
    )


def plot(res: dict, path: Path) -> None:
    """The curve as a figure: each configuration's success against env steps (mean over seeds
    with 95% bands over episodes, each seed a thin line), and A92 - A0 with the band inside
    which the statement's rule calls a difference not separated."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = res["curve"]
    fig, (ax, bx) = plt.subplots(2, 1, figsize=(7, 6.4), sharex=True, height_ratios=(3, 2))
    for cfg, colour in (("A92", "#4c72b0"), ("A0", "#7f7f7f"), ("A21", "#8172b2")):
        pts = [(r["env_steps"], r["configs"][cfg]) for r in rows if cfg in r["configs"]]
        if not pts:
            continue
        x = np.array([p[0] for p in pts]) / 1e6
        y = np.array([p[1]["success"] for p in pts])
        se = np.array([p[1]["se_episodes"] for p in pts])
        n = np.array([len(p[1]["per_seed"]) for p in pts])
        full = n == n.max()  # where a run lags, the mean is over fewer seeds: drawn hollow
        ax.plot(x[full], y[full], "o-", color=colour, label=f"{cfg} (mean over {n.max()} seeds)")
        if (~full).any():
            ax.plot(x[~full], y[~full], "o", mfc="white", color=colour, label=f"{cfg}, fewer seeds so far")
        ax.fill_between(x[full], (y - 1.96 * se)[full], (y + 1.96 * se)[full], color=colour, alpha=0.15, lw=0)
        for seed in sorted({k for _, p in pts for k in p["per_seed"]}):
            sx = [s / 1e6 for s, p in pts if seed in p["per_seed"]]
            sy = [p["per_seed"][seed] for _, p in pts if seed in p["per_seed"]]
            ax.plot(sx, sy, "-", color=colour, lw=0.7, alpha=0.5)
    ax.set_ylabel(f"success ({res['eval_episodes']} common episodes)")
    ax.set_ylim(0, 1)
    ax.legend(loc="upper left", frameon=False)
    ax.set_title(f"{res['task']}: touch (A92) against none (A0) as the budget grows", fontsize=10)
    # the statement tests a snapshot only with 2 seeds of both; one seed has no seed noise to
    # test against, so its difference is drawn hollow, without a band, as not tested
    pairs = [r for r in rows if "A92_minus_A0" in r]
    full = [r for r in pairs if len(r["A92_minus_A0"]["seeds"]) >= 2]
    one = [r for r in pairs if len(r["A92_minus_A0"]["seeds"]) < 2]
    bx.axhline(0, color="black", lw=0.6)
    lim = 0.35
    if full:
        x = np.array([r["env_steps"] for r in full]) / 1e6
        d = np.array([r["A92_minus_A0"]["diff"] for r in full])
        m = np.array([margin(r["A92_minus_A0"]) for r in full])
        bx.fill_between(x, -m, m, color="#dddddd", lw=0, label="not separated at 95% (the statement's rule)")
        bx.plot(x, d, "o-", color="black", label="A92 - A0 (paired, mean over 2+ seeds)")
        lim = max(lim, float(np.abs(d).max()) * 1.2)
    if one:
        x1 = [r["env_steps"] / 1e6 for r in one]
        d1 = [r["A92_minus_A0"]["diff"] for r in one]
        bx.plot(x1, d1, "o", mfc="white", color="black", label="one seed so far: not tested")
        lim = max(lim, max(abs(v) for v in d1) * 1.2)
    bx.set_ylim(-lim, lim)
    bx.legend(loc="lower left", frameon=False, fontsize=8)
    bx.set_ylabel("A92 - A0")
    bx.set_xlabel("env steps a run (millions)")
    fig.text(0.01, 0.005, res["statement"], fontsize=6.5, wrap=True)
    fig.tight_layout(rect=(0, 0.04, 1, 1))
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument(
        "what",
        choices=["part", "summary", "plot"],
        help="part: train then summarise; summary: only summarise; plot: draw --out into --figure",
    )
    ap.add_argument("--figure", default=FIGURE, help="plot: the PNG to write")
    ap.add_argument("--epochs", type=int, default=10, help="part: epochs more for each run")
    ap.add_argument("--runs", default="A92:0,A0:0,A92:1,A0:1", help="CONFIG:SEED,... in training order")
    ap.add_argument("--until", type=int, default=1_600_000, help="each run's length in env steps")
    ap.add_argument("--every", type=int, default=100_000, help="env steps between snapshots")
    ap.add_argument("--episodes", type=int, default=200, help="evaluation episodes per snapshot (seeds 0..)")
    ap.add_argument("--cores", type=int, default=1, help="cores of the run training (stepper and learner)")
    ap.add_argument("--store", default="results/touch_vs_budget.db")
    ap.add_argument("--out", default=OUT)
    a = ap.parse_args(argv)
    for name in ("epochs", "until", "every", "episodes", "cores"):
        if getattr(a, name) < 1:
            ap.exit(2, f"error: --{name} must be >= 1, got {getattr(a, name)}\n")
    if a.what == "plot":
        plot(json.loads(Path(a.out).read_text()), Path(a.figure))
        print(f"wrote {a.figure}")
        return
    runs, bud = parse_runs(a.runs), budget(a.until)
    log = lambda msg: print(msg, flush=True)  # noqa: E731  (a script: printing is its job)
    Path(a.store).parent.mkdir(parents=True, exist_ok=True)
    store = open_store(a.store)
    snaps = Path(a.store + ".snapshots")
    old = json.loads(Path(a.out).read_text()) if Path(a.out).exists() else {}
    head = _meta.header(a.cores)
    if a.what == "part":
        t0 = time.time()
        train_part(store, runs, bud, a.epochs, a.every, a.cores, snaps, log)
        part = {**head, "epochs": a.epochs, "runs": a.runs, "wall_s": time.time() - t0}
    runs_out = evaluate_snapshots(store, runs, bud, snaps, a.episodes, old.get("runs", {}), log)
    with open(a.store + ".lock", "w") as lock:  # parts over other runs may write at the same time
        fcntl.flock(lock, fcntl.LOCK_EX)
        old = json.loads(Path(a.out).read_text()) if Path(a.out).exists() else {}
        parts = old.get("parts", []) + ([part] if a.what == "part" else [])
        runs_out = {**old.get("runs", {}), **runs_out}
        rows = curve(runs_out, a.episodes)
        res = {
            "benchmark": "touch effect against the budget: A92 and A0 snapshots on common episode seeds",
            **head,
            "task": TASK,
            "budget": bud.to_dict(),
            "snapshot_every_env_steps": a.every,
            "eval_episodes": a.episodes,
            "episode_seeds": f"0..{a.episodes - 1}, the same for every snapshot",
            "parts": parts,
            "curve": rows,
            "statement": statement(rows),
            "runs": runs_out,
        }
        _meta.write_json(a.out, res)
    for r in rows:
        cells = "  ".join(f"{c} {v['success']:.3f}" for c, v in r["configs"].items())
        d = r.get("A92_minus_A0")
        tail = f"  A92-A0 {d['diff']:+.3f} (se {d['se_paired_episodes']:.3f})" if d else ""
        log(f"{r['env_steps']:>9,}  {cells}{tail}")
    log(res["statement"])
    log(f"wrote {a.out}")
    store.close()


if __name__ == "__main__":
    main()
