"""benchmarks/bench_reproduce.py: shared runs and amortized evaluations of two stores, compared."""

from tactopt.store import RunSpec, open_store


def _run(store, spec, tests, evals, final):
    rec = store.submit(spec)
    assert store.claim(rec.key, "test")
    for i, t in enumerate(tests):
        store.log_epoch(rec.key, i, {"test_success": t, "train_success": t / 2})
    store.complete(rec.key, {"final_success": final, "eval_successes": evals})
    return rec.key


def _eval(store, config, successes):
    spec = RunSpec("block-rotate-z", config, 0, "quick", evaluator="amortized", params={"c": config})
    rec = store.submit(spec)
    assert store.claim(rec.key, "test")
    result = {"source_key": "src", "episode_seed": 0, "episodes": len(successes), "successes": successes}
    store.complete(rec.key, {**result, "final_success": sum(successes) / len(successes)})


def test_identical_and_differing_runs_and_evaluations(load_benchmark, tmp_path):
    bench = load_benchmark("bench_reproduce")
    a, b = open_store(tmp_path / "a.db"), open_store(tmp_path / "b.db")
    same = RunSpec("block-rotate-z", "A21", 0, "quick")
    other = RunSpec("block-rotate-z", "A0", 0, "quick")
    key = _run(a, same, [0.0, 0.1], [0.3, 0.4], 0.35)
    _run(b, same, [0.0, 0.1], [0.3, 0.4], 0.35)
    key2 = _run(a, other, [0.0, 0.2], [0.3], 0.3)
    _run(b, other, [0.0, 0.3], [0.3], 0.3)  # one epoch differs
    _run(a, RunSpec("block-rotate-z", "A92", 0, "quick"), [0.1], [0.5], 0.5)  # in one store only
    _eval(a, "A21", [1, 0, 1, 1])
    _eval(b, "A21", [1, 0, 1, 1])
    _eval(a, "A0", [1, 0, 0, 1])
    _eval(b, "A0", [0, 0, 1, 1])
    out = bench.compare_stores(a, b)
    runs = {r["key"]: r for r in out["shared_runs"]}
    assert set(runs) == {key, key2}
    assert (
        runs[key]["test_success_equal"]
        and runs[key]["train_success_equal"]
        and runs[key]["eval_successes_equal"]
    )
    assert not runs[key2]["test_success_equal"] and not runs[key2]["train_success_equal"]
    assert runs[key2]["eval_successes_equal"] and runs[key2]["epochs"] == [2, 2]
    ev = {e["config"]: e for e in out["shared_evaluations"]}
    assert ev["A21"]["episodes_differing"] == 0 and ev["A0"]["episodes_differing"] == 2
    assert out["n_evaluations_differing"] == 1 and out["max_episodes_differing"] == 2
