"""The HTML report: one self-contained page (``index.html`` + ``figures/``) per pipeline result.

:func:`build_report` reads a store (:func:`tactopt.report.data.load_report_data`), builds
every figure's data (:mod:`tactopt.report.builders`), draws and saves them
(:mod:`tactopt.report.plots`) and writes ``index.html``. The page uses no external CSS,
JavaScript or fonts; images are referenced relatively, so the folder can be moved or
zipped. A tiny inline script marks ``<html data-images-loaded="k/n">`` once the page has
loaded (the browser test reads it) and shows a warning if an image failed to load.
"""

from __future__ import annotations

import datetime as _dt
import html
import logging
import math
from pathlib import Path

import numpy as np
import pandas as pd

from tactopt.configs import A21_CHANNELS, ConfigError, config_to_mask, mask_to_string, resolve
from tactopt.report import builders as B
from tactopt.report import plots as P
from tactopt.report.data import STAGE1_ORDER, ReportData, load_report_data

log = logging.getLogger(__name__)

FIGURES_DIR = "figures"

#: Section ids of the page, in order (tests check they are all present).
SECTIONS = (
    "summary",
    "guide",
    "stage1",
    "designs",
    "importance",
    "verification",
    "significance",
    "cross-robot",
    "cost-gap",
    "provenance",
)

_CSS = """
body{font-family:system-ui,-apple-system,"Segoe UI",Roboto,Helvetica,Arial,sans-serif;margin:0;
 color:#1d1d1f;background:#f6f6f4;line-height:1.45}
main{max-width:1080px;margin:0 auto;padding:18px 28px 60px}
h1{font-size:1.55em;margin:.4em 0 .1em}h2{font-size:1.2em;margin:1.6em 0 .4em;border-bottom:2px solid #ddd;
 padding-bottom:.2em}h3{font-size:1em;margin:1.1em 0 .3em}
.sub{color:#555;margin:0 0 1em}
.banner{background:#b3261e;color:#fff;padding:10px 16px;border-radius:6px;font-weight:600;margin:10px 0}
.banner small{font-weight:400;display:block;opacity:.92}
.note{background:#fff8e1;border-left:4px solid #f0b400;padding:8px 12px;margin:8px 0}
.card{background:#fff;border:1px solid #e3e3e3;border-radius:8px;padding:12px 16px;margin:10px 0}
.kv{display:grid;grid-template-columns:max-content 1fr;gap:2px 18px}.kv dt{color:#666}.kv dd{margin:0}
figure{margin:12px 0;background:#fff;border:1px solid #e3e3e3;border-radius:8px;padding:10px}
figure img{max-width:100%;height:auto;display:block;margin:0 auto}
figcaption{font-size:.88em;color:#444;margin-top:6px}figcaption a{color:#555}
table{border-collapse:collapse;font-size:.88em;background:#fff;margin:6px 0}
th,td{border:1px solid #d8d8d8;padding:3px 8px;text-align:right}th{background:#efefef}
td.l,th.l{text-align:left}tr.rec td{background:#e6f4e6;font-weight:600}
td.sig{color:#8b0000;font-weight:600}code{font-size:.92em}
.two{display:grid;grid-template-columns:1fr 1fr;gap:10px}@media(max-width:900px){.two{grid-template-columns:1fr}}
"""

_SCRIPT = """
window.addEventListener('load', function () {
  var imgs = Array.prototype.slice.call(document.images);
  var ok = imgs.filter(function (i) { return i.complete && i.naturalWidth > 0; });
  var root = document.documentElement;
  root.setAttribute('data-images-total', String(imgs.length));
  root.setAttribute('data-images-loaded', ok.length + '/' + imgs.length);
  root.setAttribute('data-images-failed', imgs.filter(function (i) { return ok.indexOf(i) < 0; })
    .map(function (i) { return i.getAttribute('src'); }).join(' '));
  if (ok.length < imgs.length) {
    var d = document.createElement('div'); d.className = 'banner';
    d.textContent = (imgs.length - ok.length) + ' figure(s) failed to load';
    document.body.insertBefore(d, document.body.firstChild);
  }
});
"""


def _e(x) -> str:
    return html.escape(str(x), quote=True)


def _fmt(v, digits: int = 3) -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "–"
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    return f"{float(v):.{digits}f}"


def _table(header: list[str], rows: list[list], left: int = 1, row_class=None) -> str:
    th = "".join(
        f'<th class="l">{_e(h)}</th>' if i < left else f"<th>{_e(h)}</th>" for i, h in enumerate(header)
    )
    body = []
    for k, r in enumerate(rows):
        cls = row_class(k) if row_class else ""
        tds = "".join(f'<td class="l">{c}</td>' if i < left else f"<td>{c}</td>" for i, c in enumerate(r))
        body.append(f'<tr class="{cls}">{tds}</tr>' if cls else f"<tr>{tds}</tr>")
    return f"<table><thead><tr>{th}</tr></thead><tbody>{''.join(body)}</tbody></table>"


def significance_table_html(table: B.SignificanceTable) -> str:
    """Table I as an HTML ``<table>``: tasks down, comparisons across, ``p*** < 0.001`` / ``n.s.``.

    Each cell's ``title`` holds the exact ``t`` and ``p``; each cell shows the paper's paired
    test with its ``n`` (epoch x seed pairs) and, under "seeds", Welch's test over the
    independent training seeds with theirs (issue 11 item 7).
    """
    if not table.tasks:
        return '<p class="note">No significance tests in the pipeline result.</p>'
    head = "".join(f"<th>{_e(c)}</th>" for c in table.comparisons)
    rows = []
    for t in table.tasks:
        tds = []
        for c in table.comparisons:
            cell = table.cells.get((t, c))
            if cell is None:
                tds.append("<td>–</td>")
                continue
            cls = ' class="sig"' if cell.stars else ""
            tip = f"t = {_fmt(cell.t, 3)}, p = {cell.p:.3g}" if math.isfinite(cell.p) else ""
            n_pairs = f"; n = {cell.n} epoch×seed pairs" if cell.n is not None else ""
            ns = cell.n_seeds
            runs = f"n = {ns[0]} vs {ns[1]} runs" if ns else "n unknown"
            if math.isfinite(cell.p_seeds):
                seeds = f"{cell.text_seeds} (p = {cell.p_seeds:.3g}; {runs})"
            else:
                seeds = f"not testable ({runs}; needs 2+ a side)" if ns else "–"
            tds.append(
                f'<td{cls} title="{_e(tip)}">{_e(cell.text)}<br><small>{_e(tip + n_pairs)}</small>'
                f'<br><small class="seeds">seeds: {_e(seeds)}</small></td>'
            )
        rows.append(f'<tr><td class="l"><b>{_e(t)}</b></td>{"".join(tds)}</tr>')
    synth = ' <b style="color:#b3261e">SYNTHETIC</b>' if table.synthetic else ""
    return (
        f'<table class="sig-table"><caption style="caption-side:top;text-align:left">'
        f"t-tests (p-value; * &lt; 0.05, ** &lt; 0.01, *** &lt; 0.001){synth}. First line: the "
        "paper's paired t-test over evaluation epochs × seeds; its n counts epochs, but the 50 "
        "epochs of one run share that run's policy (pseudo-replicates), so it says whether these "
        "trained policies differ and is optimistic about configurations. <i>seeds</i>: Welch's "
        "t-test over the mean of each run's evaluation epochs, n = independent training runs "
        "(the test of configurations).</caption>"
        f'<thead><tr><th class="l">Task</th>{head}</tr></thead><tbody>{"".join(rows)}</tbody></table>'
    )


class _Figures:
    """Saves figures under ``out_dir/figures`` and returns their ``<figure>`` HTML."""

    def __init__(self, out_dir: Path):
        self.dir = out_dir / FIGURES_DIR
        self.dir.mkdir(parents=True, exist_ok=True)
        self.files: list[Path] = []

    def add(self, fig, stem: str, caption: str, alt: str) -> str:
        png, svg = P.save_figure(fig, self.dir, stem)
        self.files += [png, svg]
        rel_png, rel_svg = f"{FIGURES_DIR}/{png.name}", f"{FIGURES_DIR}/{svg.name}"
        return (
            f'<figure id="fig-{_e(stem)}"><img src="{_e(rel_png)}" alt="{_e(alt)}">'
            f'<figcaption>{caption} <a href="{_e(rel_svg)}">[SVG]</a></figcaption></figure>'
        )


def _wall_time(data: ReportData) -> float | None:
    prov = data.provenance
    for k in ("wall_time", "wall_time_s", "wall_s", "elapsed_s"):
        if isinstance(prov.get(k), (int, float)):
            return float(prov[k])
    return None


def _runs_wall_time(runs: pd.DataFrame) -> float | None:
    d = runs.dropna(subset=["started_at", "finished_at"])
    if d.empty:
        return None
    return float((d["finished_at"] - d["started_at"]).clip(lower=0).sum())


def _human_seconds(s: float | None) -> str:
    if s is None:
        return "unknown"
    if s < 120:
        return f"{s:.1f} s"
    if s < 7200:
        return f"{s / 60:.1f} min"
    return f"{s / 3600:.2f} h"


def _guide_rows(cg: dict) -> list[dict]:
    budgets = cg.get("budgets") or []
    cfgs = cg.get("configs") or [""] * len(budgets)
    masks = cg.get("masks") or [None] * len(budgets)
    out = []
    for i, b in enumerate(budgets):
        mask = masks[i] if i < len(masks) else None
        cfg = cfgs[i] if i < len(cfgs) else ""
        if not isinstance(mask, str) and cfg:
            try:
                mask = mask_to_string(config_to_mask(resolve(cfg)))
            except (ConfigError, KeyError, ValueError):
                mask = None
        chans = [A21_CHANNELS[j] for j, c in enumerate(mask) if c == "1"] if isinstance(mask, str) else None
        out.append({"budget": int(b), "config": cfgs[i] if i < len(cfgs) else "", "channels": chans})
    return out


def build_report(store, out_dir: str | Path, pipeline_id: str | None = None) -> Path:
    """Write the HTML report of a pipeline result.

    Parameters
    ----------
    store : Store
        The results store (e.g. ``open_store("results.db")``).
    out_dir : str or Path
        Folder for ``index.html`` and ``figures/`` (created; existing files are replaced).
    pipeline_id : str, optional
        Which pipeline result (meta namespace ``"pipeline"``); default the latest finished.

    Returns
    -------
    Path
        The written ``index.html``.

    Raises
    ------
    tactopt.report.data.ReportError
        A ``ValueError``: the store has no complete runs or no pipeline result (the message
        says what to run first).
    """
    import matplotlib

    data = load_report_data(store, pipeline_id)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    figs = _Figures(out)
    syn = data.synthetic
    with matplotlib.rc_context({"font.size": 9}):
        parts = _sections(data, figs, syn)
    page = _page(data, parts)
    # figures of an earlier build that this one did not draw (e.g. Fig. 7 now skipped)
    written = set(figs.files)
    for old in figs.dir.glob("fig*"):
        if old.suffix in (".png", ".svg") and old not in written:
            old.unlink()
    index = out / "index.html"
    tmp = out / ".index.html.tmp"
    tmp.write_text(page, encoding="utf-8")
    tmp.replace(index)  # readers never see a half-written page
    log.info("wrote %s (%d figure files)", index, len(figs.files))
    return index


def _sections(data: ReportData, figs: _Figures, syn: bool) -> dict[str, str]:
    s: dict[str, str] = {}
    labels = data.label_to_config()
    syn_cap = ' <b style="color:#b3261e">[SYNTHETIC]</b>' if syn else ""

    # -- summary ---------------------------------------------------------------------------
    cg = dict(data.cost_gap)
    sig = _signal(data)
    rec_budget = cg.get("recommended_budget", cg.get("recommended"))
    rec_config = cg.get("recommended_config")
    if rec_config is None and rec_budget is not None and cg.get("configs"):
        rec_config = cg["configs"][list(cg["budgets"]).index(rec_budget)]
    if not sig.separable:  # issue 13 item 7: never report noise as a finding
        rec_budget = rec_config = None
    kv = [
        ("task", data.task),
        ("tasks verified", ", ".join(data.tasks)),
        ("evaluator", data.evaluator + (" (synthetic known-answer landscape)" if syn else "")),
        ("training budget", data.budget or "–"),
        ("seeds", ", ".join(map(str, data.seeds)) or "–"),
        ("strategy", data.strategy or "–"),
        ("evaluated configurations", str(len(data.designs))),
        (
            "recommended (cost-effective)",
            f"{rec_budget} sensors: <code>{_e(rec_config)}</code>"
            if rec_budget is not None
            else (
                '<b style="color:#b3261e">none: the data cannot separate configurations</b>'
                if not sig.separable
                else "–"
            ),
        ),
    ]
    s["summary"] = (
        '<dl class="kv">'
        + "".join(f"<dt>{_e(k)}</dt><dd>{v if k.startswith('recommended') else _e(v)}</dd>" for k, v in kv)
        + "</dl>"
        + _signal_evidence_html(sig)
    )

    # -- deployment guide: recommended configuration per budget ---------------------------
    cgd = None
    if cg.get("budgets") and cg.get("performance"):
        cgd = B.cost_gap_data(
            cg["budgets"],
            cg["performance"],
            cg.get("cost"),
            recommended=rec_budget,
            configs=cg.get("configs"),
            synthetic=syn,
            sources=cg.get("source"),
            withheld=not sig.separable,
        )
        rows, prev = [], set()
        for g in sorted(_guide_rows(cg), key=lambda g: g["budget"]):
            j = int(np.flatnonzero(cgd.budgets == g["budget"])[0])
            if g["channels"] is not None:
                chans = g["channels"]
                added = [c for c in chans if c not in prev]
                removed = [c for c in prev if c not in chans]
                prev = set(chans)
                change = " ".join([f"+{c}" for c in added] + [f"−{c}" for c in sorted(removed)])
                shown = ", ".join(chans) if chans else "none (A0)"
            else:
                change, shown = "", g["config"]
            rows.append(
                [
                    str(g["budget"]),
                    _e(change),
                    f"<code>{_e(shown)}</code>",
                    _fmt(cgd.performance[j], 1),
                    _fmt(cgd.cost[j], 1),
                    _fmt(cgd.gap[j], 1),
                    _e(cgd.sources[j] or "–"),
                ]
            )
        rec_note = (
            "The recommended budget (largest performance–cost gap) is highlighted."
            if sig.separable
            else '</p><p class="note" id="no-recommendation"><b>No recommendation.</b> The data '
            "cannot separate configurations (evidence in the summary), so the ranking below "
            "orders noise; its numbers are shown, not recommended."
        )
        s["guide"] = (
            f"<p>For each sensor budget, the configuration chosen by the importance ranking "
            f"(normalization: {_e(cg.get('normalization', '–'))}). {rec_note}{syn_cap}</p>"
            + _table(
                ["sensors", "change", "channels", "performance %", "cost %", "gap %", "performance from"],
                rows,
                left=3,
                row_class=lambda k: "rec" if int(cgd.budgets[k]) == cgd.recommended else "",
            )
        )
    else:
        s["guide"] = '<p class="note">The pipeline result has no cost-gap guide.</p>'

    # -- stage 1 -------------------------------------------------------------------------
    st1 = data.stage1
    rows = [
        [
            f"<code>{_e(r.config)}</code>",
            _fmt(r.n_channels),
            _fmt(r.mean),
            _fmt(r.normalized, 1),
            _e(", ".join(_fmt(v) for v in r.per_seed)),
        ]
        for r in st1.itertuples(index=False)
    ]
    lc = B.learning_curve_data(
        data.epochs, list(st1["config"]) or list(STAGE1_ORDER), task=data.task, synthetic=syn
    )
    if not lc.curves and st1["curve"].notna().any():
        # no per-epoch rows in the store: fall back on the curves the pipeline summarized
        lc = B.learning_curve_data_from_summary(
            {r.config: r.curve for r in st1.itertuples() if isinstance(r.curve, dict)},
            n_seeds={r.config: len(r.per_seed) for r in st1.itertuples()},
            task=data.task,
            synthetic=syn,
        )
    s["stage1"] = _table(["config", "channels", "mean success", "P (%)", "per seed"], rows) + figs.add(
        P.plot_learning_curves(lc),
        "fig6a_learning_curves",
        f"Fig. 6a. Test success per epoch for each coarse configuration on <b>{_e(data.task)}</b>; "
        f"line = mean over seeds, band = ±1 std.{syn_cap}",
        "learning curves",
    )

    # -- designs (Fig. 5a) -----------------------------------------------------------------
    mrows = [r for r in data.designs.to_dict("records") if r.get("mask")]
    mrows += [r for r in data.groups.to_dict("records") if r.get("mask")]
    cm = B.config_matrix_data(mrows, synthetic=syn)
    drows = [
        [_e(r.label), f"<code>{_e(r.config)}</code>", _fmt(r.n_channels), _fmt(r.mean)]
        for r in data.designs.itertuples(index=False)
    ]
    s["designs"] = (
        figs.add(
            P.plot_config_matrix(cm),
            "fig5a_config_matrix",
            f"Fig. 5a. Every evaluated configuration ({_e(_families(cm.labels))}); "
            f"1 on white = channel present, 0 on grey = absent.{syn_cap}",
            "configuration matrix",
        )
        + "<h3>Evaluated configurations</h3>"
        + _table(["label", "config", "channels", "mean success"], drows, left=2)
    )

    # -- importance (Fig. 6b, 6c) ------------------------------------------------------------
    imp = B.importance_data(data.importance, synthetic=syn, truth=_landscape_truth(data))
    if imp.channels:
        hand21 = B.hand_layout_data("A21", imp.as_mapping(), synthetic=syn)
        body = figs.add(
            P.plot_importance(imp),
            "fig6b_importance",
            "Fig. 6b. Lasso importance per channel, % of the largest positive coefficient; "
            f"red = beneficial, blue = detrimental, grey = redundant; whiskers = interval. "
            f"{_class_rule(data.raw.get('importance') or {})}{syn_cap}"
            + ("" if sig.separable else _NOISE_CAP),
            "importance bars",
        )
        body += figs.add(
            P.plot_hand(hand21),
            "fig6c_hand_A21",
            "Fig. 6c. The 21 channels of A21 at their sensors' sites (palm plane), coloured "
            f"by importance.{syn_cap}",
            "hand, A21",
        )
        if rec_config and rec_config not in ("A21", "A0"):
            try:
                hrec = B.hand_layout_data(rec_config, imp.as_mapping(), synthetic=syn)
                body += figs.add(
                    P.plot_hand(hrec),
                    "fig6c_hand_recommended",
                    f"The recommended configuration (<code>{_e(rec_config)}</code>) on the hand.{syn_cap}",
                    "hand, recommended configuration",
                )
            except Exception as exc:  # a configuration the hand drawing cannot place
                log.warning("cannot draw %s on the hand: %s", rec_config, exc)
        gr = [
            [_e(r.label), _fmt(r.n_channels), f"<code>{_e(r.config)}</code>"]
            for r in data.groups.itertuples(index=False)
        ]
        if gr:
            body += "<h3>Verification groups</h3>" + _table(["group", "channels", "config"], gr, left=3)
        s["importance"] = body
    else:
        s["importance"] = '<p class="note">The pipeline result has no importance estimate.</p>'

    # -- verification (Fig. 5b) ------------------------------------------------------------
    ver = data.verification
    if not ver.empty:
        present = list(dict.fromkeys(ver["config"]))
        order = [c for c in STAGE1_ORDER if c in present] + sorted(
            [c for c in present if c not in STAGE1_ORDER],
            key=lambda c: (c.rstrip("0123456789"), _num_suffix(c)),
        )
        perf = B.performance_data(ver, reference="A92", configs=order, synthetic=syn)
        s["verification"] = figs.add(
            P.plot_performance(perf),
            "fig5b_performance",
            "Fig. 5b. Mean success of each configuration per task, in % of the reference "
            f"(A92 where evaluated, else the task's best configuration, Eq. 1).{syn_cap}",
            "normalized performance",
        )
    else:
        s["verification"] = '<p class="note">The pipeline result has no verification runs.</p>'

    # -- significance (Table I) ------------------------------------------------------------
    s["significance"] = significance_table_html(B.significance_table_data(data.stats, synthetic=syn))

    # -- cross-robot (Fig. 7) --------------------------------------------------------------
    cr = B.cross_robot_data(data.cross_robot, synthetic=syn)
    if cr.empty:
        s["cross-robot"] = (
            f'<p class="note">Skipped: {_e(cr.note)}. Cross-robot runs (Allegro, Leap) '
            "are drawn here when the store holds them.</p>"
        )
    else:
        s["cross-robot"] = figs.add(
            P.plot_cross_robot(cr),
            "fig7_cross_robot",
            f"Fig. 7. Performance per robot in % of {_e(cr.reference)}; "
            f"error bars = std over seeds.{syn_cap}",
            "cross-robot bars",
        )

    # -- cost gap (Fig. 8) -----------------------------------------------------------------
    if cgd is not None:
        peak = (
            f"(green) peaks at the recommended budget, {cgd.recommended} sensors."
            if cgd.recommended is not None
            else "(green); no budget is recommended." + _NOISE_CAP
        )
        s["cost-gap"] = figs.add(
            P.plot_cost_gap(cgd),
            "fig8_cost_gap",
            f"Fig. 8. Normalized performance and cost per sensor budget; the gap {peak}{syn_cap}",
            "performance-cost gap",
        )
    else:
        s["cost-gap"] = '<p class="note">The pipeline result has no cost-gap curve.</p>'

    # -- provenance ------------------------------------------------------------------------
    from tactopt import __version__

    prov = data.provenance
    wall = _wall_time(data)
    kv = [
        ("tactopt version (report)", __version__),
        ("tactopt version (pipeline)", prov.get("version", "–")),
        ("pipeline id", data.pipeline_id),
        ("evaluator", data.evaluator + ("  — SYNTHETIC" if syn else "")),
        ("training budget", data.budget or "–"),
        ("sensor budgets", _budget_range(cg.get("budgets"))),
        ("seeds", ", ".join(map(str, data.seeds)) or "–"),
        ("pipeline wall time", _human_seconds(wall)),
        ("summed run time in store", _human_seconds(_runs_wall_time(data.runs))),
        ("complete runs in store", str(len(data.runs))),
        ("report generated", _dt.datetime.now(_dt.UTC).strftime("%Y-%m-%d %H:%M UTC")),
    ]
    shown = {"version", "wall_time", "wall_time_s", "wall_s", "elapsed_s", "synthetic", "landscape"}
    for k, v in prov.items():
        if k in shown or not isinstance(v, (str, int, float, bool)):
            continue
        if k.endswith("_at") and isinstance(v, (int, float)) and v > 1e9:
            v = _dt.datetime.fromtimestamp(v, _dt.UTC).strftime("%Y-%m-%d %H:%M:%S UTC")
        kv.append((k.replace("_", " "), str(v)))
    land = prov.get("landscape")
    if isinstance(land, dict):
        kv.append(("synthetic landscape", f"{land.get('family', '?')}, seed {land.get('seed', '?')}"))
    s["provenance"] = (
        '<dl class="kv">' + "".join(f"<dt>{_e(k)}</dt><dd>{_e(v)}</dd>" for k, v in kv) + "</dl>"
    )
    _ = labels
    return s


#: What the label prefixes of evaluated configurations stand for.
_FAMILIES = {
    "A": "anchors",
    "B": "physically motivated initial design",
    "PB": "Plackett–Burman initial design",
    "R": "random initial design",
    "C": "active learning",
    "D": "verification groups",
}


def _families(labels) -> str:
    present = dict.fromkeys(lab.rstrip("0123456789") for lab in labels)
    return "; ".join(f"{f}: {_FAMILIES.get(f, 'design')}" for f in present) or "none"


def _landscape_truth(data: ReportData) -> dict[str, float] | None:
    """True per-channel importance of the synthetic landscape, when the result records it."""
    land = data.provenance.get("landscape") if data.synthetic else None
    truth = (land or {}).get("truth") if isinstance(land, dict) else None
    chans = (truth or {}).get("channels")
    if not chans or truth.get("task", data.task) != data.task:
        return None
    return {c["name"]: float(c["importance"]) for c in chans if c.get("importance") is not None}


def _num_suffix(label: str) -> int:
    digits = label[len(label.rstrip("0123456789")) :]
    return int(digits) if digits else -1


def _budget_range(budgets) -> str:
    if not budgets:
        return "–"
    b = sorted(int(x) for x in budgets)
    return (
        f"{b[0]}..{b[-1]} ({len(b)} budgets)" if b == list(range(b[0], b[-1] + 1)) else ", ".join(map(str, b))
    )


_TITLES = {
    "summary": "Summary",
    "guide": "Recommended configuration per sensor budget",
    "stage1": "Stage 1: coarse pruning (A92 → A0)",
    "designs": "Stage 2: evaluated configurations",
    "importance": "Per-channel importance",
    "verification": "Verification and transfer: normalized performance",
    "significance": "Statistical significance (Table I)",
    "cross-robot": "Cross-robot verification",
    "cost-gap": "Performance–cost gap",
    "provenance": "Provenance",
}


def _class_rule(imp: dict) -> str:
    """How the importance's classes were decided (issue 14 item 4), for the caption."""
    if imp.get("classify") == "interval":
        level = imp.get("ci_level") or 0.95
        how = {"seeds": "seeds resampled, design kept", "configurations": "configurations resampled"}
        src = how.get(imp.get("resample"), "bootstrap")
        return f"Class from the {100 * level:g}% bootstrap interval ({src}): redundant when it contains 0."
    if imp.get("classify") == "sign":
        return "Class from the sign of the coefficient (the paper's rule)."
    return ""


_NOISE_CAP = ' <b style="color:#b3261e">[NOT SEPARABLE FROM NOISE]</b>'


def _signal(data: ReportData):
    """The pipeline result's verdict: do its data separate configurations at all?

    The stored verdict; for a result written before verdicts existed, assessed from the
    report's tables (stage-1 seeds, design means, importance intervals).
    """
    from tactopt.analysis.signal import SignalVerdict, assess_signal

    if isinstance(data.raw.get("signal"), dict):
        return SignalVerdict.from_dict(data.raw["signal"])
    succ = {r.config: [v for v in r.per_seed if v is not None] for r in data.stage1.itertuples()}
    for r in data.designs.itertuples():
        if r.mean is not None and np.isfinite(r.mean):
            succ.setdefault(r.config, [r.mean])
    imp = data.importance
    ci = imp[["ci_low", "ci_high"]].to_numpy(dtype=float) if not imp.empty else None
    return assess_signal(
        {k: v for k, v in succ.items() if v},
        importance_ci=ci,
        channel_names=list(imp["name"]) if not imp.empty else None,
    )


def _signal_evidence_html(sig) -> str:
    """The checks behind the verdict, as a list (shown whether or not they passed)."""
    mark = {True: "pass", False: "FAIL", None: "n/a"}
    items = "".join(
        f"<li><b>{_e(mark[c.passed])}</b> {_e(c.name)}{' (advisory)' if c.advisory else ''}: "
        f"{_e(c.detail)}</li>"
        for c in sig.checks
    )
    verdict = "separate configurations" if sig.separable else "cannot separate configurations"
    return f'<div class="card" id="signal-evidence"><b>Signal check:</b> the data {verdict}.<ul>{items}</ul></div>'


def _page(data: ReportData, parts: dict[str, str]) -> str:
    syn = data.synthetic
    sig = _signal(data)
    banner = (
        '<div class="banner" id="no-signal-banner">NO SIGNAL — the data cannot separate '
        "configurations, so this report makes no recommendation.<small>"
        + _e("; ".join(c.detail for c in sig.failed))
        + ". The figures show the numbers; none of them is a finding (evidence under Summary).</small></div>"
        if not sig.separable
        else ""
    )
    banner += (
        '<div class="banner" id="synthetic-banner">SYNTHETIC EVALUATOR — these results come from a '
        "known-answer synthetic landscape, not from trained policies.<small>Every figure is stamped "
        "SYNTHETIC. Use them to check the pipeline, never as findings about the hand.</small></div>"
        if syn
        else ""
    )
    nav = " · ".join(f'<a href="#{k}">{_e(_TITLES[k])}</a>' for k in SECTIONS)
    body = "".join(f'<section id="{k}"><h2>{_e(_TITLES[k])}</h2>{parts[k]}</section>' for k in SECTIONS)
    title = f"tactopt report — {data.task} ({data.evaluator})" + (" [SYNTHETIC]" if syn else "")
    return (
        "<!DOCTYPE html>\n"
        f'<html lang="en" data-synthetic="{str(syn).lower()}" data-separable="{str(sig.separable).lower()}">'
        '<head><meta charset="utf-8">'
        f'<meta name="viewport" content="width=device-width, initial-scale=1">'
        f"<title>{_e(title)}</title><style>{_CSS}</style></head><body><main>"
        f"<h1>{_e(title)}</h1>"
        f'<p class="sub">Which touch sensors does the hand need? Two-stage selection (coarse pruning, '
        f"GP active learning + Lasso importance) — pipeline <code>{_e(data.pipeline_id)}</code>.</p>"
        f"{banner}<nav class='card'>{nav}</nav>{body}</main><script>{_SCRIPT}</script></body></html>\n"
    )
