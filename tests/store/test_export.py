"""The export schema (docs/export.md): the same columns and types whatever the store holds."""

import json
import os
import stat
from pathlib import Path

import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from tactopt.runner import LIST_COLUMNS, list_runs
from tactopt.store import RunSpec, export, open_store
from tactopt.store.export import EPOCH_COLUMNS, RUN_COLUMNS, SCHEMA_VERSION, arrow_schema


def _spec(seed, config="A21", **params):
    return RunSpec("block", config, seed, "smoke", params=params)


def _empty(tmp_path):
    return open_store(tmp_path / "s.db")


def _subdir(tmp_path, name):
    (tmp_path / name).mkdir()
    return tmp_path / name


def _failed(tmp_path):
    st = open_store(tmp_path / "s.db")
    k = st.submit(_spec(0, budget={"epochs": 4})).key
    st.claim(k, "w")
    st.log_epoch(k, 0, {"test_success": 0.25, "env_steps": 40})
    st.fail(k, "Traceback (most recent call last):\n  ...\nValueError: boom")
    st.submit(_spec(1))  # pending
    return st


def _complete(tmp_path):
    st = open_store(tmp_path / "s.db")
    k = st.submit(_spec(0, budget={"epochs": 2})).key
    st.claim(k, "w")
    for e in range(2):
        st.log_epoch(
            k, e, {"test_success": 0.5 * e, "env_steps": 40 * (e + 1), "critic_loss": 0.1, "extra": 7}
        )
    result = {"final_success": 0.4, "eval_successes": [0.3, 0.5], "env_steps": 80, "epochs": 2}
    st.complete(k, result, {"checkpoint": "/a/checkpoint.pt", "policy": "/a/policy.pt"})
    k2 = st.submit(_spec(1, "A0", n_epochs=30)).key  # a synthetic-style run: no epochs logged
    st.claim(k2, "w")
    st.complete(k2, {"final_success": 0.1, "eval_successes": [0.1] * 3, "synthetic": True})
    return st


STORES = {"empty": _empty, "failed": _failed, "complete": _complete}


@pytest.mark.parametrize("kind", sorted(STORES))
def test_same_columns_and_types_whatever_the_store_holds(tmp_path, kind):
    st = STORES[kind](tmp_path)
    ref = _empty(_subdir(tmp_path, "ref"))
    for df, ref_df, cols in (
        (st.dataframe(), ref.dataframe(), RUN_COLUMNS),
        (st.epochs_dataframe(), ref.epochs_dataframe(), EPOCH_COLUMNS),
    ):
        assert list(df.columns) == [c for c, _ in cols]
        assert df.dtypes.to_dict() == ref_df.dtypes.to_dict()
    for epochs, cols in ((False, RUN_COLUMNS), (True, EPOCH_COLUMNS)):
        p = tmp_path / f"out-{epochs}.parquet"
        st.export(p, epochs=epochs)
        schema = pq.read_schema(p)
        assert schema.remove_metadata() == arrow_schema(cols).remove_metadata()
        assert schema.metadata[b"tactopt_export_schema"] == str(SCHEMA_VERSION).encode()
        c = tmp_path / f"out-{epochs}.csv"
        st.export(c, epochs=epochs)
        assert list(pd.read_csv(c).columns) == [n for n, _ in cols]


def test_parquet_holds_lists_datetimes_and_integers(tmp_path):
    st = _complete(tmp_path)
    st.export(tmp_path / "r.parquet")
    t = pq.read_table(tmp_path / "r.parquet")
    assert t.schema.field("eval_successes").type == pa.list_(pa.float64())
    assert t.schema.field("finished_at").type == pa.timestamp("ns", tz="UTC")
    assert t.schema.field("env_steps").type == pa.int64()
    df = pd.read_parquet(tmp_path / "r.parquet").set_index("config")
    assert list(df.loc["A21", "eval_successes"]) == [0.3, 0.5]
    assert isinstance(df.loc["A21", "finished_at"], pd.Timestamp)
    rec = st.runs(config="A21")[0]
    assert df.loc["A21", "finished_at"].timestamp() == pytest.approx(rec.finished_at, abs=1e-6)
    assert df.loc["A21", "checkpoint"] == "/a/checkpoint.pt" and df.loc["A21", "policy"] == "/a/policy.pt"


def test_epochs_means_one_thing(tmp_path):
    df = _complete(tmp_path).dataframe().set_index("config")
    # logged epochs, of the planned ones; the result's own "epochs" does not override it
    assert (df.loc["A21", "epochs"], df.loc["A21", "epochs_total"]) == (2, 2)
    assert (df.loc["A0", "epochs"], df.loc["A0", "epochs_total"]) == (0, 30)
    assert df.loc["A21", "test_success"] == 0.5  # of the last logged epoch
    f = _failed(_subdir(tmp_path, "f")).dataframe()
    row = f[f.state == "failed"].iloc[0]
    assert (row.epochs, row.epochs_total, row.test_success) == (1, 4, 0.25)


def test_epochs_table_keeps_every_metric(tmp_path):
    e = _complete(tmp_path).epochs_dataframe()
    assert list(e.epoch) == [0, 1] and list(e.env_steps) == [40, 80]
    assert json.loads(e.metrics.iloc[1]) == {
        "test_success": 0.5,
        "env_steps": 80,
        "critic_loss": 0.1,
        "extra": 7,
    }


def test_csv_cells_are_plain(tmp_path):
    st = _complete(tmp_path)
    st.export(tmp_path / "r.csv")
    df = pd.read_csv(tmp_path / "r.csv").set_index("config")
    assert json.loads(df.loc["A21", "eval_successes"]) == [0.3, 0.5]
    assert (tmp_path / "r.csv").read_text().count(",80,") == 1  # an integer, not 80.0
    assert pd.Timestamp(df.loc["A21", "finished_at"]).tzinfo is not None


def test_exports_have_ordinary_permissions(tmp_path):
    from typer.testing import CliRunner

    from tactopt.cli import app

    st = _complete(tmp_path)
    old = os.umask(0o022)
    try:
        st.export(tmp_path / "lib.parquet")
        r = CliRunner().invoke(app, ["export", str(tmp_path / "cli.csv"), "--store", str(tmp_path / "s.db")])
    finally:
        os.umask(old)
    assert r.exit_code == 0, r.output
    for name in ("lib.parquet", "cli.csv"):
        assert stat.S_IMODE(os.stat(tmp_path / name).st_mode) == 0o644
    assert sorted(p.name for p in tmp_path.iterdir() if p.name.startswith(".")) == []  # no temp left


def test_list_runs_is_a_view_of_the_store_frame(tmp_path):
    st = _failed(tmp_path)
    df = list_runs(st)
    assert tuple(df.columns) == LIST_COLUMNS
    full = st.dataframe()
    pd.testing.assert_frame_equal(
        df.drop(columns="error"), full.loc[:, list(LIST_COLUMNS)].drop(columns="error")
    )
    assert df.loc[df.state == "failed", "error"].iloc[0] == "ValueError: boom"


# -- docs/export.md: its column tables are the schema's, in the files' order -------------------

DOCS = Path(__file__).resolve().parents[2] / "docs" / "export.md"


@pytest.mark.parametrize(
    ("columns", "meanings"),
    [(RUN_COLUMNS, export.RUN_MEANINGS), (EPOCH_COLUMNS, export.EPOCH_MEANINGS)],
    ids=["runs", "epochs"],
)
def test_every_column_has_a_meaning(columns, meanings):
    assert list(meanings) == [name for name, _ in columns]  # no column left out, none extra
    assert all(kind in export.KIND_WORDS for _, kind in columns)


def test_docs_tables_are_the_schema():
    """A column added, moved or renamed in export.py without `make docs` fails here."""
    text = DOCS.read_text()
    assert export.docs_with_schema(text) == text, "docs/export.md is stale: run `make docs`"
    runs = text.split(export.DOCS_BEGIN.format("runs"))[1].split(export.DOCS_END.format("runs"))[0]
    listed = [line.split("`")[1] for line in runs.splitlines() if line.startswith("| `")]
    assert listed == [name for name, _ in RUN_COLUMNS]
    assert listed.index("seed") == listed.index("config") + 1  # issue 23: seed follows config


def test_files_have_the_documented_order(tmp_path):
    store = open_store(tmp_path / "s.db")
    store.submit(_spec(0))
    for suffix in (".csv", ".parquet"):
        out = tmp_path / f"runs{suffix}"
        store.export(out)
        got = list(pd.read_csv(out).columns) if suffix == ".csv" else pq.read_schema(out).names
        assert got == [name for name, _ in RUN_COLUMNS]


def test_stale_docs_are_caught():
    text = DOCS.read_text().replace("| `seed` | integer | the spec's seed |\n", "")
    assert export.docs_with_schema(text) != text
    with pytest.raises(ValueError, match="runs table"):
        export.docs_with_schema("no markers here")
