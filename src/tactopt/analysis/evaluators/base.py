"""What every evaluator shares: the request and result types, the :class:`Evaluator` protocol,
and reading a configuration by name or mask.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from tactopt.configs import Config, mask_to_config, resolve
from tactopt.envs.tasks import task_hand
from tactopt.hands import Hand
from tactopt.training.budget import Budget, get_budget

#: Keys of the runs this process is computing now (a run it holds but is not computing was
#: left by an evaluation stopped by a storage fault, and is taken over by the next claim).
COMPUTING: set[str] = set()


@dataclass(frozen=True)
class EvalRequest:
    """Evaluate ``config`` on ``task`` with ``seeds`` at ``budget``.

    ``config`` is a :class:`~tactopt.configs.Config` (a pipeline's stages pass the one they
    hold); a name or mask given instead is read here, once, as the configuration of the hand
    of the task its policies are trained on, so no evaluator parses it again. ``budget`` is
    the training :class:`~tactopt.training.budget.Budget` (a preset's name is looked up here).
    With ``source_task``, the policies are trained on ``source_task`` and deployed on
    ``task`` without training (zero-shot transfer, Sec. V-B).
    """

    config: Config
    task: str
    seeds: tuple[int, ...]
    budget: Budget
    source_task: str | None = None

    def __post_init__(self):
        object.__setattr__(self, "budget", get_budget(self.budget))  # an unknown name: its error
        if not isinstance(self.config, Config):
            object.__setattr__(self, "config", as_config(self.config, task=self.source_task or self.task))


@dataclass(frozen=True)
class SeedResult:
    """One training run: its final success and the post-convergence evaluation epochs."""

    config: str
    task: str
    seed: int
    final_success: float
    eval_successes: tuple[float, ...]
    key: str = ""


@dataclass(frozen=True)
class ConfigResult:
    """All seeds of one configuration on one task (``config`` and ``budget`` by their names,
    as the pipeline's results and the store hold them; a :class:`Budget` given is named)."""

    config: str
    task: str
    budget: str
    per_seed: tuple[SeedResult, ...] = field(default_factory=tuple)

    def __post_init__(self):
        if isinstance(self.budget, Budget):
            object.__setattr__(self, "budget", self.budget.name)

    @property
    def successes(self) -> np.ndarray:
        return np.array([r.final_success for r in self.per_seed])

    @property
    def mean(self) -> float:
        """Mean final success over seeds (the ``S`` of Eq. 1)."""
        return float(self.successes.mean())

    @property
    def eval_matrix(self) -> np.ndarray:
        """Seeds x evaluation epochs."""
        return np.array([r.eval_successes for r in self.per_seed], dtype=float)


class Evaluator(Protocol):
    """What the pipeline needs from a backend."""

    name: str
    synthetic: bool

    def evaluate(self, requests: Sequence[EvalRequest]) -> list[ConfigResult]: ...


def as_config(config, task: str | None = None, hand: str | Hand | None = None) -> Config:
    """The :class:`Config` of a configuration given as one, by name or by mask.

    It is read as ``hand``'s; without one, as ``task``'s hand's (``task`` given), else the
    Shadow Hand's (an A21 mask).
    """
    if hand is None and task is not None:
        # the hand's own names: "A17[Thumb1,...]" is an Allegro/LEAP config (cross-robot runs)
        hand = task_hand(task)
    if isinstance(config, (str, Config)):
        return resolve(config, hand=hand)
    return mask_to_config(config, hand)


def config_name(config, task: str | None = None, hand: str | Hand | None = None) -> str:
    """Canonical name of a configuration given as one, by name or mask (:func:`as_config`)."""
    return as_config(config, task, hand).name


def seed_result(rec) -> SeedResult:
    res = rec.result or {}
    return SeedResult(
        config=rec.spec.config,
        task=rec.spec.task,
        seed=int(rec.spec.seed),
        final_success=float(res["final_success"]),
        eval_successes=tuple(float(v) for v in res.get("eval_successes", [res["final_success"]])),
        key=rec.key,
    )


def evaluate_config(
    evaluator: Evaluator, config, task: str, seeds: Sequence[int], budget: str
) -> ConfigResult:
    """Evaluate configuration ``config`` (name or A21 mask) on ``task`` with ``seeds`` at ``budget``.

    An evaluator with a ``hand`` (the synthetic one of another hand) reads ``config`` as that hand's.
    """
    cfg = as_config(config, hand=getattr(evaluator, "hand", None))
    (res,) = evaluator.evaluate([EvalRequest(cfg, task, tuple(int(s) for s in seeds), budget)])
    return res


#: Evaluator names accepted by :func:`make_evaluator`.
EVALUATORS = ("synthetic", "rl", "amortized")
