"""Training callbacks (SB3-style lifecycle): start, after every epoch, end.

A callback that raises aborts the run; the run is then recorded as failed with the traceback
and resumes from its last checkpoint the next time it is run (that is how the tests kill a run).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any


class TrainingCallback:
    """Hooks called by :func:`tactopt.training.run.train_spec`; override what you need."""

    def on_run_start(self, key: str, start_epoch: int, total_epochs: int) -> None:
        """Before the first epoch (``start_epoch`` > 0 after a resume)."""

    def on_epoch_end(self, key: str, epoch: int, metrics: Mapping[str, Any]) -> None:
        """After epoch ``epoch`` is logged to the store and checkpointed."""

    def on_eval_end(self, key: str, eval_successes: Sequence[float]) -> None:
        """After the final evaluation epochs, before the run is completed."""

    def on_run_end(self, key: str, result: Mapping[str, Any]) -> None:
        """After the run is completed in the store."""


class CallbackList(TrainingCallback):
    def __init__(self, callbacks: Sequence[TrainingCallback] = ()):
        self.callbacks = list(callbacks)

    def on_run_start(self, key, start_epoch, total_epochs):
        for c in self.callbacks:
            c.on_run_start(key, start_epoch, total_epochs)

    def on_epoch_end(self, key, epoch, metrics):
        for c in self.callbacks:
            c.on_epoch_end(key, epoch, metrics)

    def on_eval_end(self, key, eval_successes):
        for c in self.callbacks:
            c.on_eval_end(key, eval_successes)

    def on_run_end(self, key, result):
        for c in self.callbacks:
            c.on_run_end(key, result)


class StopAfterEpoch(TrainingCallback):
    """Raise :class:`RunInterrupted` after epoch ``epoch`` (simulates a killed run)."""

    def __init__(self, epoch: int):
        self.epoch = epoch

    def on_epoch_end(self, key, epoch, metrics):
        if epoch >= self.epoch:
            raise RunInterrupted(f"stopped after epoch {epoch}")


class RunInterrupted(RuntimeError):
    """Raised by :class:`StopAfterEpoch`."""
