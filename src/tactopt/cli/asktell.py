"""Ask and tell over a runs CSV, for users who train elsewhere: `suggest`, `importance`, `predict`."""

from __future__ import annotations

import enum
import json
from pathlib import Path

import typer

from tactopt.cli.options import (
    MAX_BATCH,
    MAX_BOOTSTRAP,
    MAX_EVALS,
    MAX_RUNS_BUDGET,
    METHOD_HELP,
    STRATEGY_HELP,
    TASK_HELP,
    CsvHandOpt,
    Format,
    UsageError,
    _as_options,
    _pipeline_hand,
    app,
)
from tactopt.method import Method
from tactopt.report.text import print_csv_importance, print_json, print_predictions


@app.command(epilog="details: docs/cli.md#suggest")
def suggest(
    runs_csv: Path = typer.Option(
        Path("runs.csv"),
        "--runs",
        metavar="CSV",
        help="Evaluated runs: config, success[, task, seed]. Missing/empty: start.",
    ),
    n: int = typer.Option(
        1, "--n", min=1, max=MAX_BATCH, metavar="N", help="How many configurations to suggest (a batch)."
    ),
    strategy: str | None = typer.Option(None, metavar="NAME", help=f"Strategy: {STRATEGY_HELP}."),
    max_evals: int | None = typer.Option(
        None, min=1, max=MAX_EVALS, metavar="N", help="Evaluations at most (default: the strategy's cap)."
    ),
    task: str | None = typer.Option(None, metavar="TASK", help=f"Only use rows of this task ({TASK_HELP})."),
    method: Method = typer.Option(Method.default, "--method", help=METHOD_HELP),
    runs_budget: int | None = typer.Option(
        None,
        "--runs-budget",
        min=1,
        max=MAX_RUNS_BUDGET,
        metavar="N",
        help="Budget in training runs (rows of the CSV); each suggestion lists its seeds.",
    ),
    hand: str | None = CsvHandOpt,
):
    """Ask: the next configuration(s) to train, as JSON.

    For users who train elsewhere. Output: {"suggestions": [{"config": "A21[...]", "mask":
    "0101..."}], "stop": false, ...} (with --runs-budget each suggestion also has "seeds":
    [0, ...])."""
    from tactopt.analysis.asktell import suggest_from_csv

    hand_name = _pipeline_hand(hand, task)
    with _as_options():
        res = suggest_from_csv(
            runs_csv, n=n, strategy=strategy, max_evals=max_evals, task=task, method=method,
            runs_budget=runs_budget, hand=hand_name,
        )  # fmt: skip
    print_json(res)


class MultiTask(str, enum.Enum):
    """``tactopt.analysis.importance.MULTI_TASK_MODES`` (spelled out: sklearn is heavy for `--help`)."""

    shared = "shared"
    per_task = "per-task"


@app.command(epilog="details: docs/cli.md#importance")
def importance(
    runs_csv: Path = typer.Option(
        Path("runs.csv"), "--runs", metavar="CSV", help="Evaluated runs: config, success[, task, seed]."
    ),
    fmt: Format = typer.Option(Format.json, "--format", help="JSON or a table."),
    n_bootstrap: int = typer.Option(
        200, min=0, max=MAX_BOOTSTRAP, metavar="N", help="Bootstrap replicates for the confidence intervals."
    ),
    task: str | None = typer.Option(None, metavar="TASK", help=f"Only use rows of this task ({TASK_HELP})."),
    four_finger: bool = typer.Option(
        False,
        "--four-finger",
        help="Also map the ranking to a four-fingered hand (Allegro/LEAP rule, Sec. V-C).",
    ),
    method: Method = typer.Option(Method.default, "--method", help=METHOD_HELP),
    multi_task: MultiTask | None = typer.Option(
        None,
        "--multi-task",
        help="One model over every task's rows (default: one task).",
    ),
    hand: str | None = CsvHandOpt,
):
    """Tell: per-sensor Lasso importance and D-groups from a CSV.

    Lasso importance (Eq. 4), the three-way partition and D1..D6."""
    from tactopt.analysis.asktell import importance_from_csv, multitask_importance_from_csv

    if not runs_csv.exists():  # a directory, binary file ... are named by read_runs_csv
        raise UsageError(f"runs file {str(runs_csv)!r} does not exist")
    hand = _pipeline_hand(hand, task)
    if multi_task is not None and task is not None:
        raise UsageError("--task and --multi-task exclude each other (--multi-task uses every task)")
    kw = dict(n_bootstrap=n_bootstrap, method=method, hand=hand, four_finger=four_finger)
    with _as_options():
        if multi_task is not None:
            res = multitask_importance_from_csv(runs_csv, mode=multi_task.value, **kw)
        else:
            res = importance_from_csv(runs_csv, task=task, **kw)
    if fmt is Format.json:
        print_json(res)
    else:
        print_csv_importance(res)


class PredictModelOpt(str, enum.Enum):
    """``tactopt.analysis.predict.PredictModel`` (spelled out: sklearn is heavy for `--help`)."""

    lasso = "lasso"
    gp = "gp"


@app.command(epilog="details: docs/cli.md#predict")
def predict(
    configs: list[str] = typer.Argument(
        ..., help="A21 subsets to predict: A21[Thumb2,Ring2], A21, A0, 21-character 0/1 masks."
    ),
    runs_csv: Path = typer.Option(
        Path("runs.csv"), "--runs", metavar="CSV", help="Evaluated runs: config, success[, task, seed]."
    ),
    fmt: Format = typer.Option(Format.table, "--format", help="A table or JSON."),
    model: PredictModelOpt = typer.Option(
        PredictModelOpt.lasso, "--model", help="lasso (Eq. 4, bootstrap interval) or gp (Eq. 2)."
    ),
    task: str | None = typer.Option(None, metavar="TASK", help=f"Only use rows of this task ({TASK_HELP})."),
    hand: str | None = CsvHandOpt,
):
    """Predicted success of any layout, with a 95% interval.

    From the runs already trained (--runs). JSON: [{"config", "mask", "mean", "lo", "hi",
    "level", "model", "trained"}]."""
    from tactopt.analysis.predict import predict_configs

    if not runs_csv.exists():  # a directory, binary file ... are named by read_runs_csv
        raise UsageError(f"runs file {str(runs_csv)!r} does not exist")
    hand = _pipeline_hand(hand, task)
    preds = predict_configs(runs_csv, configs, model=model.value, task=task, hand=hand)
    if fmt is Format.json:
        print(json.dumps([p.to_dict() for p in preds], indent=2))
        return
    print_predictions(preds, model.value, runs_csv)
