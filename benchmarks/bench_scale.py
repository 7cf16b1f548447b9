"""Wall time of ``tactopt suggest`` and ``tactopt importance`` on large runs CSVs (issue 8 item 10).

For each size (1k, 10k, 100k rows by default) a runs CSV is written (one row per
(configuration, seed): ``rows / 5`` random A21 subsets x 5 seeds, success from a linear
model plus noise; and, at the largest size, a file of distinct configurations), then each
command is run through the CLI entry point in a fresh subprocess, as a user runs it:

* ``new``: this working tree (``python -m tactopt.cli``);
* ``old``: the code before the scale changes (``--baseline``, default the commit before
  them), checked out with ``git worktree`` into a temporary folder and run with that
  folder's ``src`` first on ``PYTHONPATH``. The old code is skipped at sizes where it
  is known not to finish in reasonable time (``--old-max-rows``), and stopped after
  ``--timeout`` seconds (recorded as not finished).

Each measurement records the wall time, the child's CPU time (user + system, less
sensitive to other load on the machine) and ``os.getloadavg()`` before it. Writes
``benchmarks/results/scale.json`` with the command line, git commit, CPU count and load.

Usage: ``python benchmarks/bench_scale.py [--sizes 1000 10000 100000] [--old-max-rows 10000]``
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "benchmarks" / "results" / "scale.json"
#: The commit before the scale changes (``Strategy.tell`` list rebuild, bootstrap loop).
DEFAULT_BASELINE = "ededd71eddce23bd79db20e26cc2df0687cb4965"
CHANNELS = tuple(f"{f}{k}" for f in ("Thumb", "Fore", "Mid", "Ring", "Little") for k in (1, 2, 3, 4)) + (
    "Palm",
)


def _name(mask) -> str:
    on = [c for c, b in zip(CHANNELS, mask) if b]
    return "A0" if not on else "A21" if len(on) == len(CHANNELS) else f"A21[{','.join(on)}]"


def write_csv(path: Path, n_rows: int, seeds_per_config: int, seed: int = 0) -> int:
    """A runs CSV of ``n_rows`` rows; returns the number of distinct configurations."""
    rng = np.random.default_rng(seed)
    n_cfg = n_rows // seeds_per_config
    masks = rng.integers(0, 2, (n_cfg, len(CHANNELS))).astype(bool)
    beta = np.r_[np.linspace(0.04, 0.0, 11), -np.linspace(0.0, 0.02, 10)]
    base = 0.3 + masks @ beta
    names = [_name(m) for m in masks]
    with path.open("w") as fh:
        fh.write("task,config,seed,success\n")
        for s in range(seeds_per_config):
            succ = np.clip(base + rng.normal(0, 0.05, n_cfg), 0.0, 1.0)
            for name, v in zip(names, succ):
                fh.write(f'block,"{name}",{s},{v:.4f}\n')
    return len(set(names))


def run_cli(python: str, src: Path, args: list[str], timeout: float) -> dict:
    env = dict(os.environ, PYTHONPATH=str(src), PYTHONHASHSEED="0")
    cmd = [python, "-m", "tactopt.cli", *args]
    load = os.getloadavg()
    r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    try:
        p = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=timeout)
        finished, rc, err = True, p.returncode, p.stderr.strip().splitlines()[-1:] if p.returncode else []
    except subprocess.TimeoutExpired:
        finished, rc, err = False, None, [f"stopped after {timeout:g} s"]
    wall = time.perf_counter() - t0
    r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (r1.ru_utime - r0.ru_utime) + (r1.ru_stime - r0.ru_stime)
    return {
        "argv": ["python", "-m", "tactopt.cli", *args],
        "finished": finished,
        "returncode": rc,
        "error": err[0] if err else None,
        "wall_s": round(wall, 3),
        "cpu_s": round(cpu, 3) if finished else None,
        "loadavg_before": [round(x, 2) for x in load],
    }


def git(*args: str) -> str:
    return subprocess.run(["git", *args], cwd=ROOT, capture_output=True, text=True, check=True).stdout.strip()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[1000, 10_000, 100_000])
    ap.add_argument("--seeds-per-config", type=int, default=5)
    ap.add_argument("--baseline", default=DEFAULT_BASELINE, help="git revision of the old code")
    ap.add_argument("--old-max-rows", type=int, default=10_000, help="largest size to run the old code at")
    ap.add_argument("--timeout", type=float, default=600.0, help="seconds before a run is stopped")
    ap.add_argument("--out", type=Path, default=OUT)
    a = ap.parse_args()

    head = git("rev-parse", "HEAD")
    base = git("rev-parse", a.baseline)
    dirty = git("status", "--porcelain", "--", "src/tactopt/analysis", "src/tactopt/cli")
    results = []
    t_start = time.time()
    with tempfile.TemporaryDirectory(prefix="bench_scale_") as tmp:
        tmp = Path(tmp)
        old_tree = tmp / "old"
        git("worktree", "add", "--detach", str(old_tree), base)
        try:
            files = []
            for n in a.sizes:
                p = tmp / f"runs_{n}.csv"
                files.append((n, a.seeds_per_config, p, write_csv(p, n, a.seeds_per_config)))
            n_max = max(a.sizes)
            p = tmp / f"runs_{n_max}_distinct.csv"
            files.append((n_max, 1, p, write_csv(p, n_max, 1, seed=1)))
            for n, spc, p, n_cfg in files:
                for command in ("suggest", "importance"):
                    for code, src in (("new", ROOT / "src"), ("old", old_tree / "src")):
                        if code == "old" and n > a.old_max_rows:
                            continue
                        r = run_cli(sys.executable, src, [command, "--runs", str(p)], a.timeout)
                        r["argv"] = [x if x != str(p) else p.name for x in r["argv"]]
                        results.append(
                            {
                                "command": command,
                                "code": code,
                                "rows": n,
                                "seeds_per_config": spc,
                                "configs": n_cfg,
                                **r,
                            }
                        )
                        print(
                            f"{command:10s} {code:3s} rows={n:>7d} configs={n_cfg:>7d} "
                            f"wall={r['wall_s']:8.2f}s cpu={r['cpu_s']}s finished={r['finished']} "
                            f"load={r['loadavg_before'][0]:.2f}",
                            flush=True,
                        )
        finally:
            git("worktree", "remove", "--force", str(old_tree))
    data = {
        "benchmark": "scale: tactopt suggest / importance on large runs CSVs (issue 8 item 10)",
        "command": [Path(sys.executable).name, *sys.argv],
        "git_commit": head,
        "tree_dirty_in_measured_paths": bool(dirty),
        "baseline_commit": base,
        "cpu_count": os.cpu_count(),
        "loadavg_start": None,
        "loadavg_end": [round(x, 2) for x in os.getloadavg()],
        "machine": {"python": platform.python_version(), "platform": platform.platform()},
        "timeout_s": a.timeout,
        "old_max_rows": a.old_max_rows,
        "defaults": "suggest: default strategy and max_evals, --n 1; importance: --n-bootstrap 200",
        "wall_s_total": round(time.time() - t_start, 1),
        "results": results,
    }
    data["loadavg_start"] = results[0]["loadavg_before"] if results else None
    a.out.parent.mkdir(parents=True, exist_ok=True)
    a.out.write_text(json.dumps(data, indent=2) + "\n")
    print(f"wrote {a.out}")


if __name__ == "__main__":
    main()
