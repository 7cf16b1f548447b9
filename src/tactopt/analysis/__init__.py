"""Stage-2 analysis: designs, GP surrogate + acquisition, Lasso importance, statistics, cost gap.

Layers (each imports only the ones before it): :mod:`~tactopt.analysis.landscape` (the
synthetic known-answer family) -> :mod:`~tactopt.analysis.evaluators` ->
:mod:`~tactopt.analysis.designs`, :mod:`~tactopt.analysis.surrogate` ->
:mod:`~tactopt.analysis.strategies` -> :mod:`~tactopt.analysis.importance`,
:mod:`~tactopt.analysis.stats`, :mod:`~tactopt.analysis.costgap` ->
:mod:`~tactopt.analysis.pipeline`.
"""

from tactopt.analysis.asktell import importance_from_csv, suggest_from_csv
from tactopt.analysis.costgap import CostGap, CostModel, SensorBudgetError, cost_gap
from tactopt.analysis.csvio import RunsCSVError, read_runs_csv
from tactopt.analysis.evaluators import (
    EVALUATORS,
    ConfigResult,
    EvalRequest,
    EvaluationError,
    RLEvaluator,
    SeedResult,
    SyntheticEvaluator,
    evaluate_config,
    make_evaluator,
)
from tactopt.analysis.importance import LassoImportance, verification_groups
from tactopt.analysis.landscape import SyntheticLandscape
from tactopt.analysis.pipeline import Pipeline, PipelineConfig, PipelineResult, PipelineRun, run_pipeline
from tactopt.analysis.predict import Prediction, PredictModel, predict_configs
from tactopt.analysis.stats import paired_ttest, seed_level_ttest, significance_table, stars
from tactopt.analysis.strategies import DEFAULT_STRATEGY, STRATEGIES, Strategy, make_strategy
from tactopt.analysis.surrogate import GPSurrogate

__all__ = [
    "SensorBudgetError",
    "CostGap",
    "CostModel",
    "cost_gap",
    "RunsCSVError",
    "read_runs_csv",
    "EVALUATORS",
    "ConfigResult",
    "EvalRequest",
    "EvaluationError",
    "RLEvaluator",
    "SeedResult",
    "SyntheticEvaluator",
    "make_evaluator",
    "evaluate_config",
    "LassoImportance",
    "verification_groups",
    "SyntheticLandscape",
    "PipelineResult",
    "PipelineConfig",
    "Pipeline",
    "PipelineRun",
    "importance_from_csv",
    "run_pipeline",
    "suggest_from_csv",
    "Prediction",
    "PredictModel",
    "predict_configs",
    "paired_ttest",
    "seed_level_ttest",
    "significance_table",
    "stars",
    "DEFAULT_STRATEGY",
    "STRATEGIES",
    "Strategy",
    "make_strategy",
    "GPSurrogate",
]
