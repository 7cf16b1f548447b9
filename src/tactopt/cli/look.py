"""Looking things up: `sensors`, `hands`, `configs list|show`, `tasks`, and `export` of the store."""

from __future__ import annotations

import json
import os
from pathlib import Path

import typer

from tactopt.cli.options import (
    Format,
    HandOpt,
    ReadStoreOpt,
    UsageError,
    _check_output,
    _hand,
    _open_existing_store,
    app,
    configs_app,
    out,
)
from tactopt.errors import storage_error
from tactopt.report.text import listing, print_config, print_configs, print_hands, print_sensors


@app.command(epilog="details: docs/cli.md#sensors")
def sensors(
    fmt: Format = typer.Option(Format.table, "--format", help="A table or JSON."),
    hand: str | None = HandOpt,
):
    """The touch sensors of a hand, discovered from its MuJoCo model.

    The Shadow Hand's 92 (or --hand's), each with finger, segment, face, category,
    observation index and site position (palm frame; metres in JSON, mm in the table)."""
    h = _hand(hand)
    if fmt is Format.json:
        print(json.dumps([x.to_dict() for x in h.sensors], indent=2))
        return
    print_sensors(h)


@app.command("hands", epilog="details: docs/cli.md#hands")
def hands_cmd(
    spec: list[Path] = typer.Option(
        [], "--spec", metavar="FILE", help="Also a hand spec file (TOML); repeatable."
    ),
    fmt: Format = typer.Option(Format.table, "--format", help="A table or JSON."),
):
    """The robot hands: sensors, channels, configurations, tasks."""
    from tactopt.envs.tasks import hand_rows
    from tactopt.hands.spec import load_hand_spec

    for p in spec:  # every spec checked before anything is shown
        load_hand_spec(p)
    rows = hand_rows()
    if fmt is Format.json:
        print(json.dumps(rows, indent=2))
        return
    print_hands(rows)


@configs_app.command("list", epilog="details: docs/cli.md#configs-list")
def configs_list(hand: str | None = HandOpt):
    """The built-in configurations and how to name subsets.

    The Shadow Hand's are the paper's (Section IV-A); with --hand, that hand's."""
    print_configs(_hand(hand))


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
    from tactopt.configs import resolve

    c = resolve(name, hand=_hand(hand) if hand is not None else None)
    if fmt is Format.json:
        print(json.dumps(c.to_dict(), indent=2))
        return
    print_config(c)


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


@app.command(epilog="details: docs/cli.md#tasks")
def tasks():
    """The task names and the Gymnasium env ids they map to."""
    from tactopt.envs import TASKS

    entries = [(name, t.description, [("env id", t.env_id())]) for name, t in TASKS.items()]
    out.print(listing("tasks (env ids with boolean touch)", entries))
