"""Figure data builders: the numbers each figure of the report shows.

Every figure of :mod:`tactopt.report` is made in two steps, as in Optuna's visualization
module: a *builder* here turns plain inputs (the pipeline's result dict, DataFrames read
from the store) into a small frozen dataclass holding exactly what will be drawn, and a
*drawer* in :mod:`tactopt.report.plots` draws it. Builders do no plotting and are what the
tests check against hand computations.

Every data class carries ``synthetic``: True when the numbers come from the synthetic
evaluator, in which case the drawer stamps the figure "SYNTHETIC".
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from tactopt.configs import A21_CHANNELS, Config, parse_mask, resolve
from tactopt.hands import get_hand

#: Colours by sign of an importance value (Fig. 6b): red positive, blue negative, grey zero.
POSITIVE_COLOR = "#c0392b"
NEGATIVE_COLOR = "#2e6fbd"
ZERO_COLOR = "#9a9a9a"
#: Fill of a channel without an importance value on the hand drawing.
NO_VALUE_COLOR = "#e9e9e9"
#: Diverging colormap of the hand drawing (Fig. 6c): red positive, blue negative.
HAND_CMAP = "RdBu_r"

#: Coefficients with ``|value| <= ZERO_TOL`` count as zero (Lasso gives exact zeros).
ZERO_TOL = 1e-12
#: a bar's colour is its class's (Fig. 6b); a withheld class is grey
CLASS_COLORS = {"beneficial": POSITIVE_COLOR, "detrimental": NEGATIVE_COLOR, "redundant": ZERO_COLOR}


def sign_of(value: float, tol: float = ZERO_TOL) -> int:
    """+1, -1 or 0 for a coefficient (``|value| <= tol`` is zero)."""
    if value is None or not np.isfinite(value) or abs(value) <= tol:
        return 0
    return 1 if value > 0 else -1


def sign_color(value: float, tol: float = ZERO_TOL) -> str:
    """The Fig. 6b colour of a coefficient: red positive, blue negative, grey zero."""
    return {1: POSITIVE_COLOR, -1: NEGATIVE_COLOR, 0: ZERO_COLOR}[sign_of(value, tol)]


def stars_for(p: float) -> str:
    """Significance stars of a p-value (Sec. IV-D): ``***`` < 0.001, ``**`` < 0.01, ``*`` < 0.05, else ``""``."""
    from tactopt.analysis.stats import stars

    s = stars(p)
    return "" if s == "n.s." else s


_STAR_THRESHOLD = {"***": "0.001", "**": "0.01", "*": "0.05"}


def significance_text(stars: str) -> str:
    """Table I's cell text: ``p*** < 0.001``, ``p** < 0.01``, ``p* < 0.05`` or ``n.s.``."""
    return f"p{stars} < {_STAR_THRESHOLD[stars]}" if stars in _STAR_THRESHOLD else "n.s."


# ---------------------------------------------------------------------------------------
# Fig. 6a: learning curves per configuration, with seed bands
# ---------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Curve:
    """One configuration's learning curve: mean over seeds and a band of +-1 std.

    ``low``/``high`` are ``mean -+ std`` with the sample standard deviation (ddof=1) over
    the seeds that logged that epoch (zero width where only one seed did).
    """

    config: str
    epochs: np.ndarray
    mean: np.ndarray
    low: np.ndarray
    high: np.ndarray
    n_seeds: int
    final_mean: float

    @classmethod
    def from_std(cls, config: str, epochs, mean, std, n_seeds: int, final_window: int) -> Curve:
        """The curve of band ``mean -+ std``; ``final_mean`` over its last ``final_window`` epochs."""
        final_mean = float(np.mean(mean[-final_window:]))
        return cls(config, epochs, mean, mean - std, mean + std, n_seeds, final_mean)


@dataclass(frozen=True)
class LearningCurveData:
    curves: tuple[Curve, ...]
    metric: str
    task: str | None
    synthetic: bool


def learning_curve_data(
    epochs: pd.DataFrame,
    configs: Sequence[str] | None = None,
    *,
    metric: str = "test_success",
    task: str | None = None,
    synthetic: bool = False,
    final_window: int = 50,
) -> LearningCurveData:
    """Mean learning curve and seed band per configuration (Fig. 6a).

    Parameters
    ----------
    epochs : DataFrame
        One row per (run, epoch), as from :meth:`Store.epochs_dataframe`: columns
        ``config``, ``seed``, ``epoch`` and ``metric`` (``task`` if ``task`` is given).
    configs : sequence of str, optional
        Configurations to draw, in this order; default: those present, in order of appearance.
        Configurations without epochs are left out.
    metric : str
        The per-epoch column to average.
    task : str, optional
        Keep only rows of this task.
    synthetic : bool
        The numbers come from the synthetic evaluator.
    final_window : int
        ``final_mean`` is the mean curve averaged over its last ``final_window`` epochs.

    Returns
    -------
    LearningCurveData
    """
    df = epochs
    if df is None or len(df) == 0 or metric not in df.columns:
        return LearningCurveData((), metric, task, synthetic)
    if task is not None and "task" in df.columns:
        df = df[df["task"] == task]
    df = df.dropna(subset=[metric])
    order = list(configs) if configs is not None else list(dict.fromkeys(df["config"]))
    curves = []
    for cfg in order:
        d = df[df["config"] == cfg]
        if d.empty:
            continue
        # epochs x seeds; a resumed run never duplicates epochs, so (seed, epoch) is unique
        table = d.pivot_table(index="epoch", columns="seed", values=metric, aggfunc="mean").sort_index()
        vals = table.to_numpy(dtype=float)
        mean = np.nanmean(vals, axis=1)
        counts = np.sum(~np.isnan(vals), axis=1)
        std = np.zeros_like(mean)
        multi = counts > 1
        if multi.any():
            std[multi] = np.nanstd(vals[multi], axis=1, ddof=1)
        curves.append(
            Curve.from_std(cfg, table.index.to_numpy(), mean, std, int(table.shape[1]), final_window)
        )
    return LearningCurveData(tuple(curves), metric, task, synthetic)


def learning_curve_data_from_summary(
    curves: Mapping[str, Mapping],
    *,
    n_seeds: Mapping[str, int] | None = None,
    task: str | None = None,
    synthetic: bool = False,
    final_window: int = 50,
) -> LearningCurveData:
    """Learning curves from per-configuration summaries (the pipeline's stored ``curve``).

    Parameters
    ----------
    curves : mapping
        Configuration -> ``{"epoch": [...], "mean": [...], "std": [...]}`` (std optional).
    n_seeds : mapping, optional
        Configuration -> number of seeds (0 when unknown).
    task, synthetic, final_window
        As in :func:`learning_curve_data`.

    Returns
    -------
    LearningCurveData
        Band ``mean -+ std``.
    """
    out = []
    for cfg, c in curves.items():
        if not c or not c.get("mean"):
            continue
        mean = np.asarray(c["mean"], dtype=float)
        std = np.nan_to_num(np.asarray(c.get("std") or np.zeros_like(mean), dtype=float))
        epochs = np.asarray(c.get("epoch") or np.arange(len(mean)))
        out.append(
            Curve.from_std(str(cfg), epochs, mean, std, int((n_seeds or {}).get(cfg, 0)), final_window)
        )
    return LearningCurveData(tuple(out), "test_success", task, synthetic)


# ---------------------------------------------------------------------------------------
# Fig. 6b: per-channel importance with confidence intervals
# ---------------------------------------------------------------------------------------


@dataclass(frozen=True)
class ImportanceData:
    """Normalized importance per channel (percent of the largest positive coefficient).

    ``ci_low``/``ci_high`` are the interval bounds on the same normalized scale (NaN where
    unknown, and NaN throughout when the classes came from another rule than that interval);
    ``colors`` follow the class (red beneficial, blue detrimental, grey redundant), so a bar's
    colour, its class and its whisker tell one story (issue 24 item 3). ``withheld``: the
    data cannot separate configurations, so every bar is grey and no class is shown.
    """

    channels: tuple[str, ...]
    coef: np.ndarray
    normalized: np.ndarray
    ci_low: np.ndarray
    ci_high: np.ndarray
    signs: np.ndarray
    colors: tuple[str, ...]
    classes: tuple[str, ...]
    synthetic: bool
    #: known true importance on the same normalized scale (synthetic landscapes), else None
    truth: np.ndarray | None = None
    withheld: bool = False
    #: the rule the classes came from (``interval``, ``posterior``, ``sign``), if known
    rule: str | None = None

    def as_mapping(self) -> dict[str, float]:
        """Channel name -> normalized importance (the input of :func:`hand_layout_data`)."""
        return dict(zip(self.channels, self.normalized.tolist()))


def importance_data(
    channels: pd.DataFrame | Sequence[Mapping],
    *,
    synthetic: bool = False,
    sort: bool = False,
    truth: Mapping[str, float] | None = None,
    rule: str | None = None,
    withheld: bool = False,
) -> ImportanceData:
    """Per-channel importance bars (Fig. 6b).

    Parameters
    ----------
    channels : DataFrame or sequence of mappings
        One row per channel with ``name`` and ``coef``; optional ``ci_low``/``ci_high``
        (coefficient units) and ``class``.
    synthetic : bool
    sort : bool
        Sort by normalized importance, largest first; default keeps the given order.
    truth : mapping, optional
        Channel name -> known true importance in coefficient units (a synthetic
        landscape's); scaled like the coefficients (NaN for channels not in it).
    rule : str, optional
        The rule the classes came from. Any rule but ``interval`` (or None) drops the
        interval, which did not decide them: one uncertainty rule per figure.
    withheld : bool
        The data cannot separate configurations: classes ``"withheld"``, bars grey.

    Returns
    -------
    ImportanceData
        ``normalized = 100 * coef / max(coef)`` (the paper's "Ring2: +100 %"; ``max|coef|``
        when no coefficient is positive); the interval is scaled by the same factor.
    """
    df = pd.DataFrame(list(channels) if not isinstance(channels, pd.DataFrame) else channels).copy()
    if df.empty:
        e = np.array([], dtype=float)
        return ImportanceData((), e, e, e, e, np.array([], dtype=int), (), (), synthetic)
    coef = df["coef"].to_numpy(dtype=float)
    # the paper's scale (and tactopt.analysis.importance.normalize_coefficients): the largest
    # positive coefficient is +100 %; with no positive one, the largest |coef|
    top = float(coef.max(initial=0.0))
    if top <= ZERO_TOL:
        top = float(np.abs(coef).max(initial=0.0))
    scale = 100.0 / top if top > ZERO_TOL else 0.0
    normalized = coef * scale
    ci_low = (
        df["ci_low"].to_numpy(dtype=float) * scale if "ci_low" in df.columns else np.full(len(df), np.nan)
    )
    ci_high = (
        df["ci_high"].to_numpy(dtype=float) * scale if "ci_high" in df.columns else np.full(len(df), np.nan)
    )
    classes = (
        tuple(str(c) for c in df["class"])
        if "class" in df.columns
        else tuple({1: "beneficial", -1: "detrimental", 0: "redundant"}[sign_of(c)] for c in coef)
    )
    if rule is not None and rule != "interval":
        ci_low, ci_high = np.full(len(df), np.nan), np.full(len(df), np.nan)
    if withheld:
        classes = ("withheld",) * len(df)
    names = tuple(str(n) for n in df["name"])
    idx = np.argsort(-normalized, kind="stable") if sort else np.arange(len(df))
    signs = np.array([sign_of(c) for c in coef], dtype=int)
    true = None
    if truth is not None:
        true = np.array([float(truth.get(n, np.nan)) for n in names], dtype=float)[idx] * scale
    return ImportanceData(
        truth=true,
        channels=tuple(names[i] for i in idx),
        coef=coef[idx],
        normalized=normalized[idx],
        ci_low=ci_low[idx],
        ci_high=ci_high[idx],
        signs=signs[idx],
        colors=tuple(CLASS_COLORS.get(classes[i], ZERO_COLOR) for i in idx),
        classes=tuple(classes[i] for i in idx),
        synthetic=synthetic,
        withheld=withheld,
        rule=rule,
    )


# ---------------------------------------------------------------------------------------
# Fig. 6c: the hand, each channel at its sensors' sites
# ---------------------------------------------------------------------------------------


@dataclass(frozen=True)
class ChannelShape:
    """One channel on the hand drawing.

    ``points`` are its sensors' sites projected onto the palm plane (metres); ``outline``
    is the convex hull of discs of radius ``radius`` around them (a rounded polygon, which
    also covers one- and two-sensor channels); ``view`` is ``palmar`` or ``dorsal``.
    """

    name: str
    view: str
    sensors: tuple[str, ...]
    points: np.ndarray
    outline: np.ndarray
    centroid: np.ndarray
    value: float | None
    color: str


@dataclass(frozen=True)
class HandLayoutData:
    config: str
    channels: tuple[ChannelShape, ...]
    #: view -> the sites of the hand's sensors on that side (palmar: all but dorsal ones)
    backdrop: Mapping[str, np.ndarray]
    views: tuple[str, ...]
    vmax: float
    synthetic: bool
    value_label: str = "normalized importance (%)"
    #: view -> outlines of the hand's phalanges and palm on that side (a silhouette)
    silhouette: Mapping[str, tuple[np.ndarray, ...]] = field(default_factory=dict)


def _principal_frame(sensors):
    """Positions -> a frame like the Shadow palm's (``z`` along the fingers, ``y`` normal).

    For a hand whose palm axes are not known: ``z`` is the sensors' direction of largest
    spread (signed so the fingertips are up), ``x`` the second, ``y`` the least (the hand's
    thickness), all about the sensors' centroid.
    """
    P = np.asarray([m.position for m in sensors], dtype=float).reshape(-1, 3)
    mean = P.mean(axis=0) if len(P) else np.zeros(3)
    _, _, Vt = np.linalg.svd(P - mean, full_matrices=False) if len(P) >= 3 else (None, None, np.eye(3))
    z, x, y = Vt[0], Vt[1], Vt[2]
    tips = [m.position for m in sensors if m.is_fingertip]
    if tips and (np.mean(tips, axis=0) - mean) @ z < 0:
        z = -z

    def at(positions) -> np.ndarray:
        Q = np.asarray(positions, dtype=float).reshape(-1, 3) - mean
        return np.column_stack([Q @ x, Q @ y, Q @ z])

    return at


def project_to_palm_plane(positions, view: str = "palmar") -> np.ndarray:
    """Project palm-frame positions (metres) onto the palm plane.

    The Shadow Hand's palm body frame has ``z`` along the fingers, ``x`` across the palm
    and ``y`` normal to it (palmar side towards ``-y``), so the palm plane is ``x``-``z``.
    Seen from the palmar side (looking along ``+y``, fingers up) the image axes are
    ``(x, z)`` -- the right hand's thumb on the right; seen from the dorsal side they are
    ``(-x, z)``.

    Parameters
    ----------
    positions : array-like, shape (n, 3)
    view : {"palmar", "dorsal"}

    Returns
    -------
    ndarray, shape (n, 2)
    """
    p = np.asarray(positions, dtype=float).reshape(-1, 3)
    if view == "palmar":
        return np.column_stack([p[:, 0], p[:, 2]])
    if view == "dorsal":
        return np.column_stack([-p[:, 0], p[:, 2]])
    raise ValueError(f"unknown view {view!r}; choose 'palmar' or 'dorsal'")


def _rounded_hull(points: np.ndarray, radius: float, n_arc: int = 24) -> np.ndarray:
    """Convex hull of discs of ``radius`` around ``points`` (closed polygon, CCW)."""
    t = np.linspace(0.0, 2 * np.pi, n_arc, endpoint=False)
    disc = radius * np.column_stack([np.cos(t), np.sin(t)])
    cloud = (points[:, None, :] + disc[None, :, :]).reshape(-1, 2)
    # Andrew's monotone chain: robust for collinear and repeated points, unlike Qhull
    pts = sorted(set(map(tuple, np.round(cloud, 12))))

    def cross(o, a, b):
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])

    lower, upper = [], []
    for q in pts:
        while len(lower) >= 2 and cross(lower[-2], lower[-1], q) <= 0:
            lower.pop()
        lower.append(q)
    for q in reversed(pts):
        while len(upper) >= 2 and cross(upper[-2], upper[-1], q) <= 0:
            upper.pop()
        upper.append(q)
    return np.array(lower[:-1] + upper[:-1])


def hand_value_color(value: float | None, vmax: float, cmap: str = HAND_CMAP) -> str:
    """Fill colour of a channel: diverging ``cmap`` centred on 0 (red positive, blue negative),
    grey for exactly zero, light grey for no value."""
    from matplotlib import colormaps
    from matplotlib.colors import to_hex

    if value is None or not np.isfinite(value):
        return NO_VALUE_COLOR
    if sign_of(value) == 0 or vmax <= 0:
        return ZERO_COLOR
    # keep the palest 15 % of the map for nothing: a tiny non-zero value is still visibly signed
    frac = min(abs(value) / vmax, 1.0)
    pos = 0.5 + math.copysign(0.5 * (0.15 + 0.85 * frac), value)
    return to_hex(colormaps[cmap](pos))


def hand_layout_data(
    config: Config | str,
    importance: Mapping[str, float] | None = None,
    *,
    synthetic: bool = False,
    sensors=None,
    radius: float = 0.0045,
    value_label: str = "normalized importance (%)",
    hand: str = "shadow",
) -> HandLayoutData:
    """Every channel of ``config`` drawn at its sensors' sites on the palm plane (Fig. 6c).

    Parameters
    ----------
    config : Config or str
        Any configuration (``A21``, ``A92``, ``A21[Thumb2,Ring2]``, a mask, a file).
    importance : mapping, optional
        Channel name -> value (e.g. :meth:`ImportanceData.as_mapping`); channels missing
        from it get no value and are drawn light grey.
    synthetic : bool
    sensors : SensorSet, optional
        Defaults to :func:`tactopt.sensors.shadow_hand_sensors`.
    radius : float
        Disc radius (metres) of the rounded hull around each sensor site.
    value_label : str
    hand : str
        Whose configuration and sensors (a name of :func:`tactopt.hands.get_hand`, default
        ``"shadow"``); another hand's sites are its sensors' positions in its palm frame
        (:attr:`tactopt.hands.Hand.sensors`).

    Returns
    -------
    HandLayoutData
        A channel whose sensors are all dorsal (``back`` face) is in the ``dorsal`` view,
        every other one in the ``palmar`` view; ``views`` lists the views used.
    """
    from tactopt.sensors import Face, shadow_hand_sensors

    cfg = resolve(config, hand)
    shadow = hand == "shadow"
    if sensors is None:
        sensors = shadow_hand_sensors() if shadow else get_hand(hand).sensors
    # the Shadow palm frame's axes are known (project_to_palm_plane); another hand's are not
    at = (lambda ps: ps) if shadow else _principal_frame(sensors)
    importance = dict(importance or {})
    values = [importance.get(c.name) for c in cfg.channels]
    finite = [abs(v) for v in values if v is not None and np.isfinite(v)]
    vmax = max(finite) if finite else 0.0
    shapes = []
    for ch, v in zip(cfg.channels, values):
        members = [sensors.get(s) for s in ch.sensors]
        view = "dorsal" if all(m.face is Face.BACK for m in members) else "palmar"
        pts = project_to_palm_plane(at([m.position for m in members]), view)
        shapes.append(
            ChannelShape(
                name=ch.name,
                view=view,
                sensors=tuple(ch.sensors),
                points=pts,
                outline=_rounded_hull(pts, radius),
                centroid=pts.mean(axis=0),
                value=None if v is None else float(v),
                color=hand_value_color(v, vmax),
            )
        )
    views = tuple(v for v in ("palmar", "dorsal") if any(s.view == v for s in shapes)) or ("palmar",)
    backdrop, silhouette = {}, {}
    for v in views:
        side = [m for m in sensors if (m.face is Face.BACK) == (v == "dorsal")]
        backdrop[v] = project_to_palm_plane(at([m.position for m in side]), v)
        parts: dict = {}
        for m in side:
            parts.setdefault((m.finger, m.segment), []).append(m.position)
        silhouette[v] = tuple(
            _rounded_hull(project_to_palm_plane(at(pos), v), 2.2 * radius) for pos in parts.values()
        )
    return HandLayoutData(cfg.name, tuple(shapes), backdrop, views, vmax, synthetic, value_label, silhouette)


# ---------------------------------------------------------------------------------------
# Fig. 5a: the configuration matrix
# ---------------------------------------------------------------------------------------


@dataclass(frozen=True)
class ConfigMatrixData:
    """Rows = evaluated configurations, columns = channels; 1 = channel present."""

    labels: tuple[str, ...]
    configs: tuple[str, ...]
    channels: tuple[str, ...]
    matrix: np.ndarray
    n_sensors: np.ndarray
    synthetic: bool


def config_matrix_data(
    rows: Sequence[Mapping] | pd.DataFrame,
    *,
    channels: Sequence[str] = A21_CHANNELS,
    synthetic: bool = False,
    hand: str | None = None,
) -> ConfigMatrixData:
    """The configuration matrix of Fig. 5a.

    Parameters
    ----------
    rows : sequence of mappings or DataFrame
        One per configuration, in drawing order, with ``label`` and either ``mask`` (a 0/1
        string or sequence over ``channels``) or ``config`` (an A21 subset name).
    channels : sequence of str
        Column names (default: the 21 channels of A21; with ``hand``, that hand's channels).
    synthetic : bool
    hand : str, optional
        Whose configurations the rows are (default the Shadow Hand).

    Returns
    -------
    ConfigMatrixData
    """
    from tactopt.configs import config_to_mask

    recs = rows.to_dict("records") if isinstance(rows, pd.DataFrame) else list(rows)
    base = get_hand(hand)
    if hand is not None and tuple(channels) == A21_CHANNELS:
        channels = base.channel_names
    labels, names, mat = [], [], []
    for r in recs:
        mask = r.get("mask")
        if mask is None or (isinstance(mask, float) and math.isnan(mask)):
            m = config_to_mask(resolve(r["config"], hand))
        else:
            m = parse_mask(mask, base) if len(channels) == base.n_channels else np.asarray(mask, dtype=bool)
        labels.append(str(r.get("label") or r.get("config")))
        names.append(str(r.get("config") or ""))
        mat.append(np.asarray(m, dtype=int))
    matrix = np.array(mat, dtype=int).reshape(len(mat), len(channels))
    return ConfigMatrixData(
        tuple(labels), tuple(names), tuple(channels), matrix, matrix.sum(axis=1), synthetic
    )


# ---------------------------------------------------------------------------------------
# Fig. 5b: normalized performance per task and configuration
# ---------------------------------------------------------------------------------------


@dataclass(frozen=True)
class PerformanceData:
    """``normalized[i, j]`` = 100 * mean(task i, config j) / reference(task i); NaN = not run."""

    tasks: tuple[str, ...]
    configs: tuple[str, ...]
    mean: np.ndarray
    normalized: np.ndarray
    reference: tuple[str, ...]
    synthetic: bool


def performance_data(
    rows: Sequence[Mapping] | pd.DataFrame,
    *,
    reference: str = "A92",
    configs: Sequence[str] | None = None,
    tasks: Sequence[str] | None = None,
    synthetic: bool = False,
) -> PerformanceData:
    """Normalized performance per task and configuration (Fig. 5b).

    Parameters
    ----------
    rows : sequence of mappings or DataFrame
        ``task``, ``config`` (a label such as ``D1`` or a name such as ``A92``) and
        ``mean`` (mean success over seeds).
    reference : str
        The 100 % configuration (Fig. 5b normalizes to A92). For a task without it, Eq. (1)
        is used: the best configuration of that task is 100 %.
    configs, tasks : sequence of str, optional
        Order of the columns / rows (default: order of appearance).
    synthetic : bool

    Returns
    -------
    PerformanceData
        ``reference[i]`` names what task ``i`` was normalized to (``max`` for Eq. 1).
    """
    df = pd.DataFrame(list(rows) if not isinstance(rows, pd.DataFrame) else rows)
    if df.empty:
        e = np.zeros((0, 0))
        return PerformanceData((), (), e, e, (), synthetic)
    tasks = tuple(tasks) if tasks is not None else tuple(dict.fromkeys(df["task"]))
    configs = tuple(configs) if configs is not None else tuple(dict.fromkeys(df["config"]))
    mean = np.full((len(tasks), len(configs)), np.nan)
    for r in df.itertuples(index=False):
        if r.task in tasks and r.config in configs:
            mean[tasks.index(r.task), configs.index(r.config)] = float(r.mean)
    normalized = np.full_like(mean, np.nan)
    refs = []
    for i in range(len(tasks)):
        if reference in configs and np.isfinite(mean[i, configs.index(reference)]):
            ref_value, ref_name = mean[i, configs.index(reference)], reference
        else:
            ref_value, ref_name = np.nanmax(mean[i]), "max"  # Eq. (1): S_Max
        refs.append(ref_name)
        if ref_value > 0:
            normalized[i] = 100.0 * mean[i] / ref_value
    return PerformanceData(tasks, configs, mean, normalized, tuple(refs), synthetic)


# ---------------------------------------------------------------------------------------
# Fig. 7: cross-robot bars
# ---------------------------------------------------------------------------------------


@dataclass(frozen=True)
class CrossRobotData:
    """``mean[i, j]``/``std[i, j]``: robot i, config j, in percent of the reference config."""

    robots: tuple[str, ...]
    configs: tuple[str, ...]
    mean: np.ndarray
    std: np.ndarray
    reference: str
    synthetic: bool
    note: str = ""

    @property
    def empty(self) -> bool:
        return len(self.robots) == 0


def cross_robot_data(
    rows: Sequence[Mapping] | pd.DataFrame,
    *,
    configs: Sequence[str] = ("A21", "A0", "D1", "D6"),
    reference: str | Mapping[str, str] = "A21",
    synthetic: bool = False,
) -> CrossRobotData:
    """Cross-robot bars with error bars (Fig. 7), normalized to ``reference`` per robot.

    Parameters
    ----------
    rows : sequence of mappings or DataFrame
        ``robot``, ``config`` and ``successes`` (per-seed success rates).
    configs : sequence of str
        Bars per robot, in order (those without data are dropped).
    reference : str or mapping of str to str
        The 100 % configuration (the paper normalizes to A21), or one per robot (the
        pipeline's cross-robot stage: each hand's all-sensor label, e.g. ``A17``).
    synthetic : bool

    Returns
    -------
    CrossRobotData
        ``mean`` = 100 * mean(successes) / mean(reference successes) and ``std`` the sample
        standard deviation (ddof=1, 0 for one seed) of the normalized per-seed successes.
        Empty, with a ``note``, when there are no rows or no reference runs.
    """
    df = pd.DataFrame(list(rows) if not isinstance(rows, pd.DataFrame) else rows)
    ref_name = reference if isinstance(reference, str) else "/".join(dict.fromkeys(reference.values()))
    if df.empty:
        return CrossRobotData(
            (),
            (),
            np.zeros((0, 0)),
            np.zeros((0, 0)),
            ref_name,
            synthetic,
            note="no cross-robot runs in the store",
        )
    robots = tuple(dict.fromkeys(df["robot"]))
    present = set(df["config"])
    configs = tuple(c for c in configs if c in present)
    mean = np.full((len(robots), len(configs)), np.nan)
    std = np.full_like(mean, np.nan)
    kept = []
    for i, robot in enumerate(robots):
        d = df[df["robot"] == robot]

        def succ(cfg, d=d):
            vals = [float(v) for s in d[d["config"] == cfg]["successes"] for v in np.atleast_1d(s)]
            return np.array(vals, dtype=float)

        ref = succ(reference if isinstance(reference, str) else reference.get(robot, ""))
        if ref.size == 0 or ref.mean() <= 0:
            continue
        kept.append(i)
        for j, cfg in enumerate(configs):
            v = 100.0 * succ(cfg) / ref.mean()
            if v.size:
                mean[i, j] = v.mean()
                std[i, j] = v.std(ddof=1) if v.size > 1 else 0.0
    if not kept:
        return CrossRobotData(
            (),
            (),
            np.zeros((0, 0)),
            np.zeros((0, 0)),
            ref_name,
            synthetic,
            note=(
                f"the {ref_name} runs never succeeded (mean success 0): nothing to normalize the cross-robot runs to"
                if (
                    df["config"].isin([ref_name, *([] if isinstance(reference, str) else reference.values())])
                ).any()
                else f"no {ref_name} runs to normalize the cross-robot runs to"
            ),
        )
    return CrossRobotData(tuple(robots[i] for i in kept), configs, mean[kept], std[kept], ref_name, synthetic)


# ---------------------------------------------------------------------------------------
# Fig. 8: the performance-cost gap
# ---------------------------------------------------------------------------------------


@dataclass(frozen=True)
class CostGapData:
    """Performance, cost and their gap (all in percent) per sensor budget."""

    budgets: np.ndarray
    performance: np.ndarray
    cost: np.ndarray
    gap: np.ndarray
    #: ``None``: withheld, the data cannot separate configurations (``analysis.signal``)
    recommended: int | None
    configs: tuple[str, ...]
    synthetic: bool
    #: per budget, ``measured`` or ``predicted`` (empty strings when unknown)
    sources: tuple[str, ...] = ()

    @property
    def recommended_index(self) -> int | None:
        if self.recommended is None:
            return None
        return int(np.flatnonzero(self.budgets == self.recommended)[0])


def cost_gap_data(
    budgets: Sequence[int],
    performance: Sequence[float],
    cost: Sequence[float] | None = None,
    *,
    recommended: int | None = None,
    configs: Sequence[str] | None = None,
    synthetic: bool = False,
    sources: Sequence[str] | None = None,
    withheld: bool = False,
    percent: bool = False,
) -> CostGapData:
    """The performance-cost gap curve (Fig. 8).

    Parameters
    ----------
    budgets : sequence of int
        Numbers of sensors.
    performance : sequence of float
        Normalized performance per budget, as fractions (the pipeline's ``cost_gap``);
        shown in percent.
    cost : sequence of float, optional
        Normalized cost per budget, in the same unit; default linear in the budget.
    recommended : int, optional
        The recommended budget; default the budget with the largest gap (first on ties).
    configs : sequence of str, optional
        The configuration chosen for each budget.
    synthetic : bool
    sources : sequence of str, optional
        Per budget, whether its performance was ``measured`` or ``predicted``.
    percent : bool
        ``performance`` and ``cost`` are in percent already (no conversion).
    withheld : bool
        No recommendation (the data cannot separate configurations): ``recommended`` is
        ``None`` whatever was passed.

    Returns
    -------
    CostGapData
        ``gap = performance - cost``.
    """
    b = np.asarray(budgets, dtype=int)
    perf = np.asarray(performance, dtype=float)
    if len(b) == 0 or len(b) != len(perf):
        raise ValueError(
            f"budgets ({len(b)}) and performance ({len(perf)}) must be non-empty and of equal length"
        )
    if cost is None:
        c = 100.0 * b / max(int(b.max()), 1)
        c_given = False
    else:
        c = np.asarray(cost, dtype=float)
        c_given = True
        if len(c) != len(b):
            raise ValueError(f"cost has {len(c)} values for {len(b)} budgets")
    if not percent:
        perf = perf * 100.0
        if c_given:
            c = c * 100.0
    order = np.argsort(b, kind="stable")
    b, perf, c = b[order], perf[order], c[order]
    cfgs = tuple(str(configs[i]) for i in order) if configs is not None else ("",) * len(b)
    gap = perf - c
    if withheld:
        recommended = None
    elif recommended is None:
        recommended = int(b[int(np.nanargmax(gap))])
    elif int(recommended) not in set(b.tolist()):
        raise ValueError(f"recommended budget {recommended} is not one of the budgets {b.tolist()}")
    srcs = tuple(str(sources[i]) for i in order) if sources is not None else ("",) * len(b)
    rec = None if recommended is None else int(recommended)
    return CostGapData(b, perf, c, gap, rec, cfgs, synthetic, srcs)


# ---------------------------------------------------------------------------------------
# Table I: significance
# ---------------------------------------------------------------------------------------


@dataclass(frozen=True)
class SignificanceCell:
    """One comparison: the paper's paired test, and Welch's test over independent seeds."""

    t: float
    p: float
    stars: str
    text: str
    #: pairs of the paper's test (evaluation epochs x seeds: pseudo-replicates); None if unknown
    n: int | None = None
    #: Welch's t-test over the per-seed means; NaN where a side has fewer than 2 seeds
    p_seeds: float = float("nan")
    n_seeds: tuple[int, int] | None = None
    text_seeds: str = ""


@dataclass(frozen=True)
class SignificanceTable:
    tasks: tuple[str, ...]
    comparisons: tuple[str, ...]
    cells: Mapping[tuple[str, str], SignificanceCell] = field(default_factory=dict)
    synthetic: bool = False


def _is_count(v) -> bool:
    return v is not None and not (isinstance(v, float) and math.isnan(v))


def significance_table_data(
    rows: Sequence[Mapping] | pd.DataFrame, *, synthetic: bool = False
) -> SignificanceTable:
    """Table I: paired t-test results per task (rows) and comparison (columns).

    Parameters
    ----------
    rows : sequence of mappings or DataFrame
        ``task``, ``comparison`` (e.g. ``"A92 vs A21"``), ``t``, ``p``; optional ``stars``
        (recomputed from ``p`` when missing), ``n`` (pairs of the paper's test) and the
        seed-level test's ``p_seeds``, ``n_seeds_a``, ``n_seeds_b``.
    synthetic : bool

    Returns
    -------
    SignificanceTable
    """
    recs = rows.to_dict("records") if isinstance(rows, pd.DataFrame) else [dict(r) for r in rows]
    tasks = tuple(dict.fromkeys(str(r["task"]) for r in recs))
    comps = tuple(dict.fromkeys(str(r["comparison"]) for r in recs))
    cells = {}
    for r in recs:
        p = float(r["p"]) if r.get("p") is not None else float("nan")
        t = float(r["t"]) if r.get("t") is not None else float("nan")
        stars = r.get("stars")
        if stars is None or (isinstance(stars, float) and math.isnan(stars)):
            stars = stars_for(p)
        stars = "" if str(stars).lower() in ("", "n.s.", "ns") else str(stars)
        ps = r.get("p_seeds")
        ps = float(ps) if ps is not None and not (isinstance(ps, float) and math.isnan(ps)) else float("nan")
        na, nb = r.get("n_seeds_a"), r.get("n_seeds_b")
        n_seeds = (int(na), int(nb)) if _is_count(na) and _is_count(nb) else None
        text_seeds = significance_text(stars_for(ps)) if math.isfinite(ps) else ""
        cells[(str(r["task"]), str(r["comparison"]))] = SignificanceCell(
            t,
            p,
            stars,
            significance_text(stars),
            n=int(r["n"]) if _is_count(r.get("n")) else None,
            p_seeds=ps,
            n_seeds=n_seeds,
            text_seeds=text_seeds,
        )
    return SignificanceTable(tasks, comps, cells, synthetic)
