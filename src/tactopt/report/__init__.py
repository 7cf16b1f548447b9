"""The report: figure data builders, drawers and the self-contained HTML page.

Entry point: :func:`build_report` (``tactopt report --out DIR``). Figures follow Optuna's
split: a builder in :mod:`tactopt.report.builders` computes what a figure shows (tested),
a drawer in :mod:`tactopt.report.plots` draws it.
"""

import importlib

#: name -> module: imported on first use (PEP 562), so `tactopt.report.text` (the terminal
#: presenters the CLI loads) does not pull in the plotting stack.
_LAZY: dict[str, str] = {
    "config_matrix_data": "tactopt.report.builders",
    "cost_gap_data": "tactopt.report.builders",
    "cross_robot_data": "tactopt.report.builders",
    "hand_layout_data": "tactopt.report.builders",
    "importance_data": "tactopt.report.builders",
    "learning_curve_data": "tactopt.report.builders",
    "performance_data": "tactopt.report.builders",
    "project_to_palm_plane": "tactopt.report.builders",
    "significance_table_data": "tactopt.report.builders",
    "ReportData": "tactopt.report.data",
    "ReportError": "tactopt.report.data",
    "load_report_data": "tactopt.report.data",
    "pipeline_ids": "tactopt.report.data",
    "build_report": "tactopt.report.html",
    "significance_table_html": "tactopt.report.html",
    "plot_config_matrix": "tactopt.report.plots",
    "plot_cost_gap": "tactopt.report.plots",
    "plot_cross_robot": "tactopt.report.plots",
    "plot_hand": "tactopt.report.plots",
    "plot_importance": "tactopt.report.plots",
    "plot_learning_curves": "tactopt.report.plots",
    "plot_performance": "tactopt.report.plots",
    "save_figure": "tactopt.report.plots",
}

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


def __getattr__(name: str):
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'tactopt.report' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted({*globals(), *__all__})
