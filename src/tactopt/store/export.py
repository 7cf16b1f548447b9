"""The export schema: the one view of a store's runs and epochs as tables (docs/export.md).

:func:`runs_frame` turns :class:`~tactopt.store.base.RunRecord` objects into a
:class:`pandas.DataFrame` and :func:`epochs_frame` their per-epoch metrics; both always have
the columns of :data:`RUN_COLUMNS` / :data:`EPOCH_COLUMNS`, in that order and with those
types, whatever the store holds (no runs, only failed runs, runs of any evaluator).
:func:`write_table` writes such a frame to CSV or Parquet with the same schema.

Column kinds
------------
``str``      text; missing is ``None`` (Parquet ``string``).
``int``      never missing: ``int64``.
``int?``     an integer that can be missing: ``float64`` with NaN in pandas (as pandas reads
             a nullable integer), ``int64`` with nulls in Parquet.
``float``    ``float64``; missing is NaN (Parquet: null).
``floats``   a list of floats; missing is ``None``. Parquet ``list<double>``; CSV JSON text.
``datetime`` ``datetime64[ns, UTC]``; missing is NaT. Parquet ``timestamp[ns, UTC]``; CSV
             ISO 8601.
"""

from __future__ import annotations

import json
import os
import uuid
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

from tactopt.errors import InputError, storage_error
from tactopt.store.canonical import canonical_json

#: Bumped when a column is removed or changes meaning (adding one is compatible).
SCHEMA_VERSION = 1

#: One row per run: (column, kind). See docs/export.md for what each means.
RUN_COLUMNS: tuple[tuple[str, str], ...] = (
    ("key", "str"),
    ("task", "str"),
    ("config", "str"),
    ("seed", "int"),
    ("budget", "str"),
    ("evaluator", "str"),
    ("version", "str"),
    ("state", "str"),
    ("attempts", "int"),
    ("worker", "str"),
    ("error", "str"),
    ("epochs", "int"),
    ("epochs_total", "int?"),
    ("test_success", "float"),
    ("final_success", "float"),
    ("stderr", "float"),
    ("eval_successes", "floats"),
    ("eval_episodes", "int?"),
    ("env_steps", "int?"),
    ("grad_steps", "int?"),
    ("wall_time_s", "float"),
    ("checkpoint", "str"),
    ("policy", "str"),
    ("created_at", "datetime"),
    ("started_at", "datetime"),
    ("finished_at", "datetime"),
    ("params", "str"),
    ("result", "str"),
    ("artifacts", "str"),
)

#: One row per (run, epoch): (column, kind).
EPOCH_COLUMNS: tuple[tuple[str, str], ...] = (
    ("key", "str"),
    ("task", "str"),
    ("config", "str"),
    ("seed", "int"),
    ("budget", "str"),
    ("evaluator", "str"),
    ("epoch", "int"),
    ("test_success", "float"),
    ("train_success", "float"),
    ("env_steps", "int?"),
    ("grad_steps", "int?"),
    ("samples", "int?"),
    ("wall_time", "float"),
    ("epoch_time", "float"),
    ("critic_loss", "float"),
    ("actor_loss", "float"),
    ("metrics", "str"),
)

#: What each column of :data:`RUN_COLUMNS` means: the third column of docs/export.md's runs
#: table, which :func:`schema_markdown` writes from these two tuples (so the docs list the
#: columns in the files' order; ``tests/store/test_export.py`` checks they match).
RUN_MEANINGS: Mapping[str, str] = {
    "key": "the run's id: a hash of its spec",
    "task": "the spec's task",
    "config": "the spec's sensor configuration",
    "seed": "the spec's seed",
    "budget": "the spec's budget preset",
    "evaluator": "the spec's evaluator: `rl`, `synthetic`, ...",
    "version": "the spec's version (of the evaluator's code)",
    "state": "`pending`, `running`, `complete` or `failed`",
    "attempts": "times the run was claimed",
    "worker": "the worker that last claimed it",
    "error": "the traceback of the last failure (missing once the run is retried or complete)",
    "epochs": "**epochs with metrics in the store**: the run's progress (0 for runs that log none, "
    "e.g. synthetic runs by default)",
    "epochs_total": "epochs the run plans: its budget's `epochs` (training), its `n_epochs` (synthetic)",
    "test_success": "test success of the last logged epoch",
    "final_success": "the result: mean success of the evaluation epochs after training (Sec. IV-D)",
    "stderr": "standard error of `final_success`, where the evaluator reports one (amortized)",
    "eval_successes": "success of each evaluation epoch",
    "eval_episodes": "episodes per evaluation epoch",
    "env_steps": "environment steps of the training",
    "grad_steps": "gradient steps of the training",
    "wall_time_s": "training wall time in seconds",
    "checkpoint": "path of the training checkpoint (for a zero-shot run: its source's checkpoint)",
    "policy": "path of the policy-only file (`tactopt.load_policy`)",
    "created_at": "when the run was submitted (UTC)",
    "started_at": "when the run was last claimed (UTC)",
    "finished_at": "when the run completed or failed (UTC)",
    "params": "the spec's parameters as canonical JSON",
    "result": "the whole result as canonical JSON (every field, including those without a column)",
    "artifacts": "every artifact path as canonical JSON (`checkpoint`, `policy`, `tensorboard`, ...)",
}

#: What each column of :data:`EPOCH_COLUMNS` means (as :data:`RUN_MEANINGS`).
EPOCH_MEANINGS: Mapping[str, str] = {
    "key": "the run's id, as in the runs table",
    "task": "the run's task",
    "config": "the run's sensor configuration",
    "seed": "the run's seed",
    "budget": "the run's budget preset",
    "evaluator": "the run's evaluator",
    "epoch": "the epoch's index, from 0",
    "test_success": "success over the epoch's test episodes",
    "train_success": "success of the epoch's exploring training episodes",
    "env_steps": "environment steps at the end of the epoch",
    "grad_steps": "gradient steps at the end of the epoch",
    "samples": "samples learned from by the end of the epoch (gradient steps x batch size)",
    "wall_time": "seconds since the run started (resumes included)",
    "epoch_time": "seconds this epoch took",
    "critic_loss": "the epoch's mean critic loss",
    "actor_loss": "the epoch's mean actor loss",
    "metrics": "all the epoch's metrics as canonical JSON",
}

#: A column kind in words, as docs/export.md's table of types names it.
KIND_WORDS: Mapping[str, str] = {
    "str": "text",
    "int": "integer",
    "int?": "integer or missing",
    "float": "number",
    "floats": "list of numbers",
    "datetime": "time",
}

#: The generated tables in docs/export.md sit between these lines (``{}``: ``runs``, ``epochs``).
DOCS_BEGIN = "<!-- {} table: written by `make docs` from tactopt/store/export.py; edit it there -->"
DOCS_END = "<!-- end of generated {} table -->"


def schema_markdown(table: str) -> str:
    """The Markdown table of ``table``'s columns (``runs`` or ``epochs``), in the files' order."""
    columns, meanings = {"runs": (RUN_COLUMNS, RUN_MEANINGS), "epochs": (EPOCH_COLUMNS, EPOCH_MEANINGS)}[
        table
    ]
    lines = ["| column | kind | meaning |", "|---|---|---|"]
    lines += [f"| `{name}` | {KIND_WORDS[kind]} | {meanings[name]} |" for name, kind in columns]
    return "\n".join(lines)


def docs_with_schema(text: str) -> str:
    """``text`` (docs/export.md) with each generated table replaced by :func:`schema_markdown`."""
    for table in ("runs", "epochs"):
        begin, end = DOCS_BEGIN.format(table), DOCS_END.format(table)
        head, sep, rest = text.partition(begin + "\n")
        _, sep2, tail = rest.partition(end)
        if not sep or not sep2:
            raise ValueError(f"docs/export.md has no {begin!r} ... {end!r} block")
        text = f"{head}{begin}\n{schema_markdown(table)}\n{end}{tail}"
    return text


_RESULT_COLUMNS = ("final_success", "stderr", "eval_successes", "eval_episodes", "env_steps", "grad_steps")


def _json(v) -> str | None:
    return None if v is None else canonical_json(v)


def _planned_epochs(params: Mapping, result: Mapping) -> int | None:
    budget = params.get("budget")
    if isinstance(budget, Mapping) and budget.get("epochs") is not None:
        return int(budget["epochs"])  # a training run's budget
    if params.get("n_epochs") is not None:
        return int(params["n_epochs"])  # a synthetic run's simulated curve
    return int(result["epochs"]) if isinstance(result.get("epochs"), int) else None


def run_row(rec, epochs: Sequence[Mapping]) -> dict[str, Any]:
    """The :data:`RUN_COLUMNS` values of one record and its logged epochs."""
    spec, res, arts = rec.spec, rec.result or {}, rec.artifacts or {}
    evals = res.get("eval_successes")
    return {
        "key": rec.key,
        "task": spec.task,
        "config": spec.config,
        "seed": int(spec.seed),
        "budget": spec.budget,
        "evaluator": spec.evaluator,
        "version": spec.version,
        "state": rec.state.value,
        "attempts": int(rec.attempts),
        "worker": rec.worker,
        "error": rec.error,
        # ``epochs`` is one thing: epochs with metrics in the store (a run's progress)
        "epochs": len(epochs),
        "epochs_total": _planned_epochs(spec.params, res),
        "test_success": epochs[-1].get("test_success") if epochs else None,
        **{k: res.get(k) for k in _RESULT_COLUMNS},
        "eval_successes": [float(v) for v in evals] if isinstance(evals, list) else None,
        "wall_time_s": res.get("wall_time_s"),
        "checkpoint": arts.get("checkpoint") or arts.get("source_checkpoint"),
        "policy": arts.get("policy"),
        "created_at": rec.created_at,
        "started_at": rec.started_at,
        "finished_at": rec.finished_at,
        "params": _json(spec.params),
        "result": _json(rec.result),
        "artifacts": _json(arts),
    }


def _frame(rows: list[dict], columns: Sequence[tuple[str, str]]):
    import numpy as np
    import pandas as pd

    data = {}
    for name, kind in columns:
        vals = [r.get(name) for r in rows]
        if kind == "int":
            data[name] = pd.Series(vals, dtype="int64")
        elif kind in ("int?", "float"):
            data[name] = pd.Series([np.nan if v is None else float(v) for v in vals], dtype="float64")
        elif kind == "datetime":
            secs = pd.Series([np.nan if v is None else float(v) for v in vals], dtype="float64")
            data[name] = pd.to_datetime(secs, unit="s", utc=True).astype("datetime64[ns, UTC]")
        else:  # str, floats
            data[name] = pd.Series(vals, dtype=object)
    return pd.DataFrame(data, columns=[c for c, _ in columns])


def runs_frame(records: Iterable, epochs_of) -> Any:
    """Records as a DataFrame with exactly :data:`RUN_COLUMNS`.

    Parameters
    ----------
    records : iterable of RunRecord
    epochs_of : callable
        ``epochs_of(key) -> list[dict]``, the run's logged epochs (``Store.epochs``).
    """
    return _frame([run_row(r, epochs_of(r.key)) for r in records], RUN_COLUMNS)


def epochs_frame(records: Iterable, epochs_of) -> Any:
    """The records' logged epochs as a DataFrame with exactly :data:`EPOCH_COLUMNS`.

    Metrics without a column of their own are in ``metrics`` (JSON of all of the epoch's).
    """
    rows = []
    for r in records:
        ident = {
            "key": r.key,
            "task": r.spec.task,
            "config": r.spec.config,
            "seed": int(r.spec.seed),
            "budget": r.spec.budget,
            "evaluator": r.spec.evaluator,
        }
        for e in epochs_of(r.key):
            metrics = {k: v for k, v in e.items() if k != "epoch"}
            rows.append({**ident, **metrics, "epoch": int(e["epoch"]), "metrics": _json(metrics)})
    return _frame(rows, EPOCH_COLUMNS)


def arrow_schema(columns: Sequence[tuple[str, str]]):
    """The Parquet (Arrow) schema of a table with ``columns``."""
    import pyarrow as pa

    types = {
        "str": pa.string(),
        "int": pa.int64(),
        "int?": pa.int64(),
        "float": pa.float64(),
        "floats": pa.list_(pa.float64()),
        "datetime": pa.timestamp("ns", tz="UTC"),
    }
    meta = {"tactopt_export_schema": str(SCHEMA_VERSION)}
    return pa.schema([pa.field(c, types[k]) for c, k in columns], metadata=meta)


def write_table(df, path: str | Path, columns: Sequence[tuple[str, str]]) -> None:
    """Write a frame of :func:`runs_frame`/:func:`epochs_frame` to ``path`` (.csv or .parquet).

    Parquet gets :func:`arrow_schema` whatever the rows hold (an empty table has the same
    types as a full one). The file is written under a temporary name in the same folder and
    renamed, so ``path`` is never half written; it gets the permissions of any new file
    (``0666`` less the umask).
    """
    p = Path(path)
    if p.suffix not in (".csv", ".parquet"):
        raise InputError(f"export path {str(p)!r}: use a .csv or .parquet extension")
    tmp = p.with_name(f".{p.name}.{uuid.uuid4().hex[:12]}.tmp")
    try:
        _write(df, tmp, p.suffix, columns)
        os.replace(tmp, p)
    except OSError as e:  # a full disk or an I/O error: StorageError naming the export file
        if (fault := storage_error(e, p, "export file")) is None:
            raise
        raise fault from None
    finally:
        tmp.unlink(missing_ok=True)


def _write(df, path: Path, suffix: str, columns) -> None:
    kinds = dict(columns)
    if suffix == ".csv":
        out = df.copy()
        for c in out.columns:
            if kinds.get(c) == "floats":  # a list in a CSV cell: JSON text
                out[c] = [None if v is None else json.dumps(v) for v in out[c]]
            elif kinds.get(c) == "int?":  # 3, not 3.0
                out[c] = out[c].astype("Int64")
        out.to_csv(path, index=False)
        return
    import pyarrow as pa
    import pyarrow.parquet as pq

    schema = arrow_schema(columns)
    arrays = []
    for field in schema:
        s = df[field.name]
        if kinds[field.name] == "int?":
            s = s.astype("Int64")  # NaN -> null, so Parquet holds integers
        arrays.append(pa.array(s, type=field.type, from_pandas=True))
    pq.write_table(pa.Table.from_arrays(arrays, schema=schema), path)


def update_docs(path: str | Path = "docs/export.md") -> None:
    """Rewrite the generated tables of ``path`` (``make docs``)."""
    p = Path(path)
    p.write_text(docs_with_schema(p.read_text()))
