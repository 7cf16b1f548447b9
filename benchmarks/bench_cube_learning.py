"""Learning check of the four-fingered hands (issue 12 item 6): the all-sensor config learns.

Run from the repository root, in resumable parts (each part reads what the store holds)::

    # 1. the all-sensor configuration (A17) on each hand's cube task
    .venv/bin/python benchmarks/bench_cube_learning.py train --task allegro-cube --store results/hands.db
    .venv/bin/python benchmarks/bench_cube_learning.py train --task leap-cube --store results/hands.db
    # 2. the curves and final success of both, and the untrained baselines, into the JSON
    .venv/bin/python benchmarks/bench_cube_learning.py summary --store results/hands.db
    # a second seed: the same three commands with --seed 1 (its summary goes beside the
    # first seed's, under "summary_seed"; "by_seed" lists every seed's verdict per hand)

``train`` trains the spec ``tactopt train --task T --config A17 --seed S --budget B`` makes
(through :func:`tactopt.runner.train_one`), so a run the CLI already trained into the store has
the same key and is read back, not redone. ``summary`` writes
``benchmarks/results/cube_learning.json`` (``--out``): per hand the run key and state, the
test success and time of every epoch (a run still training gives its epochs so far), the final
success (mean over the evaluation epochs), the mean evaluation success, the last test success,
env steps and wall time; and, measured in the same call on the same episodes' settings (the
budget's episode length, the task's goals), the success of two policies that learn nothing:
zero actions (the hand holds its home pose) and uniform random actions. ``learns`` says
whether the final success is above the better baseline by more than two standard errors of
the difference (binomial, over the episodes each was measured on).

Every file records the command line, the commit and ``os.getloadavg()`` before and after each
part (:mod:`benchmarks._meta`).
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

OUT = Path("benchmarks/results/cube_learning.json")
TASKS = ("allegro-cube", "leap-cube")


def _read(out: Path) -> dict:
    return json.loads(out.read_text()) if out.exists() else {"benchmark": __doc__.splitlines()[0]}


def _write(out: Path, d: dict) -> None:
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_suffix(".tmp")
    tmp.write_text(json.dumps(d, indent=1) + "\n")
    tmp.replace(out)


class _locked:
    """An exclusive lock next to the result file: two parts may run at once (one per hand)."""

    def __init__(self, out: Path):
        self.path = Path(str(out) + ".lock")

    def __enter__(self):
        import fcntl

        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.f = open(self.path, "w")  # noqa: SIM115  (held until __exit__)
        fcntl.flock(self.f, fcntl.LOCK_EX)
        return self

    def __exit__(self, *exc):
        self.f.close()
        self.path.unlink(missing_ok=True)


def _config(task: str) -> str:
    """The hand's all-sensor configuration (``A17`` on Allegro and LEAP)."""
    from tactopt.envs.tasks import task_hand

    return task_hand(task).base_config


def _spec(task: str, seed: int, budget: str):
    from tactopt.runner import make_spec

    return make_spec(task, _config(task), seed, budget)


def _supersede(d: dict, part: str, name: str, entry: dict) -> None:
    """Write ``entry`` as ``d[part]``'s ``name`` (a summary's under its "hands"); an entry there
    for another run key (a revised hand model's runs have new keys) moves to
    ``d["superseded"][part + "/" + name + "/" + old key]`` with the header of the call that
    wrote it, so a model's history stays in the file."""
    holder = d.get(part, {})
    old_parent = {k: v for k, v in holder.items() if k != "hands"} if part == "summary" else {}
    old = holder.get("hands", {}).get(name) if part == "summary" else holder.get(name)
    if old is not None and old.get("key") != entry.get("key"):
        d.setdefault("superseded", {})[f"{part}/{name}/{old.get('key')}"] = (
            {**old, "written_by": old_parent} if old_parent else old
        )
    if part != "summary":
        d.setdefault(part, {})[name] = entry


def part_train(a) -> None:
    from tactopt.runner import RunOptions, train_one
    from tactopt.store import RunState, open_store

    st = open_store(a.store)
    spec = _spec(a.task, a.seed, a.budget)
    load0, t0 = _meta.loadavg(), time.time()
    rec = st.get(spec.key)
    trained = rec is None or rec.state is not RunState.COMPLETE
    if trained:
        options = RunOptions(env_procs=a.env_procs, tensorboard=False)
        rec = train_one(a.task, _config(a.task), a.seed, a.budget, st, options)
    entry = {
        "command": _meta.command(),
        "commit": _meta.commit(),
        "key": spec.key,
        "budget": a.budget,
        "state": rec.state.value,
        "trained_in_this_call": trained and rec.state is RunState.COMPLETE,
        "wall_s_this_call": round(time.time() - t0, 3),
        "loadavg_before": load0,
        "loadavg_after": _meta.loadavg(),
    }
    with _locked(a.out):
        d = _read(a.out)
        _supersede(d, "train", f"{a.task}/seed{a.seed}", entry)
        _write(a.out, d)
    print(json.dumps(entry, indent=1))


def _curve(st, key: str) -> dict:
    eps = st.epochs(key)
    return {
        "epoch": [e.get("epoch") for e in eps],
        "test_success": [e.get("test_success") for e in eps],
        "epoch_time_s": [e.get("epoch_time") for e in eps],
        "env_steps": [e.get("env_steps") for e in eps],
    }


def _baselines(task: str, budget: str, episodes: int, seed: int) -> dict:
    """Final-step success of zero and of uniform random actions: what a policy that learns
    nothing gets, on the episodes the run is tested on (the budget's length, fresh goals)."""
    from tactopt.training import get_budget
    from tactopt.training.collect import EnvPool

    b = get_budget(budget)
    n_envs = min(episodes, 10)
    seeds = np.random.default_rng(seed).integers(0, 2**31 - 1, size=episodes)
    rng = np.random.default_rng(seed + 1)
    out = {"episodes": episodes, "max_episode_steps": b.max_episode_steps}
    with EnvPool(task, _config(task), n_envs, max_episode_steps=b.max_episode_steps) as pool:
        out["horizon"] = pool.horizon
        policies = {
            "zero_actions": lambda o, g: np.zeros((len(o), pool.act_dim), np.float32),
            "random_actions": lambda o, g: rng.uniform(-1, 1, (len(o), pool.act_dim)).astype(np.float32),
        }
        for name, policy in policies.items():
            t0 = time.time()
            success = pool.episodes(policy, seeds)
            out[name] = {"success": float(np.mean(success)), "wall_s": round(time.time() - t0, 3)}
    return out


def _se(p: float, n: int) -> float:
    return float(np.sqrt(p * (1.0 - p) / n))


def _learns(entry: dict) -> dict:
    """Final success against the better baseline: above it by more than two standard errors
    of the difference (binomial, over the episodes each was measured on)?"""
    b = entry["baseline"]
    name = max(("zero_actions", "random_actions"), key=lambda k: b[k]["success"])
    p_b, n_b = b[name]["success"], b["episodes"]
    p_f, n_f = entry["final_success"], entry["eval_epochs"] * (entry["eval_episodes_per_epoch"] or 1)
    diff, se = p_f - p_b, float(np.hypot(_se(p_f, n_f), _se(p_b, n_b)))
    return {
        "baseline": name,
        "difference": diff,
        "se_difference": se,
        "episodes_final": n_f,
        "learns": bool(diff > 2 * se),
    }


def part_summary(a) -> None:
    from tactopt.store import open_store

    if not Path(a.store).is_file():
        _fail(f"--store {a.store!r}: no such store file")
    st = open_store(a.store)
    head = _meta.header(torch_threads=1)
    load0 = _meta.loadavg()
    hands = {}
    for task in a.tasks:
        spec = _spec(task, a.seed, a.budget)
        rec = st.get(spec.key)
        entry = {
            "task": task,
            "config": spec.config,
            "seed": a.seed,
            "budget": a.budget,
            "key": spec.key,
            "state": None if rec is None else rec.state.value,
        }
        if rec is not None:
            entry["curve"] = _curve(st, spec.key)
            res = rec.result or {}
            evals = res.get("eval_successes")
            entry.update(
                final_success=res.get("final_success"),
                eval_success_mean=float(np.mean(evals)) if evals else None,
                eval_epochs=len(evals) if evals else None,
                eval_episodes_per_epoch=res.get("eval_episodes"),
                last_test_success=res.get("last_test_success"),
                env_steps=res.get("env_steps"),
                grad_steps=res.get("grad_steps"),
                wall_time_s=res.get("wall_time_s"),
                horizon=res.get("horizon"),
            )
        entry["baseline"] = _baselines(task, a.budget, a.baseline_episodes, a.seed)
        if entry.get("final_success") is not None and entry.get("eval_epochs"):
            entry["learns"] = _learns(entry)
        hands[spec.params.get("hand", task)] = entry
    summary = {
        **head,
        "store": str(a.store),
        "hands": hands,
        "loadavg_before": load0,
        "loadavg_after": _meta.loadavg(),
    }
    with _locked(a.out):
        d = _read(a.out)
        if a.seed == 0:  # the first seed's summary, where the file always kept it
            for h, e in hands.items():
                _supersede(d, "summary", h, e)
            d["summary"] = summary
        else:  # further seeds beside it, one summary each
            d.setdefault("summary_seed", {})[str(a.seed)] = summary
        d["by_seed"] = _by_seed(d)
        _write(a.out, d)
    short = {
        h: {k: e.get(k) for k in ("state", "final_success", "eval_success_mean")}
        | {"learns": (e.get("learns") or {}).get("learns")}
        | {"baseline_zero": e["baseline"]["zero_actions"]["success"]}
        | {"baseline_random": e["baseline"]["random_actions"]["success"]}
        for h, e in hands.items()
    }
    print(json.dumps(short, indent=1))


def _by_seed(d: dict) -> dict:
    """Per hand, per seed: final success, the better baseline and whether it learns."""
    out: dict = {}
    summaries = [d.get("summary", {}), *d.get("summary_seed", {}).values()]
    for summ in summaries:
        for h, e in summ.get("hands", {}).items():
            learns = e.get("learns") or {}
            out.setdefault(h, {})[str(e.get("seed"))] = {
                "key": e.get("key"),
                "final_success": e.get("final_success"),
                "baseline": learns.get("baseline"),
                "difference": learns.get("difference"),
                "se_difference": learns.get("se_difference"),
                "learns": learns.get("learns"),
            }
    return out


def _fail(msg: str) -> None:
    print(f"error: {msg}", file=sys.stderr)
    sys.exit(2)


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="part", required=True)
    t = sub.add_parser("train", help="train (or read back) the all-sensor run of one hand's cube task")
    t.add_argument("--task", required=True, help=f"one of {', '.join(TASKS)}")
    t.add_argument("--env-procs", type=int, default=1)
    s = sub.add_parser("summary", help="curves, final success and untrained baselines into the JSON")
    s.add_argument("--tasks", default=",".join(TASKS), help="comma-separated (default: both hands)")
    s.add_argument("--baseline-episodes", type=int, default=100)
    for q in (t, s):
        q.add_argument("--store", required=True)
        q.add_argument("--seed", type=int, default=0)
        q.add_argument("--budget", default="quick")
        q.add_argument("--out", type=Path, default=OUT)
    a = p.parse_args(argv)
    if a.seed < 0:
        _fail(f"--seed {a.seed}: give a non-negative integer")
    from tactopt.training import BudgetError, get_budget

    try:
        get_budget(a.budget)
    except BudgetError as e:
        _fail(f"--budget: {e}")
    if a.part == "train":
        if a.task not in TASKS:
            _fail(f"--task {a.task!r}: choose one of {list(TASKS)}")
        if a.env_procs < 1:
            _fail(f"--env-procs {a.env_procs}: give a positive number")
        part_train(a)
    else:
        a.tasks = [x.strip() for x in a.tasks.split(",") if x.strip()]
        bad = [x for x in a.tasks if x not in TASKS]
        if bad or not a.tasks:
            _fail(f"--tasks {','.join(a.tasks)!r}: unknown task(s) {bad}; choose from {list(TASKS)}")
        if a.baseline_episodes < 1:
            _fail(f"--baseline-episodes {a.baseline_episodes}: give a positive number")
        part_summary(a)


if __name__ == "__main__":
    main()
