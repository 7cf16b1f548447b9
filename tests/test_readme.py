"""Every command the README shows is run by a test, so the README cannot promise a command,
option or value that does not exist.

The README's code blocks (its ```python block excepted: ``tests/test_api_notebook.py`` runs
that one) are read line by line; each ``tactopt ...`` and ``make ...`` line is a case:

* ``tactopt`` lines that train (``train``, ``run``, ``demo``, ``evaluate`` of a run, and
  ``pipeline`` with any evaluator but ``synthetic``) go through the CLI's own parser (the
  click command typer builds from ``tactopt.cli.app``), so a renamed command or option, or a
  value of the wrong type, fails here; their task, configuration and budget values are
  resolved by the library.
* every other ``tactopt`` line runs for real through ``tactopt.cli.main`` (what the venv's
  ``tactopt`` script calls), in one fresh folder, in the README's order (so the default store
  ``results/tactopt.db`` is the folder's own), and must exit 0. ``runs.csv`` is written first: a Plackett-Burman design scored by the
  synthetic landscape.
* ``make`` lines must name a target of the Makefile (``make -n`` dry-runs it where make is
  installed).

The README's relative links (and their ``#anchors``) must resolve, and the README stays a
guide of about 250 lines (issue 28).
"""

from __future__ import annotations

import re
import shlex
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
TACTOPT = Path(sys.executable).with_name("tactopt")
MAX_LINES = 260  # "at most about 250" (issue 28)

#: commands that train or evaluate a policy: parsed, not run (minutes to days each)
TRAINS = {"train", "run", "demo", "evaluate", "robustness", "estimate"}  # estimate: calibrates
#: links written before the file they point to exists: the report's screenshot and the
#: command reference, each made by another job of issue 28
PENDING: set[str] = set()


def readme_commands() -> list[list[str]]:
    """Each ``tactopt``/``make`` line of the README's non-Python code blocks, as argv."""
    text = README.read_text(encoding="utf-8")
    commands = []
    for lang, body in re.findall(r"^```(\w*)\n(.*?)^```", text, re.S | re.M):
        if lang == "python":
            continue
        for line in body.replace("\\\n", " ").splitlines():
            argv = shlex.split(line.strip().removeprefix("$ "), comments=True)
            if argv and argv[0] in ("tactopt", "make"):
                commands.append(argv)
    return commands


def _option(argv: list[str], name: str) -> str | None:
    """The value of option `name` in argv (``--name V`` or ``--name=V``), or None."""
    for i, a in enumerate(argv):
        if a == name and i + 1 < len(argv):
            return argv[i + 1]
        if a.startswith(name + "="):
            return a.split("=", 1)[1]
    return None


def trains(argv: list[str]) -> bool:
    """Whether a ``tactopt`` line trains or evaluates a policy (parsed, not run)."""
    if argv[1] == "pipeline":
        return _option(argv, "--evaluator") != "synthetic"
    return argv[1] in TRAINS


COMMANDS = readme_commands()
TACTOPT_LINES = [a for a in COMMANDS if a[0] == "tactopt"]
MAKE_LINES = [a for a in COMMANDS if a[0] == "make"]


def _id(argv: list[str]) -> str:
    return " ".join(argv)[:70]


def parse(argv: list[str]) -> tuple[str, dict]:
    """``tactopt ARGV`` through the CLI's parser: (command name, parsed parameters)."""
    import typer.main

    from tactopt.cli import app

    cmd = typer.main.get_command(app)
    ctx = cmd.context_class(cmd, info_name="tactopt")
    args = list(argv)
    while hasattr(cmd, "commands"):  # a group (tactopt, configs): descend to the subcommand
        assert args and args[0] in cmd.commands, f"no command {args[:1]} under {ctx.command_path!r}"
        name, args = args[0], args[1:]
        cmd = cmd.commands[name]
        ctx = cmd.context_class(cmd, info_name=name, parent=ctx)
    return cmd.name, cmd.make_context(ctx.info_name, args, parent=ctx.parent).params


def check_values(params: dict) -> None:
    """The task, configuration, budget and seed values a parsed command holds, resolved."""
    from tactopt.configs import resolve
    from tactopt.envs.tasks import resolve_task, task_hand
    from tactopt.training import get_budget

    task = params.get("task")
    tasks = [task] if task else []
    tasks += [t for t in (params.get("verify_tasks") or "").split(",") if t]
    tasks += [t for pair in (params.get("transfer") or "").split(",") if pair for t in pair.split(":")]
    for t in tasks:
        resolve_task(t)
    if params.get("config"):
        resolve(params["config"], hand=task_hand(task or "block"))
    if params.get("budget"):
        get_budget(params["budget"])
    if isinstance(params.get("seeds"), str):
        assert all(s.strip().isdigit() for s in params["seeds"].split(",")), params["seeds"]


def test_readme_has_commands_and_stays_short():
    lines = README.read_text(encoding="utf-8").splitlines()
    assert len(lines) <= MAX_LINES, f"README.md has {len(lines)} lines; move detail to docs/"
    assert ["make", "demo"] in MAKE_LINES and ["make", "test"] in MAKE_LINES
    assert any(trains(a) for a in TACTOPT_LINES) and any(not trains(a) for a in TACTOPT_LINES)


@pytest.mark.parametrize("argv", [a for a in TACTOPT_LINES if trains(a)], ids=_id)
def test_training_command_parses(argv):
    name, params = parse(argv[1:])
    assert name == argv[1]
    check_values(params)


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    """One folder the cheap commands run in, in order, with the ``runs.csv`` they read."""
    from tactopt import SyntheticLandscape, make_strategy

    root = tmp_path_factory.mktemp("readme")
    masks = make_strategy("plackett_burman", random_state=0).ask(24)
    success = SyntheticLandscape(seed=0).success(masks)
    rows = ["config,success,seed"] + [
        f"{''.join('1' if b else '0' for b in m)},{s:.4f},0" for m, s in zip(masks, success, strict=True)
    ]
    (root / "runs.csv").write_text("\n".join(rows) + "\n")
    return root


def test_cheap_commands_run(folder, monkeypatch, capsys):
    """Every README command that does not train, run for real in the README's order.

    In this process, through ``tactopt.cli.main`` (the ``tactopt`` script's entry point,
    checked below), so the heavy imports are paid once."""
    from tactopt.cli import main

    monkeypatch.chdir(folder)
    monkeypatch.setenv("COLUMNS", "100")
    for argv in [a for a in TACTOPT_LINES if not trains(a)]:
        parse(argv[1:])  # the parser agrees first (the same check as the training lines)
        rc = main(argv[1:])
        out, err = capsys.readouterr()
        assert rc == 0, (argv, out[-2000:], err[-2000:])
        assert "Traceback" not in err, (argv, err[-2000:])
    assert (folder / "results" / "tactopt.db").is_file()  # the default store, the folder's own


def test_console_script_is_the_cli():
    from tactopt import __version__

    proc = subprocess.run([str(TACTOPT), "--version"], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0 and __version__ in proc.stdout, (proc.stdout, proc.stderr)


@pytest.mark.parametrize("argv", MAKE_LINES, ids=_id)
def test_make_target_exists(argv):
    makefile = (ROOT / "Makefile").read_text()
    for target in argv[1:]:
        assert re.search(rf"^{re.escape(target)}:", makefile, re.M), f"no Makefile target {target!r}"
    if shutil.which("make") is None:
        return
    proc = subprocess.run(["make", "-n", "-C", str(ROOT), *argv[1:]], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    assert {"demo": "tactopt demo", "test": "pytest"}.get(argv[1], "") in proc.stdout


def _anchors(md: Path) -> set[str]:
    """GitHub's anchors of a Markdown file's headings."""
    heads = re.findall(r"^#+ (.+)$", md.read_text(encoding="utf-8"), re.M)
    return {re.sub(r"[^\w\- ]", "", h.strip().lower()).replace(" ", "-") for h in heads}


def test_readme_links_resolve():
    text = README.read_text(encoding="utf-8")
    for target in re.findall(r"\]\(([^)\s]+)\)", text):
        if re.match(r"[a-z]+:", target):
            continue
        path, _, anchor = target.partition("#")
        if path in PENDING:
            continue
        assert (ROOT / path).exists(), f"README links to a missing {path}"
        if anchor:
            assert anchor in _anchors(ROOT / path), f"no heading #{anchor} in {path}"
