"""`tactopt pipeline` as a thin command (issue 9 items 1 and 4): the options become one
frozen `PipelineConfig` before the store is touched, the study runs from it, and the
presenters read the typed `PipelineResult`."""

from __future__ import annotations

import ast
import inspect
import json

import pytest

import tactopt.cli as cli
from tactopt.analysis.pipeline import prepare_pipeline, run_pipeline
from tactopt.analysis.result import PipelineResult
from tactopt.configs import A21_CHANNELS
from tactopt.report import text
from tactopt.store import open_store

#: A synthetic study small enough for a test (seconds), on the CLI and in Python.
ARGS = ["--evaluator", "synthetic", "--budget", "smoke", "--seeds", "0", "--max-evals", "12",
        "--verify-tasks", "block"]  # fmt: skip
KW = dict(
    evaluator="synthetic", budget="smoke", seeds=(0,), max_evals=12, verify_tasks=("block",), landscape=0
)


def _flat(text: str) -> str:
    return "".join(text.split())


def run(capsys, *args):
    rc = cli.main([str(a) for a in args])
    cap = capsys.readouterr()
    return rc, cap.out, cap.err


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    """The CLI's study and its store (one run shared by the tests below)."""
    db = tmp_path_factory.mktemp("thin") / "s.db"
    assert cli.main(["pipeline", *ARGS, "--store", str(db)]) == 0
    return db


def test_the_cli_runs_the_study_the_library_would(study):
    # same options, same PipelineConfig, same id: the library call resumes the CLI's study
    st = open_store(study)
    (pid,) = st.meta_keys("pipeline")
    n = len(st.runs())
    res = run_pipeline(st, **KW)
    assert res.id == pid and len(st.runs()) == n


def test_summary_reads_the_typed_result(study, capsys):
    st = open_store(study)
    (pid,) = st.meta_keys("pipeline")
    result = PipelineResult.from_dict(st.get_meta("pipeline", pid))  # the stored JSON, typed
    capsys.readouterr()
    text.print_pipeline_summary(result, "s.db")
    out = capsys.readouterr().out
    assert f"pipeline {pid} on block at budget smoke" in out and "SYNTHETIC" in out
    assert "sensor importance" in out and all(ch in out for ch in A21_CHANNELS)
    cg = result.cost_gap
    if cg.recommended_budget is None:
        assert "no recommendation" in out and "cost-gap optimum" not in out
    else:
        assert _flat(
            f"cost-gap optimum: {cg.recommended_budget} sensors -> {cg.recommended_config}"
        ) in _flat(out)
    for label, group in result.importance.groups.items():
        assert f"{label}:{group.config}" in _flat(out)


def test_a_strategy_cap_is_refused_before_the_store(capsys, tmp_path, monkeypatch):
    # the uncertainty strategy caps max_evals at 200; once the store was opened first
    monkeypatch.chdir(tmp_path)
    rc, out, err = run(capsys, "pipeline", *ARGS, "--strategy", "uncertainty", "--max-evals", "500",
                       "--store", "s.db")  # fmt: skip
    assert rc == 2 and out == "" and "max_evals 500" in err
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize(
    "args, line",
    [
        (["--strategy", "nope"], "error: --strategy: unknown 'nope'"),
        (["--budget", "huge"], "error: --budget: unknown 'huge'"),
    ],
)
def test_config_errors_name_the_option(capsys, tmp_path, monkeypatch, args, line):
    monkeypatch.chdir(tmp_path)
    rc, out, err = run(capsys, "pipeline", *ARGS, *args, "--store", "s.db")
    assert rc == 2 and out == "" and err.startswith(line), err
    assert list(tmp_path.iterdir()) == []


def test_importance_table_is_the_json_and_no_pipeline_footer(capsys, tmp_path):
    p = tmp_path / "r.csv"
    rows = ["config,success,seed"] + [f"{'1' * k + '0' * (21 - k)},{0.2 + 0.02 * k:.2f},0" for k in range(22)]
    p.write_text("\n".join(rows) + "\n")
    rc, out, _ = run(capsys, "importance", "--runs", p, "--n-bootstrap", "5")
    data = json.loads(out)
    rc2, table, _ = run(capsys, "importance", "--runs", p, "--n-bootstrap", "5", "--format", "table")
    assert rc == rc2 == 0
    for ch in data["channels"]:
        assert f"{ch['coef']:+.4f}" in table and ch["class"] in table
    for label, name in data["group_configs"].items():
        assert f"{label}:{name}" in _flat(table)  # long names wrap at the terminal's width
    # a CSV is not a store: no "tactopt report --store r.csv" hint
    assert "tactopt report" not in table and "pipeline -" not in table


FUNCTIONS = [(cli, "_pipeline"), (cli, "_pipeline_config"), (cli, "suggest"), (cli, "importance"),
             (text, "print_pipeline_summary"), (text, "print_importance"), (text, "importance_table"),
             (text, "print_cost_gap")]  # fmt: skip


@pytest.mark.parametrize("where, name", FUNCTIONS, ids=[n for _, n in FUNCTIONS])
def test_each_function_reads_in_one_screen(where, name):
    (node,) = ast.parse(inspect.getsource(getattr(where, name))).body
    assert node.end_lineno - node.lineno + 1 <= 50, f"{name}: split it"


def test_a_source_run_gives_the_study_its_seed_and_a_retraining_fallback(tmp_path):
    from tactopt.analysis.evaluators import RLEvaluator
    from tactopt.runner import make_spec

    db, ckpt = tmp_path / "s.db", tmp_path / "policy.pt"
    ckpt.write_bytes(b"")  # the checkpoint is only looked for, not loaded, before the study runs
    st = open_store(db)
    src = make_spec("block-rotate-z", "A21", 7, "smoke", conditioning="keep-p")
    st.submit(src)
    st.claim(src.key, "test")
    st.complete(src.key, {"final_success": 0.0}, {"checkpoint": str(ckpt)})
    config = cli._pipeline_config(
        cli.EvaluatorKind.amortized, task="block-rotate-z", budget="smoke", seeds="0,1", strategy=None,
        max_evals=24, batch_size=1, verify_tasks="block-rotate-z", landscape=0, cost_model=None,
    )  # fmt: skip
    rl = dict(executor="inline", jobs=1, progress=False, transfer_episodes=1000, address=None)
    ev, config = prepare_pipeline(config, open_store(db), rl, {"episodes": 50, "source": src.key})
    assert config.seeds == (7,) and ev.source.key == src.key
    assert isinstance(ev.fallback, RLEvaluator) and ev.fallback.executor == "inline"
    assert [r.key for r in open_store(db).runs()] == [src.key]  # nothing else written
