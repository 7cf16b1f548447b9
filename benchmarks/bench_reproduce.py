"""Does a run reproduce? The runs and amortized evaluations two stores share, compared.

Run from the repository root::

    .venv/bin/python benchmarks/bench_reproduce.py --store A.db --other B.db [--out F]
    # writes benchmarks/results/reproduce.json

A run's key is a hash of everything that defines it, so the same key in two stores means the
same training asked for twice, e.g. by `make demo` in a fresh clone and by
``bench_conditioned.py`` in another store. For every complete training run in both: are its
per-epoch test and train successes and its evaluation epochs equal? For every amortized
evaluation of the same configuration from the same source run: in how many of its episodes do
the two successes differ? Nothing is trained; both stores are only read.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import _meta  # noqa: E402  (benchmarks/ is not a package)

from tactopt.store import RunState, open_store  # noqa: E402


def _complete(store, evaluator: str) -> dict:
    return {r.key: r for r in store.runs(state=RunState.COMPLETE) if r.spec.evaluator == evaluator}


def _col(epochs, name: str) -> list:
    return [e.get(name) for e in epochs]


def compare_stores(a, b) -> dict:
    """The shared training runs and amortized evaluations of stores ``a`` and ``b``, compared."""
    runs = []
    ra, rb = _complete(a, "rl"), _complete(b, "rl")
    for key in sorted(set(ra) & set(rb)):
        ea, eb = a.epochs(key), b.epochs(key)
        runs.append(
            {
                "key": key,
                "config": ra[key].spec.config,
                "epochs": [len(ea), len(eb)],
                "test_success_equal": _col(ea, "test_success") == _col(eb, "test_success"),
                "train_success_equal": _col(ea, "train_success") == _col(eb, "train_success"),
                "eval_successes_equal": ra[key].result.get("eval_successes")
                == rb[key].result.get("eval_successes"),
                "final_success": [ra[key].result.get("final_success"), rb[key].result.get("final_success")],
            }
        )

    def by_config(store):
        return {
            (r.spec.config, r.result["source_key"], r.result["episode_seed"], r.result["episodes"]): r.result
            for r in _complete(store, "amortized").values()
        }

    aa, ab = by_config(a), by_config(b)
    evals = []
    for k in sorted(set(aa) & set(ab)):
        sa, sb = aa[k]["successes"], ab[k]["successes"]
        evals.append(
            {
                "config": k[0],
                "source_key": k[1],
                "episodes": len(sa),
                "episodes_differing": sum(x != y for x, y in zip(sa, sb)),
                "success": [aa[k]["final_success"], ab[k]["final_success"]],
            }
        )
    return {
        "shared_runs": runs,
        "shared_evaluations": evals,
        "n_evaluations_differing": sum(e["episodes_differing"] > 0 for e in evals),
        "max_episodes_differing": max((e["episodes_differing"] for e in evals), default=0),
    }


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--store", required=True, help="One store (e.g. the fresh clone's results/demo.db).")
    ap.add_argument("--other", required=True, help="The store to compare it with.")
    ap.add_argument("--out", default="benchmarks/results/reproduce.json")
    args = ap.parse_args(argv)
    for p in (args.store, args.other):
        if not Path(p).exists():
            ap.error(f"store {p} does not exist")
    res = {**_meta.header(), "stores": [args.store, args.other]}
    res.update(compare_stores(open_store(args.store), open_store(args.other)))
    res["loadavg_after"] = _meta.loadavg()
    _meta.write_json(args.out, res)
    for r in res["shared_runs"]:
        same = r["test_success_equal"] and r["train_success_equal"] and r["eval_successes_equal"]
        print(
            f"run {r['key']} ({r['config']}): {'identical' if same else 'DIFFERS'}; final {r['final_success']}"
        )
    print(
        f"{len(res['shared_evaluations'])} shared amortized evaluations, {res['n_evaluations_differing']} differ "
        f"(at most {res['max_episodes_differing']} episodes); wrote {args.out}"
    )
    return res


if __name__ == "__main__":
    main()
