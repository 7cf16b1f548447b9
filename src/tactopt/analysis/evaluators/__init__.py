"""Evaluators: "evaluate configuration c on task t with seeds S at budget b", one module each.

An evaluator turns :class:`EvalRequest` objects into :class:`ConfigResult` objects, one
:class:`SeedResult` per seed (the final success and the 50 post-convergence evaluation
epochs used by the paired t-tests of Sec. IV-D). Every result lives in the store: an
evaluation whose run is already complete is read back, never redone, which is what makes
the pipeline resumable.

Backends (see :data:`EVALUATORS`), each a module of this package, built by name with
:func:`make_evaluator` (the one factory; ``base`` holds the types they share):

``synthetic``
    :class:`SyntheticEvaluator`, the known-answer landscape of
    :mod:`tactopt.analysis.landscape`. Runs are stored with ``evaluator="synthetic"`` and
    ``params={"synthetic": True, "landscape": <id>, ...}``; per-epoch ``test_success``
    curves are logged like real runs. The landscape's parameters are stored in meta
    namespace ``"landscape"`` under its id.
``rl``
    :class:`RLEvaluator`, real DDPG+HER training through ``tactopt.runner.run_specs``.
``amortized``
    :class:`~tactopt.analysis.evaluators.amortized.AmortizedEvaluator`, the success of one
    configuration-conditioned policy under each configuration, all on the same episodes;
    results stored with ``evaluator="amortized"``, ``fidelity="amortized"`` and their source run.
"""

from __future__ import annotations

from tactopt.analysis.evaluators.amortized import AmortizedEvaluator
from tactopt.analysis.evaluators.base import (
    EVALUATORS,
    ConfigResult,
    EvalRequest,
    Evaluator,
    SeedResult,
    config_name,
    evaluate_config,
)
from tactopt.analysis.evaluators.rl import RLEvaluator
from tactopt.analysis.evaluators.synthetic import SYNTHETIC_EPOCHS, SyntheticEvaluator
from tactopt.configs import N_A21
from tactopt.errors import EvaluationError, InputError
from tactopt.store import Store

__all__ = [
    "EVALUATORS",
    "N_A21",
    "SYNTHETIC_EPOCHS",
    "AmortizedEvaluator",
    "ConfigResult",
    "EvalRequest",
    "EvaluationError",
    "Evaluator",
    "RLEvaluator",
    "SeedResult",
    "SyntheticEvaluator",
    "config_name",
    "evaluate_config",
    "make_evaluator",
]


def make_evaluator(name: str, store: Store, **kwargs) -> Evaluator:
    """Build the evaluator called ``name`` (``synthetic``, ``rl`` or ``amortized``).

    ``amortized``: :class:`~tactopt.analysis.evaluators.amortized.AmortizedEvaluator` (success
    of a configuration-conditioned policy under each configuration; ``fidelity = "amortized"``).
    """
    if name == "synthetic":
        return SyntheticEvaluator(store, **kwargs)
    if name == "rl":
        return RLEvaluator(store, **kwargs)
    if name == "amortized":
        return AmortizedEvaluator(store, **kwargs)
    raise InputError(f"unknown evaluator {name!r}; choose one of {list(EVALUATORS)}")
