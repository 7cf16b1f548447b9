"""Training and policies: `train`, `run` (a plan), `runs` (the store's list), `evaluate` and
`robustness` of a trained policy.
"""

from __future__ import annotations

import json
from pathlib import Path

import typer

from tactopt.cli.options import (
    BUDGET_HELP,
    EXECUTOR_HELP,
    TASK_HELP,
    DeviceOpt,
    EvaluatorKind,
    Format,
    ReadStoreOpt,
    RunsPerGpuOpt,
    StepperOpt,
    StoreOpt,
    UsageError,
    _open_existing_store,
    _open_store,
    app,
    err,
    out,
)
from tactopt.report.text import print_record, print_robustness, runs_table
from tactopt.store.base import RunState


@app.command(epilog="details: docs/cli.md#train")
def train(
    task: str = typer.Option(
        "block", metavar="TASK", help=f"Task ({TASK_HELP}) or a hand spec NAME.toml (its cube task)."
    ),
    config: str = typer.Option(
        "A21",
        metavar="CONFIG",
        help="A92, A62, A39, A29, A21, A0, a subset, a mask or a .toml/.json file.",
    ),
    seed: int = typer.Option(0, min=0, metavar="N", help="Random seed."),
    budget: str = typer.Option("quick", metavar="BUDGET", help=f"Budget preset: {BUDGET_HELP}."),
    store: str = StoreOpt,
    env_procs: int | None = typer.Option(
        None, min=1, metavar="N", help="Env processes for parallel collection (default: cores)."
    ),
    tensorboard: bool = typer.Option(True, help="TensorBoard logs next to the checkpoints."),
    device: str = DeviceOpt,
    stepper: str = StepperOpt,
    conditioned: bool = typer.Option(
        False,
        "--conditioned",
        help="One policy for every subset of --config: it sees which channels are present.",
    ),
    mask_dist: str = typer.Option(
        "keep-p",
        "--mask-dist",
        metavar="DIST",
        help="With --conditioned: keep-p, keep-p:LOW:HIGH, uniform or list:CFG;...",
    ),
):
    """Train one DDPG+HER policy into the store.

    One (task, configuration, seed, budget). Resumes from the last checkpoint if the run
    was interrupted; a complete run is not redone."""
    from tactopt.runner import RunOptions, make_spec, run_spec

    # every value read and checked into the spec (a hand spec task registered, the
    # configuration read as the task's hand's): the store is untouched until then
    options = RunOptions(
        env_procs=env_procs, tensorboard=tensorboard, progress=True, device=device, stepper=stepper
    )
    spec = make_spec(task, config, seed, budget, conditioning=mask_dist if conditioned else None)
    rec = run_spec(spec, _open_store(store), options)
    print_record(rec)
    if rec.state.value != "complete":
        raise typer.Exit(1)


@app.command("run", epilog="details (a plan file): docs/cli.md#run")
def run_cmd(
    plan: Path = typer.Argument(..., help="Plan file (TOML): tasks, configs, seeds, budget."),
    store: str = StoreOpt,
    executor: str = typer.Option("pool", metavar="NAME", help=f"Where runs execute: {EXECUTOR_HELP}."),
    jobs: int | None = typer.Option(
        None, "--jobs", "-j", min=1, metavar="N", help="Runs at once (default: cores)."
    ),
    address: str | None = typer.Option(
        None, metavar="ADDR", help="Ray: 'auto' or HOST:PORT of a running cluster (default: start one)."
    ),
    max_runs: int | None = typer.Option(
        None, min=1, metavar="N", help="Refuse a plan of more runs than this (default 1,000)."
    ),
    device: str = DeviceOpt,
    runs_per_gpu: int = RunsPerGpuOpt,
    stepper: str = StepperOpt,
):
    """Run a plan of training runs into the store.

    A plan is tasks x configurations x seeds at one budget. Complete runs are skipped,
    interrupted ones resumed; a failing run is recorded with its traceback while the
    others go on."""
    from tactopt.runner import RunOptions, load_plan, run_plan

    # plan (its configurations and budget resolved once) and options validated before the
    # store is touched
    p = load_plan(plan, **({} if max_runs is None else {"max_runs": max_runs}))
    options = RunOptions(
        executor=executor,
        jobs=jobs,
        address=address,
        progress=True,
        device=device,
        runs_per_gpu=runs_per_gpu,
        stepper=stepper,
    )
    recs = run_plan(p, _open_store(store), options)
    states = [r.state.value for r in recs]
    out.print(
        f"{p.name}: {states.count('complete')}/{len(recs)} complete, {states.count('failed')} failed; store: {store}"
    )
    for r in recs:
        if r.state.value == "failed":
            print_record(r)
    if states.count("complete") != len(recs):
        raise typer.Exit(1)


@app.command(epilog="details: docs/cli.md#runs")
def runs(
    store: str = ReadStoreOpt,
    state: RunState | None = typer.Option(None, help="Only runs in this state."),
    task: str | None = typer.Option(None, metavar="TASK", help=f"Only runs of this task ({TASK_HELP})."),
    evaluator: EvaluatorKind | None = typer.Option(None, help="Only runs of this evaluator."),
    fmt: Format = typer.Option(Format.table, "--format", help="A table or JSON."),
):
    """List the store's runs with their states, epochs and success.

    The table fits 80 columns; `success` is the final success of a complete run, else the
    last test success; the JSON output has every column."""
    from tactopt.envs import resolve_task
    from tactopt.runner import list_runs

    if task is not None:
        resolve_task(task)
    df = list_runs(
        _open_existing_store(store),
        state=state.value if state else None,
        task=task,
        evaluator=evaluator.value if evaluator else None,
    )
    if fmt is Format.json:
        print(df.to_json(orient="records", indent=2))
        return
    if df.empty:
        out.print("no runs")
        return
    out.print(runs_table(df, store))


MAX_EVAL_EPISODES = 100_000


@app.command(epilog="details: docs/cli.md#evaluate")
def evaluate(
    run: str = typer.Argument(
        ...,
        help="Run key or a unique prefix of at least 4 characters (see `tactopt runs`), or a "
        "policy.pt / checkpoint.pt file.",
    ),
    task: str | None = typer.Option(
        None,
        metavar="TASK",
        help=f"Task to evaluate on (default: the run's own; {TASK_HELP}).",
    ),
    episodes: int = typer.Option(
        100, min=1, max=MAX_EVAL_EPISODES, metavar="N", help="Deterministic episodes."
    ),
    seed: int = typer.Option(0, min=0, metavar="SEED", help="Episode i starts from reset seed SEED + i."),
    store: str = ReadStoreOpt,
    fmt: Format = typer.Option(Format.table, "--format", help="A table or JSON."),
    hand_spec: Path | None = typer.Option(
        None,
        "--hand-spec",
        metavar="FILE",
        help="The hand spec (TOML) a spec hand's run was trained on; checked against its hash.",
    ),
):
    """Success rate and standard error of a trained policy.

    Over deterministic episodes; reads the run's policy.pt (or its checkpoint) and writes
    nothing. With --task another object, e.g. a block policy on pentagonal-prism, it is the
    zero-shot transfer of Section V-B. A run of a hand spec's hand needs that spec:
    --hand-spec FILE."""
    from tactopt.envs import resolve_task
    from tactopt.training.policy import evaluate as evaluate_policy
    from tactopt.training.policy import load_policy

    is_file = Path(run).exists() or run.endswith((".pt", ".pth"))
    policy = load_policy(run, store=None if is_file else _open_existing_store(store))
    _evaluate_hand_spec(policy, hand_spec)
    if task is not None:  # after the spec: --task may name the spec hand's task
        resolve_task(task)
    r = evaluate_policy(policy, task=task, episodes=episodes, seed=seed)
    if fmt is Format.json:
        print(
            json.dumps(
                {
                    "run": policy.key,
                    "source_task": policy.task,
                    "config": policy.config,
                    "task": r.task,
                    "episodes": r.episodes,
                    "seed": seed,
                    "success_rate": r.success_rate,
                    "standard_error": r.standard_error,
                }
            )
        )
        return
    how = "" if r.task == policy.task else f" (zero-shot from {policy.task})"
    out.print(
        f"{policy.key} {policy.config} on {r.task}{how}: success {r.success_rate:.3f} "
        f"\u00b1 {r.standard_error:.3f} (standard error, {r.episodes} episodes)",
        highlight=False,
        soft_wrap=True,
    )


@app.command(epilog="details: docs/cli.md#robustness")
def robustness(
    run: str = typer.Argument(
        ..., help="Run key or a unique prefix (see `tactopt runs`), or a policy.pt / checkpoint.pt file."
    ),
    modes: str = typer.Option(
        "absent,stuck,flicker",
        metavar="MODES",
        help="Failure modes, comma-separated: absent, stuck, flicker.",
    ),
    config: str | None = typer.Option(
        None,
        metavar="CONFIG",
        help="Configuration under test: a subset of a conditioned run's base (default: the base).",
    ),
    failure_p: float = typer.Option(
        0.05, "--failure-p", metavar="P", help="Each channel's failure probability in [0, 1)."
    ),
    flicker_q: float = typer.Option(
        0.1, "--flicker-q", metavar="Q", help="A flickering channel's per-step flip probability in [0, 1)."
    ),
    episodes: int = typer.Option(
        100, min=2, max=MAX_EVAL_EPISODES, metavar="N", help="Episodes per evaluation, the same for all."
    ),
    patterns: int = typer.Option(
        20, min=2, metavar="K", help="Failure patterns drawn for the expected success."
    ),
    seed: int = typer.Option(0, min=0, metavar="SEED", help="Episode i starts from reset seed SEED + i."),
    store: str = ReadStoreOpt,
    fmt: Format = typer.Option(Format.table, "--format", help="A table or JSON."),
):
    """What a failing touch sensor costs a trained policy.

    Each channel of the configuration under test absent, stuck on or flickering, on the
    same episodes as the intact policy (paired standard errors); then the expected success
    when every channel fails with probability P. A plain run's policy never saw a missing
    channel: its numbers are marked out of distribution. A run of a store: the result is
    kept in the store, where the report shows it."""
    from tactopt.analysis import robustness as R
    from tactopt.training.policy import load_policy

    # every value checked before anything is evaluated
    mode_list = R.parse_modes(modes)
    R.check_probability(failure_p, "--failure-p")
    R.check_probability(flicker_q, "--flicker-q")
    is_file = Path(run).exists() or run.endswith((".pt", ".pth"))
    st = None if is_file else _open_existing_store(store)
    policy = load_policy(run, store=st)
    chosen = R.config_under_test(policy, config)
    n = len(chosen.channel_names) * len(mode_list) + 1
    with err.status(f"evaluating {n} failure cases x {episodes} episodes"):
        costs, exp = R.measure(
            policy,
            chosen,
            mode_list,
            failure_p=failure_p,
            flicker_q=flicker_q,
            episodes=episodes,
            patterns=patterns,
            seed=seed,
        )
    result = R.result_dict(policy, chosen.name, costs, exp)
    if st is not None and not getattr(st, "readonly", False):
        R.keep(st, result)  # the report's section reads it
        err.print(f"kept in store {store} (the report's robustness section shows it)", highlight=False)
    if fmt is Format.json:
        print(json.dumps(result))
        return
    print_robustness(policy, chosen.name, costs, exp, mode_list)


def _evaluate_hand_spec(policy, hand_spec: Path | None) -> None:
    """The run's spec hand registered here from ``--hand-spec`` (its hash checked), if it has one.

    A process that did not train the run has neither the hand nor its task (a spec hand's run
    carries its spec's hash, ``params["hand_spec"]``, not the spec).
    """
    from tactopt.envs.spec_tasks import load_spec_task, spec_task_loaded

    params = policy.spec.params
    if "hand_spec" not in params:
        if hand_spec is not None:
            raise UsageError(
                f"--hand-spec {str(hand_spec)!r}: run {policy.key} (task {policy.task!r}) was not"
                " trained on a hand spec"
            )
        return
    if hand_spec is not None:
        load_spec_task(policy.task, params, hand_spec)
    elif not spec_task_loaded(policy.task, params):
        raise UsageError(
            f"run {policy.key} was trained on hand spec {params.get('hand')!r} (task {policy.task!r},"
            f" sha256 {str(params['hand_spec'])[:12]}): pass that spec's file, --hand-spec FILE.toml"
        )
