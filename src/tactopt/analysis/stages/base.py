"""What every stage shares: the pipeline's context (store, evaluator, hand, progress), the
``Stage`` base type, and the fidelity a configuration was measured at.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

from tactopt.analysis.evaluators import ConfigResult, EvalRequest, Evaluator
from tactopt.analysis.landscape import COARSE_CHANNELS
from tactopt.analysis.result import Fidelity
from tactopt.configs import Config, config_to_mask, resolve
from tactopt.envs.tasks import task_hand
from tactopt.errors import InputError
from tactopt.hands import get_hand
from tactopt.store import Store
from tactopt.training.budget import Budget, get_budget

ProgressFn = Callable[[str, dict], None]


def base_of(hand: str) -> str:
    """The hand's all-channel configuration: ``A21`` (Shadow), ``A17`` (four fingers)."""
    return get_hand(hand).base_config


def subset_mask(config: str | Config, hand: str | None = None) -> np.ndarray | None:
    """``config``'s 0/1 mask over its hand's base channels (A21's for the Shadow Hand), or None
    when it is not a subset of them (A92, A62 ...)."""
    try:
        return config_to_mask(resolve(config, hand))
    except (InputError, KeyError, ValueError):
        return None


def fidelity_of(ev: Evaluator, config: str | Config, source_task: str | None = None) -> str:
    """The fidelity of ``ev``'s numbers for one request (see :class:`Fidelity`)."""
    if getattr(ev, "synthetic", False):
        return Fidelity.synthetic
    amortizable = getattr(ev, "amortizable", None)
    if amortizable is not None and amortizable(config, source_task):
        return Fidelity.amortized  # the amortized evaluator retrains the rest (its fallback)
    return Fidelity.retrained


@dataclass
class PipelineContext:
    """What every stage needs: the store, the evaluator, the seeds and training budget (a
    preset's name is looked up once, here), progress."""

    store: Store
    evaluator: Evaluator
    seeds: tuple[int, ...]
    budget: Budget
    pipeline_id: str
    progress: ProgressFn | None = None
    checkpoint: Callable[[], None] = lambda: None  # persists every stage's state_dict
    n_evaluations: int = 0
    #: the robot: configurations are resolved and masks taken over its base channels
    hand: str = "shadow"
    _configs: dict = field(default_factory=dict, repr=False)

    def __post_init__(self):
        self.budget = get_budget(self.budget)

    def config(self, name: str, hand: str | None = None) -> Config:
        """The :class:`Config` of a configuration named in a result (results store names), as
        ``hand``'s (default the pipeline's): each name is read once per pipeline, here, for every
        stage and every request."""
        key = (name, hand or self.hand)
        if key not in self._configs:
            self._configs[key] = resolve(name, key[1])
        return self._configs[key]

    def mask(self, config: str) -> np.ndarray:
        """``config``'s 0/1 mask over the hand's base channels (a fresh array: a caller may write
        into it); raises for a configuration that is not a subset of them (A92, A62 ...)."""
        return config_to_mask(self.config(config))

    def subset_mask(self, config: str) -> np.ndarray | None:
        """:meth:`mask`, or None for a configuration that is not a subset of the hand's base
        (or, as before, one whose name does not read)."""
        try:
            c = self.config(config)
        except (InputError, KeyError, ValueError):
            return None
        return subset_mask(c)

    def n_channels(self, config: str) -> int:
        """How many channels ``config`` has (A92's 92 included)."""
        if self.hand == "shadow" and config in COARSE_CHANNELS:
            return COARSE_CHANNELS[config]
        return self.config(config).n_channels

    def emit(self, event: str, **info) -> None:
        if self.progress is not None:
            self.progress(event, info)

    def evaluate(
        self,
        configs: Sequence[str],
        task: str,
        source_task: str | None = None,
        seeds: Sequence[Sequence[int]] | None = None,
    ) -> list[ConfigResult]:
        """Evaluate ``configs`` on ``task``; ``seeds``: per configuration (default the pipeline's)."""
        per = [self.seeds] * len(configs) if seeds is None else [tuple(int(x) for x in s) for s in seeds]
        hand = task_hand(source_task or task).name  # the cross-robot stage's are another hand's
        reqs = [
            EvalRequest(self.config(c, hand), task, tuple(sd), self.budget, source_task)
            for c, sd in zip(configs, per)
        ]
        res = self.evaluator.evaluate(reqs)
        self.n_evaluations += len(res)
        for r in res:
            self.emit("evaluated", config=r.config, task=task, mean=r.mean)
        return res

    def fidelity(self, config: str | Config, source_task: str | None = None) -> str:
        return fidelity_of(self.evaluator, config, source_task)


class Stage:
    """A step of the pipeline; ``state_dict`` holds what the store cannot give back on resume."""

    name = "stage"

    def state_dict(self) -> dict:
        return {}

    def load_state_dict(self, state: dict) -> None:  # noqa: B027  (stateless by default)
        pass


def run_fidelity(evaluator: str) -> str:
    """The fidelity of a stored run, from its evaluator name."""
    return {"synthetic": Fidelity.synthetic, "amortized": Fidelity.amortized}.get(
        evaluator, Fidelity.retrained
    )
