"""The ``tactopt`` command line: thin commands over the library.

Every command parses its arguments, calls the library, and prints. Errors in what the
user gave (unknown sensor, malformed file, impossible budget, unusable store...) are the
library's :class:`tactopt.errors.TactoptError`; they print one line starting with
``error:`` and exit with status 2, and every argument is checked before a store or an
output file is touched, so nothing is written. A full or failing disk under the store or its
artifacts (:class:`tactopt.errors.StorageError`) prints one ``error:`` line and exits with
status 3; the store keeps every finished run and the rerun resumes. Any other exception is
a bug: it exits with status 1 and shows its traceback. A command whose runs failed exits
with status 1.
"""

from __future__ import annotations

import contextlib
import dataclasses
import enum
import json
import logging
import os
import sys
import traceback
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import typer
from rich import box
from rich.console import Console, Group
from rich.padding import Padding
from rich.table import Table
from rich.text import Text

from tactopt.errors import (
    STORAGE_EXIT,
    EvaluationError,
    InputError,
    StorageError,
    TactoptError,
    storage_error,
)
from tactopt.method import Method
from tactopt.store.base import RunState
from tactopt.store.workers import worker_is_dead
from tactopt.version import __version__

if TYPE_CHECKING:  # numpy-backed: not imported for `--help`
    from tactopt.analysis.result import ChannelImportance, CostGapResult, PipelineResult

#: Help is click's plain layout (rich_markup_mode=None): at 80 columns rich's option table
#: leaves a help column of about 23 characters, the plain one 44 or more. Each command's help is
#: a one-line summary, a short paragraph and a last line pointing to its section of docs/cli.md,
#: where the longer explanations are; each option's help fits two lines at 80 columns
#: (tests/cli/test_help_concise.py).
HELP = dict(rich_markup_mode=None)
app = typer.Typer(
    help="tactopt: which touch sensors does a tactile robot hand need, and how many?\n\n"
    "Trains RL policies under sensor configurations, learns which sensors help, and writes a "
    "deployment guide. Start with `tactopt demo`, or `tactopt configs show A21`.",
    epilog="details: docs/cli.md",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
    **HELP,
)
configs_app = typer.Typer(
    help="List and inspect sensor configurations.",
    epilog="details: docs/cli.md#configs",
    no_args_is_help=True,
    **HELP,
)
app.add_typer(configs_app, name="configs")

out = Console()
err = Console(stderr=True)


class UsageError(InputError):
    """Bad user input found by the CLI itself; printed as `error: ...`, exit status 2."""


METHOD_HELP = "default (ours) or paper (exactly Sec. IV; docs/method.md)."


class Format(str, enum.Enum):
    table = "table"
    json = "json"


class EvaluatorKind(str, enum.Enum):
    """The evaluator backends (``tactopt.analysis.evaluators.EVALUATORS``)."""

    rl = "rl"
    synthetic = "synthetic"
    amortized = "amortized"


# Help texts name every valid value, or (the 14 tasks, too many for two lines) the listing
# that does: `tactopt tasks`. The lists live in modules too heavy to import for `--help`
# (torch, sklearn), so they are spelled out here and a test checks them against the library
# (tests/cli/test_bad_input.py::test_help_names_every_value). What each value means:
# docs/cli.md.
TASK_HELP = "see `tactopt tasks`"
BUDGET_HELP = "smoke, demo, quick or paper"
STRATEGY_HELP = "plackett_burman (the default), uncertainty, random, d_optimal, a_optimal, budget"
EXECUTOR_HELP = "inline, pool or ray"
#: `--retrains` of `pipeline` (issue 13 items 4 and 6; tactopt.analysis.retrain; what it does:
#: docs/cli.md#pipeline); `demo`'s says the same in the demo's terms.
RETRAINS_HELP = "bias-correcting retrains (amortized), each one full training run per seed"
#: Caps on counts that otherwise make a command run for hours: 2^21 configurations exist,
#: but a study evaluates tens to hundreds (the paper: 24), and each suggestion costs a
#: surrogate fit (uncertainty: ~1.6 s a proposal on a loaded 2-core machine, so a batch of
#: 64 stays within minutes). Strategies may cap max_evals lower (their own error).
MAX_EVALS = 1000
MAX_BATCH = 64
#: ``--runs-budget`` cap: training runs (a run is hours at the paper budget).
MAX_RUNS_BUDGET = 10000
MAX_BOOTSTRAP = 10_000


DEFAULT_STORE = "results/tactopt.db"
StoreOpt = typer.Option(
    DEFAULT_STORE, "--store", metavar="PATH", help="SQLite results store (created if missing)."
)
ReadStoreOpt = typer.Option(DEFAULT_STORE, "--store", metavar="PATH", help="SQLite results store to read.")


def _version(value: bool) -> None:
    if value:
        print(f"tactopt {__version__}")
        raise typer.Exit()


@app.callback()
def _root(
    version: bool = typer.Option(
        False, "--version", callback=_version, is_eager=True, help="Print the version and exit."
    ),
) -> None:
    """tactopt: which touch sensors does a tactile robot hand need, and how many?"""


# ---------------------------------------------------------------------------------------
# sensors & configs
# ---------------------------------------------------------------------------------------


HandOpt = typer.Option(
    None,
    "--hand",
    metavar="HAND",
    help="A hand (see `tactopt hands`: shadow, allegro, leap) or a hand spec NAME.toml.",
)


def _hand(text: str | None):
    """The hand a ``--hand`` names: a registered one, or the hand spec file it points to."""
    if text is not None and text.lower().endswith(".toml"):
        from tactopt.hands.spec import load_hand_spec

        return load_hand_spec(text)
    from tactopt.hands import get_hand

    return get_hand(text)


CsvHandOpt = typer.Option(
    None,
    "--hand",
    metavar="HAND",
    help="Whose configurations (see `tactopt hands`; default shadow: A21 subsets).",
)


def _csv_hand(text: str | None, task: str | None, **shadow_only) -> str:
    """``--hand`` of suggest/importance/predict (``--task`` checked); options over A21 only refused."""
    name = _study_hand(text, task)
    for flag, given in shadow_only.items():
        if given and name != "shadow":
            opt = "--method paper" if flag == "method" else "--" + flag.replace("_", "-")
            raise UsageError(f"{opt} works on the Shadow Hand's A21; not with --hand {name}")
    return name


def _study_hand(text: str | None, task: str | None = None) -> str:
    """The registered name of ``--hand`` (default shadow); a ``--task`` of another hand is refused."""
    name = _hand(text).name
    if task is not None:
        from tactopt.envs.tasks import task_hand

        owner = task_hand(task).name  # an unknown task: its own error
        if owner != name:
            raise UsageError(f"--task {task!r} is a task of hand {owner!r}, not of --hand {name!r}")
    return name


@app.command(epilog="details: docs/cli.md#sensors")
def sensors(
    fmt: Format = typer.Option(Format.table, "--format", help="A table or JSON."),
    hand: str | None = HandOpt,
):
    """The touch sensors of a hand, discovered from its MuJoCo model.

    The Shadow Hand's 92 (or --hand's), each with finger, segment, face, category,
    observation index and site position (palm frame; metres in JSON, mm in the table)."""
    h = _hand(hand)
    s = h.sensors
    if fmt is Format.json:
        print(json.dumps([x.to_dict() for x in s], indent=2))
        return
    t = Table(
        title=f"{len(s)} touch sensors (robot0:TS_*)"
        if h.name == "shadow"
        else f"{h.name}: {len(s)} touch sensors"
    )
    for col in ("#", "name", "finger", "segment", "face", "category", "obs", "position (mm)"):
        t.add_column(col)
    for x in s:
        t.add_row(
            str(x.touch_index),
            x.short,
            x.finger.value,
            x.segment.value,
            x.face.value,
            x.category.value,
            str(x.obs_index),
            ",".join(f"{1000 * v:.0f}" for v in x.position),
        )
    out.print(t)


@app.command("hands", epilog="details: docs/cli.md#hands")
def hands_cmd(
    spec: list[Path] = typer.Option(
        [], "--spec", metavar="FILE", help="Also a hand spec file (TOML); repeatable."
    ),
    fmt: Format = typer.Option(Format.table, "--format", help="A table or JSON."),
):
    """The robot hands: sensors, channels, configurations, tasks."""
    from tactopt.envs.tasks import TASKS
    from tactopt.hands import HandError, hands
    from tactopt.hands.spec import load_hand_spec

    for p in spec:  # every spec checked before anything is shown
        load_hand_spec(p)
    rows = []
    for h in hands():
        try:
            info = {
                "touch_sensors": len(h.sensors),
                "channels": h.n_channels,
                "configs": list(h.config_names),
            }
        except HandError as e:  # a built-in hand whose model file is missing: say so, list the rest
            info = {"touch_sensors": None, "channels": None, "configs": [], "problem": str(e)}
        tasks = [t.name for t in TASKS.values() if t.hand == h.name]
        rows.append({**h.to_dict(), **info, "tasks": tasks})
    if fmt is Format.json:
        print(json.dumps(rows, indent=2))
        return
    out.print(
        _entries(
            "hands",
            [
                (
                    r["name"],
                    r["description"],
                    [
                        ("fingers", ", ".join(r["fingers"])),
                        ("touch sensors", "-" if r["touch_sensors"] is None else str(r["touch_sensors"])),
                        ("channels", "-" if r["channels"] is None else str(r["channels"])),
                        ("configs", ", ".join(r["configs"]) or r.get("problem", "")),
                        ("tasks", ", ".join(r["tasks"]) or "-"),
                    ],
                )
                for r in rows
            ],
        )
    )


def _entries(title: str, entries) -> Group:
    """Records as a list, one block each: its name, a description, then ``label  value`` lines.

    For listings whose names and ids the user types (tasks, hands): a table at 80 columns
    cuts or wraps them (``block-rotate-z-pose-on…``); here a name stands whole on its own
    line and a value wraps between its comma-separated items, never inside one, unless the
    item alone is wider than the terminal. ``entries``: ``(name, description, [(label, value)])``.
    """
    parts: list = [Text(title, style="bold")]
    for name, description, fields in entries:
        grid = Table.grid(padding=(0, 2, 0, 0), pad_edge=False)
        grid.add_column(no_wrap=True, style="dim")
        grid.add_column(overflow="fold")
        for label, value in fields:
            grid.add_row(label, value)
        parts += [
            Text(""),
            Text(name, style="bold"),
            Padding(Group(Text(description), grid), (0, 0, 0, 2), expand=False),
        ]
    return Group(*parts)


@configs_app.command("list", epilog="details: docs/cli.md#configs-list")
def configs_list(hand: str | None = HandOpt):
    """The built-in configurations and how to name subsets.

    The Shadow Hand's are the paper's (Section IV-A); with --hand, that hand's."""
    from tactopt import configs as C

    h = _hand(hand) if hand is not None else None  # a hand spec is read once
    if h is not None and h.name != "shadow":
        t = Table(title=f"built-in configurations of {h.name}")
        for col in ("name", "channels", "raw sensors", "rule"):
            t.add_column(col, justify="right" if col in ("channels", "raw sensors") else "left")
        for n in h.config_names:
            c = C.builtin(n, h)
            rule = "no touch (proprioception only)" if n == "A0" else "every channel of the hand"
            t.add_row(n, str(c.n_channels), str(len(c.sensor_names)), rule)
        out.print(t)
        out.print(
            f"Subsets: '{h.base_config}[{h.channel_names[0]},{h.channel_names[-1]}]' or a {h.n_channels}-character"
            " 0/1 mask in the order " + ",".join(h.channel_names) + "; files: NAME.toml / NAME.json."
        )
        return

    t = Table(title="built-in configurations")
    t.add_column("name")
    t.add_column("channels", justify="right")
    t.add_column("raw sensors", justify="right")
    t.add_column("rule")
    rules = {
        "A92": "every sensor its own channel",
        "A62": "dorsal sensors removed",
        "A39": "front sensors of each phalanx merged",
        "A29": "joint spheres removed except fingertips",
        "A21": "palm + metacarpal merged into Palm",
        "A0": "no touch (proprioception only)",
    }
    for n in C.BUILTIN_NAMES:
        c = C.builtin(n)
        t.add_row(n, str(c.n_channels), str(len(c.sensor_names)), rules[n])
    out.print(t)
    out.print(
        "Subsets: 'A21[Thumb2,Ring2]' or a 21-character 0/1 mask in the order "
        + ",".join(C.A21_CHANNELS)
        + "; files: NAME.toml / NAME.json."
    )


@configs_app.command("show", epilog="details: docs/cli.md#configs-show")
def configs_show(
    name: str = typer.Argument(
        ..., help="A built-in (A21), a subset ('A21[Thumb2,Ring2]'), a 21-char mask, or a .toml/.json file."
    ),
    fmt: Format = typer.Option(Format.table, "--format", help="A table or JSON."),
    hand: str | None = HandOpt,
):
    """One configuration's channels and their raw sensors.

    Each channel is the OR of its raw sensors."""
    from tactopt import configs as C

    c = C.resolve(name, hand=_hand(hand) if hand is not None else None)
    if fmt is Format.json:
        print(json.dumps(c.to_dict(), indent=2))
        return
    t = Table(title=f"{c.name}: {c.n_channels} channels")
    t.add_column("channel")
    t.add_column("raw sensors")
    for ch in c.channels:
        t.add_row(ch.name, ", ".join(s.removeprefix("robot0:TS_") for s in ch.sensors))
    out.print(t)


# ---------------------------------------------------------------------------------------
# store
# ---------------------------------------------------------------------------------------


#: Stores a command opened; `main` closes them, so SQLite's -wal/-shm files go with the command.
_OPENED: list = []


def _store_path(path: str) -> Path:
    return Path(path.removeprefix("sqlite:///"))


def _open_existing_store(path: str):
    """Open a store to read; a missing, unusable or non-store file is a user error."""
    from tactopt.store import open_store

    p = _store_path(path)
    if not p.exists() and not p.is_symlink():
        raise UsageError(
            f"store {path!r} does not exist; run `tactopt train`, `tactopt run` or `tactopt pipeline` first, or pass --store"
        )
    st = open_store(path)  # a directory, a non-SQLite file ...: StoreError naming it
    _OPENED.append(st)
    return st


def _open_store(path: str):
    """Open (or create) a store to write; call it only after every other argument is checked."""
    from tactopt.store import open_store

    st = open_store(path)
    _OPENED.append(st)
    if getattr(st, "readonly", False):
        raise UsageError(f"store {path!r} is read-only; pass a writable --store")
    st.release_dead_runs()  # runs of a killed process (or one a full disk stopped) say so
    return st


def _make_dir(path: Path, what: str) -> None:
    """Create an output folder; failing (a read-only file system ...) is a user error."""
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        if (fault := storage_error(e, path, what)) is not None:  # a full disk is not bad input
            raise fault from None
        raise UsageError(f"cannot create {what} {str(path)!r}: {e.strerror or e}") from None


def _check_output(path: Path, what: str, *, folder: bool) -> None:
    """Fail before anything is written when ``path`` cannot be written (as a file or folder)."""
    if folder and path.exists() and not path.is_dir():
        raise UsageError(f"{what} {str(path)!r} is an existing file, not a folder")
    if not folder and path.is_dir():
        raise UsageError(f"{what} {str(path)!r} is a directory; give a file path")
    # the nearest existing ancestor is where the first file or folder would be created
    here = path if folder else path.parent
    while not here.exists() and here != here.parent:
        here = here.parent
    if not here.is_dir():
        raise UsageError(f"{what} {str(path)!r}: {str(here)!r} is a file, not a folder")
    if path.exists() and not os.access(path, os.W_OK):
        raise UsageError(f"{what} {str(path)!r} is not writable")
    if not (path.exists() and folder) and not os.access(here, os.W_OK | os.X_OK):
        raise UsageError(f"{what} {str(path)!r}: folder {str(here)!r} is not writable")


@app.command(epilog="details: docs/cli.md#export")
def export(
    out_path: Path = typer.Argument(..., help="Output file: .csv or .parquet."),
    store: str = ReadStoreOpt,
    epochs: bool = typer.Option(
        False, "--epochs", help="Export per-epoch metrics instead of one row per run."
    ),
):
    """Export the store's runs to CSV or Parquet.

    One row per run, or per epoch with --epochs; the columns: docs/export.md."""
    import tempfile

    from tactopt.store.export import EPOCH_COLUMNS, RUN_COLUMNS, write_table

    if out_path.suffix not in (".csv", ".parquet"):
        raise UsageError(f"export path {str(out_path)!r}: use a .csv or .parquet extension")
    _check_output(out_path, "export path", folder=False)

    def temp_file() -> str:
        try:
            out_path.parent.mkdir(parents=True, exist_ok=True)
            fd, tmp = tempfile.mkstemp(dir=out_path.parent, suffix=out_path.suffix)
        except OSError as e:  # e.g. a read-only file system, where os.access cannot tell
            if (fault := storage_error(e, out_path, "export file")) is not None:  # not bad input
                raise fault from None
            raise UsageError(f"cannot write export path {str(out_path)!r}: {e.strerror or e}") from None
        os.close(fd)
        return tmp

    # An existing folder is probed before the store is opened; a missing one is created only
    # once the store is known to be good, so bad input leaves no folder behind.
    tmp = temp_file() if out_path.parent.is_dir() else None
    try:
        st = _open_existing_store(store)
        df = st.epochs_dataframe() if epochs else st.dataframe()
        tmp = tmp or temp_file()
        # The export schema (docs/export.md), written to a temporary file of ordinary
        # permissions and renamed; ``tmp`` (mkstemp's, mode 0600) only proved the folder writable.
        write_table(df, out_path, EPOCH_COLUMNS if epochs else RUN_COLUMNS)
    finally:
        if tmp is not None and os.path.exists(tmp):
            os.unlink(tmp)
    out.print(f"wrote {len(df)} rows to {out_path}")


# ---------------------------------------------------------------------------------------
# training and runs
# ---------------------------------------------------------------------------------------


def _split(text: str) -> list[str]:
    return [x.strip() for x in text.split(",") if x.strip()]


def _seeds(text: str) -> list[int]:
    try:
        seeds = [int(x) for x in _split(text)]
    except ValueError:
        raise UsageError(
            f"--seeds {text!r}: give comma-separated non-negative integers, e.g. 0,1,2"
        ) from None
    if not seeds or any(s < 0 for s in seeds):
        raise UsageError(f"--seeds {text!r}: give comma-separated non-negative integers, e.g. 0,1,2")
    dup = sorted({s for s in seeds if seeds.count(s) > 1})
    if dup:
        # a seed counted twice would enter the paired t-tests as two independent samples
        raise UsageError(f"--seeds {text!r}: seed(s) {dup} listed twice; give each seed once")
    return seeds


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
    from tactopt.conditioning import MaskDistribution
    from tactopt.configs import resolve
    from tactopt.envs.tasks import task_hand
    from tactopt.runner import RunOptions, make_spec, train_one
    from tactopt.training import get_budget

    # parsed once, here; the runner gets the objects. Task, configuration, budget, mask
    # distribution and options checked: the store is untouched. The task's hand says what a
    # configuration name means (A17 on allegro-cube)
    if task.lower().endswith(".toml"):  # a hand spec: the cube task on its hand
        from tactopt.envs.spec_tasks import register_cube_task
        from tactopt.hands.spec import load_hand_spec

        task = register_cube_task(load_hand_spec(task)).name
    cfg, bud = resolve(config, hand=task_hand(task)), get_budget(budget)
    conditioning = MaskDistribution.parse(mask_dist) if conditioned else None
    options = RunOptions(env_procs=env_procs, tensorboard=tensorboard, progress=True)
    make_spec(task, cfg, seed, bud, conditioning=conditioning)
    rec = train_one(task, cfg, seed, bud, _open_store(store), options, conditioning=conditioning)
    _print_record(rec)
    if rec.state.value != "complete":
        raise typer.Exit(1)


def _print_record(rec) -> None:
    res = rec.result or {}
    line = (
        f"{rec.spec.task} {rec.spec.config} seed={rec.spec.seed} budget={rec.spec.budget}: {rec.state.value}"
    )
    if "final_success" in res:
        line += f", final success {res['final_success']:.3f}"
    out.print(line, highlight=False)
    if rec.error:
        err.print(rec.error.strip().splitlines()[-1], highlight=False)
    if rec.artifacts:
        out.print(f"artifacts: {rec.artifacts}", highlight=False)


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
):
    """Run a plan of training runs into the store.

    A plan is tasks x configurations x seeds at one budget. Complete runs are skipped,
    interrupted ones resumed; a failing run is recorded with its traceback while the
    others go on."""
    from tactopt.runner import RunOptions, load_plan, run_plan

    # plan (its configurations and budget resolved once) and options validated before the
    # store is touched
    p = load_plan(plan, **({} if max_runs is None else {"max_runs": max_runs}))
    options = RunOptions(executor=executor, jobs=jobs, address=address, progress=True)
    recs = run_plan(p, _open_store(store), options)
    states = [r.state.value for r in recs]
    out.print(
        f"{p.name}: {states.count('complete')}/{len(recs)} complete, {states.count('failed')} failed; store: {store}"
    )
    for r in recs:
        if r.state.value == "failed":
            _print_record(r)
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
    out.print(_runs_table(df, store))


def _runs_table(df, store: str) -> Table:
    """The key columns of ``list_runs`` narrow enough for an 80-column terminal.

    A budget or evaluator shared by every run goes into the title instead of a column, and
    columns are one space apart, which leaves the configuration room to read."""
    shared = {c: sorted(set(df[c])) for c in ("budget", "evaluator")}
    shared = {c: v[0] for c, v in shared.items() if len(v) == 1}
    title = f"{len(df)} runs in {store}" + "".join(f", {c} {v}" for c, v in shared.items())
    t = Table(title=title, box=box.SIMPLE_HEAD, pad_edge=False, padding=(0, 0), header_style="bold")
    t.add_column("key", no_wrap=True)
    t.add_column("task", overflow="fold", max_width=16)
    t.add_column("config", overflow="fold", ratio=1)
    t.add_column("seed", justify="right", no_wrap=True)
    for c in ("budget", "evaluator"):
        if c not in shared:
            t.add_column(c, overflow="fold")
    for c in ("state", "epochs", "success", "time"):
        t.add_column(c, justify="left" if c == "state" else "right", no_wrap=True)
    stopped = 0
    for _, r in df.iterrows():
        state = str(r["state"])
        if state == "running" and worker_is_dead(r.get("worker")):  # killed, or stopped by a full disk
            state, stopped = "stopped", stopped + 1
        success = r.get("final_success")
        if success is None or success != success:  # None or NaN: not complete
            success = r.get("test_success")
        cells = [str(r["key"])[:8], str(r["task"]), str(r["config"]), _count(r["seed"])]
        cells += [str(r[c]) for c in ("budget", "evaluator") if c not in shared]
        cells += [
            state,
            f"{_count(r['epochs'])}/{_count(r['epochs_total'])}",
            _num(success, "{:.3f}") + _stderr(r.get("stderr")),
        ]
        cells.append(_duration(r.get("wall_time_s")))
        t.add_row(*cells)
    if stopped:
        t.caption = (
            f"stopped: {stopped} run(s) held by a process of this host that has ended (killed, or"
            " stopped by a full disk); rerun its command to resume from the last checkpoint"
        )
    return t


def _stderr(v) -> str:
    """``±se`` for a result with a standard error (amortized evaluations), else nothing."""
    return "" if v is None or v != v else f"±{v:.3f}"


def _count(v) -> str:
    return "-" if v is None or v != v else str(int(v))  # pandas turns ints with a None into floats


def _num(v, fmt: str) -> str:
    return "-" if v is None or v != v else fmt.format(v)


def _duration(s) -> str:
    if s is None or s != s:
        return "-"
    return f"{s:.0f}s" if s < 600 else f"{s / 60:.0f}m" if s < 36_000 else f"{s / 3600:.0f}h"


@app.command(epilog="details: docs/cli.md#tasks")
def tasks():
    """The task names and the Gymnasium env ids they map to."""
    from tactopt.envs import TASKS

    entries = [(name, t.description, [("env id", t.env_id())]) for name, t in TASKS.items()]
    out.print(_entries("tasks (env ids with boolean touch)", entries))


# ---------------------------------------------------------------------------------------
# analysis
# ---------------------------------------------------------------------------------------


def _cost_model(cost_file: Path | None, cost_exponent: float, hand=None):
    """``--cost-file`` / ``--cost-exponent``; with another ``hand`` (a Hand or its name) its channels are the costed ones."""
    from tactopt.analysis.costgap import CostModel
    from tactopt.hands import get_hand

    h = get_hand(hand)
    channels = None if h.name == "shadow" else h.channel_names
    if cost_file is not None:
        cm = CostModel.from_file(cost_file, channels)
        if cost_exponent != 1.0:
            cm = CostModel(costs=cm.costs, exponent=cost_exponent, default=cm.default, channels=channels)
        return cm
    return CostModel(exponent=cost_exponent)


@app.command(epilog="details (each option): docs/cli.md#pipeline")
def pipeline(
    task: str = typer.Option(
        "block", metavar="TASK", help=f"Task of stages 1-2, importance and cost gap ({TASK_HELP})."
    ),
    budget: str = typer.Option(
        "quick", metavar="BUDGET", help=f"Training budget of each evaluation: {BUDGET_HELP}."
    ),
    evaluator: str = typer.Option(
        "rl",
        metavar="NAME",
        help="rl (real training), synthetic (known answer, labelled SYNTHETIC) or amortized.",
    ),
    seeds: str = typer.Option("0,1,2", metavar="LIST", help="Comma-separated seeds, each once."),
    strategy: str | None = typer.Option(None, metavar="NAME", help=f"{STRATEGY_HELP}."),
    max_evals: int = typer.Option(
        24, min=1, max=MAX_EVALS, metavar="N", help="Stage-2 evaluations at most (initial design included)."
    ),
    batch_size: int = typer.Option(
        1,
        min=1,
        max=MAX_BATCH,
        metavar="N",
        help="Configurations per stage-2 round (q), for parallel workers.",
    ),
    verify_tasks: str | None = typer.Option(
        None,
        metavar="TASKS",
        help="Tasks of the D-group checks and t-tests (default block,egg,pen; other hands: --task).",
    ),
    transfer: str = typer.Option(
        "", metavar="PAIRS", help="Zero-shot transfer pairs SOURCE:TARGET, e.g. block:pentagonal-prism."
    ),
    transfer_episodes: int = typer.Option(
        1000, min=50, metavar="N", help="rl only: trials per transferred policy, a multiple of 50."
    ),
    landscape: int = typer.Option(
        0, min=0, metavar="N", help="Synthetic evaluator only: the landscape's seed."
    ),
    cost_file: Path | None = typer.Option(
        None,
        metavar="FILE",
        help="Per-channel costs (TOML/JSON: costs = {Thumb1 = 2.0, ...}, exponent = 1.5).",
    ),
    cost_exponent: float = typer.Option(1.0, metavar="X", help="Super-linear cost exponent (1 = linear)."),
    executor: str = typer.Option("pool", metavar="NAME", help=f"rl only: {EXECUTOR_HELP}."),
    address: str | None = typer.Option(
        None, metavar="ADDR", help="rl + ray only: 'auto' or HOST:PORT of a running cluster."
    ),
    jobs: int | None = typer.Option(
        None, "--jobs", "-j", min=1, metavar="N", help="rl only: runs at once (default: cores)."
    ),
    store: str = StoreOpt,
    report: Path | None = typer.Option(
        None, metavar="DIR", help="Also write the HTML report to this folder."
    ),
    base: str = typer.Option(
        "A21", metavar="CONFIG", help="amortized only: the conditioned runs' base configuration."
    ),
    mask_dist: str = typer.Option(
        "keep-p",
        "--mask-dist",
        metavar="DIST",
        help="amortized only: keep-p, keep-p:LOW:HIGH, uniform or list:CFG;... (as train's).",
    ),
    amortized_episodes: int = typer.Option(
        100,
        min=50,
        metavar="N",
        help="amortized only: episodes per configuration, a multiple of 50.",
    ),
    source: str | None = typer.Option(
        None, metavar="KEY", help="amortized only: a complete conditioned run to use instead of training one."
    ),
    method: Method = typer.Option(Method.default, "--method", help=METHOD_HELP),
    stage1: str | None = typer.Option(
        None,
        metavar="CONFIGS",
        help="Stage-1 configurations, comma-separated; default A92,A62,A39,A29,A21,A0.",
    ),
    runs_budget: int | None = typer.Option(
        None,
        "--runs-budget",
        min=1,
        max=MAX_RUNS_BUDGET,
        metavar="N",
        help="Stage 2's budget in training runs, instead of --max-evals.",
    ),
    cross_robot: str = typer.Option(
        "",
        "--cross-robot",
        metavar="HANDS",
        help="Also train the ranking on these hands, e.g. allegro,leap (Sec. V-C; rl/amortized).",
    ),
    retrains: int = typer.Option(0, "--retrains", min=0, metavar="K", help=f"K {RETRAINS_HELP}."),
    hand: str | None = typer.Option(
        None,
        "--hand",
        metavar="HAND",
        help="The robot (see `tactopt hands`; default shadow); stage 1 is its base and A0.",
    ),
):
    """Run the whole selection pipeline, resumably.

    Stage 1 (A92..A0), stage 2 (designs + active learning), Lasso importance, D-groups,
    t-tests and the cost-gap guide; every evaluation goes to the store. Rerun to continue
    where it stopped."""
    _pipeline(
        task=task,
        budget=budget,
        evaluator=evaluator,
        seeds=seeds,
        strategy=strategy,
        max_evals=max_evals,
        batch_size=batch_size,
        verify_tasks=verify_tasks,
        transfer=transfer,
        transfer_episodes=transfer_episodes,
        landscape=landscape,
        cost_file=cost_file,
        cost_exponent=cost_exponent,
        executor=executor,
        address=address,
        jobs=jobs,
        store=store,
        report=report,
        amortized={"base": base, "mask_dist": mask_dist, "episodes": amortized_episodes, "source": source},
        stage1=stage1,
        method=method,
        runs_budget=runs_budget,
        cross_robot=cross_robot,
        retrains=retrains,
        hand=hand,
    )


#: The amortized evaluator's options where a caller gives none (the `pipeline` defaults).
AMORTIZED_DEFAULTS = {"base": "A21", "mask_dist": "keep-p", "episodes": 100, "source": None}
#: `PipelineConfig` fields whose `pipeline` option is not ``--`` + the field's name.
_CONFIG_OPTION = {"stage1_configs": "--stage1", "verify_baselines": "--stage1"}


def _pipeline(
    *,
    evaluator,
    store,
    report,
    jobs,
    executor="pool",
    address=None,
    transfer_episodes=1000,
    amortized=None,
    cost_file=None,
    cost_exponent=1.0,
    **study,
):
    """`pipeline` and `demo`: the options parsed once, the study run, its result presented.

    ``study`` holds the options of :func:`_pipeline_config`. Everything is checked before
    the store is opened, so bad input writes nothing.
    """
    import time

    from tactopt.analysis.study import run_study

    kind = _evaluator_kind(evaluator)
    amortized = {**AMORTIZED_DEFAULTS, **(amortized or {})}
    hand = _hand(study.pop("hand", None))  # resolved once: a hand spec file is read once
    cost_model = _cost_model(cost_file, cost_exponent, hand)
    config = _pipeline_config(kind, cost_model=cost_model, hand=hand, **study)
    _check_retrains_base(config.retrains, amortized["base"])
    _check_evaluator_options(kind, executor, transfer_episodes, amortized)
    if report is not None:
        _check_output(report, "--report folder", folder=True)
    rl = dict(
        executor=executor, jobs=jobs, progress=True, transfer_episodes=transfer_episodes, address=address
    )
    st, ev, config = _pipeline_evaluator(kind, config, store, rl, amortized)
    _print_estimate_line(config, executor, jobs, amortized["episodes"], transfer_episodes)
    t0 = time.time()
    with _pipeline_progress(kind) as progress:
        run = run_study(st, config, ev, progress)
    _print_pipeline_summary(run.result, store)
    out.print(f"wall time: {time.time() - t0:.0f} s")
    if report is not None:
        from tactopt.report import build_report

        _make_dir(report, "--report folder")
        out.print(f"report: {build_report(st, report, pipeline_id=run.id)}")
    return run


def _print_estimate_line(config, executor, jobs, amortized_episodes: int, transfer_episodes: int) -> None:
    """`tactopt estimate` in one line on stderr; hours only with this machine's calibration cached."""
    from tactopt.analysis.estimate import estimate_study, load_calibration, summary_line

    try:
        est = estimate_study(
            config,
            calibration=load_calibration(),  # never calibrates: the study does not wait for it
            calibration_cached=True,
            executor=executor,
            jobs=jobs,
            amortized_episodes=amortized_episodes,
            transfer_episodes=transfer_episodes,
        )
    except Exception:  # advice only: it never stops the study it describes
        logging.getLogger(__name__).warning("no estimate", exc_info=True)
        return
    err.print(summary_line(est), highlight=False, soft_wrap=True)


def _check_retrains_base(retrains: int, base: str) -> None:
    """The bias-corrected model is over A21's 21 channels: its amortized data need base A21."""
    from tactopt.configs import canonical_name

    if retrains and canonical_name(base) != "A21":
        raise UsageError(
            f"--retrains {retrains}: needs the conditioned base A21 (got {base!r}); the bias-corrected "
            "model estimates all 21 channels of A21"
        )


def _evaluator_kind(text: str) -> EvaluatorKind:
    try:
        return EvaluatorKind(text)
    except ValueError:
        raise UsageError(f"--evaluator {text!r}: choose rl, synthetic or amortized") from None


def _pipeline_config(
    kind: EvaluatorKind,
    *,
    task,
    budget,
    seeds,
    strategy,
    max_evals,
    batch_size,
    verify_tasks,
    landscape,
    cost_model,
    transfer="",
    method=Method.default,
    stage1=None,
    runs_budget=None,
    cross_robot="",
    retrains=0,
    hand=None,
):
    """The study's frozen :class:`PipelineConfig`; its own errors name the option."""
    from tactopt.analysis.strategies import DEFAULT_STRATEGY, make_strategy
    from tactopt.analysis.study import PipelineConfig, PipelineConfigError

    given = dict(strategy=strategy, max_evals=None if max_evals == 24 else max_evals, runs_budget=runs_budget)
    _refuse_for_paper(method, _PAPER_STAGE2, **given)
    try:
        config = PipelineConfig(
            task=task,
            budget=budget,
            evaluator=kind.value,
            seeds=tuple(_seeds(seeds)),
            strategy=strategy or ("budget" if runs_budget is not None else DEFAULT_STRATEGY),
            max_evals=max_evals,
            batch_size=batch_size,
            **_study_tasks(task, verify_tasks, transfer),
            landscape=landscape if kind is EvaluatorKind.synthetic else None,
            cost_model=cost_model,
            method=method,
            **_stage1(stage1, method, hand, task),
            runs_budget=runs_budget,
            cross_robot=tuple(_split(cross_robot)),
            retrains=retrains,
        )
    except PipelineConfigError as e:
        raise _option_error(e) from None
    if not config.paper:  # a strategy's own cap on max_evals (uncertainty: 200), before any write
        make_strategy(config.strategy, max_evals=config.max_evals)
    return config


_PAPER_STAGE2 = "its stage 2 is Sec. IV-B: B1..B10, then GP picks to std < 0.05 or C10"


def _option_error(e) -> UsageError:
    """A ``PipelineConfigError`` naming its option: "budget: unknown 'huge'" -> "--budget: ..."."""
    option = _CONFIG_OPTION.get(e.field, "--" + e.field.replace("_", "-"))
    return UsageError(option + str(e)[len(e.field) :])


def _refuse_for_paper(method: Method, why: str, **given) -> None:
    """`--method paper` fixes its stage 2 (Sec. IV-B): an option that would change it is refused."""
    if method is not Method.paper:
        return
    for name, value in given.items():
        if value is not None:
            raise UsageError(f"--{name.replace('_', '-')} {value!r} does not apply to --method paper ({why})")


def _stage1(text: str | None, method: Method, hand=None, task: str = "block") -> dict:
    """``--stage1``'s configurations and the baselines among them, and the hand (a resolved
    ``Hand``; None: the Shadow), as PipelineConfig fields."""
    from tactopt.hands import get_hand

    name = get_hand(hand).name
    return {**_stage1_configs(text, method, name, task), "hand": name}


def _stage1_configs(text: str | None, method: Method, hand: str, task: str) -> dict:
    """Given ``--stage1``, checked against the hand; not given, nothing (PipelineConfig's hand default)."""
    from tactopt.analysis.study import STAGE1_CONFIGS, PipelineConfig
    from tactopt.configs import canonical_name

    if text is None:
        return {}
    # an unknown name, or one of another hand (A92 on the Allegro), fails here naming it
    s1 = tuple(canonical_name(c, hand) for c in _split(text))
    if not s1 or len(set(s1)) != len(s1):
        raise UsageError(f"--stage1 {text!r}: give each configuration once, at least one")
    known = PipelineConfig.hand_defaults(hand, task)["verify_baselines"]
    baselines = tuple(c for c in known if c in s1)
    if not baselines:
        raise UsageError(f"--stage1 {text!r}: include at least one of {', '.join(known)} (the baselines)")
    if method is Method.paper and s1 != STAGE1_CONFIGS:
        raise UsageError(f"--stage1 {text!r} does not apply to --method paper (Sec. IV-A)")
    return {"stage1_configs": s1, "verify_baselines": baselines}


def _study_tasks(task: str, verify_tasks: str | None, transfer: str) -> dict:
    """``--verify-tasks`` and ``--transfer`` parsed (PipelineConfig fields); every task named is a known one.

    ``--verify-tasks`` not given stays None: PipelineConfig fills in the hand's default.
    """
    from tactopt.envs import resolve_task

    verify, pairs = _split(verify_tasks or ""), _transfer_pairs(transfer)
    if verify_tasks is not None and not verify:
        raise UsageError(
            f"--verify-tasks {verify_tasks!r} names no task: give one or more (e.g. block,egg),"
            " or leave the option out for the hand's default tasks"
        )
    if len(set(verify)) != len(verify):
        raise UsageError(f"--verify-tasks {verify_tasks!r}: a task is listed twice")
    for t in [task, *verify, *(x for p in pairs for x in p)]:
        resolve_task(t)  # PipelineConfig takes any name; the env registry knows the tasks
    return {"verify_tasks": None if verify_tasks is None else tuple(verify), "transfer": pairs}


def _transfer_pairs(text: str) -> tuple[tuple[str, str], ...]:
    pairs = []
    for item in _split(text):
        src, sep, tgt = item.partition(":")
        if not sep or not src or not tgt:
            raise UsageError(f"--transfer {item!r}: write SOURCE:TARGET, e.g. block:pentagonal-prism")
        pairs.append((src.strip(), tgt.strip()))
    return tuple(pairs)


def _check_evaluator_options(kind: EvaluatorKind, executor: str, transfer_episodes: int, amortized: dict):
    """What the evaluators check only once they run: checked here, before the store is opened."""
    from tactopt.runner import Executor

    if transfer_episodes % 50:
        raise UsageError(
            f"--transfer-episodes {transfer_episodes}: use a multiple of 50 (the t-tests' 50 blocks)"
        )
    Executor.parse(executor)
    if kind is EvaluatorKind.amortized:
        from tactopt.conditioning import ConditionedConfig, MaskDistribution
        from tactopt.configs import resolve

        if amortized["episodes"] % 50:
            raise UsageError(
                f"--amortized-episodes {amortized['episodes']}: use a multiple of 50 (the t-tests' 50 blocks)"
            )
        # an unsamplable distribution (or a list entry outside the base) fails here
        ConditionedConfig(resolve(amortized["base"]), MaskDistribution.parse(amortized["mask_dist"]))


def _pipeline_evaluator(kind: EvaluatorKind, config, store: str, rl: dict, amortized: dict):
    """The store and the evaluator (from the one factory) of a checked config; and the config.

    With ``--source`` the config takes that conditioned run's seed.
    """
    from dataclasses import replace

    from tactopt.analysis.factory import make_evaluator
    from tactopt.analysis.study import make_pipeline_evaluator

    if kind is EvaluatorKind.synthetic:
        # another hand: a generated n-channel landscape (SYNTHETIC, seeded by --landscape)
        st = _open_store(store)
        return st, make_pipeline_evaluator(config, st), config
    source = amortized["source"] if kind is EvaluatorKind.amortized else None
    # a source run must exist, be complete and conditioned: read before anything is written
    st = _open_existing_store(store) if source else _open_store(store)
    # run_specs draws a live table of each batch's jobs; stage changes print as lines
    ev = make_evaluator("rl", st, **rl)
    if kind is EvaluatorKind.amortized:
        # configurations outside the base (stage 1's A92..A29) and transfers are retrained
        opts = {k: rl[k] for k in ("executor", "jobs", "progress", "address")}
        params = {k: amortized[k] for k in ("base", "mask_dist", "episodes", "source")}
        ev = make_evaluator("amortized", st, **params, fallback=ev, **opts)
        if ev.source is not None:
            ev.check([], config.task)
            _check_retrains_base(config.retrains, ev.base.name)
            config = replace(config, seeds=(int(ev.source.spec.seed),))
    return st, ev, config


def _pipeline_progress(kind: EvaluatorKind):
    """Stage changes as lines where runs draw their own tables; else one rich status line."""
    if kind is EvaluatorKind.synthetic:
        return _stage_progress()
    return contextlib.nullcontext(_line_progress)


#: What `tactopt demo` (and so `make demo`) runs (README, "Demo"): one configuration-conditioned
#: run on block-rotate-z at the quick budget (a policy for every subset of A21, issue 13), then
#: the whole pipeline on amortized estimates from it: stage 1 over A21 and A0 (A92..A29 are not
#: subsets of A21, so only retraining could answer them), a 24-run Plackett-Burman design,
#: Lasso, D-groups, t-tests, the cost gap and the report. Every configuration is evaluated on
#: the same 100 episodes (common random numbers).
DEMO = dict(
    task="block-rotate-z",  # the hand task that learns fastest on 2 cores
    budget="quick",
    evaluator="amortized",
    seeds="0",
    strategy=None,
    max_evals=24,
    batch_size=1,
    verify_tasks="block-rotate-z",
    landscape=0,
    cost_file=None,
    cost_exponent=1.0,
    executor="pool",
    amortized={"base": "A21", "mask_dist": "keep-p", "episodes": 100, "source": None},
    stage1="A21,A0",
    retrains=0,  # `demo --retrains K`: none by default, so the demo keeps its hour
)


@app.command(epilog="details (and the paper's protocol): docs/cli.md#demo")
def demo(
    store: str = typer.Option("results/demo.db", metavar="PATH", help="Results store of the demo."),
    out_dir: Path = typer.Option(
        Path("results/demo-report"), "--out", metavar="DIR", help="Folder of the HTML report."
    ),
    jobs: int | None = typer.Option(
        None, "--jobs", "-j", min=1, metavar="N", help="Runs at once (default: cores)."
    ),
    seed: int = typer.Option(
        0, min=0, metavar="N", help="Seed of the conditioned run (a second seed measures reproducibility)."
    ),
    task: str = typer.Option(
        DEMO["task"],
        metavar="TASK",
        help="Shadow Hand task of the conditioned run and the verification (see `tactopt tasks`).",
    ),
    retrains: int = typer.Option(
        0,
        "--retrains",
        min=0,
        metavar="K",
        help="K bias-correcting retrains, each one full training run per seed: about the "
        "conditioned run's time.",
    ),
):
    """The main job: one conditioned run, then the pipeline on it.

    block-rotate-z, quick budget (400k env steps; `make demo` in a fresh clone measured 52
    min on 2 cores): a policy trained for every subset of A21, then stage 1 (A21, A0), a
    24-configuration design, Lasso importance with intervals, D-groups, t-tests and the
    cost gap, each configuration the conditioned policy's success over the same 100
    episodes (fidelity "amortized"). Resumable (rerun to continue)."""
    _pipeline(
        **{**DEMO, "seeds": str(seed), "retrains": retrains, "task": task, "verify_tasks": task},
        jobs=jobs,
        store=store,
        report=out_dir,
    )


@app.command(epilog="details: docs/cli.md#estimate")
def estimate(
    task: str = typer.Option("block", metavar="TASK", help=f"The study's main task ({TASK_HELP})."),
    budget: str = typer.Option(
        "quick", metavar="BUDGET", help=f"Training budget of each run: {BUDGET_HELP}."
    ),
    evaluator: str = typer.Option("rl", metavar="NAME", help="rl, synthetic or amortized (as pipeline's)."),
    seeds: str = typer.Option("0,1,2", metavar="LIST", help="Comma-separated seeds, each once."),
    strategy: str | None = typer.Option(None, metavar="NAME", help=f"{STRATEGY_HELP}."),
    max_evals: int = typer.Option(24, min=1, max=MAX_EVALS, metavar="N", help="Stage-2 evaluations at most."),
    batch_size: int = typer.Option(
        1, min=1, max=MAX_BATCH, metavar="N", help="Configurations per stage-2 round (q)."
    ),
    verify_tasks: str | None = typer.Option(
        None, metavar="TASKS", help="Tasks of the D-group checks (default block,egg,pen)."
    ),
    transfer: str = typer.Option("", metavar="PAIRS", help="Zero-shot transfer pairs SOURCE:TARGET."),
    transfer_episodes: int = typer.Option(1000, min=50, metavar="N", help="Trials per transferred policy."),
    amortized_episodes: int = typer.Option(
        100, min=50, metavar="N", help="amortized only: episodes per configuration."
    ),
    method: Method = typer.Option(Method.default, "--method", help=METHOD_HELP),
    stage1: str | None = typer.Option(
        None, metavar="CONFIGS", help="Stage-1 configurations, comma-separated."
    ),
    runs_budget: int | None = typer.Option(
        None, "--runs-budget", min=1, max=MAX_RUNS_BUDGET, metavar="N", help="Stage 2's budget in runs."
    ),
    cross_robot: str = typer.Option(
        "", "--cross-robot", metavar="HANDS", help="Cross-robot hands, e.g. allegro."
    ),
    retrains: int = typer.Option(0, "--retrains", min=0, metavar="K", help=f"K {RETRAINS_HELP}."),
    hand: str | None = typer.Option(None, "--hand", metavar="HAND", help="The robot (default shadow)."),
    executor: str = typer.Option("pool", metavar="NAME", help=f"How runs would run here: {EXECUTOR_HELP}."),
    jobs: int | None = typer.Option(
        None, "--jobs", "-j", min=1, metavar="N", help="Runs at once here (default: cores)."
    ),
    workers: int | None = typer.Option(
        None, "--workers", min=0, metavar="N", help="Also project onto N machines like this one (Ray)."
    ),
    store: str | None = typer.Option(
        None, "--store", metavar="PATH", help="A store whose runs measure the seed noise (read only)."
    ),
    recalibrate: bool = typer.Option(False, "--recalibrate", help="Measure this machine again."),
    format: Format = typer.Option(Format.table, "--format", help="table or json."),
):
    """A study's runs, hours and detectable effect.

    Before anything is trained: the training runs and env steps of `pipeline` with these
    options, stage by stage; hours on this machine from a few seconds' calibration
    (cached); and the smallest A92-A0 difference and per-channel effect its seeds and
    episodes can separate (95%, 80% power)."""
    from tactopt.analysis.estimate import cached_calibration, check_store, estimate_study

    kind = _evaluator_kind(evaluator)
    amortized = {**AMORTIZED_DEFAULTS, "episodes": amortized_episodes}
    h = _hand(hand)
    config = _pipeline_config(
        kind,
        task=task,
        budget=budget,
        seeds=seeds,
        strategy=strategy,
        max_evals=max_evals,
        batch_size=batch_size,
        verify_tasks=verify_tasks,
        landscape=0,
        cost_model=None,
        transfer=transfer,
        method=method,
        stage1=stage1,
        runs_budget=runs_budget,
        cross_robot=cross_robot,
        retrains=retrains,
        hand=h,
    )
    _check_retrains_base(config.retrains, amortized["base"])
    _check_evaluator_options(kind, executor, transfer_episodes, amortized)
    st = None
    if store is not None:
        st = _open_existing_store(store)
        check_store(st, config.task, f"--store {store!r}")
    cal, cached = cached_calibration(recalibrate)  # after every check: bad input writes nothing
    est = estimate_study(
        config,
        store=st,
        store_name=f"--store {store!r}",
        calibration=cal,
        calibration_cached=cached,
        executor=executor,
        jobs=jobs,
        workers=workers,
        amortized_episodes=amortized_episodes,
        transfer_episodes=transfer_episodes,
    )
    if format is Format.json:
        _print_json(est.to_dict())
    else:
        _print_estimate(est)


def _big(n: int) -> str:
    """A count in 6 characters or so: 961.2M, 8.01G."""
    for div, unit in ((1e9, "G"), (1e6, "M"), (1e3, "k")):
        if n >= div:
            return f"{n / div:.3g}{unit}"
    return str(n)


def _print_estimate(est) -> None:
    """`estimate`'s text: the plan's table, the time, the detectable effect (labelled by source)."""
    from tactopt.analysis.estimate import format_hours as _h

    c, plan, t, d = est.config, est.plan, est.time, est.detectable
    r = plan.run
    sim = (
        " [bold yellow](SYNTHETIC: simulated; counts as the rl evaluator would train)[/]"
        if plan.simulated
        else ""
    )
    out.print(
        f"study: {c.task} ({c.hand}), budget {c.budget}, method {c.method.value}, strategy {c.strategy}, "
        f"evaluator {c.evaluator}, seeds {','.join(map(str, c.seeds))}{sim}",
        highlight=False,
    )
    out.print(
        f"one training run at {c.budget}: {r.env_steps:,} env steps ({r.train_env_steps:,} training, "
        f"{r.test_env_steps:,} test, {r.eval_env_steps:,} evaluation) and {r.grad_steps:,} learner "
        f"batches of {r.batch}",
        highlight=False,
    )
    table = Table(title="the plan (counted from the stages the pipeline runs)", box=box.SIMPLE)
    for col in ("stage", "evaluations", "training runs", "episodes", "env steps", "wall here"):
        table.add_column(col, justify="left" if col == "stage" else "right")

    def row(name, submitted, runs, episodes, steps, wall, exact, **kw):
        le = "" if exact else "≤"
        n = [f"{le}{v:,}" if v else "0" for v in (submitted, runs, episodes)]
        table.add_row(name, *n, f"{le}{_big(steps)}", "-" if wall is None else _h(wall), **kw)

    for i, s in enumerate(plan.stages):
        row(s.stage, s.submitted, s.training_runs, s.episodes, plan.env_steps(s),
            None if t is None else t.stage_wall_hours[i], s.exact)  # fmt: skip
    row("total", sum(s.submitted for s in plan.stages), plan.training_runs, plan.episodes, plan.env_steps(),
        None if t is None else t.wall_hours, plan.exact, style="bold")  # fmt: skip
    out.print(table)
    if not plan.exact:
        out.print("≤: at most; the stage chooses configurations as it runs", highlight=False)
    for s in plan.stages:
        if s.note:
            out.print(f"  {s.stage}: {s.note}", highlight=False)
    if t is not None:
        cal = est.calibration
        how = "cached" if est.calibration_cached else "measured now"
        load = f", load {cal.loadavg[0]:.1f}" if cal.loadavg else ""
        out.print(
            f"[bold]time on this machine[/] ({cal.cpu}, {cal.cores} cores): extrapolated from its calibration "
            f"({how}, {cal.measured_at}{load}): {cal.env_steps_per_s:,.0f} env steps/s ({cal.task}, "
            f"{cal.n_envs} envs, 1 thread); learner batch {cal.batch_seconds[0] * 1e3:.0f} ms at "
            f"{cal.batch_sizes[0]}, {cal.batch_seconds[1] * 1e3:.0f} ms at {cal.batch_sizes[1]} samples",
            highlight=False,
        )
        out.print(
            f"  one run {_h(t.run_s / 3600)} at one core; the study {t.core_hours:,.1f} core-hours, "
            f"{_h(t.wall_hours)} wall with {t.jobs} run(s) at once",
            highlight=False,
        )
        if t.check:
            k = t.check
            out.print(
                f"  check: a measured {k['budget']} run ({k['config']}, {k['task']}; {k['file']}) took "
                f"{k['measured_s']:,.0f} s; this calibration predicts {k['predicted_s']:,.0f} s (it leaves "
                "out replay storage, checkpoints and other work's load)",
                highlight=False,
            )
        if t.workers:
            out.print(
                f"  {t.workers} workers: {_h(t.workers_wall_hours)} wall (projection: {t.workers} x this "
                "machine's measured throughput, assumes no scheduling overhead)",
                highlight=False,
            )
    gpu = est.gpu
    out.print(
        f"  GPU: measured in {gpu['file']} ({gpu['device']})" if gpu else "  GPU: no GPU measurement",
        highlight=False,
    )
    out.print("[bold]detectable effect[/] (two-sided 95%, 80% power)", highlight=False)
    sd = "unknown" if d.seed_sd is None else f"{d.seed_sd:.3f}"
    up = "" if d.seed_sd_upper is None else f" (95% upper bound {d.seed_sd_upper:.3f})"
    out.print(
        f"  seed sd {sd}{up} from {d.noise_source}; episode noise p(1-p)/{d.episodes} at p = {d.success:.3f}",
        highlight=False,
    )
    tt = "" if d.mde_t is None else f", {d.mde_t:.3f} with the seed-level t-test ({2 * d.seeds[0] - 2} df)"
    at_up = "" if d.mde_upper is None else f"; {d.mde_upper:.3f} with the seed sd at its upper bound"
    a, z = d.pair
    out.print(
        f"  {a}-{z}, {d.seeds[0]} seeds a side: SE {d.se_diff:.4f}, smallest detectable difference "
        f"{d.mde:.3f}{tt}{at_up}",
        highlight=False,
    )
    if est.measured_gap is not None:
        g = est.measured_gap
        se = "" if g.se is None else f" ± {g.se:.3f}"
        out.print(
            f"  measured in the store: {g.pair[0]}-{g.pair[1]} = {g.diff:+.3f}{se} ({g.seeds[0]} vs {g.seeds[1]} seeds)",
            highlight=False,
        )
    out.print(
        f"  per channel: SE {d.channel_se:.4f}, smallest detectable effect {d.channel_mde:.3f} ({d.channel_design})",
        highlight=False,
    )
    if d.paper:
        pt = Table(title="power for the paper's block gaps (Fig. 5b, at its 48M env steps)", box=box.SIMPLE)
        for col in ("difference", "size", "power (z)", "t-test", "t, seed sd at bound"):
            pt.add_column(col, justify="left" if col == "difference" else "right")
        for e in d.paper:
            pt.add_row(e.label, f"{e.delta:.3f}", f"{e.power:.2f}", _num(e.power_t, "{:.2f}"),
                       _num(e.power_t_upper, "{:.2f}"))  # fmt: skip
        out.print(pt)
        up = "" if d.seed_sd_upper is None else f", {d.seeds_for_paper_upper or 'over 100'} at the bound"
        out.print(
            f"  seeds a side for 80% power (t-test) on the middle one: {d.seeds_for_paper or 'over 100'}{up}",
            highlight=False,
        )
    changes = "; ".join(
        f"{w.change}: {w.mde:.3f}" + ("" if w.mde_t is None else f" (t {w.mde_t:.3f})") for w in d.what_if
    )
    out.print(f"  what would change it: {changes}; a larger budget: see the curve below", highlight=False)
    for n in d.notes:
        out.print(f"  note: {n}", highlight=False)
    out.print(f"budget curve: {est.curve}", highlight=False)


def _line_progress(event: str, info: dict) -> None:
    if event == "stage":
        err.print(f"[bold]pipeline stage:[/] {info.get('name')}", highlight=False)
    elif event == "evaluated":
        err.print(
            f"  {info.get('task')} {info.get('config')}: mean success {info.get('mean', float('nan')):.3f}",
            highlight=False,
        )


class _stage_progress:
    """A rich status line fed by the pipeline's progress callback."""

    def __enter__(self):
        from rich.status import Status

        self._status = Status("starting pipeline", console=err)
        self._status.start()
        return self

    def __call__(self, stage: str, info: dict) -> None:
        detail = ", ".join(f"{k}={v}" for k, v in info.items() if isinstance(v, (int, float, str)))
        self._status.update(f"[bold]{stage}[/] {detail}")

    def __exit__(self, *exc):
        self._status.stop()
        return False


# -- presenters: a typed result -> the terminal ---------------------------------------------


def _print_pipeline_summary(result: PipelineResult, store: str) -> None:
    """What `pipeline` prints at its end, from the typed result the study stored."""
    flag = " [bold yellow](SYNTHETIC evaluator)[/]" if result.evaluator == "synthetic" else ""
    out.print(f"pipeline {result.id} on {result.task} at budget {result.budget}{flag}")
    imp = result.importance
    from tactopt.analysis.signal import SignalVerdict, next_steps

    steps = ()
    if result.signal is not None:
        verdict = SignalVerdict.from_dict(result.signal)
        steps = next_steps(verdict, result.evaluator, result.budget, result.seeds)
    _print_importance(
        imp.channels,
        result.signal,
        {g: v.config for g, v in imp.groups.items()},
        imp.groups_from,
        steps,
        rule=imp.classify,
    )
    if result.multifidelity is not None:
        _print_multifidelity(result.multifidelity)
    _print_cost_gap(result.cost_gap, result.paper_cost_gap)
    if result.active_learning.stop_detail:
        out.print(f"stage 2 stopped: {result.active_learning.stop_detail}", highlight=False)
    out.print(
        f"results in {store} (pipeline id {result.id}); `tactopt report --store {store} --out DIR` draws them"
    )


def _print_importance(
    channels: Sequence[ChannelImportance],
    signal: Mapping | None,
    group_configs: Mapping[str, str],
    groups_from: str | None = None,
    steps: Sequence[str] = (),
    rule: str | None = None,
) -> None:
    """The NO SIGNAL panel (when it applies), the Lasso table and the D-groups' configurations."""
    _print_signal(signal, steps)
    out.print(_importance_table(channels, noise=signal is not None and not signal["separable"], rule=rule))
    if group_configs and groups_from:
        out.print(f"D-groups from the {groups_from} channel effects (not this Lasso):", highlight=False)
    for g, name in group_configs.items():
        out.print(f"  {g}: {name}", highlight=False)


#: What decided a class, under the table (one uncertainty rule per table, issue 24 item 3).
_CLASS_RULE = {
    "interval": "class from the 95% bootstrap interval shown (redundant when it holds 0)",
    "posterior": "class from the least-squares posterior (one seed per configuration); the "
    "bootstrap interval did not decide it, so none is shown",
    "sign": "class from the sign of the coefficient (the paper's rule); no interval decided it",
}


def _importance_table(channels: Sequence[ChannelImportance], noise: bool, rule: str | None = None) -> Table:
    """The Lasso table: its class column and its interval from one rule; under NO SIGNAL no class."""
    interval = rule in (None, "interval")  # None: a CSV result of before the rule was recorded
    caption = (
        "classes withheld: the data cannot separate configurations"
        if noise
        else _CLASS_RULE.get(rule or "interval", f"class rule: {rule}")
    )
    t = Table(
        title="sensor importance (Lasso, Eq. 4)"
        + (" [bold red]— NOT SEPARABLE FROM NOISE[/]" if noise else ""),
        caption=caption,
    )
    cols = ["rank", "channel", "coef", "normalized", "class"] + (["95% CI"] if interval else [])
    for c in cols:
        t.add_column(c)
    for ch in sorted(channels, key=lambda c: c.rank):
        lo, hi = tuple(ch.ci or ())[:2] or (None, None)
        row = [
            str(ch.rank),
            ch.name,
            _f(ch.coef),
            f"{(ch.normalized or 0) * 100:+.1f}%",
            "—" if noise else ch.cls,
        ]
        t.add_row(*row, *([f"[{_f(lo)}, {_f(hi)}]"] if interval else []))
    return t


def _print_multifidelity(mf) -> None:
    """The retrains (fidelity retrained) and the bias-corrected ranking, or why it is not used."""
    t = Table(title=f"retrained configurations ({mf.retrains}, fidelity retrained) vs amortized")
    for c in ("label", "config", "retrained", "amortized", "bias-corrected"):
        t.add_column(c)
    for r in mf.retrained:
        t.add_row(r.label, r.config, _num(r.mean_success, "{:.3f}"), _num(r.amortized, "{:.3f}"),
                  _num(r.predicted, "{:.3f}"))  # fmt: skip
    out.print(t)
    if mf.used:
        top = ", ".join(mf.ranking[:5])
        out.print(f"bias-corrected ranking (fidelity {mf.fidelity}): {top}, ...", highlight=False)
        out.print("it chose the D-groups and draws the cost gap (retrained scale)", highlight=False)
    else:
        out.print(f"bias-corrected estimates not used: {mf.reason}", highlight=False)


def _print_cost_gap(cost_gap: CostGapResult, paper_cost_gap: Mapping | None) -> None:
    """The cost-gap recommendation (none when the data cannot separate configurations)."""
    if cost_gap.recommended_budget is None:
        out.print("[bold red]no recommendation:[/] the data cannot separate configurations (see above)")
    else:
        out.print(
            f"cost-gap optimum: {cost_gap.recommended_budget} sensors -> {cost_gap.recommended_config}",
            highlight=False,
        )
    if paper_cost_gap:
        tasks = ", ".join(paper_cost_gap.get("tasks", []))
        out.print(
            f"paper cost gap (Fig. 6, over {tasks}): optimum {paper_cost_gap.get('optimum')}", highlight=False
        )


def _print_csv_importance(res: dict) -> None:
    """`importance --format table`: the importance dict of a runs CSV, as the pipeline's table."""
    from tactopt.analysis.result import ChannelImportance

    channels = [
        ChannelImportance(
            name=c["name"],
            coef=c["coef"],
            normalized=c.get("normalized"),
            cls=c["class"],
            ci=tuple(c.get("ci") or ()),
            rank=c.get("rank", 0),
        )
        for c in res["channels"]
    ]
    _print_importance(channels, res.get("signal"), res.get("group_configs", {}), rule=res.get("classify"))


def _print_json(res) -> None:
    print(json.dumps(res, indent=2))


def _f(v) -> str:
    return "nan" if v is None else f"{v:+.4f}"


def _print_signal(sig: dict | None, steps: Sequence[str] = ()) -> None:
    """A red panel with the evidence (and what would help) when the data cannot separate configurations."""
    if sig is None or sig["separable"]:
        return
    from rich.panel import Panel
    from rich.text import Text

    body = Text("The data cannot separate configurations: nothing below is a finding, and no ")
    body.append("configuration is recommended. Evidence:\n")
    for c in sig["checks"]:
        mark = {True: "pass", False: "FAIL", None: "n/a "}[c["passed"]]
        note = " (advisory)" if c.get("advisory") else ""
        body.append(f"  [{mark}] {c['name']}{note}: {c['detail']}\n")
    if steps:
        body.append("What would help:\n")
        for st in steps:
            body.append(f"  - {st}\n")
    out.print(Panel(body, title="NO SIGNAL", border_style="bold red", title_align="left"))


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
    from tactopt.analysis.pipeline import suggest_from_csv
    from tactopt.analysis.strategies import DEFAULT_STRATEGY

    why = "B1..B10, then GP picks to C10"
    _refuse_for_paper(method, why, strategy=strategy, max_evals=max_evals, runs_budget=runs_budget)
    if runs_budget is not None and max_evals is not None:
        raise UsageError("--max-evals and --runs-budget both set a budget; give one")
    kw = {"task": task, "hand": _csv_hand(hand, task, method=method is Method.paper)}
    if runs_budget is not None:
        from tactopt.analysis.strategies import suggest_for_runs_budget

        res = suggest_for_runs_budget(runs_csv, runs_budget, n=n, strategy=strategy or "budget", **kw)
    else:
        strategy = strategy or DEFAULT_STRATEGY
        res = suggest_from_csv(runs_csv, n=n, strategy=strategy, max_evals=max_evals, method=method, **kw)
    _print_json(res)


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
    from tactopt.analysis.pipeline import importance_from_csv

    if not runs_csv.exists():  # a directory, binary file ... are named by read_runs_csv
        raise UsageError(f"runs file {str(runs_csv)!r} does not exist")
    hand = _csv_hand(hand, task, four_finger=four_finger)
    if multi_task is not None:
        if task is not None:
            raise UsageError("--task and --multi-task exclude each other (--multi-task uses every task)")
        res = _multitask_importance(runs_csv, multi_task, n_bootstrap, method, hand)
    else:
        res = importance_from_csv(runs_csv, n_bootstrap=n_bootstrap, task=task, method=method, hand=hand)
    if four_finger:
        from tactopt.analysis.crossrobot import four_finger_importance

        res["four_finger"] = four_finger_importance([c["coef"] for c in res["channels"]])
    if fmt is Format.json:
        _print_json(res)
    else:
        _print_csv_importance(res)


def _multitask_importance(
    runs_csv: Path, mode: MultiTask, n_bootstrap: int, method: Method, hand: str
) -> dict:
    from tactopt.analysis import paper as paper_method
    from tactopt.analysis.importance import multitask_importance_from_csv

    paper = {"alpha": paper_method.ALPHA, "classify": paper_method.CLASSIFY} if method is Method.paper else {}
    return multitask_importance_from_csv(
        runs_csv, mode=mode.value, n_bootstrap=n_bootstrap, hand=hand, **paper
    )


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
    hand = _csv_hand(hand, task)
    preds = predict_configs(runs_csv, configs, model=model.value, task=task, hand=hand)
    if fmt is Format.json:
        print(json.dumps([p.to_dict() for p in preds], indent=2))
        return
    t = Table(title=f"predicted success ({model.value}, 95% interval) from {runs_csv}")
    for c in ("config", "mean", "interval", "trained"):
        t.add_column(c)
    for p in preds:
        t.add_row(p.config, f"{p.mean:.3f}", f"[{p.lo:.3f}, {p.hi:.3f}]", "yes" if p.trained else "no")
    out.print(t)


@app.command(epilog="details: docs/cli.md#guide")
def guide(
    sensors: int | None = typer.Option(
        None,
        "--sensors",
        "-k",
        metavar="K",
        help="Your sensor budget (0-21): the best configuration within it.",
    ),
    store: str = ReadStoreOpt,
    pipeline_id: str | None = typer.Option(
        None, "--pipeline", metavar="ID", help="Which pipeline result (default: the latest)."
    ),
    cost_file: Path | None = typer.Option(
        None, metavar="FILE", help="Per-channel costs (TOML/JSON) to re-rank under."
    ),
    cost_exponent: float = typer.Option(1.0, metavar="X", help="Super-linear cost exponent (1 = linear)."),
    fmt: Format = typer.Option(Format.table, "--format", help="A table or JSON."),
):
    """Deployment guide: performance, cost and gap per sensor budget.

    For every sensor budget 0-21 (Sec. VI-G); marks the cost-effective optimum (largest
    gap) and, with --sensors K, the best configuration within K sensors. A cost model given
    here re-ranks the stored result without retraining. When the data cannot separate
    configurations it says so, shows the evidence and recommends nothing."""
    from tactopt.analysis.costgap import check_budget, cost_gap_from_dict
    from tactopt.analysis.signal import signal_from_result
    from tactopt.report.data import find_pipeline_result

    if sensors is not None:
        check_budget(sensors)
    if cost_exponent != 1.0:
        _cost_model(None, cost_exponent)  # the exponent checked before the store is read
    pid, data = find_pipeline_result(_open_existing_store(store), pipeline_id)
    hand = data.get("hand")  # a study of another hand: its masks and channels (absent: Shadow)
    cm = _cost_model(cost_file, cost_exponent, hand) if (cost_file or cost_exponent != 1.0) else None
    sig = signal_from_result(data)
    cg = cost_gap_from_dict(data["cost_gap"], cm, signal=sig, hand=hand)
    d = cg.to_dict()
    pick = cg.recommend(sensors) if sensors is not None else None
    if fmt is Format.json:
        print(
            json.dumps(
                {
                    "pipeline": pid,
                    "evaluator": data.get("evaluator"),
                    "signal": sig.to_dict(),
                    "cost_gap": d,
                    "recommendation": pick,
                },
                indent=2,
            )
        )
        return
    _print_signal(sig.to_dict())
    syn = " [bold yellow](SYNTHETIC evaluator)[/]" if data.get("evaluator") == "synthetic" else ""
    t = Table(title=f"performance-cost gap, pipeline {pid}{syn}")
    for c in ("sensors", "configuration", "performance", "cost", "gap", "from"):
        t.add_column(c)
    for k in d["budgets"]:
        mark = " *" if k == d["recommended_budget"] else ""
        t.add_row(
            f"{k}{mark}",
            d["configs"][k],
            f"{d['performance'][k]:.3f}",
            f"{d['cost'][k]:.3f}",
            f"{d['gap'][k]:+.3f}",
            d["source"][k],
        )
    out.print(t)
    if cg.withheld:
        out.print("[bold red]no recommendation:[/] the data cannot separate configurations (see above)")
        return
    out.print(
        f"cost-effective optimum (*): {d['recommended_budget']} sensors -> {d['recommended_config']}",
        highlight=False,
    )
    if pick is not None:
        out.print(
            f"best within {sensors} sensors: {pick['budget']} sensors -> {pick['config']} "
            f"(performance {pick['performance']:.3f})",
            highlight=False,
        )


@app.command(epilog="details: docs/cli.md#report")
def report(
    out_dir: Path = typer.Option(
        Path("report"), "--out", metavar="DIR", help="Folder for index.html and its figures."
    ),
    store: str = ReadStoreOpt,
    pipeline_id: str | None = typer.Option(
        None, "--pipeline", metavar="ID", help="Which pipeline result (default: the latest)."
    ),
):
    """Write the HTML report of a pipeline result.

    Every figure of the paper, the deployment guide, provenance."""
    from tactopt.report import build_report

    _check_output(out_dir, "--out folder", folder=True)
    st = _open_existing_store(store)
    created = not out_dir.exists()
    _make_dir(out_dir, "--out folder")
    try:
        index = build_report(st, out_dir, pipeline_id=pipeline_id)
    except TactoptError:
        # nothing to report (no pipeline result ...): leave no empty folder behind
        if created and not any(out_dir.iterdir()):
            out_dir.rmdir()
        raise
    out.print(f"report: {index}")


# ---------------------------------------------------------------------------------------
# policies
# ---------------------------------------------------------------------------------------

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
    channel: its numbers are marked out of distribution. Reads the store, writes nothing."""
    from tactopt.analysis import robustness as R
    from tactopt.conditioning import presence
    from tactopt.configs import resolve
    from tactopt.envs.tasks import task_hand
    from tactopt.training.policy import load_policy
    from tactopt.training.spec import spec_config

    # every value checked before anything is evaluated
    mode_list = R.parse_modes(modes)
    R.check_probability(failure_p, "--failure-p")
    R.check_probability(flicker_q, "--flicker-q")
    is_file = Path(run).exists() or run.endswith((".pt", ".pth"))
    policy = load_policy(run, store=None if is_file else _open_existing_store(store))
    layout = R.policy_layout(policy)
    base = spec_config(policy.spec)
    if config is None:
        chosen = base
    else:
        chosen = resolve(config, hand=task_hand(policy.task))
        if layout.conditioned:
            presence(base, chosen)  # a channel outside the base: an error naming it
        elif chosen.channel_names != base.channel_names:
            raise R.RobustnessError(
                f"run {policy.key} is not conditioned: it is tested on its own configuration "
                f"{base.name}, not {chosen.name}"
            )
    channels = chosen.channel_names
    if not channels:
        raise R.RobustnessError(f"configuration {chosen.name!r} has no channel that could fail")
    runner = R.env_runner(policy)
    with err.status(f"evaluating {len(channels) * len(mode_list) + 1} failure cases x {episodes} episodes"):
        costs = R.failure_costs(
            runner,
            policy,
            layout,
            channels,
            mode_list,
            episodes=episodes,
            seed=seed,
            q=flicker_q,
            present=channels,
        )
        exp = R.expected_success(
            runner, policy, layout, channels, failure_p, patterns=patterns, episodes=episodes, seed=seed
        )
    if fmt is Format.json:
        print(
            json.dumps(
                {
                    "run": policy.key,
                    "task": policy.task,
                    "config": chosen.name,
                    "conditioned": layout.conditioned,
                    "out_of_distribution": costs.out_of_distribution,
                    "episodes": episodes,
                    "seed": seed,
                    "flicker_q": flicker_q,
                    "intact": {"success": costs.intact, "se": costs.intact_se},
                    "costs": [dataclasses.asdict(c) for c in costs.costs],
                    "expected": dataclasses.asdict(exp),
                }
            )
        )
        return
    _print_robustness(policy, chosen.name, costs, exp, mode_list)


def _print_robustness(policy, config: str, costs, exp, modes) -> None:
    ood = " [bold yellow](plain run: out of distribution)[/]" if costs.out_of_distribution else ""
    out.print(
        f"{policy.key} on {policy.task}, {config}{ood}: intact success {costs.intact:.3f} "
        f"\u00b1 {costs.intact_se:.3f} ({costs.episodes} episodes, reset seeds {costs.seed}+i)",
        highlight=False,
        soft_wrap=True,
    )
    t = Table(title="success lost when a channel fails (paired, \u00b1 se)", box=None)
    t.add_column("channel")
    for m in modes:
        t.add_column(m.value + (f" q={costs.q:g}" if m.value == "flicker" else ""), justify="right")
    by = {(c.channel, c.mode): c for c in costs.costs}
    order = sorted({c.channel for c in costs.costs}, key=lambda ch: (-by[(ch, modes[0].value)].cost, ch))
    for ch in order:
        cells = []
        for m in modes:
            c = by[(ch, m.value)]
            # within 1.96 standard errors of no cost: shown, and marked as not separable from 0
            ns = "" if abs(c.cost) > 1.96 * c.cost_se else " n.s."
            cells.append(f"{c.cost:+.3f} \u00b1 {c.cost_se:.3f}{ns}")
        t.add_row(ch, *cells)
    out.print(t)
    lo, hi = exp.interval
    out.print(
        f"each channel failing (absent) with probability {exp.p:g}: expected success {exp.mean:.3f} "
        f"[{lo:.3f}, {hi:.3f}] (95%, {exp.patterns} patterns x {exp.episodes} episodes; intact "
        f"{exp.intact:.3f}); n.s. = within 1.96 standard errors of no cost",
        highlight=False,
        soft_wrap=True,
    )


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


# ---------------------------------------------------------------------------------------
# entry point
# ---------------------------------------------------------------------------------------


def _error(message: str) -> None:
    """The one `error:` line (markup escaped: messages hold names like A21[Thumb2])."""
    from rich.markup import escape

    one_line = " ".join(str(message).split())
    err.print(f"[bold red]error:[/] {escape(one_line)}", highlight=False, soft_wrap=True)


def main(argv: list[str] | None = None) -> int:
    """Console entry point; returns the exit status.

    0 success; 1 when a run failed, or on an internal error (a bug: its traceback is
    printed); 2 on bad input (a :class:`~tactopt.errors.TactoptError` or a command-line
    usage error: one `error:` line); 3 when the disk holding the store or its artifacts is
    full or fails (a :class:`~tactopt.errors.StorageError`: one `error:` line; free space and
    rerun the same command); 130 when interrupted.
    """
    logging.basicConfig(level=logging.WARNING, format="%(levelname)s %(name)s: %(message)s")
    try:
        # standalone_mode=False: click returns a command's `typer.Exit` code instead of exiting
        rc = app(args=argv, standalone_mode=False, prog_name="tactopt")
    except StorageError as e:  # the disk, not the input: its own status
        _error(str(e))
        return STORAGE_EXIT
    except TactoptError as e:
        _error(str(e))
        return 2
    except EvaluationError as e:  # a run failed, or another process holds it: not a bug
        _error(str(e))
        return 1
    except typer.Exit as e:
        return e.exit_code
    except typer.Abort:
        err.print("aborted")
        return 130
    except typer.TyperException as e:  # found by the parser: unknown option, bad value...
        # (typer vendors click; its exception classes are private, so read them by attribute)
        ctx = getattr(e, "ctx", None)
        hint = f" (see `{ctx.command_path} --help`)" if ctx is not None else ""
        message = e.format_message() if hasattr(e, "format_message") else str(e)
        if type(e).__name__ == "NoArgsIsHelpError":  # a bare group (`tactopt`): the message is its
            print(message)  # help (in click's plain layout), shown as such on stdout
            message = ""
        _error(message + hint)
        return 2
    except Exception as e:
        if (fault := storage_error(e)) is not None:  # a write no layer below translated (a plot ...)
            _error(str(fault))
            return STORAGE_EXIT
        # not the user's fault: a bug, shown as one
        traceback.print_exc()
        err.print(
            "[bold red]internal error:[/] this is a bug in tactopt, not a problem with your input; "
            "please report it with the traceback above",
            highlight=False,
        )
        return 1
    finally:
        while _OPENED:
            _OPENED.pop().close()
    return rc if isinstance(rc, int) and not isinstance(rc, bool) else 0


if __name__ == "__main__":
    sys.exit(main())
