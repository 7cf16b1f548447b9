"""Training: DDPG+HER (Baselines settings), budgets, batched collection, runs with checkpoints.

Layers: :mod:`ddpg_her` (the algorithm), :mod:`collect` (batched env stepping),
:mod:`budget` (presets), :mod:`run` (one run against the store: epochs, checkpoints, the
paper's evaluation), :mod:`callbacks` (lifecycle hooks).
"""

from tactopt.training.budget import BUDGETS, Budget, BudgetError, get_budget
from tactopt.training.callbacks import CallbackList, RunInterrupted, StopAfterEpoch, TrainingCallback
from tactopt.training.collect import EnvPool, Episodes
from tactopt.training.ddpg_her import DDPGHer, DDPGHerArgs, EpisodeReplay, Normalizer
from tactopt.training.policy import load_policy
from tactopt.training.run import ALGO, RunBusy, run_params, train_spec

__all__ = [
    "ALGO",
    "BUDGETS",
    "Budget",
    "BudgetError",
    "CallbackList",
    "DDPGHer",
    "DDPGHerArgs",
    "EnvPool",
    "EpisodeReplay",
    "Episodes",
    "Normalizer",
    "RunBusy",
    "RunInterrupted",
    "StopAfterEpoch",
    "TrainingCallback",
    "get_budget",
    "load_policy",
    "run_params",
    "train_spec",
]
