"""The README's promise, checked: bad input gets one `error:` line, exit 2, nothing written.

One table of malformed inputs (configurations, plans, runs CSVs, cost files, stores, output
paths, command-line values). Each case builds its files in a fresh folder, runs the CLI
in-process from that folder (so default paths such as ``results/tactopt.db`` land there),
and asserts: exit status 2, nothing on stdout, exactly one ``error:`` line that names the
offender, no traceback, and the folder byte-for-byte unchanged. No case trains.
"""

from __future__ import annotations

import io
import os
from pathlib import Path

import pytest
import typer
from rich.console import Console

from tactopt import __version__
from tactopt.cli import EvaluatorKind, app, main
from tactopt.report.text import runs_table as _runs_table

from .conftest import DIR, STORE, check_one_error, make_files, snapshot

A21 = "A21"
PLAN = 'tasks = ["block"]\nconfigs = ["A21", "A0"]\nseeds = [0]\nbudget = "smoke"\n'
CSV = "config,success,seed\nA21,0.4,0\nA0,0.2,0\n"
ROOT = os.geteuid() == 0  # root reads and writes through chmod: those cases cannot fail as root


def _cfg(body: str) -> str:
    return 'name = "c"\n' + body


# (id, files to create, argv, a substring the error line must contain)
CASES = [
    # -- configurations ---------------------------------------------------------------
    ("config-unknown-channel", {}, ["configs", "show", "A21[Thumb9]"], "'Thumb9'"),
    ("config-empty-channel", {}, ["configs", "show", "A21[Thumb2,,Ring2]"], "A21[Thumb2,,Ring2]"),
    ("config-unknown-name", {}, ["configs", "show", "A77"], "'A77'"),
    ("config-unknown-base", {}, ["configs", "show", "A77[Thumb1]"], "'A77'"),
    ("config-channel-twice", {}, ["configs", "show", "A21[Thumb1,Thumb1]"], "'Thumb1'"),
    ("mask-short", {}, ["configs", "show", "0101"], "mask '0101' has 4 characters"),
    ("mask-with-2", {}, ["configs", "show", "0" * 20 + "2"], "has '2' at position 21"),
    ("config-file-missing", {}, ["configs", "show", "missing.toml"], "'missing.toml' does not exist"),
    ("config-file-dir", {"d.toml": DIR}, ["configs", "show", "d.toml"], "'d.toml' is a directory"),
    ("config-binary", {"b.toml": b"\x00\x01\x02name"}, ["configs", "show", "b.toml"], "'b.toml' is a binary"),
    (
        "config-utf16",
        {"u.toml": 'name = "u"\n'.encode("utf-16")},
        ["configs", "show", "u.toml"],
        "'u.toml' is UTF-16",
    ),
    (
        "config-latin1",
        {"l.toml": b'name = "caf\xe9"\n'},
        ["configs", "show", "l.toml"],
        "'l.toml' is not UTF-8",
    ),
    ("config-bad-toml", {"t.toml": "name = [\n"}, ["configs", "show", "t.toml"], "'t.toml' is malformed"),
    (
        "config-unknown-key",
        {"k.toml": _cfg("colour = 1\nchannels = []\n")},
        ["configs", "show", "k.toml"],
        "colour",
    ),
    (
        "config-unknown-sensor",
        {"s.toml": _cfg('[[channels]]\nname = "T"\nsensors = ["nosuch_sensor"]\n')},
        ["configs", "show", "s.toml"],
        "'nosuch_sensor'",
    ),
    (
        "config-sensor-twice-in-channel",
        {"s.toml": _cfg('[[channels]]\nname = "T"\nsensors = ["thtip_tip", "thtip_tip"]\n')},
        ["configs", "show", "s.toml"],
        "listed twice in channel 'T'",
    ),
    (
        "config-sensor-in-two-channels",
        {
            "s.toml": _cfg(
                '[[channels]]\nname = "T"\nsensors = ["thtip_tip"]\n'
                '[[channels]]\nname = "U"\nsensors = ["thtip_tip"]\n'
            )
        },
        ["configs", "show", "s.toml"],
        "'T' and 'U'",
    ),
    (
        "config-channels-not-list",
        {"c.toml": _cfg('channels = "T"\n')},
        ["configs", "show", "c.toml"],
        "'channels'",
    ),
    (
        "config-empty-channel-file",
        {"c.toml": _cfg('[[channels]]\nname = "T"\nsensors = []\n')},
        ["configs", "show", "c.toml"],
        "'T' has no sensors",
    ),
    ("config-json-list", {"c.json": "[1, 2]"}, ["configs", "show", "c.json"], "expected a table"),
    (
        "config-name-list",
        {"c.toml": "name = [1]\n"},
        ["configs", "show", "c.toml"],
        "'name' must be a string",
    ),
    (
        "config-channel-unknown-key",
        {"c.toml": _cfg('[[channels]]\nname = "Tip"\nsensors = ["robot0:TS_fftip_tip"]\nnote = "x"\n')},
        ["configs", "show", "c.toml"],
        "unknown key(s) ['note']",
    ),
    (
        "config-deep-json",
        {"c.json": "[" * 100_000 + "]" * 100_000},
        ["configs", "show", "c.json"],
        "nested too deeply",
    ),
    (
        "config-huge-int",
        {"c.toml": "name = " + "9" * 5000 + "\n"},
        ["configs", "show", "c.toml"],
        "4300 digits",
    ),
    ("config-yaml", {"c.yaml": "name: c\n"}, ["configs", "show", "c.yaml"], "'c.yaml'"),
    ("train-bad-config", {}, ["train", "--config", "A21[Bogus]", "--budget", "smoke"], "'Bogus'"),
    # -- plans ------------------------------------------------------------------------
    ("plan-missing", {}, ["run", "nope.toml"], "'nope.toml' does not exist"),
    ("plan-dir", {"p": DIR}, ["run", "p"], "plan file 'p' is a directory"),
    ("plan-binary", {"p.toml": b"\x00\x00tasks"}, ["run", "p.toml"], "'p.toml' is a binary"),
    ("plan-bad-toml", {"p.toml": "tasks = [\n"}, ["run", "p.toml"], "is malformed"),
    ("plan-unknown-key", {"p.toml": PLAN + "colour = 1\n"}, ["run", "p.toml"], "colour"),
    ("plan-missing-budget", {"p.toml": PLAN.replace('budget = "smoke"\n', "")}, ["run", "p.toml"], "budget"),
    ("plan-unknown-task", {"p.toml": PLAN.replace('"block"', '"nope"')}, ["run", "p.toml"], "'nope'"),
    ("plan-unknown-config", {"p.toml": PLAN.replace('"A0"', '"A5"')}, ["run", "p.toml"], "'A5'"),
    ("plan-duplicate-seeds", {"p.toml": PLAN.replace("[0]", "[0, 0]")}, ["run", "p.toml"], "duplicates"),
    ("plan-zero-seeds", {"p.toml": PLAN.replace("[0]", "0")}, ["run", "p.toml"], "seeds must be a positive"),
    ("plan-negative-seed", {"p.toml": PLAN.replace("[0]", "[-1]")}, ["run", "p.toml"], "-1"),
    ("plan-unknown-budget", {"p.toml": PLAN.replace('"smoke"', '"huge"')}, ["run", "p.toml"], "'huge'"),
    (
        "plan-same-config-twice",
        {"p.toml": PLAN.replace('"A0"', '"' + "1" * 21 + '"')},
        ["run", "p.toml"],
        "same configuration twice",
    ),
    ("run-bad-executor", {"p.toml": PLAN}, ["run", "p.toml", "--executor", "bogus"], "'bogus'"),
    # issue 23: a plan of a wrong-typed item, or of far more runs than anyone means
    ("plan-nested-config", {"p.toml": PLAN.replace('"A0"', '["A0"]')}, ["run", "p.toml"], "got ['A0']"),
    (
        "plan-nested-task",
        {"p.toml": PLAN.replace('["block"]', '[["block"]]')},
        ["run", "p.toml"],
        "got ['block']",
    ),
    ("plan-table-config", {"p.toml": PLAN.replace('"A0"', "{ a = 1 }")}, ["run", "p.toml"], "got {'a': 1}"),
    ("plan-name-table", {"p.toml": PLAN + "name = { a = 1 }\n"}, ["run", "p.toml"], "name must be a string"),
    (
        "plan-100k-seeds",
        {"p.toml": PLAN.replace("[0]", "100000")},
        ["run", "p.toml"],
        "expands to 200,000 runs (1 tasks x 2 configs x 100,000 seeds), more than the cap of 1,000",
    ),
    (
        "plan-seed-list-over-cap",
        {"p.toml": PLAN.replace("[0]", str(list(range(600))))},
        ["run", "p.toml"],
        "expands to 1,200 runs",
    ),
    (
        "plan-10e12-seeds",
        {"p.toml": PLAN.replace("[0]", "1000000000000")},
        ["run", "p.toml"],
        "2,000,000,000,000",
    ),
    ("plan-over-own-cap", {"p.toml": PLAN}, ["run", "p.toml", "--max-runs", "1"], "more than the cap of 1;"),
    # -- runs CSVs (suggest / importance) ---------------------------------------------
    ("csv-no-config", {"r.csv": "cfg,success\nA21,0.4\n"}, ["suggest", "--runs", "r.csv"], "'config'"),
    ("csv-success-range", {"r.csv": "config,success\nA21,1.5\n"}, ["suggest", "--runs", "r.csv"], "1.5"),
    ("csv-success-nan", {"r.csv": "config,success\nA21,high\n"}, ["importance", "--runs", "r.csv"], "'high'"),
    (
        "csv-negative-seed",
        {"r.csv": "config,success,seed\nA21,0.4,-3\n"},
        ["suggest", "--runs", "r.csv"],
        "-3",
    ),
    (
        "csv-duplicated-header",
        {"r.csv": "config,success,success\nA21,0.4,0.5\n"},
        ["importance", "--runs", "r.csv"],
        "['success'] more than once",
    ),
    (
        "csv-bad-config",
        {"r.csv": "config,success\nA21[Nope],0.4\n"},
        ["suggest", "--runs", "r.csv"],
        "'Nope'",
    ),
    ("csv-short-row", {"r.csv": "config,success,seed\nA21,0.4\n"}, ["suggest", "--runs", "r.csv"], "row 1"),
    # a row of 10**6 unquoted commas (7 MB): refused by its field count, not parsed for minutes
    (
        "csv-million-commas",
        {"r.csv": "config,success\nA21[" + "Thumb2," * 10**6 + "Ring2],0.4\n"},
        ["suggest", "--runs", "r.csv"],
        "MAX_ROW_FIELDS",
    ),
    # one quoted 5 MB field: past the csv module's field limit, an error naming the line
    (
        "csv-huge-field",
        {"r.csv": 'config,success\n"A21[' + "x" * 5_000_000 + ']",0.4\n'},
        ["importance", "--runs", "r.csv"],
        "line 2",
    ),
    ("csv-dir", {"r.csv": DIR}, ["suggest", "--runs", "r.csv"], "'r.csv' is a directory"),
    ("csv-utf16", {"r.csv": CSV.encode("utf-16")}, ["importance", "--runs", "r.csv"], "'r.csv' is UTF-16"),
    ("csv-missing-importance", {}, ["importance", "--runs", "nope.csv"], "'nope.csv' does not exist"),
    ("suggest-unknown-task", {"r.csv": CSV}, ["suggest", "--runs", "r.csv", "--task", "nope"], "'nope'"),
    (
        "csv-several-tasks",
        {"r.csv": "config,success,task\nA21,0.4,block\nA0,0.2,egg\n"},
        ["importance", "--runs", "r.csv"],
        "several tasks",
    ),
    # -- cost files (checked by `pipeline` before its store) ---------------------------
    *(
        (f"cost-{name}", {"c.toml": body} if body is not None else {}, _args, offender)
        for name, body, _args, offender in [
            ("missing", None, ["--cost-file", "c.toml"], "'c.toml' does not exist"),
            ("unknown-channel", "[costs]\nThumb9 = 2.0\n", ["--cost-file", "c.toml"], "Thumb9"),
            ("negative", "[costs]\nPalm = -1.0\n", ["--cost-file", "c.toml"], "Palm"),
            ("zero-exponent", "exponent = 0\n", ["--cost-file", "c.toml"], "exponent"),
            ("bool", "[costs]\nPalm = true\n", ["--cost-file", "c.toml"], "'Palm' must be a finite number"),
            ("unknown-key", "gamma = 2\n", ["--cost-file", "c.toml"], "gamma"),
            ("bad-toml", "[costs\n", ["--cost-file", "c.toml"], "'c.toml' is malformed"),
        ]
    ),
    ("cost-extension", {"c.txt": "exponent = 1\n"}, ["--cost-file", "c.txt"], "'c.txt'"),
    # -- stores -----------------------------------------------------------------------
    ("store-dir-runs", {"s.db": DIR}, ["runs", "--store", "s.db"], "'s.db' is a directory"),
    ("store-not-sqlite", {"s.db": "hello, not a database\n"}, ["runs", "--store", "s.db"], "'s.db'"),
    ("store-missing", {}, ["runs", "--store", "s.db"], "'s.db' does not exist"),
    (
        "store-dir-train",
        {"s.db": DIR},
        ["train", "--budget", "smoke", "--store", "s.db"],
        "'s.db' is a directory",
    ),
    ("store-not-sqlite-guide", {"s.db": "x" * 200}, ["guide", "--store", "s.db"], "'s.db'"),
    ("store-missing-report", {}, ["report", "--store", "s.db", "--out", "rep"], "'s.db' does not exist"),
    ("store-url-scheme", {}, ["train", "--budget", "smoke", "--store", "mysql://h/db"], "mysql://h/db"),
    (
        "store-empty-report",
        {"s.db": STORE},
        ["report", "--store", "s.db", "--out", "rep"],
        "no complete runs",
    ),
    ("store-empty-guide", {"s.db": STORE}, ["guide", "--store", "s.db"], "no pipeline result"),
    ("store-no-such-pipeline", {"s.db": STORE}, ["guide", "--store", "s.db", "--pipeline", "p1"], "'p1'"),
    # -- outputs ----------------------------------------------------------------------
    ("report-out-is-file", {"rep": "I am a file\n"}, ["report", "--out", "rep"], "'rep' is an existing file"),
    ("export-extension", {"s.db": STORE}, ["export", "out.txt", "--store", "s.db"], "'out.txt'"),
    ("export-onto-dir", {"s.db": STORE, "o.csv": DIR}, ["export", "o.csv", "--store", "s.db"], "'o.csv'"),
    ("export-under-file", {"s.db": STORE, "f": "x"}, ["export", "f/o.csv", "--store", "s.db"], "'f/o.csv'"),
    ("pipeline-report-is-file", {"rep": "x"}, ["--report", "rep"], "'rep' is an existing file"),
    ("export-no-store", {}, ["export", "o.csv", "--store", "s.db"], "'s.db' does not exist"),
    ("export-new-folder-no-store", {}, ["export", "new/o.csv", "--store", "s.db"], "'s.db' does not exist"),
    # -- command-line values ----------------------------------------------------------
    ("train-unknown-task", {}, ["train", "--task", "nope"], "'nope'"),
    ("train-unknown-budget", {}, ["train", "--budget", "huge"], "'huge'"),
    ("train-negative-seed", {}, ["train", "--seed", "-1"], "'--seed'"),
    ("pipeline-seeds-twice", {}, ["--seeds", "0,0"], "[0] listed twice"),
    ("pipeline-seeds-text", {}, ["--seeds", "a,b"], "'a,b'"),
    ("pipeline-evaluator", {}, ["--evaluator", "magic"], "'magic'"),
    ("pipeline-strategy", {}, ["--strategy", "nope"], "'nope'"),
    ("pipeline-stage1-unknown", {}, ["--stage1", "A21,A77"], "'A77'"),
    ("pipeline-stage1-no-baseline", {}, ["--stage1", "A62,A39"], "--stage1 ['A62', 'A39']: include"),
    ("pipeline-stage1-twice", {}, ["--stage1", "A21,A21"], "--stage1 ['A21', 'A21']: give each"),
    ("pipeline-transfer", {}, ["--transfer", "block"], "'block'"),
    ("pipeline-transfer-episodes", {}, ["--transfer-episodes", "75"], "75"),
    ("pipeline-max-evals-cap", {}, ["--max-evals", "100000"], "'--max-evals'"),
    ("pipeline-verify-twice", {}, ["--verify-tasks", "block,block"], "--verify-tasks ['block', 'block']"),
    ("pipeline-verify-unknown", {}, ["--verify-tasks", "block,nope"], "'nope'"),
    ("pipeline-verify-empty", {}, ["--verify-tasks", ""], "--verify-tasks: names no task"),
    ("pipeline-verify-commas", {}, ["--verify-tasks", " , "], "names no task"),
    ("pipeline-cost-exponent-inf", {}, ["--cost-exponent", "inf"], "exponent"),
    ("pipeline-cost-exponent-huge", {}, ["--cost-exponent", "1e308"], "exponent"),
    (
        "guide-cost-exponent-inf",
        {"s.db": STORE},
        ["guide", "--store", "s.db", "--cost-exponent", "inf"],
        "inf",
    ),
    (
        "guide-cost-exponent-huge",
        {"s.db": STORE},
        ["guide", "--store", "s.db", "--cost-exponent", "1e308"],
        "1e+308",
    ),
    (
        "evaluate-short-prefix",
        {"s.db": STORE},
        ["evaluate", "abc", "--store", "s.db"],
        "at least 4 characters",
    ),
    ("pipeline-budget", {}, ["--budget", "huge"], "'huge'"),
    ("pipeline-landscape", {}, ["--landscape", "-1"], "'--landscape'"),
    ("pipeline-executor", {}, ["--evaluator", "rl", "--executor", "bogus"], "'bogus'"),
    ("suggest-n-cap", {}, ["suggest", "--n", "100000"], "'--n'"),
    ("suggest-max-evals-cap", {}, ["suggest", "--max-evals", "100000"], "'--max-evals'"),
    (
        "importance-bootstrap-cap",
        {"r.csv": CSV},
        ["importance", "--runs", "r.csv", "--n-bootstrap", "1000000000"],
        "'--n-bootstrap'",
    ),
    ("guide-sensors", {}, ["guide", "--sensors", "22"], "22"),
    ("runs-state", {}, ["runs", "--state", "bogus"], "'bogus'"),
    ("runs-task", {}, ["runs", "--task", "nope"], "'nope'"),
    ("unknown-command", {}, ["fly"], "'fly'"),
    ("unknown-option", {}, ["train", "--colour", "red"], "--colour"),
]

#: `pipeline` cases give only their options; these complete them (synthetic: fast, no training).
PIPELINE = ["pipeline", "--evaluator", "synthetic", "--budget", "smoke", "--seeds", "0"]


def _argv(args: list[str]) -> list[str]:
    if args[0].startswith("--"):
        return PIPELINE + args  # a later option of the same name wins (click's rule)
    return args


@pytest.mark.parametrize("case_id, files, args, offender", CASES, ids=[c[0] for c in CASES])
def test_bad_input(case_id, files, args, offender, bad_input):
    bad_input(_argv(args), files, offender)


def test_table_is_large():
    assert len(CASES) >= 40 and len({c[0] for c in CASES}) == len(CASES)


@pytest.mark.skipif(ROOT, reason="root reads and writes through file permissions")
@pytest.mark.parametrize(
    "files, args, offender, chmod",
    [
        (
            {"c.toml": _cfg("channels = []\n")},
            ["configs", "show", "c.toml"],
            "'c.toml' is not readable",
            "c.toml",
        ),
        ({"r.csv": CSV}, ["suggest", "--runs", "r.csv"], "'r.csv' is not readable", "r.csv"),
        ({"s.db": STORE, "ro": DIR}, ["export", "ro/o.csv", "--store", "s.db"], "'ro' is not writable", "ro"),
        ({"ro": DIR}, ["report", "--out", "ro/rep"], "'ro' is not writable", "ro"),
    ],
    ids=["config-unreadable", "csv-unreadable", "export-read-only-folder", "report-read-only-folder"],
)
def test_permissions(files, args, offender, chmod, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    make_files(tmp_path, files)
    target = tmp_path / chmod
    mode = 0o555 if target.is_dir() else 0o000
    target.chmod(mode)
    try:
        before = snapshot(tmp_path) if target.is_dir() else None
        rc = main(args)
        cap = capsys.readouterr()
        check_one_error(rc, cap.out, cap.err, offender)
        if before is not None:
            assert snapshot(tmp_path) == before
    finally:
        target.chmod(0o755)


def test_unreadable_file_even_as_root(tmp_path, monkeypatch, capsys):
    """A file that cannot be read at all (an I/O error, whoever reads it) is named."""
    mem = Path("/proc/self/mem")
    if not mem.exists():
        pytest.skip("needs Linux /proc")
    monkeypatch.chdir(tmp_path)
    (tmp_path / "c.toml").symlink_to(mem)
    rc = main(["configs", "show", "c.toml"])
    cap = capsys.readouterr()
    check_one_error(rc, cap.out, cap.err, "'c.toml' cannot be read")


def test_export_into_unwritable_folder_even_as_root(tmp_path, monkeypatch, capsys):
    """/proc takes no new files, not even root's: the export fails with one line, no traceback."""
    from tactopt.store import open_store

    if not Path("/proc/self").exists():
        pytest.skip("needs Linux /proc")
    monkeypatch.chdir(tmp_path)
    open_store(tmp_path / "s.db").close()
    before = snapshot(tmp_path)
    rc = main(["export", "/proc/tactopt-out.csv", "--store", "s.db"])
    cap = capsys.readouterr()
    check_one_error(rc, cap.out, cap.err, "'/proc/tactopt-out.csv'")
    assert snapshot(tmp_path) == before


# ---------------------------------------------------------------------------------------
# exit codes: user errors 2, failed runs 1, bugs 1 with their traceback
# ---------------------------------------------------------------------------------------


def _record(state: str, error: str | None = None):
    from tactopt.store import RunRecord, RunSpec, RunState

    spec = RunSpec(task="block", config="A21", seed=0, budget="smoke")
    return RunRecord(key=spec.key, spec=spec, state=RunState(state), error=error)


def test_run_with_a_failed_run_exits_1(tmp_path, monkeypatch, capsys):
    import tactopt.runner

    (tmp_path / "p.toml").write_text(PLAN)
    recs = [_record("complete"), _record("failed", "Traceback ...\nRuntimeError: diverged")]
    monkeypatch.setattr(tactopt.runner, "run_plan", lambda *a, **k: recs)
    rc = main(["run", str(tmp_path / "p.toml"), "--store", str(tmp_path / "s.db"), "--executor", "inline"])
    cap = capsys.readouterr()
    assert rc == 1 and "1/2 complete, 1 failed" in cap.out and "diverged" in cap.err
    monkeypatch.setattr(tactopt.runner, "run_plan", lambda *a, **k: [_record("complete")])
    assert main(["run", str(tmp_path / "p.toml"), "--store", str(tmp_path / "s.db")]) == 0


def test_train_failed_run_exits_1(tmp_path, monkeypatch, capsys):
    import tactopt.runner

    monkeypatch.setattr(tactopt.runner, "run_spec", lambda *a, **k: _record("failed", "boom"))
    rc = main(["train", "--budget", "smoke", "--store", str(tmp_path / "s.db")])
    assert rc == 1 and "failed" in capsys.readouterr().out


@pytest.mark.parametrize("exc", [ValueError("boom"), KeyError("boom"), FileNotFoundError("boom")])
def test_a_bug_is_not_reported_as_bad_input(exc, monkeypatch, capsys):
    """Only the library's own error types are user errors; a stray ValueError is a bug."""
    import tactopt.configs

    def broken(spec):
        raise exc

    monkeypatch.setattr(tactopt.configs, "resolve", broken)
    rc = main(["configs", "show", "A21"])
    err = capsys.readouterr().err
    assert rc == 1 and "Traceback" in err and "internal error" in err
    assert not any(ln.startswith("error:") for ln in err.splitlines())


def test_version(capsys):
    assert main(["--version"]) == 0
    assert capsys.readouterr().out.strip() == f"tactopt {__version__}"


# ---------------------------------------------------------------------------------------
# help texts and the runs table
# ---------------------------------------------------------------------------------------


def _help(command: str, option: str) -> str:
    cmd = typer.main.get_command(app).commands[command]
    (param,) = [p for p in cmd.params if option in p.opts]
    return param.help


def test_help_names_every_value(capsys):
    from tactopt.analysis.evaluators import EVALUATORS, SYNTHETIC_EPOCHS
    from tactopt.analysis.strategies import DEFAULT_STRATEGY, STRATEGIES
    from tactopt.envs import TASKS
    from tactopt.runner import Executor
    from tactopt.training.budget import BUDGETS

    # The tasks are too many for an option's two lines (tests/cli/test_help_concise.py): a
    # --task help names them all, or points to `tactopt tasks`, whose listing must then name
    # every one, each on a line of its own.
    assert main(["tasks"]) == 0
    listed = {ln.strip() for ln in capsys.readouterr().out.splitlines()}
    task_options = 0
    for command, cmd in typer.main.get_command(app).commands.items():
        for param in cmd.params:
            if "--task" in param.opts:
                task_options += 1
                text = param.help
                named = all(t in text for t in TASKS)
                assert named or ("`tactopt tasks`" in text and set(TASKS) <= listed), (command, text)
    assert task_options >= 8  # train, runs, pipeline, demo, suggest, importance, predict, evaluate
    for command in ("train", "pipeline"):
        assert all(b in _help(command, "--budget") for b in BUDGETS), command
    for command in ("pipeline", "suggest"):
        text = _help(command, "--strategy")
        assert all(s in text for s in STRATEGIES) and f"{DEFAULT_STRATEGY} (the default" in text
    for command in ("run", "pipeline"):
        assert all(e.value in _help(command, "--executor") for e in Executor)
    assert {e.value for e in EvaluatorKind} == set(EVALUATORS)
    # every training budget has a synthetic counterpart: `pipeline --evaluator synthetic --budget demo`
    assert set(BUDGETS) <= set(SYNTHETIC_EPOCHS)


def test_synthetic_pipeline_at_demo_budget_runs(tmp_path, capsys):
    db = tmp_path / "s.db"
    rc = main([*PIPELINE[:4], "demo", "--seeds", "0", "--max-evals", "4", "--verify-tasks", "block",
               "--store", str(db)])  # fmt: skip
    assert rc == 0 and "at budget demo" in capsys.readouterr().out


def test_runs_table_fits_80_columns(tmp_path):
    from tactopt.runner import list_runs
    from tactopt.store import RunSpec, open_store

    st = open_store(tmp_path / "s.db")
    long = "A21[Thumb1,Thumb2,Thumb3,Fore1,Fore2,Mid3,Ring1,Ring4,Little2,Little3,Palm]"
    for i, (task, config) in enumerate([("block-rotate-parallel", long), ("egg", "A21"), ("pen", "A0")]):
        st.submit(RunSpec(task=task, config=config, seed=i, budget="paper", evaluator="synthetic"))
    st.submit(RunSpec(task="block", config="A92", seed=10, budget="quick"))
    df = list_runs(st)
    buf = io.StringIO()
    Console(file=buf, width=80, color_system=None).print(_runs_table(df, "results/tactopt.db"))
    lines = buf.getvalue().splitlines()
    assert max(len(ln) for ln in lines) <= 80
    text = buf.getvalue()
    for key in df["key"]:
        assert key[:8] in text  # keys are never folded
    assert sum("pending" in ln for ln in lines) == len(df)  # one state per run, unbroken


def test_importance_table(tmp_path, capsys):
    p = tmp_path / "r.csv"
    rows = ["config,success,seed"] + [f"{'1' * k + '0' * (21 - k)},{0.2 + 0.02 * k:.2f},0" for k in range(22)]
    p.write_text("\n".join(rows) + "\n")
    rc = main(["importance", "--runs", str(p), "--format", "table", "--n-bootstrap", "5"])
    out = capsys.readouterr().out
    assert rc == 0 and "Thumb1" in out and "D1:" in out


def test_csv_with_byte_order_mark_is_read(tmp_path):
    from tactopt.analysis.csvio import read_runs_csv

    p = tmp_path / "r.csv"
    p.write_bytes(b"\xef\xbb\xbf" + CSV.encode())  # Excel's "CSV UTF-8"
    t = read_runs_csv(p)
    assert len(t) == 2 and t.seeds == (0, 0)
