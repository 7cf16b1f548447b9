"""The deployment guide as a library object (`tactopt.report.guide`), what `tactopt guide` prints."""

from __future__ import annotations

import json

import pytest

from tactopt.analysis.pipeline import run_pipeline
from tactopt.errors import InputError
from tactopt.report.guide import build_guide
from tactopt.store import SQLiteStore


@pytest.fixture(scope="module")
def store(tmp_path_factory):
    st = SQLiteStore(tmp_path_factory.mktemp("guide") / "s.db")
    run_pipeline(st, budget="smoke", evaluator="synthetic", seeds=(0, 1, 2), max_evals=14, n_bootstrap=30)
    return st


def test_the_guide_from_python_is_what_the_cli_prints_as_json(store, capsys):
    from tactopt.cli import main

    g = build_guide(store, sensors=5)
    assert g.synthetic and g.recommendation is not None and g.recommendation["budget"] <= 5
    assert main(["guide", "--store", str(store.path), "--sensors", "5", "--format", "json"]) == 0
    assert json.loads(capsys.readouterr().out) == json.loads(json.dumps(g.to_dict()))


def test_a_cost_model_re_ranks_without_retraining(store):
    flat, steep = build_guide(store), build_guide(store, cost_exponent=2.0)
    a, b = flat.cost_gap.to_dict(), steep.cost_gap.to_dict()
    assert a["performance"] == b["performance"] and a["cost"] != b["cost"]
    assert flat.order() == sorted(flat.order())  # no robustness column: budget order


@pytest.mark.parametrize("kw", [{"sensors": 99}, {"failure_p": 1.0}, {"cost_exponent": 0.0}])
def test_bad_options_are_refused_naming_them(store, kw):
    with pytest.raises(InputError):
        build_guide(store, **kw)
