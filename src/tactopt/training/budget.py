"""Training budgets: how long a run trains and how it is evaluated.

A budget is the Baselines HER loop's shape: ``epochs`` x ``cycles`` per epoch, each cycle
collecting ``episodes_per_worker`` episodes on each of ``workers`` (Baselines' MPI workers)
and then taking ``batches`` optimisation steps on a batch of ``batch_size * workers``; each
epoch ends with ``test_episodes_per_worker * workers`` deterministic test episodes. After the
last epoch the paper's evaluation (Section IV-D) runs ``eval_epochs`` evaluation epochs of
``eval_episodes`` deterministic episodes each.

========  ======  ======  =======  ========================================================
preset    epochs  cycles  workers  use
========  ======  ======  =======  ========================================================
paper     200     100     12       the paper's protocol (Section III-C); ~20 h on 2 cores
quick     40      25      2       2 cores, ~25 min: A92 ``block-rotate-z`` learns (0.05->0.3+)
demo      4       20      1       ``make demo``: every stage on real training, 16k env steps a run
smoke     2       2       1       seconds; 10-step episodes; for tests
========  ======  ======  =======  ========================================================
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import asdict, dataclass, replace
from typing import Any

from tactopt.errors import InputError


class BudgetError(InputError):
    """An unknown budget name or an invalid budget; the message names the allowed values."""


@dataclass(frozen=True)
class Budget:
    """The size of one training run. Every field enters the run key."""

    name: str
    epochs: int
    cycles: int
    """cycles per epoch"""
    workers: int
    """Baselines MPI workers: rollouts and batch are multiplied by this"""
    episodes_per_worker: int = 2
    """episodes each worker collects per cycle (Baselines' ``rollout_batch_size``)"""
    batches: int = 40
    """optimisation steps per cycle (Baselines' ``n_batches``)"""
    test_episodes_per_worker: int = 10
    """deterministic test episodes per worker at the end of each epoch"""
    eval_epochs: int = 50
    """evaluation epochs after training (the paper's 50, Section IV-D)"""
    eval_episodes: int = 120
    """deterministic episodes per evaluation epoch"""
    buffer_size: int = 1_000_000
    """replay capacity in transitions (capped further at the run's total)"""
    replacement: str = "random"
    """replay rule once full: ``random`` slots (Baselines) or ``fifo`` (the oldest first)"""
    max_episode_steps: int | None = None
    """episode length T; None keeps the env's (100 for the hand tasks)"""

    def __post_init__(self):
        for f in (
            "epochs",
            "cycles",
            "workers",
            "episodes_per_worker",
            "batches",
            "test_episodes_per_worker",
            "eval_epochs",
            "eval_episodes",
            "buffer_size",
        ):
            v = getattr(self, f)
            if not isinstance(v, int) or isinstance(v, bool) or v < 1:
                raise BudgetError(f"budget {self.name!r}: {f} must be a positive integer, got {v!r}")
        if self.replacement not in ("random", "fifo"):
            raise BudgetError(
                f"budget {self.name!r}: replacement must be 'random' or 'fifo', got {self.replacement!r}"
            )
        if self.max_episode_steps is not None and self.max_episode_steps < 1:
            raise BudgetError(f"budget {self.name!r}: max_episode_steps must be positive or None")

    @property
    def episodes_per_cycle(self) -> int:
        return self.workers * self.episodes_per_worker

    @property
    def test_episodes(self) -> int:
        return self.workers * self.test_episodes_per_worker

    def horizon(self, env_default: int = 100) -> int:
        return self.max_episode_steps or env_default

    def train_env_steps(self, env_default: int = 100) -> int:
        return self.epochs * self.cycles * self.episodes_per_cycle * self.horizon(env_default)

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> Budget:
        return cls(**dict(d))

    def with_(self, **changes) -> Budget:
        return replace(self, **changes)


BUDGETS: dict[str, Budget] = {
    b.name: b
    for b in [
        # Section III-C: 12 parallel threads, 200 epochs of 100 cycles; Baselines' n_batches 40,
        # rollout_batch_size 2, n_test_rollouts 10 (x 2 episodes = 20 test episodes a worker),
        # buffer_size 1e6 per worker with random replacement. Evaluation: 50 epochs x 10
        # episodes x 12.
        Budget(
            "paper",
            epochs=200,
            cycles=100,
            workers=12,
            test_episodes_per_worker=20,
            eval_episodes=120,
            buffer_size=12_000_000,
        ),
        # Calibrated on 2 cores so A92 block-rotate-z clearly learns (docs/training.md).
        Budget("quick", epochs=40, cycles=25, workers=2, eval_episodes=10, buffer_size=500_000),
        # `tactopt demo` (`make demo`): every stage of the pipeline on real training within
        # the hour on 2 cores. 16k env steps a run: enough to exercise every stage, far too
        # little for a trustworthy ranking (learning barely starts, see the quick curve).
        Budget(
            "demo",
            epochs=4,
            cycles=20,
            workers=1,
            test_episodes_per_worker=2,
            eval_episodes=1,
            buffer_size=20_000,
        ),
        # Seconds: 10-step episodes, a handful of batches; for tests.
        Budget(
            "smoke",
            epochs=2,
            cycles=2,
            workers=1,
            batches=2,
            test_episodes_per_worker=2,
            eval_epochs=50,
            eval_episodes=1,
            buffer_size=10_000,
            max_episode_steps=10,
        ),
    ]
}


def get_budget(name: str | Budget) -> Budget:
    """The preset called ``name``; an unknown name is a :class:`BudgetError` listing the presets."""
    if isinstance(name, Budget):
        return name
    try:
        return BUDGETS[name]
    except KeyError:
        raise BudgetError(f"unknown budget {name!r}; choose one of {sorted(BUDGETS)}") from None
