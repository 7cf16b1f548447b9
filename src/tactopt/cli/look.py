"""Looking things up: `sensors`, `hands`, `configs list|show`, `tasks`, and `export` of the store."""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import TYPE_CHECKING

import typer
from rich.table import Table

from tactopt.errors import (
    storage_error,
)

if TYPE_CHECKING:  # numpy-backed: not imported for `--help`
    pass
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
from tactopt.report.text import listing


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
        listing(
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
