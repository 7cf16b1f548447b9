"""The report: figure data builders, drawers and the self-contained HTML page.

Entry point: :func:`build_report` (``tactopt report --out DIR``). Figures follow Optuna's
split: a builder in :mod:`tactopt.report.builders` computes what a figure shows (tested),
a drawer in :mod:`tactopt.report.plots` draws it.
"""

from tactopt.report.builders import (
    config_matrix_data,
    cost_gap_data,
    cross_robot_data,
    hand_layout_data,
    importance_data,
    learning_curve_data,
    performance_data,
    project_to_palm_plane,
    significance_table_data,
)
from tactopt.report.data import ReportData, ReportError, load_report_data, pipeline_ids
from tactopt.report.html import build_report, significance_table_html
from tactopt.report.plots import (
    plot_config_matrix,
    plot_cost_gap,
    plot_cross_robot,
    plot_hand,
    plot_importance,
    plot_learning_curves,
    plot_performance,
    save_figure,
)

__all__ = [
    "build_report",
    "load_report_data",
    "pipeline_ids",
    "ReportData",
    "ReportError",
    "learning_curve_data",
    "importance_data",
    "hand_layout_data",
    "project_to_palm_plane",
    "config_matrix_data",
    "performance_data",
    "cross_robot_data",
    "cost_gap_data",
    "significance_table_data",
    "significance_table_html",
    "plot_learning_curves",
    "plot_importance",
    "plot_hand",
    "plot_config_matrix",
    "plot_performance",
    "plot_cross_robot",
    "plot_cost_gap",
    "save_figure",
]
