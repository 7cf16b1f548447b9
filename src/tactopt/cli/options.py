"""The CLI's edge: the typer app, its consoles, the options and enums commands share, and the
helpers that parse and check what the user typed (hands, seeds, stores, output paths, a pipeline's
options) before anything is written. Every error here is a :class:`UsageError` naming the option.
"""

from __future__ import annotations

import contextlib
import enum
import inspect
import os
from pathlib import Path

import typer

from tactopt.errors import InputError, storage_error
from tactopt.method import Method
from tactopt.report.text import err, out  # noqa: F401 (the CLI's two consoles, for its modules)
from tactopt.version import __version__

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
EXECUTOR_HELP = "inline, pool, ray or batched"
#: `--retrains` of `pipeline` (issue 13 items 4 and 6; tactopt.analysis.stages.retrain; what it does:
#: docs/cli.md#pipeline); `demo`'s says the same in the demo's terms.
RETRAINS_HELP = "bias-correcting retrains (amortized), each one full training run per seed"
#: Caps on counts that otherwise make a command run for hours: 2^21 configurations exist,
#: but a pipeline evaluates tens to hundreds (the paper: 24), and each suggestion costs a
#: surrogate fit (uncertainty: ~1.6 s a proposal on a loaded 2-core machine, so a batch of
#: 64 stays within minutes). Strategies may cap max_evals lower (their own error).
MAX_EVALS = 1000
MAX_BATCH = 64
#: ``--runs-budget`` cap: training runs (a run is hours at the paper budget).
MAX_RUNS_BUDGET = 10000
MAX_BOOTSTRAP = 10_000


DEFAULT_STORE = "results/tactopt.db"
DeviceOpt = typer.Option(
    "auto", "--device", metavar="DEV", help="Learner device: auto (CUDA if any), cpu, cuda[:N]."
)
StepperOpt = typer.Option(
    "batched",
    "--stepper",
    metavar="NAME",
    help="Env stepping: batched (C MuJoCo), gym or warp (MuJoCo Warp).",
)
RunsPerGpuOpt = typer.Option(1, "--runs-per-gpu", min=1, metavar="N", help="Runs sharing one GPU at once.")
StoreOpt = typer.Option(
    DEFAULT_STORE, "--store", metavar="PATH", help="SQLite results store (created if missing)."
)
ReadStoreOpt = typer.Option(DEFAULT_STORE, "--store", metavar="PATH", help="SQLite results store to read.")

# The options of a pipeline, declared once: `pipeline` and `estimate` (its plan) take every one
# (`with_pipeline_options`), so the two read the same values the same way and say the same in --help.
PIPELINE_OPTIONS: dict[str, tuple[object, typer.models.OptionInfo]] = {
    "task": (
        str,
        typer.Option(
            "block", metavar="TASK", help=f"Task of stages 1-2, importance and cost gap ({TASK_HELP})."
        ),
    ),
    "budget": (
        str,
        typer.Option("quick", metavar="BUDGET", help=f"Training budget of each run: {BUDGET_HELP}."),
    ),
    "evaluator": (
        str,
        typer.Option(
            "rl",
            metavar="NAME",
            help="rl (real training), synthetic (known answer, labelled SYNTHETIC) or amortized.",
        ),
    ),
    "seeds": (str, typer.Option("0,1,2", metavar="LIST", help="Comma-separated seeds, each once.")),
    "strategy": (str | None, typer.Option(None, metavar="NAME", help=f"{STRATEGY_HELP}.")),
    "max_evals": (
        int | None,
        typer.Option(
            None,
            min=1,
            max=MAX_EVALS,
            metavar="N",
            help="Stage-2 evaluations at most (design included; default 24).",
        ),
    ),
    "batch_size": (
        int,
        typer.Option(
            1,
            min=1,
            max=MAX_BATCH,
            metavar="N",
            help="Configurations per stage-2 round (q), for parallel workers.",
        ),
    ),
    "verify_tasks": (
        str | None,
        typer.Option(
            None,
            metavar="TASKS",
            help="Tasks of the D-group checks and t-tests (default block,egg,pen; other hands: --task).",
        ),
    ),
    "transfer": (
        str,
        typer.Option(
            "", metavar="PAIRS", help="Zero-shot transfer pairs SOURCE:TARGET, e.g. block:pentagonal-prism."
        ),
    ),
    "transfer_episodes": (
        int,
        typer.Option(
            1000, min=50, metavar="N", help="rl only: trials per transferred policy, a multiple of 50."
        ),
    ),
    "amortized_episodes": (
        int,
        typer.Option(
            100, min=50, metavar="N", help="amortized only: episodes per configuration, a multiple of 50."
        ),
    ),
    "method": (Method, typer.Option(Method.default, "--method", help=METHOD_HELP)),
    "stage1": (
        str | None,
        typer.Option(
            None,
            metavar="CONFIGS",
            help="Stage-1 configurations, comma-separated; default A92,A62,A39,A29,A21,A0.",
        ),
    ),
    "runs_budget": (
        int | None,
        typer.Option(
            None,
            "--runs-budget",
            min=1,
            max=MAX_RUNS_BUDGET,
            metavar="N",
            help="Stage 2's budget in training runs, instead of --max-evals.",
        ),
    ),
    "cross_robot": (
        str,
        typer.Option(
            "",
            "--cross-robot",
            metavar="HANDS",
            help="Also train the ranking on these hands, e.g. allegro,leap (Sec. V-C; rl/amortized).",
        ),
    ),
    "retrains": (int, typer.Option(0, "--retrains", min=0, metavar="K", help=f"K {RETRAINS_HELP}.")),
    "hand": (
        str | None,
        typer.Option(
            None,
            "--hand",
            metavar="HAND",
            help="The robot (see `tactopt hands`; default shadow); stage 1 is its base and A0.",
        ),
    ),
    "executor": (str, typer.Option("pool", metavar="NAME", help=f"rl only: {EXECUTOR_HELP}.")),
    "jobs": (
        int | None,
        typer.Option(
            None, "--jobs", "-j", min=1, metavar="N", help="rl only: runs at once (default: cores)."
        ),
    ),
}


def with_pipeline_options(command):
    """``command`` taking the pipeline's options (:data:`PIPELINE_OPTIONS`, listed first in
    --help) in its ``**fields``: typer reads a command's options from its signature, so they
    are written into it (what click's shared-option decorators do)."""
    kw = inspect.Parameter.KEYWORD_ONLY
    shared = [inspect.Parameter(n, kw, default=o, annotation=t) for n, (t, o) in PIPELINE_OPTIONS.items()]
    own = [
        p.replace(kind=kw)
        for p in inspect.signature(command).parameters.values()
        if p.kind is not p.VAR_KEYWORD
    ]
    command.__signature__ = inspect.Signature([*shared, *own])
    return command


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


def _pipeline_hand(text: str | None, task: str | None = None) -> str:
    """The registered name of ``--hand`` (default shadow); a ``--task`` of another hand is refused."""
    name = _hand(text).name
    if task is not None:
        from tactopt.envs.tasks import task_hand

        owner = task_hand(task).name  # an unknown task: its own error
        if owner != name:
            raise UsageError(f"--task {task!r} is a task of hand {owner!r}, not of --hand {name!r}")
    return name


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


def _split(text: str) -> list[str]:
    return [x.strip() for x in text.split(",") if x.strip()]


def _seeds(text: str) -> tuple[int, ...]:
    """``--seeds`` as integers; which seeds a pipeline accepts is :class:`PipelineConfig`'s rule."""
    try:
        return tuple(int(x) for x in _split(text))
    except ValueError:
        raise UsageError(
            f"--seeds {text!r}: give comma-separated non-negative integers, e.g. 0,1,2"
        ) from None


def _cost_model(cost_file: Path | None, cost_exponent: float, hand=None):
    """``--cost-file`` / ``--cost-exponent`` (:func:`tactopt.report.guide.cost_model_for`)."""
    from tactopt.report.guide import cost_model_for

    return cost_model_for(cost_file, cost_exponent, hand)


#: `PipelineConfig` fields whose `pipeline` option is not ``--`` + the field's name.
_CONFIG_OPTION = {"stage1_configs": "--stage1", "verify_baselines": "--stage1"}


def _evaluator_kind(text: str) -> EvaluatorKind:
    try:
        return EvaluatorKind(text)
    except ValueError:
        raise UsageError(f"--evaluator {text!r}: choose rl, synthetic or amortized") from None


def _pipeline_config(
    kind: EvaluatorKind,
    *,
    task,
    seeds,
    verify_tasks,
    landscape,
    transfer="",
    stage1=None,
    cross_robot="",
    hand=None,
    **fields,
):
    """The pipeline's frozen :class:`PipelineConfig` from the options (lists split, nothing
    else decided here: its errors, which name their field, name the option)."""
    from tactopt.analysis.pipeline import PipelineConfig
    from tactopt.hands import get_hand

    with _as_options():
        return PipelineConfig(
            task=task,
            evaluator=kind.value,
            seeds=_seeds(seeds),
            **_pipeline_tasks(verify_tasks, transfer),
            landscape=landscape if kind is EvaluatorKind.synthetic else None,
            stage1_configs=None if stage1 is None else tuple(_split(stage1)),
            cross_robot=tuple(_split(cross_robot)),
            hand=get_hand(hand).name,
            **fields,
        )


def _option_error(e) -> UsageError:
    """A ``PipelineConfigError`` naming its option: "budget: unknown 'huge'" -> "--budget: ..."."""
    option = _CONFIG_OPTION.get(e.field, "--" + e.field.replace("_", "-"))
    return UsageError(option + str(e)[len(e.field) :])


@contextlib.contextmanager
def _as_options():
    """The library's field-named errors (``PipelineConfigError``) as errors naming the option."""
    try:
        yield
    except InputError as e:
        if getattr(e, "field", None) is None:
            raise
        raise _option_error(e) from None


def _pipeline_tasks(verify_tasks: str | None, transfer: str) -> dict:
    """``--verify-tasks`` and ``--transfer`` split (PipelineConfig fields, which it checks);
    ``--verify-tasks`` not given stays None: PipelineConfig fills in the hand's default."""
    verify = _split(verify_tasks or "")
    return {
        "verify_tasks": None if verify_tasks is None else tuple(verify),
        "transfer": _transfer_pairs(transfer),
    }


def _transfer_pairs(text: str) -> tuple[tuple[str, str], ...]:
    pairs = []
    for item in _split(text):
        src, sep, tgt = item.partition(":")
        if not sep or not src or not tgt:
            raise UsageError(f"--transfer {item!r}: write SOURCE:TARGET, e.g. block:pentagonal-prism")
        pairs.append((src.strip(), tgt.strip()))
    return tuple(pairs)
