"""The one evaluator factory: a name (``synthetic``, ``rl``, ``amortized``) to an :class:`Evaluator`.

It sits above the evaluator modules, so that none of them imports another to build it
(:mod:`tactopt.analysis.amortized` builds on :mod:`tactopt.analysis.evaluators`).
"""

from __future__ import annotations

from tactopt.analysis.amortized import AmortizedEvaluator
from tactopt.analysis.evaluators import EVALUATORS, Evaluator, RLEvaluator, SyntheticEvaluator
from tactopt.errors import InputError
from tactopt.store import Store

__all__ = ["make_evaluator"]


def make_evaluator(name: str, store: Store, **kwargs) -> Evaluator:
    """Build the evaluator called ``name`` (``synthetic``, ``rl`` or ``amortized``).

    ``amortized``: :class:`tactopt.analysis.amortized.AmortizedEvaluator` (success of a
    configuration-conditioned policy under each configuration; ``fidelity = "amortized"``).
    """
    if name == "synthetic":
        return SyntheticEvaluator(store, **kwargs)
    if name == "rl":
        return RLEvaluator(store, **kwargs)
    if name == "amortized":
        return AmortizedEvaluator(store, **kwargs)
    raise InputError(f"unknown evaluator {name!r}; choose one of {list(EVALUATORS)}")
