"""The HTML report: one self-contained page (``index.html`` + ``figures/``) per pipeline result.

:func:`build_report` reads a store (:func:`tactopt.report.data.load_report_data`), builds
every figure's data (:mod:`tactopt.report.builders`), draws and saves them
(:mod:`tactopt.report.plots`) and writes ``index.html``. The page uses no external CSS,
JavaScript or fonts; images are referenced relatively, so the folder can be moved or
zipped. A tiny inline script marks ``<html data-images-loaded="k/n">`` once the page has
loaded (the browser test reads it) and shows a warning if an image failed to load.
"""

from __future__ import annotations

import dataclasses
import datetime as _dt
import html
import logging
import math
from dataclasses import dataclass
from datetime import timedelta
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from tactopt.analysis.importance import POSTERIOR_BAND
from tactopt.analysis.result import BIAS_CORRECTED, combine_fidelity
from tactopt.analysis.robustness import ChannelCost, cost_text, separable_costs
from tactopt.analysis.signal import next_steps
from tactopt.configs import ConfigError, builtin
from tactopt.errors import storage_error
from tactopt.report import builders as B
from tactopt.report import data as D
from tactopt.report import media as M
from tactopt.report import plots as P
from tactopt.report.data import STAGE1_ORDER, ReportData, load_report_data
from tactopt.version import __version__

log = logging.getLogger(__name__)

FIGURES_DIR = "figures"

#: Section ids of the page, in order (tests check they are all present).
SECTIONS = (
    "summary",
    "guide",
    "stage1",
    "designs",
    "importance",
    "hand",
    "robustness",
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
.rollouts{display:flex;gap:12px;flex-wrap:wrap}.rollouts figure{flex:1 1 300px}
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
  // the rendered hand is not blank, and each rollout's frames change (it plays)
  function pixels(img) {
    var c = document.createElement('canvas'); c.width = img.naturalWidth; c.height = img.naturalHeight;
    var x = c.getContext('2d'); x.drawImage(img, 0, 0);
    return x.getImageData(0, 0, c.width, c.height).data;
  }
  function spread(p) {
    var n = p.length / 4, s = 0, s2 = 0;
    for (var i = 0; i < p.length; i += 4) { var g = (p[i] + p[i + 1] + p[i + 2]) / 3; s += g; s2 += g * g; }
    return Math.sqrt(Math.max(0, s2 / n - (s / n) * (s / n)));
  }
  document.querySelectorAll('img.render').forEach(function (img) {
    if (img.naturalWidth > 0) { img.setAttribute('data-pixel-std', spread(pixels(img)).toFixed(1)); }
  });
  // a rollout plays: the browser decodes it as an animation whose frames differ
  var rolls = Array.prototype.slice.call(document.querySelectorAll('img.rollout'));
  function frameBytes(dec, k) {
    return dec.decode({frameIndex: k}).then(function (r) {
      var f = r.image, c = document.createElement('canvas');
      c.width = f.displayWidth; c.height = f.displayHeight;
      var x = c.getContext('2d'); x.drawImage(f, 0, 0); f.close();
      return x.getImageData(0, 0, c.width, c.height).data;
    });
  }
  function playing(img) {
    if (typeof ImageDecoder === 'undefined') { return Promise.resolve('no ImageDecoder'); }
    return fetch(img.src).then(function (r) { return r.arrayBuffer(); }).then(function (buf) {
      var dec = new ImageDecoder({data: buf, type: 'image/webp'});
      return dec.tracks.ready.then(function () {
        var n = dec.tracks.selectedTrack.frameCount;
        img.setAttribute('data-frames', String(n));
        if (n < 2) { return 'still'; }
        return Promise.all([frameBytes(dec, 0), frameBytes(dec, n - 1)]).then(function (fr) {
          var d = 0;
          for (var i = 0; i < fr[0].length; i++) { if (fr[0][i] !== fr[1][i]) { d++; } }
          img.setAttribute('data-changed-bytes', String(d));
          return d > 0 ? 'playing' : 'frozen';
        });
      });
    }).catch(function (e) { return 'error ' + e; });
  }
  Promise.all(rolls.map(playing)).then(function (states) {
    root.setAttribute('data-rollouts', states.join(',') || 'none');
  });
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


def significance_table_html(table: B.SignificanceTable, fidelity: str | None = None) -> str:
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
    if fidelity:
        synth = f' <span class="fidelity">Fidelity: {_e(fidelity)}.</span>' + synth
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


def _human(d: timedelta | None) -> str:
    if d is None:
        return "unknown"
    s = d.total_seconds()
    if s < 120:
        return f"{s:.1f} s"
    if s < 7200:
        return f"{s / 60:.1f} min"
    return f"{s / 3600:.2f} h"


def _utc(t: _dt.datetime | None) -> str:
    return t.astimezone(_dt.UTC).strftime("%Y-%m-%d %H:%M:%S UTC") if t is not None else "–"


def build_report(store, out_dir: str | Path, pipeline_id: str | None = None, *, media: bool = True) -> Path:
    """Write the HTML report of a pipeline result.

    Parameters
    ----------
    store : Store
        The results store (e.g. ``open_store("results.db")``).
    out_dir : str or Path
        Folder for ``index.html`` and ``figures/`` (created; existing files are replaced).
    pipeline_id : str, optional
        Which pipeline result (meta namespace ``"pipeline"``); default the latest finished.
    media : bool
        Render the hand and the rollouts (:mod:`tactopt.report.media`, a few seconds); with
        False the hand section says they were not rendered.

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
    index = out / "index.html"
    tmp = out / ".index.html.tmp"
    try:
        out.mkdir(parents=True, exist_ok=True)
        figs = _Figures(out)
        view = _View.of(data)
        rendered = _render_media(store, view, figs) if media else None
        robust = D.robustness_results(store, data)
        with matplotlib.rc_context({"font.size": 9}):
            parts = _sections(view, figs, rendered, robust)
        page = _page(data, parts)
        # figures of an earlier build that this one did not draw (e.g. Fig. 7 now skipped)
        written = set(figs.files)
        for old in figs.dir.glob("*"):
            if old.suffix in (".png", ".svg", ".webp") and old not in written:
                old.unlink()
        tmp.write_text(page, encoding="utf-8")
        tmp.replace(index)  # readers never see a half-written page
    except OSError as e:  # a full disk or an I/O error: StorageError naming the folder
        if (fault := storage_error(e, out, "report folder")) is None:
            raise
        tmp.unlink(missing_ok=True)
        raise fault from None
    log.info("wrote %s (%d figure files)", index, len(figs.files))
    return index


@dataclass(frozen=True)
class _View:
    """The report data with what every section shares: the verdict, recommendation, stamps."""

    data: ReportData
    signal: Any
    rec_budget: int | None
    rec_config: str | None
    fidelity: dict[str, str]

    @classmethod
    def of(cls, data: ReportData) -> _View:
        sig = D.signal_of(data)
        return cls(data, sig, *D.recommendation(data, sig), D.figure_fidelity(data))

    @property
    def syn(self) -> bool:
        return self.data.synthetic

    def cap(self, fig: str) -> str:
        """The caption's stamp: which fidelity the figure shows, and SYNTHETIC in red."""
        syn = ' <b style="color:#b3261e">[SYNTHETIC]</b>' if self.syn else ""
        return f' <span class="fidelity">Fidelity: {_e(self.fidelity[fig])}.</span>{syn}'

    def cost_gap_data(self) -> B.CostGapData | None:
        cg = self.data.cost_gap
        if not cg.budgets:
            return None
        return B.cost_gap_data(
            cg.budgets,
            [np.nan if v is None else v for v in cg.performance],
            [np.nan if v is None else v for v in cg.cost],
            recommended=self.rec_budget,
            configs=cg.configs,
            synthetic=self.syn,
            sources=cg.source or None,
            withheld=not self.signal.separable,
        )


def _sections(v: _View, figs: _Figures, media: _Media | None = None, robust=()) -> dict[str, str]:
    return {
        "summary": _summary(v),
        "guide": _guide(v),
        "stage1": _stage1(v, figs),
        "designs": _designs(v, figs),
        "importance": _importance(v, figs),
        "hand": _hand(v, media),
        "robustness": _robustness(v, robust),
        "verification": _verification(v, figs),
        "significance": significance_table_html(
            B.significance_table_data(v.data.stats, synthetic=v.syn), fidelity=v.fidelity["table1"]
        ),
        "cross-robot": _cross_robot(v, figs),
        "cost-gap": _cost_gap(v, figs),
        "provenance": _provenance(v),
    }


def _kv(pairs, raw: tuple[str, ...] = ()) -> str:
    """A definition list; values of keys in ``raw`` are HTML already."""
    return (
        '<dl class="kv">'
        + "".join(f"<dt>{_e(k)}</dt><dd>{val if k in raw else _e(val)}</dd>" for k, val in pairs)
        + "</dl>"
    )


def _summary(v: _View) -> str:
    d, syn = v.data, v.syn
    if v.rec_budget is not None:
        rec = f"{v.rec_budget} sensors: <code>{_e(v.rec_config)}</code>"
    elif not v.signal.separable:
        rec = '<b style="color:#b3261e">none: the data cannot separate configurations</b>'
    else:
        rec = "–"
    pairs = [
        ("task", d.task),
        ("tasks verified", ", ".join(d.tasks)),
        ("evaluator", d.evaluator + (" (synthetic known-answer landscape)" if syn else "")),
        ("training budget", d.budget or "–"),
        ("seeds", ", ".join(map(str, d.seeds)) or "–"),
        ("strategy", d.strategy or "–"),
        ("evaluated configurations", str(len(d.designs))),
        ("recommended (cost-effective)", rec),
    ]
    mf = d.result.retrain
    if mf is not None:  # the retrain stage: which numbers are retrained, which amortized
        pairs.insert(
            -1, ("retrained configurations", f"{mf.retrains} (fidelity retrained; the rest amortized)")
        )
    steps = next_steps(v.signal, d.evaluator, d.budget or "", d.seeds)
    return (
        _kv(pairs, raw=("recommended (cost-effective)",))
        + _signal_evidence_html(v.signal, steps)
        + _gap_html(v)
    )


def _gap_html(v: _View) -> str:
    """What was measured against what a pipeline would need (issue 24 item 2), beside the verdict."""
    if v.syn:
        return ""
    g = D.stage1_gap(v.data)
    if g is None:
        measured = "Stage 1 has no A0 to measure the touch gap against."
    elif g.se is None:
        measured = (
            f"Measured at budget <code>{_e(v.data.budget)}</code>: {_e(g.top)} − A0 = {g.diff:+.3f} "
            f"(stage 1, {g.seeds[0]} and {g.seeds[1]} seed(s): no seed-level standard error)."
        )
    else:
        measured = (
            f"Measured at budget <code>{_e(v.data.budget)}</code>: {_e(g.top)} − A0 = {g.diff:+.3f} "
            f"± {g.se:.3f} (stage 1, standard error over {g.seeds[0]} and {g.seeds[1]} seeds)."
        )
    return (
        f'<p class="note" id="measured-gap">{measured} What a pipeline needs to separate the paper\'s '
        f"A92 − A0 effect (its runs, hours and smallest detectable gap): "
        f"<code>{_e(D.estimate_command(v.data))}</code>.</p>"
    )


def _guide(v: _View) -> str:
    cgd = v.cost_gap_data()
    if cgd is None:
        return '<p class="note">The pipeline result has no cost-gap guide.</p>'
    rows = [
        [
            str(g.budget),
            _e(g.change),
            f"<code>{_e(', '.join(g.channels) or 'none (A0)')}</code>",
            _fmt(g.performance, 1),
            _fmt(g.cost, 1),
            _fmt(g.gap, 1),
            _e(g.source or "–"),
        ]
        for g in D.guide_rows(v.data)
    ]
    rec_note = (
        "The recommended budget (largest performance–cost gap) is highlighted."
        if v.signal.separable
        else '</p><p class="note" id="no-recommendation"><b>No recommendation.</b> The data '
        "cannot separate configurations (evidence in the summary), so the ranking below "
        "orders noise; its numbers are shown, not recommended."
    )
    header = ["sensors", "change", "channels", "performance %", "cost %", "gap %", "performance from"]
    return (
        f"<p>For each sensor budget, the configuration chosen by the importance ranking"
        f"{_BIAS_CORRECTED_GUIDE if v.data.cost_gap.scale == BIAS_CORRECTED else ''} "
        f"(normalization: {_e(v.data.cost_gap.normalization)}). {rec_note}{v.cap('fig8')}</p>"
        + _table(
            header, rows, left=3, row_class=lambda k: "rec" if int(cgd.budgets[k]) == cgd.recommended else ""
        )
    )


def _learning_curves(v: _View) -> B.LearningCurveData:
    d = v.data
    st1 = d.stage1
    lc = B.learning_curve_data(
        d.epochs, list(st1["config"]) or list(STAGE1_ORDER), task=d.task, synthetic=v.syn
    )
    if not lc.curves and st1["curve"].notna().any():
        # no per-epoch rows in the store: fall back on the curves the pipeline summarized
        lc = B.learning_curve_data_from_summary(
            {r.config: r.curve for r in st1.itertuples() if isinstance(r.curve, dict)},
            n_seeds={r.config: len(r.per_seed) for r in st1.itertuples()},
            task=d.task,
            synthetic=v.syn,
        )
    return lc


def _stage1(v: _View, figs: _Figures) -> str:
    rows = [
        [
            f"<code>{_e(r.config)}</code>",
            _fmt(r.n_channels),
            _fmt(r.mean),
            _fmt(r.normalized, 1),
            _e(", ".join(_fmt(x) for x in r.per_seed)),
        ]
        for r in v.data.stage1.itertuples(index=False)
    ]
    table = _table(["config", "channels", "mean success", "P (%)", "per seed"], rows)
    lc = _learning_curves(v)
    if lc.curves:
        return table + figs.add(
            P.plot_learning_curves(lc),
            "fig6a_learning_curves",
            f"Fig. 6a. Test success per epoch for each coarse configuration on <b>{_e(v.data.task)}</b>; "
            f"line = mean over seeds, band = ±1 std.{v.cap('fig6a')}",
            "learning curves",
        )
    src = B.learning_curve_data(v.data.source_epochs, task=v.data.task, synthetic=v.syn)
    if src.curves:  # amortized configurations have no curves: the run they all come from has one
        return table + figs.add(
            P.plot_learning_curves(src),
            "fig6a_learning_curves",
            f"Fig. 6a. Test success per epoch of the configuration-conditioned run on "
            f"<b>{_e(v.data.task)}</b> (each test episode under a subset drawn from its mask "
            "distribution); the configurations above are amortized estimates from its final "
            "policy, so they have no curves of their own.",
            "learning curve of the conditioned run",
        )
    return table + (
        '<p class="note" id="fig6a-skipped">Fig. 6a left out: the store holds no per-epoch metrics '
        "of these runs (amortized estimates have none, and no conditioned run's are here).</p>"
    )


def _designs(v: _View, figs: _Figures) -> str:
    d = v.data
    cm = B.config_matrix_data(
        pd.concat([d.designs[["label", "mask"]], d.groups[["label", "mask"]]]),
        synthetic=v.syn,
        hand=d.result.hand_name,
    )
    rows = [
        [_e(r.label), f"<code>{_e(r.config)}</code>", _fmt(r.n_channels), _fmt(r.mean)]
        for r in d.designs.itertuples(index=False)
    ]
    return (
        figs.add(
            P.plot_config_matrix(cm),
            "fig5a_config_matrix",
            f"Fig. 5a. Every evaluated configuration ({_e(_families(cm.labels))}); "
            f"1 on white = channel present, 0 on grey = absent.{v.cap('fig5a')}",
            "configuration matrix",
        )
        + "<h3>Evaluated configurations</h3>"
        + _table(["label", "config", "channels", "mean success"], rows, left=2)
    )


def _importance(v: _View, figs: _Figures) -> str:
    d = v.data
    rule = d.result.importance.classify
    imp = B.importance_data(
        d.importance, synthetic=v.syn, truth=D.landscape_truth(d), rule=rule, withheld=not v.signal.separable
    )
    if not imp.channels:
        return '<p class="note">The pipeline result has no importance estimate.</p>'
    noise = "" if v.signal.separable else _NOISE_CAP
    if imp.withheld:
        legend = (
            "all bars grey and no class shown: the data cannot separate configurations, so the "
            "heights order noise"
        )
    else:
        whiskers = (
            "whiskers = that interval" if rule == "interval" else "no interval: it did not decide the class"
        )
        legend = f"colour = class (red beneficial, blue detrimental, grey redundant); {whiskers}"
    body = figs.add(
        P.plot_importance(imp),
        "fig6b_importance",
        f"Fig. 6b. Lasso importance per channel, % of the largest positive coefficient; {legend}. "
        f"{_class_rule(d.result.importance)}{v.cap('fig6b')}{noise}",
        "importance bars",
    )
    h = D.pipeline_hand(d)
    hand, base = h.name, h.base_config  # A21 on the Shadow Hand
    on = "" if hand == "shadow" else f" of the {_e(hand)} hand"
    # under NO SIGNAL the hand is not painted by importance: it would read as a finding
    values, how = (
        (imp.as_mapping(), "coloured by importance")
        if v.signal.separable
        else (None, "uncoloured (no signal)")
    )
    body += figs.add(
        P.plot_hand(B.hand_layout_data(base, values, synthetic=v.syn, hand=hand)),
        f"fig6c_hand_{base}",
        f"Fig. 6c. The {base[1:]} channels of {base}{on} at their sensors' sites (palm plane), "
        f"{how}.{v.cap('fig6b')}{noise}",
        f"hand, {base}",
    )
    if v.rec_config and v.rec_config not in (base, "A0"):
        body += _recommended_hand(v, figs, imp)
    gr = [
        [_e(r.label), _fmt(r.n_channels), f"<code>{_e(r.config)}</code>"]
        for r in d.groups.itertuples(index=False)
    ]
    if gr:
        src = (
            ' <p class="note">Chosen by the bias-corrected channel effects (below), not by this Lasso.</p>'
            if d.result.importance.groups_from == BIAS_CORRECTED
            else ""
        )
        body += "<h3>Verification groups</h3>" + src + _table(["group", "channels", "config"], gr, left=3)
    return body + _multifidelity(v)


#: The guide's and Fig. 8's note when the multi-fidelity model draws them.
_BIAS_CORRECTED_GUIDE = (
    " of the bias-corrected channel effects, on the retrained scale: a budget marked measured "
    "was retrained, the others are the two-fidelity model's predictions"
)


def _uses(v: _View) -> str:
    """Which of the sections above the bias-corrected effects drive."""
    r = v.data.result
    if r.importance.groups_from == BIAS_CORRECTED:
        return (
            "they chose D1..D6 and draw the cost gap; the Lasso above is the amortized data's "
            "alone, and the D-groups' success and t-tests are amortized"
        )
    return "the Lasso, D-groups, t-tests and cost gap above stay on the amortized estimates"


def _multifidelity(v: _View) -> str:
    """The retrain stage (``--retrains K``): retrained vs amortized, and the bias-corrected effects."""
    mf = v.data.result.retrain
    if mf is None:
        return ""
    stamp = f' <span class="fidelity">Fidelity: {_e(D.fidelity_label(mf.fidelity))}.</span>'
    rows = [
        [
            _e(r.label),
            f"<code>{_e(r.config)}</code>",
            _fmt(r.mean_success),
            _fmt(r.amortized),
            _fmt(r.predicted),
        ]
        for r in mf.retrained
    ]
    used = (
        f"<b>Used for the ranking</b> below: {_e(mf.reason)}."
        if mf.used
        else f"<b>Not used for the ranking</b>: {_e(mf.reason)}."
    )
    ch = [
        [str(c.rank), _e(c.name), _fmt(c.coef, 4), f"[{_fmt(c.ci[0], 4)}, {_fmt(c.ci[1], 4)}]",
         _fmt(c.amortized_coef, 4), _fmt(c.bias, 4)]
        for c in sorted(mf.channels, key=lambda c: c.rank)
    ]  # fmt: skip
    return (
        f'<h3 id="retrains">Retrained configurations ({mf.retrains}, multi-fidelity strategy)</h3>'
        f'<p class="note">Column <i>retrained</i>: fidelity retrained (a full training run per seed at '
        f"the pipeline's budget). Column <i>amortized</i>: fidelity amortized (the conditioned policy). "
        f"Column <i>bias-corrected</i>: the two-fidelity model's prediction.{stamp}</p>"
        + _table(["label", "config", "retrained", "amortized", "bias-corrected"], rows, left=2)
        + f'<h3 id="bias-corrected">Bias-corrected channel effects</h3><p class="note">{used} '
        f"Effect = rho x amortized effect + per-channel correction (rho {_fmt(mf.rho, 2)}); "
        f"{_uses(v)}{stamp}</p>"
        + _table(["rank", "channel", "effect", "95% interval", "amortized effect", "correction"], ch, left=2)
    )


def _recommended_hand(v: _View, figs: _Figures, imp: B.ImportanceData) -> str:
    try:
        hand = B.hand_layout_data(
            v.rec_config, imp.as_mapping(), synthetic=v.syn, hand=v.data.result.hand_name
        )
    except (ConfigError, KeyError, ValueError) as exc:  # a configuration the drawing cannot place
        log.warning("cannot draw %s on the hand: %s", v.rec_config, exc)
        return ""
    return figs.add(
        P.plot_hand(hand),
        "fig6c_hand_recommended",
        f"The recommended configuration (<code>{_e(v.rec_config)}</code>) on the hand.{v.cap('fig6b')}",
        "hand, recommended configuration",
    )


@dataclass(frozen=True)
class _Media:
    """What the hand section shows: the rendered hand, the rollouts, and how it was coloured."""

    hand: M.Rendered
    colouring: str  # one sentence: what the site colours mean
    rollouts: tuple[tuple[D.RolloutPick, M.Rendered], ...]
    no_rollout: str | None  # why there is no rollout (None when there are)


def _site_colors(v: _View) -> tuple[dict[str, tuple[float, ...]], str]:
    """Sensor name -> RGBA for the rendered hand, and the sentence that says what they mean.

    By importance (Fig. 6c's colours) when the data separate configurations; else every
    base channel's sites one colour, since importance colours would read as a finding.
    """
    from matplotlib.colors import to_rgba

    h = D.pipeline_hand(v.data)
    base = builtin(h.base_config, h)
    if v.signal.separable:
        imp = B.importance_data(v.data.importance, synthetic=v.syn).as_mapping()
        finite = [abs(x) for x in imp.values() if x is not None and np.isfinite(x)]
        vmax = max(finite) if finite else 0.0
        colors = {
            s: to_rgba(B.hand_value_color(imp.get(ch.name), vmax)) for ch in base.channels for s in ch.sensors
        }
        how = (
            f"Each touch sensor site coloured by its {base.name} channel's importance (red beneficial, "
            "blue detrimental, the colours of Fig. 6c); sites outside those channels light grey."
        )
    else:
        colors = {s: to_rgba("#3b6fb6") for ch in base.channels for s in ch.sensors}
        how = (
            f"The sites of the {base.n_channels} {base.name} channels in blue, the others light grey: "
            "the data cannot separate configurations, so no site is coloured by importance."
        )
    return colors, how


def _render_media(store, v: _View, figs: _Figures) -> _Media:
    """Render the hand and the rollouts into ``figures/`` (one child process, a few seconds)."""
    h = D.pipeline_hand(v.data)
    colors, how = _site_colors(v)
    picks, why = D.rollout_picks(store, v.data)
    reqs = [M.hand_request(h.name, colors, figs.dir / f"hand_{h.name}.png", spec=h.source)]
    reqs += [
        M.rollout_request(
            p.policy,
            p.config,
            D.ROLLOUT_SEED,
            figs.dir / f"rollout_{p.which}.webp",
            task=v.data.task,
            spec=h.source,
        )
        for p in picks
    ]
    done = M.render(reqs)
    figs.files += [r.path for r in done if r.path is not None]
    return _Media(done[0], how, tuple(zip(picks, done[1:])), why)


def _robustness(v: _View, results) -> str:
    """The failure costs ``tactopt robustness`` kept in the store (each its own paired measurement)."""
    if not results:
        key = v.data.runs["key"].iloc[0][:8] if len(v.data.runs) else "RUN"
        return (
            '<p class="note" id="robustness-none">No sensor-failure analysis in the store: '
            f"<code>tactopt robustness {_e(key)} --store STORE</code> measures what each failing "
            "channel costs the policy (absent, stuck on, flickering) and keeps it here.</p>"
        )
    body = []
    for d in results:
        modes = list(dict.fromkeys(c["mode"] for c in d["costs"]))
        cc = [ChannelCost(**c) for c in d["costs"]]
        sep = separable_costs(cc)
        costs = {(c.channel, c.mode): c for c in cc}
        chans = sorted({c.channel for c in cc}, key=lambda ch: (-costs[(ch, modes[0])].cost, ch))
        rows = [
            [f"<code>{_e(ch)}</code>", *[_e(cost_text(costs[(ch, m)], sep[(ch, m)])) for m in modes]]
            for ch in chans
        ]
        e = d["expected"]
        lo, hi = e["mean"] - 1.96 * e["se"], e["mean"] + 1.96 * e["se"]
        ood = ' <b style="color:#b3261e">[OUT OF DISTRIBUTION: a plain run never saw a missing channel]</b>'
        body.append(
            f"<h3>Run <code>{_e(d['run'][:8])}</code>, <code>{_e(d['config'])}</code></h3>"
            f"<p>Intact success {d['intact']['success']:.3f} ± {d['intact']['se']:.3f} over {d['episodes']} "
            f"episodes (reset seeds {d['seed']}+i); each cost is paired on those episodes, n.s. = not "
            f"separable from 0 at 5% (Holm over the table's {len(cc)} costs). With each channel absent with probability {e['p']:g}: expected "
            f"success {e['mean']:.3f} [{lo:.3f}, {hi:.3f}] (95%, {e['patterns']} failure patterns)."
            f"{ood if d.get('out_of_distribution') else ''}</p>"
            + _table(
                [
                    "channel",
                    *[f"{m} cost" + (f" (q={d['flicker_q']:g})" if m == "flicker" else "") for m in modes],
                ],
                rows,
            )
        )
    return "".join(body)


def _inline(path: Path, mime: str) -> str:
    import base64

    return f"data:{mime};base64," + base64.b64encode(path.read_bytes()).decode("ascii")


def _hand(v: _View, media: _Media | None) -> str:
    if media is None:
        return (
            '<p class="note" id="hand-skipped">The hand and the rollouts were not rendered (media off).</p>'
        )
    h = D.pipeline_hand(v.data)
    if media.hand.ok:
        p = media.hand.path
        body = (
            f'<figure id="fig-hand-render"><img class="render" src="{_inline(p, "image/png")}" '
            f'alt="hand {_e(h.name)} rendered, sensor sites coloured">'
            f"<figcaption>The MuJoCo model of hand <code>{_e(h.name)}</code> at its home pose, seen from the palm "
            f"(object hidden). {_e(media.colouring)}{v.cap('fig6b')} "
            f'<a href="{FIGURES_DIR}/{_e(p.name)}">[PNG]</a></figcaption></figure>'
        )
    else:
        body = f'<p class="note" id="hand-render-skipped">No rendered hand: {_e(media.hand.reason)}.</p>'
    if not media.rollouts:
        why = media.no_rollout or "nothing to show"
        return body + f'<p class="note" id="rollout-skipped">No rollout: {_e(why)}.</p>'
    noise = "" if v.signal.separable else _NOISE_CAP
    cells = []
    for pick, r in media.rollouts:
        if not r.ok:
            cells.append(f'<p class="note">No rollout of <code>{_e(pick.config)}</code>: {_e(r.reason)}.</p>')
            continue
        outcome = "success" if r.info.get("success") else "no success"
        cells.append(
            f'<figure class="rollout" id="rollout-{_e(pick.which)}"><img class="rollout" '
            f'src="{_inline(r.path, "image/webp")}" alt="rollout of {_e(pick.config)}">'
            f"<figcaption><b>{_e(pick.which)}</b> measured success: <code>{_e(pick.config)}</code> "
            f"({_fmt(pick.mean)}). This episode: {_e(outcome)} after {r.info.get('steps')} steps "
            f'<a href="{FIGURES_DIR}/{_e(r.path.name)}">[WebP]</a></figcaption></figure>'
        )
    src = "the conditioned policy" if v.data.evaluator == "amortized" else "each configuration's own run"
    return body + (
        f'<div class="rollouts">{"".join(cells)}</div>'
        f'<p class="note">One deterministic episode (reset seed {D.ROLLOUT_SEED}, the evaluation\'s '
        f"first: the same goal and start for both) of {src} <code>{_e(media.rollouts[0][0].run_key[:8])}</code>"
        f" under the design's highest- and lowest-success configurations.{v.cap('fig5a')}{noise}</p>"
    )


def _verification_order(labels) -> list[str]:
    """Stage-1 names in the paper's order, then the rest by family and number (D2 < D10).

    Another hand's all-channel base (``A17``) stands where A21 would, before ``A0``.
    """
    present = list(dict.fromkeys(labels))
    bases = [c for c in present if c not in STAGE1_ORDER and c[:1] == "A" and c[1:].isdigit()]
    rest = [c for c in present if c not in STAGE1_ORDER and c not in bases]
    stage1 = [c for c in STAGE1_ORDER if c in present]
    if "A0" in stage1:
        stage1 = [c for c in stage1 if c != "A0"] + sorted(bases, key=_num_suffix, reverse=True) + ["A0"]
    else:
        stage1 += sorted(bases, key=_num_suffix, reverse=True)
    return stage1 + sorted(rest, key=lambda c: (c.rstrip("0123456789"), _num_suffix(c)))


def _verification(v: _View, figs: _Figures) -> str:
    ver = v.data.verification
    if ver.empty:
        return '<p class="note">The pipeline result has no verification runs.</p>'
    # the hand's largest configuration is the 100 %: A92 on the Shadow Hand; another hand has
    # no A92, its all-channel base (A17)
    ref = D.pipeline_hand(v.data).config_names[0]
    perf = B.performance_data(ver, reference=ref, configs=_verification_order(ver["config"]), synthetic=v.syn)
    return figs.add(
        P.plot_performance(perf),
        "fig5b_performance",
        "Fig. 5b. Mean success of each configuration per task, in % of the reference "
        f"({ref} where evaluated, else the task's best configuration, Eq. 1).{v.cap('fig5b')}",
        "normalized performance",
    )


def _cross_robot(v: _View, figs: _Figures) -> str:
    cross = v.data.result.cross_robot
    # the pipeline's cross-robot stage labels each hand's runs by its own names: the 100 % is
    # the hand's all-sensor base (A17 on a four-fingered hand), not the Shadow Hand's A21
    refs = dict(cross.references)
    kw = {}
    if refs:
        kw = {"reference": refs, "configs": (*dict.fromkeys(refs.values()), "A0", "D1", "D6")}
    cr = B.cross_robot_data(v.data.cross_robot, synthetic=v.syn, **kw)
    # where the four-finger groups came from, when not this Lasso (as for D1..D6)
    source = (
        '<p class="note">The four-fingered hands\' groups are mapped from the bias-corrected '
        "channel effects (retrains), as the Shadow Hand's D1..D6 are.</p>"
        if cross.ranking_from == BIAS_CORRECTED
        else ""
    )
    tests = ""
    if cross.stats:  # the stage's t-tests on the hands' labels (all vs D1, D1 vs D6, D6 vs A0)
        table = B.significance_table_data([dataclasses.asdict(r) for r in cross.stats], synthetic=v.syn)
        tests = significance_table_html(table, fidelity=combine_fidelity(r.fidelity for r in cross.stats))
    if cr.empty:
        where = "" if refs else " Cross-robot runs (Allegro, Leap) are drawn here when the store holds them."
        return f'<p class="note">Skipped: {_e(cr.note)}.{where}</p>' + source + tests
    fig = figs.add(
        P.plot_cross_robot(cr),
        "fig7_cross_robot",
        f"Fig. 7. Performance per robot in % of {_e(cr.reference)}; error bars = std over seeds.{v.cap('fig7')}",
        "cross-robot bars",
    )
    return fig + source + tests


def _cost_gap(v: _View, figs: _Figures) -> str:
    cgd = v.cost_gap_data()
    if cgd is None:
        return '<p class="note">The pipeline result has no cost-gap curve.</p>'
    peak = (
        f"(green) peaks at the recommended budget, {cgd.recommended} sensors."
        if cgd.recommended is not None
        else "(green); no budget is recommended." + _NOISE_CAP
    )
    return figs.add(
        P.plot_cost_gap(cgd),
        "fig8_cost_gap",
        f"Fig. 8. Normalized performance and cost per sensor budget; the gap {peak}"
        " Budgets marked predicted come from "
        + (
            "the bias-corrected model (retrained scale)"
            if v.data.cost_gap.scale == BIAS_CORRECTED
            else "the Lasso"
        )
        + f".{v.cap('fig8')}",
        "performance-cost gap",
    )


def _provenance(v: _View) -> str:
    d, s = v.data, D.stamp(v.data)
    pairs = [
        ("tactopt version (report)", __version__),
        ("tactopt version (pipeline)", s["version"]),
        ("pipeline id", d.pipeline_id),
        ("result schema", d.result.schema),
        ("evaluator", d.evaluator + ("  — SYNTHETIC" if v.syn else "")),
        ("training budget", d.budget or "–"),
        ("sensor budgets", _budget_range(d.cost_gap.budgets)),
        ("seeds", ", ".join(map(str, d.seeds)) or "–"),
        ("pipeline wall time", _human(s["wall_time"])),
        ("summed run time in store", _human(D.runs_wall_time(d.runs))),
        ("complete runs in store", str(len(d.runs))),
        ("evaluations", str(s["n_evaluations"])),
        ("method", s["method"] or "–"),
        ("stage 2 stop", s["stage2_stop"] or "–"),
        ("started at", _utc(s["started_at"])),
        ("finished at", _utc(s["finished_at"])),
        ("report generated", _utc(_dt.datetime.now(_dt.UTC))),
    ]
    land = s["landscape"]
    if land:
        pairs.append(("synthetic landscape", f"{land.get('family', '?')}, seed {land.get('seed', '?')}"))
    return _kv(pairs)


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
    "hand": "The hand: its sensors and a trained policy",
    "robustness": "Sensor failures: what each costs",
    "verification": "Verification and transfer: normalized performance",
    "significance": "Statistical significance (Table I)",
    "cross-robot": "Cross-robot verification",
    "cost-gap": "Performance–cost gap",
    "provenance": "Provenance",
}


def _class_rule(imp) -> str:
    """How the importance's classes were decided (issue 14 item 4), for the caption."""
    if imp.classify == "interval":
        level = imp.ci_level or 0.95
        how = {"seeds": "seeds resampled, design kept", "configurations": "configurations resampled"}
        src = how.get(imp.resample, "bootstrap")
        return f"Class from the {100 * level:g}% bootstrap interval ({src}): redundant when it contains 0."
    if imp.classify == "sign":
        return "Class from the sign of the coefficient (the paper's rule)."
    if imp.classify == "posterior":
        return (
            "Class from the least-squares posterior of each effect (one seed per configuration): "
            f"redundant when |effect| < {POSTERIOR_BAND:g} is more probable than either sign."
        )
    return ""


_NOISE_CAP = ' <b style="color:#b3261e">[NOT SEPARABLE FROM NOISE]</b>'


def _signal_evidence_html(sig, steps=()) -> str:
    """The checks behind the verdict, as a list (shown whether or not they passed), and ``steps``."""
    mark = {True: "pass", False: "FAIL", None: "n/a"}
    items = "".join(
        f"<li><b>{_e(mark[c.passed])}</b> {_e(c.name)}{' (advisory)' if c.advisory else ''}: "
        f"{_e(c.detail)}</li>"
        for c in sig.checks
    )
    verdict = "separate configurations" if sig.separable else "cannot separate configurations"
    helps = "".join(f"<li>{_e(st)}</li>" for st in steps)
    helps = f'<p id="next-steps"><b>What would help:</b></p><ul>{helps}</ul>' if helps else ""
    return (
        f'<div class="card" id="signal-evidence"><b>Signal check:</b> the data {verdict}.'
        f"<ul>{items}</ul>{helps}</div>"
    )


def _page(data: ReportData, parts: dict[str, str]) -> str:
    syn = data.synthetic
    sig = D.signal_of(data)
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
