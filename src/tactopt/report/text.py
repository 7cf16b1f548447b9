"""The answer in a terminal: what the ``tactopt`` commands print, from the library's results
(rich tables, summaries, progress lines), for the CLI and a notebook alike. They compute
nothing; each ``print_*`` writes to :data:`out` (stdout) or :data:`err` (stderr), the CLI's
two consoles.
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING

from rich import box
from rich.console import Console, Group
from rich.padding import Padding
from rich.table import Table
from rich.text import Text

from tactopt.store.workers import worker_is_dead

if TYPE_CHECKING:  # numpy-backed: not imported for `--help`
    from tactopt.analysis.result import ChannelImportance, CostGapResult, PipelineResult


#: The two consoles every command prints to (rich finds sys.stdout / sys.stderr when it writes).
out = Console()
err = Console(stderr=True)


def listing(title: str, entries) -> Group:
    """Records as a list, one block each: its name, a description, then ``label  value`` lines.

    For listings whose names and ids the user types (tasks, hands): a table at 80 columns
    cuts or wraps them (``block-rotate-z-pose-on…``); here a name stands whole on its own
    line and a value wraps between its comma-separated items, never inside one, unless the
    item alone is wider than the terminal. ``entries``: ``(name, description, [(label, value)])``.
    """
    parts: list = [Text(title, style="bold")]
    for name, description, fields in entries:
        grid = Table.grid(padding=(0, 2, 0, 0), pad_edge=False)
        grid.add_column(no_wrap=True, style="dim")
        grid.add_column(overflow="fold")
        for label, value in fields:
            grid.add_row(label, value)
        parts += [
            Text(""),
            Text(name, style="bold"),
            Padding(Group(Text(description), grid), (0, 0, 0, 2), expand=False),
        ]
    return Group(*parts)


def print_record(rec) -> None:
    res = rec.result or {}
    line = (
        f"{rec.spec.task} {rec.spec.config} seed={rec.spec.seed} budget={rec.spec.budget}: {rec.state.value}"
    )
    if "final_success" in res:
        line += f", final success {res['final_success']:.3f}"
    out.print(line, highlight=False)
    if rec.error:
        err.print(rec.error.strip().splitlines()[-1], highlight=False)
    if rec.artifacts:
        out.print(f"artifacts: {rec.artifacts}", highlight=False)


def runs_table(df, store: str) -> Table:
    """The key columns of ``list_runs`` narrow enough for an 80-column terminal.

    A budget or evaluator shared by every run goes into the title instead of a column, and
    columns are one space apart, which leaves the configuration room to read."""
    shared = {c: sorted(set(df[c])) for c in ("budget", "evaluator")}
    shared = {c: v[0] for c, v in shared.items() if len(v) == 1}
    title = f"{len(df)} runs in {store}" + "".join(f", {c} {v}" for c, v in shared.items())
    t = Table(title=title, box=box.SIMPLE_HEAD, pad_edge=False, padding=(0, 0), header_style="bold")
    t.add_column("key", no_wrap=True)
    t.add_column("task", overflow="fold", max_width=16)
    t.add_column("config", overflow="fold", ratio=1)
    t.add_column("seed", justify="right", no_wrap=True)
    for c in ("budget", "evaluator"):
        if c not in shared:
            t.add_column(c, overflow="fold")
    for c in ("state", "epochs", "success", "time"):
        t.add_column(c, justify="left" if c == "state" else "right", no_wrap=True)
    stopped = 0
    for _, r in df.iterrows():
        state = str(r["state"])
        if state == "running" and worker_is_dead(r.get("worker")):  # killed, or stopped by a full disk
            state, stopped = "stopped", stopped + 1
        success = r.get("final_success")
        if success is None or success != success:  # None or NaN: not complete
            success = r.get("test_success")
        cells = [str(r["key"])[:8], str(r["task"]), str(r["config"]), _count(r["seed"])]
        cells += [str(r[c]) for c in ("budget", "evaluator") if c not in shared]
        cells += [
            state,
            f"{_count(r['epochs'])}/{_count(r['epochs_total'])}",
            _num(success, "{:.3f}") + _stderr(r.get("stderr")),
        ]
        cells.append(_duration(r.get("wall_time_s")))
        t.add_row(*cells)
    if stopped:
        t.caption = (
            f"stopped: {stopped} run(s) held by a process of this host that has ended (killed, or"
            " stopped by a full disk); rerun its command to resume from the last checkpoint"
        )
    return t


def _stderr(v) -> str:
    """``±se`` for a result with a standard error (amortized evaluations), else nothing."""
    return "" if v is None or v != v else f"±{v:.3f}"


def _count(v) -> str:
    return "-" if v is None or v != v else str(int(v))  # pandas turns ints with a None into floats


def _num(v, fmt: str) -> str:
    return "-" if v is None or v != v else fmt.format(v)


def _duration(s) -> str:
    if s is None or s != s:
        return "-"
    return f"{s:.0f}s" if s < 600 else f"{s / 60:.0f}m" if s < 36_000 else f"{s / 3600:.0f}h"


def _big(n: int) -> str:
    """A count in 6 characters or so: 961.2M, 8.01G."""
    for div, unit in ((1e9, "G"), (1e6, "M"), (1e3, "k")):
        if n >= div:
            return f"{n / div:.3g}{unit}"
    return str(n)


def print_estimate(est) -> None:
    """`estimate`'s text: the plan's table, the time, the detectable effect (labelled by source)."""
    from tactopt.analysis.estimate import format_hours as _h

    c, plan, t, d = est.config, est.plan, est.time, est.detectable
    r = plan.run
    sim = (
        " [bold yellow](SYNTHETIC: simulated; counts as the rl evaluator would train)[/]"
        if plan.simulated
        else ""
    )
    out.print(
        f"pipeline: {c.task} ({c.hand}), budget {c.budget}, method {c.method.value}, strategy {c.strategy}, "
        f"evaluator {c.evaluator}, seeds {','.join(map(str, c.seeds))}{sim}",
        highlight=False,
    )
    out.print(
        f"one training run at {c.budget}: {r.env_steps:,} env steps ({r.train_env_steps:,} training, "
        f"{r.test_env_steps:,} test, {r.eval_env_steps:,} evaluation) and {r.grad_steps:,} learner "
        f"batches of {r.batch}",
        highlight=False,
    )
    table = Table(title="the plan (counted from the stages the pipeline runs)", box=box.SIMPLE)
    for col in ("stage", "evaluations", "training runs", "episodes", "env steps", "wall here"):
        table.add_column(col, justify="left" if col == "stage" else "right")

    def row(name, submitted, runs, episodes, steps, wall, exact, **kw):
        le = "" if exact else "≤"
        n = [f"{le}{v:,}" if v else "0" for v in (submitted, runs, episodes)]
        table.add_row(name, *n, f"{le}{_big(steps)}", "-" if wall is None else _h(wall), **kw)

    for i, s in enumerate(plan.stages):
        row(s.stage, s.submitted, s.training_runs, s.episodes, plan.env_steps(s),
            None if t is None else t.stage_wall_hours[i], s.exact)  # fmt: skip
    row("total", sum(s.submitted for s in plan.stages), plan.training_runs, plan.episodes, plan.env_steps(),
        None if t is None else t.wall_hours, plan.exact, style="bold")  # fmt: skip
    out.print(table)
    if not plan.exact:
        out.print("≤: at most; the stage chooses configurations as it runs", highlight=False)
    for s in plan.stages:
        if s.note:
            out.print(f"  {s.stage}: {s.note}", highlight=False)
    if t is not None:
        cal = est.calibration
        how = "cached" if est.calibration_cached else "measured now"
        load = f", load {cal.loadavg[0]:.1f}" if cal.loadavg else ""
        out.print(
            f"[bold]time on this machine[/] ({cal.cpu}, {cal.cores} cores): extrapolated from its calibration "
            f"({how}, {cal.measured_at}{load}): {cal.env_steps_per_s:,.0f} env steps/s ({cal.task}, "
            f"{cal.n_envs} envs, 1 thread); learner batch {cal.batch_seconds[0] * 1e3:.0f} ms at "
            f"{cal.batch_sizes[0]}, {cal.batch_seconds[1] * 1e3:.0f} ms at {cal.batch_sizes[1]} samples",
            highlight=False,
        )
        out.print(
            f"  one run {_h(t.run_s / 3600)} at one core; the pipeline {t.core_hours:,.1f} core-hours, "
            f"{_h(t.wall_hours)} wall "
            + ("with each batch of runs as one job" if t.batched else f"with {t.jobs} run(s) at once"),
            highlight=False,
        )
        if t.batched:
            f = t.batched
            out.print(
                f"  batched executor: the runs of a batch as one job on {cal.cores} cores, exploring env steps "
                f"{f['collect']:.2f}x (joint stepper at {f['collect_n_envs']} envs a run) and learner batches "
                f"{f['learner']:.2f}x (at batch {f['learner_batch']}) the pool's, measured in {f['file']}",
                highlight=False,
            )
        if t.check:
            k = t.check
            out.print(
                f"  check: a measured {k['budget']} run ({k['config']}, {k['task']}; {k['file']}) took "
                f"{k['measured_s']:,.0f} s; this calibration predicts {k['predicted_s']:,.0f} s (it leaves "
                "out replay storage, checkpoints and other work's load)",
                highlight=False,
            )
        if t.workers:
            out.print(
                f"  {t.workers} workers: {_h(t.workers_wall_hours)} wall (projection: {t.workers} x this "
                "machine's measured throughput, assumes no scheduling overhead)",
                highlight=False,
            )
    gpu = est.gpu
    out.print(
        f"  GPU: measured in {gpu['file']} ({gpu['device']})" if gpu else "  GPU: no GPU measurement",
        highlight=False,
    )
    out.print("[bold]detectable effect[/] (two-sided 95%, 80% power)", highlight=False)
    sd = "unknown" if d.seed_sd is None else f"{d.seed_sd:.3f}"
    up = "" if d.seed_sd_upper is None else f" (95% upper bound {d.seed_sd_upper:.3f})"
    out.print(
        f"  seed sd {sd}{up} from {d.noise_source}; episode noise p(1-p)/{d.episodes} at p = {d.success:.3f}",
        highlight=False,
    )
    tt = "" if d.mde_t is None else f", {d.mde_t:.3f} with the seed-level t-test ({2 * d.seeds[0] - 2} df)"
    at_up = "" if d.mde_upper is None else f"; {d.mde_upper:.3f} with the seed sd at its upper bound"
    a, z = d.pair
    out.print(
        f"  {a}-{z}, {d.seeds[0]} seeds a side: SE {d.se_diff:.4f}, smallest detectable difference "
        f"{d.mde:.3f}{tt}{at_up}",
        highlight=False,
    )
    if est.measured_gap is not None:
        g = est.measured_gap
        se = "" if g.se is None else f" ± {g.se:.3f}"
        out.print(
            f"  measured in the store: {g.pair[0]}-{g.pair[1]} = {g.diff:+.3f}{se} ({g.seeds[0]} vs {g.seeds[1]} seeds)",
            highlight=False,
        )
    out.print(
        f"  per channel: SE {d.channel_se:.4f}, smallest detectable effect {d.channel_mde:.3f} ({d.channel_design})",
        highlight=False,
    )
    if d.paper:
        pt = Table(title="power for the paper's block gaps (Fig. 5b, at its 48M env steps)", box=box.SIMPLE)
        for col in ("difference", "size", "power (z)", "t-test", "t, seed sd at bound"):
            pt.add_column(col, justify="left" if col == "difference" else "right")
        for e in d.paper:
            pt.add_row(e.label, f"{e.delta:.3f}", f"{e.power:.2f}", _num(e.power_t, "{:.2f}"),
                       _num(e.power_t_upper, "{:.2f}"))  # fmt: skip
        out.print(pt)
        up = "" if d.seed_sd_upper is None else f", {d.seeds_for_paper_upper or 'over 100'} at the bound"
        out.print(
            f"  seeds a side for 80% power (t-test) on the middle one: {d.seeds_for_paper or 'over 100'}{up}",
            highlight=False,
        )
    changes = "; ".join(
        f"{w.change}: {w.mde:.3f}" + ("" if w.mde_t is None else f" (t {w.mde_t:.3f})") for w in d.what_if
    )
    out.print(f"  what would change it: {changes}; a larger budget: see the curve below", highlight=False)
    for n in d.notes:
        out.print(f"  note: {n}", highlight=False)
    out.print(f"budget curve: {est.curve}", highlight=False)


def line_progress(event: str, info: dict) -> None:
    if event == "stage":
        err.print(f"[bold]pipeline stage:[/] {info.get('name')}", highlight=False)
    elif event == "evaluated":
        err.print(
            f"  {info.get('task')} {info.get('config')}: mean success {info.get('mean', float('nan')):.3f}",
            highlight=False,
        )


class stage_progress:
    """A rich status line fed by the pipeline's progress callback."""

    def __enter__(self):
        from rich.status import Status

        self._status = Status("starting pipeline", console=err)
        self._status.start()
        return self

    def __call__(self, stage: str, info: dict) -> None:
        detail = ", ".join(f"{k}={v}" for k, v in info.items() if isinstance(v, (int, float, str)))
        self._status.update(f"[bold]{stage}[/] {detail}")

    def __exit__(self, *exc):
        self._status.stop()
        return False


# -- presenters: a typed result -> the terminal ---------------------------------------------


def print_demo_summary(result: PipelineResult, store: str) -> None:
    """`demo`: one screen (issue 24 item 3). Under NO SIGNAL, what was measured, that touch does
    not yet matter at this budget, what an answer needs, and the commands; no table that could
    read as a finding. With a signal, the pipeline's full summary."""
    from tactopt.analysis.signal import PAPER_COMMAND
    from tactopt.training.budget import get_budget

    sig = result.signal
    if sig is None or sig.get("separable"):
        print_pipeline_summary(result, store)
        return
    st1 = {c.config: c for c in result.stage1.configs}
    top = max(
        (c for c in result.stage1.configs if c.config != "A0"), key=lambda c: c.n_channels, default=None
    )
    steps = get_budget(result.budget).train_env_steps()
    out.print(
        f"[bold red]NO SIGNAL[/] at budget {result.budget} ({steps:,} env steps a run): the data cannot "
        "separate touch configurations, so nothing is ranked or recommended.",
        highlight=False,
    )
    if (
        top is not None
        and "A0" in st1
        and top.mean_success is not None
        and st1["A0"].mean_success is not None
    ):
        a, b = top.mean_success, st1["A0"].mean_success
        out.print(f"  measured: {top.config} {a:.3f} vs A0 {b:.3f} ({a - b:+.3f})", highlight=False)
    for c in sig.get("checks", []):
        if c.get("passed") is False and not c.get("advisory"):
            out.print(f"  {c['name']}: {c['detail']}", highlight=False, soft_wrap=True)
    if result.retrain is not None:  # the retrains: measured successes, not a ranking
        print_multifidelity(result.retrain, ranking=False)
    paper = get_budget("paper").train_env_steps()
    out.print(
        f"  touch does not change success measurably at {steps:,} env steps; the paper's effect is "
        f"at {paper:,} a run. What a pipeline would cost and could detect:",
        highlight=False,
    )
    out.print(
        "    tactopt estimate --task block --budget paper --method paper --seeds 0,1,2", highlight=False
    )
    out.print(f"  the paper's protocol, on a cluster:\n    {PAPER_COMMAND}", highlight=False)
    out.print(
        "  the evidence and every number (importance without classes, D-groups, t-tests): the "
        f"report below; the guide per sensor budget: tactopt guide --store {store}",
        highlight=False,
    )


def print_pipeline_summary(result: PipelineResult, store: str) -> None:
    """What `pipeline` prints at its end, from the typed result the pipeline stored."""
    flag = " [bold yellow](SYNTHETIC evaluator)[/]" if result.evaluator == "synthetic" else ""
    out.print(f"pipeline {result.id} on {result.task} at budget {result.budget}{flag}")
    imp = result.importance
    from tactopt.analysis.signal import SignalVerdict, next_steps

    steps = ()
    if result.signal is not None:
        verdict = SignalVerdict.from_dict(result.signal)
        steps = next_steps(verdict, result.evaluator, result.budget, result.seeds)
    print_importance(
        imp.channels,
        result.signal,
        {g: v.config for g, v in imp.groups.items()},
        imp.groups_from,
        steps,
        rule=imp.classify,
    )
    if result.retrain is not None:
        print_multifidelity(result.retrain)
    print_cost_gap(result.cost_gap, result.paper_cost_gap)
    if result.active_learning.stop_detail:
        out.print(f"stage 2 stopped: {result.active_learning.stop_detail}", highlight=False)
    out.print(
        f"results in {store} (pipeline id {result.id}); `tactopt report --store {store} --out DIR` draws them"
    )


def print_importance(
    channels: Sequence[ChannelImportance],
    signal: Mapping | None,
    group_configs: Mapping[str, str],
    groups_from: str | None = None,
    steps: Sequence[str] = (),
    rule: str | None = None,
) -> None:
    """The NO SIGNAL panel (when it applies), the Lasso table and the D-groups' configurations."""
    print_signal(signal, steps)
    out.print(importance_table(channels, noise=signal is not None and not signal["separable"], rule=rule))
    if group_configs and groups_from:
        out.print(f"D-groups from the {groups_from} channel effects (not this Lasso):", highlight=False)
    for g, name in group_configs.items():
        out.print(f"  {g}: {name}", highlight=False)


#: What decided a class, under the table (one uncertainty rule per table, issue 24 item 3).
_CLASS_RULE = {
    "interval": "class from the 95% bootstrap interval shown (redundant when it holds 0)",
    "posterior": "class from the least-squares posterior (one seed per configuration); the "
    "bootstrap interval did not decide it, so none is shown",
    "sign": "class from the sign of the coefficient (the paper's rule); no interval decided it",
}


def importance_table(channels: Sequence[ChannelImportance], noise: bool, rule: str | None = None) -> Table:
    """The Lasso table: its class column and its interval from one rule; under NO SIGNAL no class."""
    interval = rule in (None, "interval")  # None: a CSV result of before the rule was recorded
    caption = (
        "classes withheld: the data cannot separate configurations"
        if noise
        else _CLASS_RULE.get(rule or "interval", f"class rule: {rule}")
    )
    t = Table(
        title="sensor importance (Lasso, Eq. 4)"
        + (" [bold red]— NOT SEPARABLE FROM NOISE[/]" if noise else ""),
        caption=caption,
    )
    cols = ["rank", "channel", "coef", "normalized", "class"] + (["95% CI"] if interval else [])
    for c in cols:
        t.add_column(c)
    for ch in sorted(channels, key=lambda c: c.rank):
        lo, hi = tuple(ch.ci or ())[:2] or (None, None)
        row = [
            str(ch.rank),
            ch.name,
            _f(ch.coef),
            f"{(ch.normalized or 0) * 100:+.1f}%",
            "—" if noise else ch.cls,
        ]
        t.add_row(*row, *([f"[{_f(lo)}, {_f(hi)}]"] if interval else []))
    return t


def print_multifidelity(mf, ranking: bool = True) -> None:
    """The retrains (fidelity retrained) and the bias-corrected ranking (with ``ranking``), or
    why it is not used."""
    t = Table(title=f"retrained configurations ({mf.retrains}, fidelity retrained) vs amortized")
    for c in ("label", "config", "retrained", "amortized", "bias-corrected"):
        t.add_column(c)
    for r in mf.retrained:
        t.add_row(r.label, r.config, _num(r.mean_success, "{:.3f}"), _num(r.amortized, "{:.3f}"),
                  _num(r.predicted, "{:.3f}"))  # fmt: skip
    out.print(t)
    if not ranking:
        return
    if mf.used:
        top = ", ".join(mf.ranking[:5])
        out.print(f"bias-corrected ranking (fidelity {mf.fidelity}): {top}, ...", highlight=False)
        out.print("it chose the D-groups and draws the cost gap (retrained scale)", highlight=False)
    else:
        out.print(f"bias-corrected estimates not used: {mf.reason}", highlight=False)


def print_cost_gap(cost_gap: CostGapResult, paper_cost_gap: Mapping | None) -> None:
    """The cost-gap recommendation (none when the data cannot separate configurations)."""
    if cost_gap.recommended_budget is None:
        out.print("[bold red]no recommendation:[/] the data cannot separate configurations (see above)")
    else:
        out.print(
            f"cost-gap optimum: {cost_gap.recommended_budget} sensors -> {cost_gap.recommended_config}",
            highlight=False,
        )
    if paper_cost_gap:
        tasks = ", ".join(paper_cost_gap.get("tasks", []))
        out.print(
            f"paper cost gap (Fig. 6, over {tasks}): optimum {paper_cost_gap.get('optimum')}", highlight=False
        )


def print_csv_importance(res: dict) -> None:
    """`importance --format table`: the importance dict of a runs CSV, as the pipeline's table."""
    from tactopt.analysis.result import ChannelImportance

    channels = [
        ChannelImportance(
            name=c["name"],
            coef=c["coef"],
            normalized=c.get("normalized"),
            cls=c["class"],
            ci=tuple(c.get("ci") or ()),
            rank=c.get("rank", 0),
        )
        for c in res["channels"]
    ]
    print_importance(channels, res.get("signal"), res.get("group_configs", {}), rule=res.get("classify"))


def print_json(res) -> None:
    print(json.dumps(res, indent=2))


def _f(v) -> str:
    return "nan" if v is None else f"{v:+.4f}"


def print_signal(sig: dict | None, steps: Sequence[str] = ()) -> None:
    """A red panel with the evidence (and what would help) when the data cannot separate configurations."""
    if sig is None or sig["separable"]:
        return
    from rich.panel import Panel
    from rich.text import Text

    body = Text("The data cannot separate configurations: nothing below is a finding, and no ")
    body.append("configuration is recommended. Evidence:\n")
    for c in sig["checks"]:
        mark = {True: "pass", False: "FAIL", None: "n/a "}[c["passed"]]
        note = " (advisory)" if c.get("advisory") else ""
        body.append(f"  [{mark}] {c['name']}{note}: {c['detail']}\n")
    if steps:
        body.append("What would help:\n")
        for st in steps:
            body.append(f"  - {st}\n")
    out.print(Panel(body, title="NO SIGNAL", border_style="bold red", title_align="left"))


def print_robustness(policy, config: str, costs, exp, modes) -> None:
    ood = " [bold yellow](plain run: out of distribution)[/]" if costs.out_of_distribution else ""
    out.print(
        f"{policy.key} on {policy.task}, {config}{ood}: intact success {costs.intact:.3f} "
        f"\u00b1 {costs.intact_se:.3f} ({costs.episodes} episodes, reset seeds {costs.seed}+i)",
        highlight=False,
        soft_wrap=True,
    )
    t = Table(title="success lost when a channel fails (paired, \u00b1 se)", box=None)
    t.add_column("channel")
    for m in modes:
        t.add_column(m.value + (f" q={costs.q:g}" if m.value == "flicker" else ""), justify="right")
    from tactopt.analysis.robustness import cost_text, separable_costs

    sep = separable_costs(costs.costs)
    by = {(c.channel, c.mode): c for c in costs.costs}
    order = sorted({c.channel for c in costs.costs}, key=lambda ch: (-by[(ch, modes[0].value)].cost, ch))
    for ch in order:
        cells = []
        for m in modes:
            cells.append(cost_text(by[(ch, m.value)], sep[(ch, m.value)]))
        t.add_row(ch, *cells)
    out.print(t)
    lo, hi = exp.interval
    out.print(
        f"each channel failing (absent) with probability {exp.p:g}: expected success {exp.mean:.3f} "
        f"[{lo:.3f}, {hi:.3f}] (95%, {exp.patterns} patterns x {exp.episodes} episodes; intact "
        f"{exp.intact:.3f}); n.s. = not separable from no cost at 5% (Holm over the table's "
        f"{len(costs.costs)} costs)",
        highlight=False,
        soft_wrap=True,
    )


def print_guide(guide) -> None:
    """`tactopt guide`: the verdict, the table of budgets, and the picks unless withheld
    (a :class:`tactopt.report.guide.Guide`)."""
    print_signal(guide.signal.to_dict())
    out.print(guide_table(guide))
    if guide.withheld:
        out.print("[bold red]no recommendation:[/] the data cannot separate configurations (see above)")
        return
    d = guide.cost_gap.to_dict()
    out.print(
        f"cost-effective optimum (*): {d['recommended_budget']} sensors -> {d['recommended_config']}",
        highlight=False,
    )
    if (pick := guide.recommendation) is not None:
        out.print(
            f"best within {guide.sensors} sensors: {pick['budget']} sensors -> {pick['config']} "
            f"(performance {pick['performance']:.3f})",
            highlight=False,
        )


def guide_table(guide) -> Table:
    """The guide's rows in :meth:`Guide.order`, with the robustness column when evaluated."""
    d = guide.cost_gap.to_dict()
    syn = " [bold yellow](SYNTHETIC evaluator)[/]" if guide.synthetic else ""
    t = Table(title=f"performance-cost gap, pipeline {guide.pipeline}{syn}")
    robust = guide.robustness
    cols = ["sensors", "configuration", "performance", "cost", "gap", "from"]
    for c in cols + ([f"success at p={guide.failure_p:g}"] if robust is not None else []):
        t.add_column(c)
    for k in guide.order():
        mark = " *" if k == d["recommended_budget"] else ""
        row = [f"{k}{mark}", d["configs"][k], f"{d['performance'][k]:.3f}", f"{d['cost'][k]:.3f}"]
        row += [f"{d['gap'][k]:+.3f}", d["source"][k]]
        if robust is not None:
            row.append(f"{robust[k].mean:.3f} \u00b1 {robust[k].se:.3f}")
        t.add_row(*row)
    return t


# -- lookups: `sensors`, `hands`, `configs list|show` ------------------------------------------

#: What each of the paper's configurations keeps (Sec. IV-A), as `tactopt configs list` says it.
CONFIG_RULES = {
    "A92": "every sensor its own channel",
    "A62": "dorsal sensors removed",
    "A39": "front sensors of each phalanx merged",
    "A29": "joint spheres removed except fingertips",
    "A21": "palm + metacarpal merged into Palm",
    "A0": "no touch (proprioception only)",
}


def print_sensors(hand) -> None:
    """A hand's touch sensors: finger, segment, face, category, observation index, position (mm)."""
    s = hand.sensors
    title = (
        f"{len(s)} touch sensors (robot0:TS_*)"
        if hand.name == "shadow"
        else f"{hand.name}: {len(s)} touch sensors"
    )
    t = Table(title=title)
    for col in ("#", "name", "finger", "segment", "face", "category", "obs", "position (mm)"):
        t.add_column(col)
    for x in s:
        pos = ",".join(f"{1000 * v:.0f}" for v in x.position)
        t.add_row(str(x.touch_index), x.short, x.finger.value, x.segment.value, x.face.value, x.category.value, str(x.obs_index), pos)  # fmt: skip
    out.print(t)


def print_hands(rows: Sequence[Mapping]) -> None:
    """`tactopt hands`: one entry per hand (the rows of :func:`tactopt.envs.tasks.hand_rows`)."""

    def dash(v) -> str:
        return "-" if v is None else str(v)

    entries = [
        (
            r["name"],
            r["description"],
            [
                ("fingers", ", ".join(r["fingers"])),
                ("touch sensors", dash(r["touch_sensors"])),
                ("channels", dash(r["channels"])),
                ("configs", ", ".join(r["configs"]) or r.get("problem", "")),
                ("tasks", ", ".join(r["tasks"]) or "-"),
            ],
        )
        for r in rows
    ]
    out.print(listing("hands", entries))


def print_configs(hand) -> None:
    """`tactopt configs list`: a hand's built-in configurations and how to name subsets."""
    from tactopt.configs import builtin

    shadow = hand.name == "shadow"
    t = Table(title="built-in configurations" + ("" if shadow else f" of {hand.name}"))
    for col in ("name", "channels", "raw sensors", "rule"):
        t.add_column(col, justify="right" if col in ("channels", "raw sensors") else "left")
    for n in hand.config_names:
        c = builtin(n, hand)
        rule = CONFIG_RULES[n] if shadow else CONFIG_RULES["A0"] if n == "A0" else "every channel of the hand"
        t.add_row(n, str(c.n_channels), str(len(c.sensor_names)), rule)
    out.print(t)
    first, last = hand.channel_names[0], hand.channel_names[-1]
    example = "A21[Thumb2,Ring2]" if shadow else f"{hand.base_config}[{first},{last}]"
    out.print(
        f"Subsets: '{example}' or a {hand.n_channels}-character 0/1 mask in the order "
        + ",".join(hand.channel_names)
        + "; files: NAME.toml / NAME.json."
    )


def print_config(c) -> None:
    """`tactopt configs show`: one configuration's channels, each the OR of its raw sensors."""
    t = Table(title=f"{c.name}: {c.n_channels} channels")
    t.add_column("channel")
    t.add_column("raw sensors")
    for ch in c.channels:
        t.add_row(ch.name, ", ".join(s.removeprefix("robot0:TS_") for s in ch.sensors))
    out.print(t)


def print_predictions(preds, model: str, runs_csv) -> None:
    """`tactopt predict`: each layout's predicted success with its 95% interval."""
    t = Table(title=f"predicted success ({model}, 95% interval) from {runs_csv}")
    for c in ("config", "mean", "interval", "trained"):
        t.add_column(c)
    for p in preds:
        t.add_row(p.config, f"{p.mean:.3f}", f"[{p.lo:.3f}, {p.hi:.3f}]", "yes" if p.trained else "no")
    out.print(t)
