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

The commands live in modules by pipeline stage (``look``, ``train``, ``selection``,
``asktell``) over the shared edge (``options``: the app, options, parsing) and the
presenters (:mod:`tactopt.report.text`); this package holds the entry point and ``demo``,
and re-exports the few names callers use (``app``, ``main``, ``DEMO``, the thin-command
functions the tests read).
"""

from __future__ import annotations

import logging
import sys
import traceback
from pathlib import Path

import typer

import tactopt.cli.asktell  # noqa: F401 (each module registers its commands on the app)
import tactopt.cli.look  # noqa: F401
import tactopt.cli.train  # noqa: F401
from tactopt.cli.asktell import PredictModelOpt, importance, suggest  # noqa: F401 (re-exported)
from tactopt.cli.options import _OPENED, EvaluatorKind, _pipeline_config, app, err  # noqa: F401 (re-exported)
from tactopt.cli.selection import _pipeline
from tactopt.errors import (
    STORAGE_EXIT,
    EvaluationError,
    StorageError,
    TactoptError,
    storage_error,
)
from tactopt.report.text import print_demo_summary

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
        runs={"jobs": jobs},
        store=store,
        report=out_dir,
        present=print_demo_summary,
    )


#: The order `tactopt --help` lists the commands in: the pipeline's, not the modules'.
COMMANDS = (
    "sensors", "hands", "export", "train", "run", "runs", "tasks", "pipeline", "demo", "estimate",
    "suggest", "importance", "predict", "guide", "report", "evaluate", "robustness",
)  # fmt: skip
app.registered_commands.sort(key=lambda c: COMMANDS.index(c.name or c.callback.__name__))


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
