"""The pipeline: `pipeline` (and the `_pipeline` that `demo` shares), `estimate`, `guide` and `report`."""

from __future__ import annotations

import contextlib
import logging
import time
from pathlib import Path

import typer

from tactopt.cli.options import (
    DeviceOpt,
    EvaluatorKind,
    Format,
    ReadStoreOpt,
    RunsPerGpuOpt,
    StoreOpt,
    _as_options,
    _check_output,
    _cost_model,
    _evaluator_kind,
    _hand,
    _make_dir,
    _open_existing_store,
    _open_store,
    _pipeline_config,
    app,
    err,
    out,
    with_pipeline_options,
)
from tactopt.errors import TactoptError
from tactopt.report.text import (
    line_progress,
    print_estimate,
    print_guide,
    print_json,
    print_pipeline_summary,
    stage_progress,
)


@app.command(epilog="details (each option): docs/cli.md#pipeline")
@with_pipeline_options
def pipeline(
    landscape: int = typer.Option(
        0, min=0, metavar="N", help="Synthetic evaluator only: the landscape's seed."
    ),
    cost_file: Path | None = typer.Option(
        None,
        metavar="FILE",
        help="Per-channel costs (TOML/JSON: costs = {Thumb1 = 2.0, ...}, exponent = 1.5).",
    ),
    cost_exponent: float = typer.Option(1.0, metavar="X", help="Super-linear cost exponent (1 = linear)."),
    address: str | None = typer.Option(
        None, metavar="ADDR", help="rl + ray only: 'auto' or HOST:PORT of a running cluster."
    ),
    device: str = DeviceOpt,
    runs_per_gpu: int = RunsPerGpuOpt,
    store: str = StoreOpt,
    report: Path | None = typer.Option(
        None, metavar="DIR", help="Also write the HTML report to this folder."
    ),
    base: str = typer.Option(
        "A21", metavar="CONFIG", help="amortized only: the conditioned runs' base configuration."
    ),
    mask_dist: str = typer.Option(
        "keep-p",
        metavar="DIST",
        help="amortized only: keep-p, keep-p:LOW:HIGH, uniform or list:CFG;... (as train's).",
    ),
    source: str | None = typer.Option(
        None, metavar="KEY", help="amortized only: a complete conditioned run to use instead of training one."
    ),
    **fields,
):
    """Run the whole selection pipeline, resumably.

    Stage 1 (A92..A0), stage 2 (designs + active learning), Lasso importance, D-groups,
    t-tests and the cost-gap guide; every evaluation goes to the store. Rerun to continue
    where it stopped."""
    runs = {k: fields.pop(k) for k in ("executor", "jobs", "transfer_episodes")}
    amortized = {
        "base": base,
        "mask_dist": mask_dist,
        "episodes": fields.pop("amortized_episodes"),
        "source": source,
    }
    _pipeline(
        **fields,
        landscape=landscape,
        cost_file=cost_file,
        cost_exponent=cost_exponent,
        runs={**runs, "address": address, "device": device, "runs_per_gpu": runs_per_gpu},
        store=store,
        report=report,
        amortized=amortized,
    )


def _pipeline(
    *,
    evaluator,
    store,
    report,
    runs=None,
    amortized=None,
    cost_file=None,
    cost_exponent=1.0,
    present=None,
    **fields,
):
    """`pipeline` and `demo`: the options parsed once, the pipeline run, its result presented
    (by ``present(result, store)``; default the pipeline's full summary).

    ``fields`` holds the options of :func:`_pipeline_config`, ``runs`` how runs execute and
    ``amortized`` the amortized evaluator's settings (the keys of ``RUN_DEFAULTS`` and
    ``AMORTIZED_DEFAULTS`` in :mod:`tactopt.analysis.pipeline`, which checks and assembles
    them). Everything is checked before the store is opened, so bad input writes nothing.
    """
    from tactopt.analysis import pipeline as lib

    kind = _evaluator_kind(evaluator)
    amortized = {**lib.AMORTIZED_DEFAULTS, **(amortized or {})}
    hand = _hand(fields.pop("hand", None))  # resolved once: a hand spec file is read once
    config = _pipeline_config(
        kind, cost_model=_cost_model(cost_file, cost_exponent, hand), hand=hand, **fields
    )
    rl = {**lib.RUN_DEFAULTS, **(runs or {}), "progress": True}
    with _as_options():
        lib.check_evaluator_options(config, rl, amortized)
        if report is not None:
            _check_output(report, "--report folder", folder=True)
        # a source run must exist, be complete and conditioned: read before anything is written
        source = kind is EvaluatorKind.amortized and amortized["source"]
        st = _open_existing_store(store) if source else _open_store(store)
        ev, config = lib.prepare_pipeline(config, st, rl, amortized)
    _print_estimate_line(config, rl, amortized["episodes"])
    t0 = time.time()
    with _pipeline_progress(kind) as progress:
        run = lib.Pipeline(st, config, ev, progress).run()
    (present or print_pipeline_summary)(run.result, store)
    out.print(f"wall time: {time.time() - t0:.0f} s")
    if report is not None:
        from tactopt.report.html import build_report

        _make_dir(report, "--report folder")
        out.print(f"report: {build_report(st, report, pipeline_id=run.id)}")
    return run


def _print_estimate_line(config, rl: dict, amortized_episodes: int) -> None:
    """`tactopt estimate` in one line on stderr; hours only with this machine's calibration cached."""
    from tactopt.analysis.estimate import estimate_pipeline, load_calibration, summary_line

    try:
        est = estimate_pipeline(
            config,
            calibration=load_calibration(),  # never calibrates: the pipeline does not wait for it
            calibration_cached=True,
            executor=rl["executor"],
            jobs=rl["jobs"],
            amortized_episodes=amortized_episodes,
            transfer_episodes=rl["transfer_episodes"],
        )
    except Exception:  # advice only: it never stops the pipeline it describes
        logging.getLogger(__name__).warning("no estimate", exc_info=True)
        return
    err.print(summary_line(est), highlight=False, soft_wrap=True)


def _pipeline_progress(kind: EvaluatorKind):
    """Stage changes as lines where runs draw their own tables; else one rich status line."""
    if kind is EvaluatorKind.synthetic:
        return stage_progress()
    return contextlib.nullcontext(line_progress)


@app.command(epilog="details: docs/cli.md#estimate")
@with_pipeline_options
def estimate(
    workers: int | None = typer.Option(
        None, "--workers", min=0, metavar="N", help="Also project onto N machines like this one (Ray)."
    ),
    store: str | None = typer.Option(
        None, "--store", metavar="PATH", help="A store whose runs measure the seed noise (read only)."
    ),
    recalibrate: bool = typer.Option(False, "--recalibrate", help="Measure this machine again."),
    format: Format = typer.Option(Format.table, "--format", help="table or json."),
    **fields,
):
    """A pipeline's runs, hours and detectable effect.

    Before anything is trained: the training runs and env steps of `pipeline` with these
    options, stage by stage; hours on this machine from a few seconds' calibration
    (cached); and the smallest A92-A0 difference and per-channel effect its seeds and
    episodes can separate (95%, 80% power)."""
    from tactopt.analysis.estimate import cached_calibration, check_store, estimate_pipeline
    from tactopt.analysis.pipeline import check_evaluator_options

    executor, jobs = fields.pop("executor"), fields.pop("jobs")
    transfer_episodes, amortized_episodes = fields.pop("transfer_episodes"), fields.pop("amortized_episodes")
    kind = _evaluator_kind(fields.pop("evaluator"))
    config = _pipeline_config(kind, landscape=0, cost_model=None, hand=_hand(fields.pop("hand")), **fields)
    with _as_options():
        check_evaluator_options(
            config,
            dict(executor=executor, transfer_episodes=transfer_episodes),
            {"episodes": amortized_episodes},
        )
    st = None
    if store is not None:
        st = _open_existing_store(store)
        check_store(st, config.task, f"--store {store!r}")
    cal, cached = cached_calibration(recalibrate)  # after every check: bad input writes nothing
    est = estimate_pipeline(
        config,
        store=st,
        store_name=f"--store {store!r}",
        calibration=cal,
        calibration_cached=cached,
        executor=executor,
        jobs=jobs,
        workers=workers,
        amortized_episodes=amortized_episodes,
        transfer_episodes=transfer_episodes,
    )
    if format is Format.json:
        print_json(est.to_dict())
    else:
        print_estimate(est)


@app.command(epilog="details: docs/cli.md#guide")
def guide(
    sensors: int | None = typer.Option(
        None,
        "--sensors",
        "-k",
        metavar="K",
        help="Your sensor budget (0-21): the best configuration within it.",
    ),
    store: str = ReadStoreOpt,
    pipeline_id: str | None = typer.Option(
        None, "--pipeline", metavar="ID", help="Which pipeline result (default: the latest)."
    ),
    cost_file: Path | None = typer.Option(
        None, metavar="FILE", help="Per-channel costs (TOML/JSON) to re-rank under."
    ),
    cost_exponent: float = typer.Option(1.0, metavar="X", help="Super-linear cost exponent (1 = linear)."),
    failure_p: float | None = typer.Option(
        None,
        "--failure-p",
        metavar="P",
        help="Add each budget's success when each sensor fails with probability P (on the conditioned run).",
    ),
    fmt: Format = typer.Option(Format.table, "--format", help="A table or JSON."),
):
    """Deployment guide: performance, cost and gap per sensor budget.

    For every sensor budget 0-21 (Sec. VI-G); marks the cost-effective optimum (largest
    gap) and, with --sensors K, the best configuration within K sensors. A cost model given
    here re-ranks the stored result without retraining. When the data cannot separate
    configurations it says so, shows the evidence and recommends nothing."""
    from tactopt.report.guide import build_guide, check_guide_options

    check_guide_options(sensors, failure_p, cost_exponent)  # before the store is read
    g = build_guide(
        _open_existing_store(store),
        pipeline_id,
        sensors=sensors,
        cost_file=cost_file,
        cost_exponent=cost_exponent,
        failure_p=failure_p,
        progress=err.status,
    )
    if fmt is Format.json:
        print_json(g.to_dict())
    else:
        print_guide(g)


@app.command(epilog="details: docs/cli.md#report")
def report(
    out_dir: Path = typer.Option(
        Path("report"), "--out", metavar="DIR", help="Folder for index.html and its figures."
    ),
    store: str = ReadStoreOpt,
    pipeline_id: str | None = typer.Option(
        None, "--pipeline", metavar="ID", help="Which pipeline result (default: the latest)."
    ),
):
    """Write the HTML report of a pipeline result.

    Every figure of the paper, the deployment guide, provenance."""
    from tactopt.report.html import build_report

    _check_output(out_dir, "--out folder", folder=True)
    st = _open_existing_store(store)
    created = not out_dir.exists()
    _make_dir(out_dir, "--out folder")
    try:
        index = build_report(st, out_dir, pipeline_id=pipeline_id)
    except TactoptError:
        # nothing to report (no pipeline result ...): leave no empty folder behind
        if created and not any(out_dir.iterdir()):
            out_dir.rmdir()
        raise
    out.print(f"report: {index}")
