"""How the readers of user files scale with their input: linear, and capped (issue 23).

Times each reader on inputs of growing size and reports the time per input byte and per
unit (row, comma, configuration ...), so that linear scaling shows as a flat time per byte:
``ratio`` is the time per byte at the largest size over that at the smallest (about 1 for a
linear reader, the size factor for a quadratic one; a constant start-up cost makes it fall
below 1). Cases:

* ``csv_rows``: a valid runs CSV of 1k, 10k, 100k rows (``read_runs_csv``);
* ``csv_commas``: one row ``A21[Thumb2,Thumb2,...]`` of 10**3 .. 10**6 unquoted commas (the
  config names a channel twice: an error; the largest row passes the row cap, another error);
* ``csv_field``: one quoted field of 10 kB .. 10 MB (past csv's field limit of 131072: an
  error naming the line);
* ``plan_configs`` / ``plan_seeds``: a plan (``load_plan``, its cap on the number of runs
  lifted) of many distinct configurations (21-character masks) or many seeds;
* ``config_channels``: a config file ``base = "A21"`` whose channel list repeats a channel
  10**3 .. 10**6 times (``load_config_file``; an error);
* ``cost_keys``: a cost file of many unknown channel names (``CostModel.from_file``; an error).

Each time is the best of ``--repeats`` calls (3; ``--quick``: 1 call and the smaller
sizes). Where a reader refuses the input the case records the message's length: every
message quotes at most about 80 characters of a value. The hand spec reader is left out: a
load compiles its MuJoCo model, which dominates any spec file's parsing.

Writes ``benchmarks/results/reader_scaling.json`` (``--out``).

Usage: ``python benchmarks/bench_reader_scaling.py [--quick] [--repeats 3] [--out FILE]``
"""

from __future__ import annotations

import argparse
import inspect
import os
import platform
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import _meta  # noqa: E402  (benchmarks/ is not a package)

from tactopt.analysis.costgap import CostModel  # noqa: E402
from tactopt.analysis.csvio import read_runs_csv  # noqa: E402
from tactopt.configs import A21_CHANNELS, load_config_file  # noqa: E402
from tactopt.errors import TactoptError  # noqa: E402
from tactopt.runner.plan import load_plan  # noqa: E402


def load_plan_uncapped(path):
    """``load_plan`` without its cap on the number of runs (where it has one), so that a large
    plan is validated in full rather than refused for its size."""
    if "max_runs" in inspect.signature(load_plan).parameters:
        return load_plan(path, max_runs=None)
    return load_plan(path)


def _mask(i: int) -> str:
    """The 21-character mask of the integer ``i`` (distinct for distinct ``i`` < 2**21)."""
    return format(i, "021b")


def csv_rows(n: int) -> tuple[str, str]:
    cfgs = ["A21", "A0", "A21[Thumb2,Ring2]", "A21[Palm]", _mask(12345)]
    body = "".join(f'"{cfgs[i % 5]}",{(i % 100) / 100},{i % 7},block\n' for i in range(n))
    return ".csv", "config,success,seed,task\n" + body


def csv_commas(n: int) -> tuple[str, str]:
    return ".csv", "config,success\nA21[" + "Thumb2," * n + "Thumb2],0.5\n"


def csv_field(n: int) -> tuple[str, str]:
    return ".csv", 'config,success\n"' + "x" * n + '",0.5\n'


def _toml_list(items) -> str:
    return "[" + ", ".join(f'"{x}"' if isinstance(x, str) else str(x) for x in items) + "]"


def plan_configs(n: int) -> tuple[str, str]:
    configs = _toml_list(_mask(i) for i in range(n))
    return ".toml", f'tasks = ["block-rotate-z"]\nconfigs = {configs}\nseeds = [0]\nbudget = "smoke"\n'


def plan_seeds(n: int) -> tuple[str, str]:
    return (
        ".toml",
        f'tasks = ["block-rotate-z"]\nconfigs = ["A21", "A0"]\nseeds = {_toml_list(range(n))}\nbudget = "smoke"\n',
    )


def config_channels(n: int) -> tuple[str, str]:
    return ".toml", f'name = "big"\nbase = "A21"\nchannels = {_toml_list(["Thumb2"] * n)}\n'


def cost_keys(n: int) -> tuple[str, str]:
    return ".toml", "[costs]\n" + "".join(f"Chan{i} = 1.0\n" for i in range(n)) + f"{A21_CHANNELS[0]} = 2.0\n"


#: name -> (builder, reader, unit, sizes, quick sizes)
CASES: dict[str, tuple[Callable[[int], tuple[str, str]], Callable, str, list[int], list[int]]] = {
    "csv_rows": (csv_rows, read_runs_csv, "row", [1_000, 10_000, 100_000], [1_000, 10_000]),
    "csv_commas": (csv_commas, read_runs_csv, "comma", [10**3, 10**4, 10**5, 10**6], [10**3, 10**4, 10**5]),
    "csv_field": (
        csv_field,
        read_runs_csv,
        "byte",
        [10_000, 100_000, 1_000_000, 10_000_000],
        [10_000, 100_000, 1_000_000],
    ),
    "plan_configs": (plan_configs, load_plan_uncapped, "configuration", [100, 1_000, 5_000], [100, 1_000]),
    "plan_seeds": (plan_seeds, load_plan_uncapped, "seed", [1_000, 10_000, 100_000], [1_000, 10_000]),
    "config_channels": (
        config_channels,
        load_config_file,
        "channel",
        [10**3, 10**4, 10**5, 10**6],
        [10**3, 10**4, 10**5],
    ),
    "cost_keys": (cost_keys, CostModel.from_file, "key", [1_000, 10_000, 100_000], [1_000, 10_000]),
}


def outcome(result) -> str:
    if isinstance(result, TactoptError):
        return "error"
    try:
        return f"read ({len(result)} rows)"
    except TypeError:
        return f"read ({type(result).__name__})"


def time_case(name: str, folder: Path, repeats: int, quick: bool) -> dict:
    build, reader, unit, sizes, quick_sizes = CASES[name]
    suffix, text = build(quick_sizes[0])  # warm up (lazy imports, the Shadow Hand's sensors): untimed
    (folder / f"warm{suffix}").write_text(text)
    try:
        reader(folder / f"warm{suffix}")
    except TactoptError:
        pass
    points = []
    for n in quick_sizes if quick else sizes:
        suffix, text = build(n)
        path = folder / f"{name}_{n}{suffix}"
        path.write_text(text)
        n_bytes = path.stat().st_size
        best, result = float("inf"), None
        for _ in range(repeats):
            t0 = time.perf_counter()
            try:
                result = reader(path)
            except TactoptError as e:
                result = e
            best = min(best, time.perf_counter() - t0)
        point = {
            "size": n,
            "unit": unit,
            "bytes": n_bytes,
            "seconds": round(best, 6),
            "ns_per_byte": round(1e9 * best / n_bytes, 2),
            f"us_per_{unit}": round(1e6 * best / n, 3),
            "outcome": outcome(result),
        }
        if isinstance(result, TactoptError):
            point["message_chars"] = len(str(result))
            point["message"] = str(result).replace(str(folder), "DIR")
        points.append(point)
        path.unlink()
        print(
            f"{name:16s} {n:>10} {unit}s {n_bytes:>10} B  {best:8.4f} s  {point['ns_per_byte']:8.2f} ns/B"
            f"  {point['outcome']}",
            file=sys.stderr,
        )
    per_byte = [p["ns_per_byte"] for p in points]
    return {
        "unit": unit,
        "reader": f"{reader.__module__}.{reader.__qualname__}",
        "points": points,
        "size_factor": points[-1]["size"] / points[0]["size"],
        "ratio": round(per_byte[-1] / per_byte[0], 3),
        "ratio_meaning": "ns per byte at the largest size / at the smallest (1: linear)",
    }


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="the smaller sizes, 1 call each (a smoke run)")
    ap.add_argument(
        "--repeats", type=int, default=None, help="calls per input, best kept (default 3; --quick 1)"
    )
    ap.add_argument("--cases", nargs="*", default=list(CASES), choices=list(CASES))
    ap.add_argument("--out", default=str(Path(__file__).parent / "results" / "reader_scaling.json"))
    args = ap.parse_args(argv)
    repeats = args.repeats or (1 if args.quick else 3)
    t0, load0, commit = time.perf_counter(), _meta.loadavg(), _meta.commit()
    cases = {}
    with tempfile.TemporaryDirectory(prefix="reader-scaling-") as tmp:
        for name in args.cases:
            cases[name] = time_case(name, Path(tmp), repeats, args.quick)
    out = {
        "benchmark": "reader scaling: time per input byte at growing sizes (issue 23)",
        "command": _meta.command(),
        "commit": commit,
        "machine": {
            "cpu": _meta.cpu_model(),
            "cores": os.cpu_count(),
            "platform": platform.platform(),
            "python": platform.python_version(),
        },
        "loadavg_start": load0,
        "loadavg_end": _meta.loadavg(),
        "wall_s": round(time.perf_counter() - t0, 1),
        "quick": args.quick,
        "repeats": repeats,
        "cases": cases,
    }
    _meta.write_json(args.out, out)
    for name, c in cases.items():
        print(f"{name:16s} ratio {c['ratio']:6.3f} over a size factor of {c['size_factor']:g}")
    return out


if __name__ == "__main__":
    main()
