"""The ``tactopt`` command line: thin commands over the library.

Every command parses its arguments, calls the library, and prints. Errors in what the
user gave (unknown sensor, malformed file, impossible budget...) print one line starting
with ``error:`` and exit with status 2; nothing is half-written.
"""

from __future__ import annotations

import enum
import json
import logging
import sys
from pathlib import Path

import typer
from rich.console import Console
from rich.table import Table

app = typer.Typer(
    help="tactopt: which touch sensors does a tactile robot hand need, and how many?\n\n"
    "Trains RL policies under sensor configurations, learns which sensors help, and writes a "
    "deployment guide. Start with `tactopt demo`, or `tactopt configs show A21`.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)
configs_app = typer.Typer(help="List and inspect sensor configurations.", no_args_is_help=True)
app.add_typer(configs_app, name="configs")

out = Console()
err = Console(stderr=True)


class UsageError(Exception):
    """Bad user input; printed as `error: ...`, exit status 2."""


class Format(str, enum.Enum):
    table = "table"
    json = "json"


DEFAULT_STORE = "results/tactopt.db"
StoreOpt = typer.Option(DEFAULT_STORE, "--store", help="SQLite results store (created if missing).")


# ---------------------------------------------------------------------------------------
# sensors & configs
# ---------------------------------------------------------------------------------------


@app.command()
def sensors(fmt: Format = typer.Option(Format.table, "--format", help="table or json")):
    """The Shadow Hand's 92 touch sensors with finger, segment, face, category, observation
    index and site position (palm frame, metres), discovered from the MuJoCo model."""
    from tactopt.sensors import shadow_hand_sensors

    s = shadow_hand_sensors()
    if fmt is Format.json:
        print(json.dumps([x.to_dict() for x in s], indent=2))
        return
    t = Table(title=f"{len(s)} touch sensors (robot0:TS_*)")
    for col in ("#", "name", "finger", "segment", "face", "category", "obs", "position (m)"):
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
            " ".join(f"{v:+.3f}" for v in x.position),
        )
    out.print(t)


@configs_app.command("list")
def configs_list():
    """The built-in configurations (paper, Section IV-A) and how to name subsets."""
    from tactopt import configs as C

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


@configs_app.command("show")
def configs_show(
    name: str = typer.Argument(
        ..., help="A built-in (A21), a subset ('A21[Thumb2,Ring2]'), a 21-char mask, or a .toml/.json file."
    ),
    fmt: Format = typer.Option(Format.table, "--format", help="table or json"),
):
    """One configuration's channels and the raw sensors each channel ORs together."""
    from tactopt import configs as C

    c = C.resolve(name)
    if fmt is Format.json:
        print(json.dumps(c.to_dict(), indent=2))
        return
    t = Table(title=f"{c.name}: {c.n_channels} channels")
    t.add_column("channel")
    t.add_column("raw sensors")
    for ch in c.channels:
        t.add_row(ch.name, ", ".join(s.removeprefix("robot0:TS_") for s in ch.sensors))
    out.print(t)


# ---------------------------------------------------------------------------------------
# store
# ---------------------------------------------------------------------------------------


def _open_existing_store(path: str):
    from tactopt.store import open_store

    if not Path(path).exists():
        raise UsageError(
            f"store {path!r} does not exist; run `tactopt train`, `tactopt run` or `tactopt pipeline` first, or pass --store"
        )
    return open_store(path)


@app.command()
def export(
    out_path: Path = typer.Argument(..., help="Output file: .csv or .parquet."),
    store: str = StoreOpt,
    epochs: bool = typer.Option(
        False, "--epochs", help="Export per-epoch metrics instead of one row per run."
    ),
):
    """Export the store's runs (or per-epoch metrics) to CSV or Parquet."""
    import os
    import tempfile

    if out_path.suffix not in (".csv", ".parquet"):
        raise UsageError(f"export path {str(out_path)!r}: use a .csv or .parquet extension")
    st = _open_existing_store(store)
    df = st.epochs_dataframe() if epochs else st.dataframe()
    out_path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=out_path.parent, suffix=out_path.suffix)
    os.close(fd)
    try:  # write then rename: never a half-written file at out_path
        df.to_csv(tmp, index=False) if out_path.suffix == ".csv" else df.to_parquet(tmp, index=False)
        os.replace(tmp, out_path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
    out.print(f"wrote {len(df)} rows to {out_path}")


# ---------------------------------------------------------------------------------------
# entry point
# ---------------------------------------------------------------------------------------


def main(argv: list[str] | None = None) -> int:
    """Console entry point: maps user errors to one line and exit status 2."""
    from tactopt.configs import ConfigError

    logging.basicConfig(level=logging.WARNING, format="%(levelname)s %(name)s: %(message)s")
    try:
        app(args=argv, standalone_mode=False)
    except (UsageError, ConfigError, ValueError, KeyError, FileNotFoundError) as e:
        msg = e.args[0] if isinstance(e, KeyError) and e.args else str(e)
        err.print(f"[bold red]error:[/] {msg}", highlight=False, soft_wrap=True)
        return 2
    except typer.Exit as e:
        return e.exit_code
    except typer.Abort:
        err.print("aborted")
        return 130
    except typer.TyperException as e:  # usage errors found by the parser
        if hasattr(e, "show"):
            e.show()
        else:
            err.print(f"error: {e}")
        return int(getattr(e, "exit_code", 2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
