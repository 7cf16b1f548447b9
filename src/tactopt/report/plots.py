"""Drawers: one matplotlib figure per data class of :mod:`tactopt.report.builders`.

Each ``plot_*`` function takes the builder's output and returns a new
:class:`matplotlib.figure.Figure`; it computes nothing the figure shows. A figure whose data
come from the synthetic evaluator is stamped "SYNTHETIC" (a watermark across the axes and a
footer line), see :func:`mark_synthetic`. :func:`save_figure` writes PNG and SVG.
"""

from __future__ import annotations

import textwrap
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from tactopt.report.builders import (
    HAND_CMAP,
    NEGATIVE_COLOR,
    NO_VALUE_COLOR,
    POSITIVE_COLOR,
    ZERO_COLOR,
    ConfigMatrixData,
    CostGapData,
    CrossRobotData,
    HandLayoutData,
    ImportanceData,
    LearningCurveData,
    PerformanceData,
)

SYNTHETIC_LABEL = "SYNTHETIC"
SYNTHETIC_FOOTER = "SYNTHETIC evaluator: known-answer landscape, not trained policies"


def _figure(width: float, height: float) -> Figure:
    # Figure() directly (not pyplot): no global state, nothing to close, any backend
    return Figure(figsize=(width, height), dpi=110, layout="constrained")


def mark_synthetic(fig: Figure, synthetic: bool) -> Figure:
    """Stamp ``fig`` with a "SYNTHETIC" watermark and footer when ``synthetic`` is true."""
    if synthetic:
        # keep a strip at the bottom free for the footer (constrained layout lays out above it)
        engine = fig.get_layout_engine()
        if engine is not None and hasattr(engine, "set"):
            engine.set(rect=(0, 0.045, 1, 0.955))
        fig.text(
            0.5,
            0.5,
            SYNTHETIC_LABEL,
            transform=fig.transFigure,
            ha="center",
            va="center",
            rotation=22,
            fontsize=54,
            fontweight="bold",
            color="#d62728",
            alpha=0.16,
            zorder=100,
        )
        fig.text(
            0.995,
            0.005,
            SYNTHETIC_FOOTER,
            transform=fig.transFigure,
            ha="right",
            va="bottom",
            fontsize=7.5,
            color="#d62728",
            fontweight="bold",
            zorder=100,
        )
    return fig


def figure_texts(fig: Figure) -> list[str]:
    """Every text string drawn on ``fig`` (figure texts, titles, labels, annotations)."""
    from matplotlib.text import Text

    return [t.get_text() for t in fig.findobj(Text) if t.get_text()]


def save_figure(fig: Figure, out_dir: str | Path, stem: str) -> tuple[Path, Path]:
    """Write ``fig`` as ``stem.png`` and ``stem.svg`` in ``out_dir``.

    SVG text is kept as text (``svg.fonttype='none'``), so the files are small and
    searchable (the "SYNTHETIC" stamp included).
    """
    import matplotlib

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    png, svg = out / f"{stem}.png", out / f"{stem}.svg"
    with matplotlib.rc_context({"svg.fonttype": "none", "svg.hashsalt": "tactopt"}):
        fig.savefig(png, dpi=130)
        fig.savefig(svg, metadata={"Date": None})
    return png, svg


def _empty(ax, text: str) -> None:
    ax.text(0.5, 0.5, text, ha="center", va="center", transform=ax.transAxes, color="0.4")
    ax.set_axis_off()


# ---------------------------------------------------------------------------------------


def plot_learning_curves(data: LearningCurveData) -> Figure:
    """Fig. 6a: mean test success per epoch with a +-1 std seed band per configuration.

    Parameters
    ----------
    data : LearningCurveData

    Returns
    -------
    matplotlib.figure.Figure
        Stamped "SYNTHETIC" when ``data.synthetic``.
    """
    fig = _figure(8.4, 4.2)
    ax = fig.add_subplot()
    if not data.curves:
        _empty(ax, "no per-epoch metrics in the store")
        return mark_synthetic(fig, data.synthetic)
    colors = ["#e67e22", "#1f77b4", "#2ca02c", "#9467bd", "#8c564b", "#111111", "#e377c2", "#17becf"]
    for k, c in enumerate(data.curves):
        col = colors[k % len(colors)]
        ax.fill_between(c.epochs, c.low, c.high, color=col, alpha=0.18, linewidth=0)
        ax.plot(
            c.epochs,
            c.mean,
            color=col,
            linewidth=1.6,
            label=f"{c.config}  ({c.final_mean:.3f}, n={c.n_seeds})",
        )
    ax.set_xlabel("epoch")
    ax.set_ylabel(data.metric.replace("_", " "))
    title = "Learning curves per configuration (mean ± 1 std over seeds)"
    ax.set_title(title + (f" — {data.task}" if data.task else ""), fontsize=10)
    ax.grid(alpha=0.3)
    ax.set_ylim(bottom=0)
    ax.legend(
        fontsize=8,
        title="config (final mean, seeds)",
        title_fontsize=8,
        loc="upper left",
        bbox_to_anchor=(1.01, 1.0),
        borderaxespad=0,
    )
    return mark_synthetic(fig, data.synthetic)


def plot_importance(data: ImportanceData) -> Figure:
    """Fig. 6b: normalized importance per channel, coloured by class, with the class rule's intervals.

    Parameters
    ----------
    data : ImportanceData

    Returns
    -------
    matplotlib.figure.Figure
        Stamped "SYNTHETIC" when ``data.synthetic``.
    """
    fig = _figure(7.6, 3.9)
    ax = fig.add_subplot()
    if not data.channels:
        _empty(ax, "no importance estimate")
        return mark_synthetic(fig, data.synthetic)
    x = np.arange(len(data.channels))
    ax.bar(x, data.normalized, color=data.colors, edgecolor="0.25", linewidth=0.5)
    have_ci = np.isfinite(data.ci_low) & np.isfinite(data.ci_high)
    if have_ci.any():
        lo = np.where(have_ci, data.normalized - data.ci_low, 0.0)
        hi = np.where(have_ci, data.ci_high - data.normalized, 0.0)
        # an interval need not contain the (shrunk) Lasso estimate: clip the bar-relative lengths
        ax.errorbar(
            x[have_ci],
            data.normalized[have_ci],
            yerr=np.vstack([np.maximum(lo, 0), np.maximum(hi, 0)])[:, have_ci],
            fmt="none",
            ecolor="0.15",
            elinewidth=0.9,
            capsize=2.5,
        )
    ax.axhline(0, color="0.2", linewidth=0.8)
    ax.set_xticks(x, data.channels, rotation=60, ha="right", fontsize=8)
    ax.set_ylabel("normalized importance (%)")
    ax.set_title(
        "Per-channel importance (Lasso coefficient, % of the largest positive one)", fontsize=10, loc="left"
    )
    ax.grid(axis="y", alpha=0.3)
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    handles = (
        [Patch(color=ZERO_COLOR, label="not separable from noise: no class")]
        if data.withheld
        else [
            Patch(color=POSITIVE_COLOR, label="beneficial"),
            Patch(color=NEGATIVE_COLOR, label="detrimental"),
            Patch(color=ZERO_COLOR, label="redundant"),
        ]
    )
    if data.truth is not None and np.isfinite(data.truth).any():
        ax.scatter(
            x, data.truth, marker="D", s=22, facecolor="white", edgecolor="black", zorder=5, linewidths=1.0
        )
        handles.append(
            Line2D(
                [],
                [],
                marker="D",
                linestyle="none",
                markerfacecolor="white",
                markeredgecolor="black",
                label="true (landscape)",
            )
        )
    # legend above the axes: nothing in the data can hide under it
    ax.legend(
        handles=handles,
        fontsize=7.5,
        loc="lower right",
        bbox_to_anchor=(1.0, 1.06),
        ncols=len(handles),
        frameon=False,
        borderaxespad=0,
    )
    return mark_synthetic(fig, data.synthetic)


def plot_hand(data: HandLayoutData, *, labels: bool = True) -> Figure:
    """Fig. 6c: each channel as the rounded hull of its sensors' sites, coloured by value.

    Parameters
    ----------
    data : HandLayoutData
    labels : bool
        Write each channel's name on it.

    Returns
    -------
    matplotlib.figure.Figure
        Stamped "SYNTHETIC" when ``data.synthetic``.
    """
    from matplotlib.cm import ScalarMappable
    from matplotlib.colors import Normalize
    from matplotlib.patches import Polygon

    n = len(data.views)
    fig = _figure(3.6 * n + 1.3, 5.4)
    axes = fig.subplots(1, n, squeeze=False)[0]
    for ax, view in zip(axes, data.views):
        bd = data.backdrop[view]
        for outline in data.silhouette.get(view, ()):
            ax.add_patch(
                Polygon(
                    outline, closed=True, facecolor="#f1ede6", edgecolor="#d9d2c5", linewidth=0.6, zorder=0
                )
            )
        ax.scatter(bd[:, 0], bd[:, 1], s=4, color="0.75", zorder=1, linewidths=0)
        shapes = [s for s in data.channels if s.view == view]

        def area(s):
            o = s.outline
            return 0.5 * abs(np.dot(o[:, 0], np.roll(o[:, 1], 1)) - np.dot(o[:, 1], np.roll(o[:, 0], 1)))

        # big shapes (the palm) first, so finger channels stay on top
        for s in sorted(shapes, key=area, reverse=True):
            ax.add_patch(
                Polygon(
                    s.outline,
                    closed=True,
                    facecolor=s.color,
                    edgecolor="0.25",
                    linewidth=0.7,
                    alpha=0.92,
                    zorder=2,
                )
            )
            ax.scatter(s.points[:, 0], s.points[:, 1], s=6, color="0.15", zorder=3, linewidths=0)
            if labels:
                ax.annotate(
                    s.name,
                    s.centroid,
                    fontsize=6.5,
                    ha="center",
                    va="center",
                    zorder=4,
                    color="black",
                    bbox={"boxstyle": "round,pad=0.12", "fc": "white", "ec": "none", "alpha": 0.7},
                )
        ax.set_aspect("equal")
        ax.set_axis_off()
        ax.set_title(f"{view} side", fontsize=9)
    # the same scale on every view: limits of equal size, centred on each view's sites
    pad = 0.014
    boxes = []
    for view in data.views:
        pts = np.vstack([data.backdrop[view], *[s.points for s in data.channels if s.view == view]])
        boxes.append((pts.min(axis=0) - pad, pts.max(axis=0) + pad))
    size = np.max([hi - lo for lo, hi in boxes], axis=0)
    for ax, (lo, hi) in zip(axes, boxes):
        mid = (lo + hi) / 2
        ax.set_xlim(mid[0] - size[0] / 2, mid[0] + size[0] / 2)
        ax.set_ylim(mid[1] - size[1] / 2, mid[1] + size[1] / 2)

    # wrap a long subset name after its commas, never inside a channel name
    name = textwrap.fill(data.config.replace(",", ", "), 50, break_long_words=False).replace(", ", ",")
    sep = "\n" if len(name) > 30 else " "
    fig.suptitle(f"Sensor channels on the hand: {len(data.channels)} channels of{sep}{name}", fontsize=9.5)
    if data.vmax > 0:
        sm = ScalarMappable(norm=Normalize(-data.vmax, data.vmax), cmap=HAND_CMAP)
        cb = fig.colorbar(sm, ax=list(axes), shrink=0.6, pad=0.02)
        cb.set_label(data.value_label, fontsize=8)
        cb.ax.tick_params(labelsize=7)
    else:
        axes[0].text(
            0.5,
            -0.02,
            "no importance values: channel sites only",
            transform=axes[0].transAxes,
            ha="center",
            va="top",
            fontsize=7,
            color="0.4",
        )
    if any(s.value is None for s in data.channels) and data.vmax > 0:
        from matplotlib.patches import Patch

        axes[-1].legend(
            handles=[
                Patch(facecolor=NO_VALUE_COLOR, edgecolor="0.25", label="no value"),
                Patch(facecolor=ZERO_COLOR, edgecolor="0.25", label="zero"),
            ],
            fontsize=7,
            loc="lower left",
        )
    return mark_synthetic(fig, data.synthetic)


def plot_config_matrix(data: ConfigMatrixData) -> Figure:
    """Fig. 5a: rows = configurations, columns = channels; 1 on white, 0 on grey.

    Parameters
    ----------
    data : ConfigMatrixData

    Returns
    -------
    matplotlib.figure.Figure
        Stamped "SYNTHETIC" when ``data.synthetic``.
    """
    from matplotlib.colors import ListedColormap

    n_rows, n_cols = data.matrix.shape if data.matrix.size else (0, len(data.channels))
    fig = _figure(max(6.5, 0.34 * n_cols + 2.0), max(2.0, 0.27 * n_rows + 1.5))
    ax = fig.add_subplot()
    if n_rows == 0:
        _empty(ax, "no evaluated configurations")
        return mark_synthetic(fig, data.synthetic)
    ax.imshow(data.matrix, cmap=ListedColormap(["#b5b5b5", "#ffffff"]), vmin=0, vmax=1, aspect="auto")
    for i in range(n_rows):
        for j in range(n_cols):
            ax.text(
                j,
                i,
                str(data.matrix[i, j]),
                ha="center",
                va="center",
                fontsize=6.5,
                color="0.1" if data.matrix[i, j] else "0.35",
            )
    ax.set_xticks(np.arange(n_cols), data.channels, rotation=60, ha="right", fontsize=7.5)
    ax.set_yticks(
        np.arange(n_rows), [f"{lab} ({k})" for lab, k in zip(data.labels, data.n_sensors)], fontsize=7.5
    )
    ax.set_xticks(np.arange(-0.5, n_cols), minor=True)
    ax.set_yticks(np.arange(-0.5, n_rows), minor=True)
    ax.grid(which="minor", color="0.55", linewidth=0.5)
    ax.tick_params(which="minor", length=0)
    # separate the design families (B, C, D, ...) with a thicker rule
    fam = [lab.rstrip("0123456789") for lab in data.labels]
    for i in range(1, n_rows):
        if fam[i] != fam[i - 1]:
            ax.axhline(i - 0.5, color="0.1", linewidth=1.6)
    ax.set_title(
        "Evaluated configurations (1 = channel present; number of channels in brackets)", fontsize=9.5
    )
    return mark_synthetic(fig, data.synthetic)


def plot_performance(data: PerformanceData) -> Figure:
    """Fig. 5b: normalized performance (%) per task (rows) and configuration (columns).

    Parameters
    ----------
    data : PerformanceData

    Returns
    -------
    matplotlib.figure.Figure
        Stamped "SYNTHETIC" when ``data.synthetic``.
    """
    n_t, n_c = data.normalized.shape if data.normalized.size else (0, 0)
    fig = _figure(max(5.5, 0.62 * n_c + 2.2), max(2.2, 0.5 * n_t + 1.6))
    ax = fig.add_subplot()
    if n_t == 0:
        _empty(ax, "no verification results")
        return mark_synthetic(fig, data.synthetic)
    vals = np.ma.masked_invalid(data.normalized)
    finite = data.normalized[np.isfinite(data.normalized)]
    lo = min(50.0, float(finite.min())) if finite.size else 0.0
    hi = max(110.0, float(finite.max())) if finite.size else 100.0
    im = ax.imshow(vals, cmap="YlGnBu", vmin=lo, vmax=hi, aspect="auto")
    for i in range(n_t):
        for j in range(n_c):
            v = data.normalized[i, j]
            txt = "–" if not np.isfinite(v) else f"{v:.1f}"
            dark = np.isfinite(v) and (v - lo) / (hi - lo) > 0.6
            ax.text(j, i, txt, ha="center", va="center", fontsize=7.5, color="white" if dark else "black")
    ax.set_xticks(np.arange(n_c), data.configs, fontsize=8)
    ax.set_yticks(np.arange(n_t), [f"{t} (÷{r})" for t, r in zip(data.tasks, data.reference)], fontsize=8)
    cb = fig.colorbar(im, ax=ax, shrink=0.85)
    cb.set_label("normalized performance (%)", fontsize=8)
    ax.set_title("Normalized performance per task and configuration (100 % = reference)", fontsize=9.5)
    return mark_synthetic(fig, data.synthetic)


def plot_cross_robot(data: CrossRobotData) -> Figure:
    """Fig. 7: normalized performance per robot and configuration, +-1 std error bars.

    Parameters
    ----------
    data : CrossRobotData

    Returns
    -------
    matplotlib.figure.Figure
        Stamped "SYNTHETIC" when ``data.synthetic``.
    """
    fig = _figure(6.8, 3.6)
    ax = fig.add_subplot()
    if data.empty:
        _empty(ax, data.note or "no cross-robot runs")
        return mark_synthetic(fig, data.synthetic)
    n_r, n_c = data.mean.shape
    width = 0.8 / max(n_c, 1)
    colors = ["#9a9a9a", "#4a4a4a", POSITIVE_COLOR, NEGATIVE_COLOR, "#2ca02c", "#9467bd"]
    x = np.arange(n_r)
    for j, cfg in enumerate(data.configs):
        bars = ax.bar(
            x + (j - (n_c - 1) / 2) * width,
            data.mean[:, j],
            width * 0.92,
            yerr=data.std[:, j],
            capsize=3,
            error_kw={"ecolor": "#111111", "elinewidth": 1.0},
            color=colors[j % len(colors)],
            label=cfg,
            edgecolor="0.2",
            linewidth=0.5,
        )
        ax.bar_label(
            bars,
            labels=[f"{v:.1f}" if np.isfinite(v) else "" for v in data.mean[:, j]],
            label_type="center",
            fontsize=7,
            color="white",
        )
    ax.set_xticks(x, data.robots)
    ax.axhline(100, color="0.3", linestyle="--", linewidth=0.8)
    ax.set_ylabel(f"performance (% of {data.reference})")
    ax.set_title("Cross-robot verification (mean ± std over seeds)", fontsize=10, loc="left")
    ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0)
    ax.grid(axis="y", alpha=0.3)
    return mark_synthetic(fig, data.synthetic)


def plot_cost_gap(data: CostGapData) -> Figure:
    """Fig. 8: performance and cost per sensor budget, their gap, the recommended budget.

    Parameters
    ----------
    data : CostGapData

    Returns
    -------
    matplotlib.figure.Figure
        Stamped "SYNTHETIC" when ``data.synthetic``.
    """
    fig = _figure(8.0, 4.0)
    ax = fig.add_subplot()
    ax.plot(data.budgets, data.performance, "-", color="#1f77b4", label="performance")
    measured = np.array([src == "measured" for src in data.sources], dtype=bool)
    if measured.size and measured.any() and not measured.all():
        ax.plot(
            data.budgets[measured],
            data.performance[measured],
            "o",
            color="#1f77b4",
            markersize=4.5,
            label="performance: measured",
        )
        ax.plot(
            data.budgets[~measured],
            data.performance[~measured],
            "o",
            markersize=4,
            markerfacecolor="white",
            markeredgecolor="#1f77b4",
            label="performance: predicted",
        )
    else:
        ax.plot(data.budgets, data.performance, "o", color="#1f77b4", markersize=3.5)
    ax.plot(data.budgets, data.cost, "s-", color="#ff7f0e", markersize=3, label="cost")
    ax.plot(data.budgets, data.gap, "^-", color="#2ca02c", markersize=3.5, label="gap = performance − cost")
    k = data.recommended_index
    if k is None:  # withheld: the data cannot separate configurations, so no optimum is marked
        ax.text(
            0.5,
            0.5,
            "NO SIGNAL: no recommendation\n(the data cannot separate configurations)",
            transform=ax.transAxes,
            ha="center",
            va="center",
            fontsize=10,
            color="#b3261e",
            bbox={"boxstyle": "round,pad=0.4", "fc": "white", "ec": "#b3261e"},
        )
    else:
        ax.axvline(data.recommended, color="#2ca02c", linestyle=":", linewidth=1.2)
        cfg = data.configs[k]
        label = f"recommended: {data.recommended} sensors" + (f"\n{cfg}" if cfg and len(cfg) <= 40 else "")
        ax.annotate(
            label,
            (data.recommended, data.gap[k]),
            xytext=(12, 18),
            textcoords="offset points",
            fontsize=8,
            color="#1a6e1a",
            arrowprops={"arrowstyle": "->", "color": "#1a6e1a"},
            bbox={"boxstyle": "round,pad=0.25", "fc": "white", "ec": "#2ca02c"},
        )
        ax.scatter([data.recommended], [data.gap[k]], s=70, facecolor="none", edgecolor="#1a6e1a", zorder=5)
    ax.set_xlabel("number of sensors (budget)")
    ax.set_ylabel("normalized (%)")
    ax.set_title("Performance–cost gap (higher gap = more cost-effective)", fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0)
    return mark_synthetic(fig, data.synthetic)
