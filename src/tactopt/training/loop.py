"""The training loop as an object (SB3's ``learn()`` with callbacks), and the callbacks a run uses.

:class:`TrainingLoop` holds what one run trains (the agent, its env pool, its random streams
and counters) and runs the paper's protocol: epochs of cycles of collection and learning,
each epoch ending with greedy test episodes, then the final evaluation epochs (Sec. IV-D).
What a run does with an epoch's metrics is a callback of the loop, each readable alone:

* :class:`LogToStore`: the epoch's metrics into the store (first: a checkpoint is only
  trusted when the store has its epochs, see ``tactopt.training.run._load_checkpoint``);
* :class:`TensorBoardScalars`: the metrics as TensorBoard scalars, at env steps;
* :class:`SaveCheckpoint`: the whole state, atomically, so a killed run resumes exactly.

Each phase of a cycle gets the cores it can use (:class:`PhaseThreads`): collection runs the
actor on one torch thread while the stepper's threads step the envs, the learner runs on
all the run's cores while the envs wait. Measured on this project's 2-core machine
(``benchmarks/results/learner.json``): one torch thread everywhere left a core idle while
the learner ran; two everywhere slowed collection, the actor's forward pass on 24 rows
contending with the stepper's threads.

:func:`tactopt.training.run.train_spec` builds the loop from a run spec, resumes it from a
checkpoint and passes these callbacks before the user's.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from tactopt.store import RunSpec, Store
from tactopt.training.budget import Budget
from tactopt.training.callbacks import CallbackList, TrainingCallback
from tactopt.training.ddpg_her import DDPGHer
from tactopt.training.evaluate import evaluate_policy, torch_threads
from tactopt.training.files import atomic_save

log = logging.getLogger("tactopt.training.run")  # the run's log, as before the loop was split out


@dataclass(frozen=True)
class Streams:
    """A run's independent random streams, all from its seed: the agent's seed, then the
    training, test and evaluation episodes' reset seeds."""

    agent: int
    train: np.random.Generator
    test: np.random.Generator
    eval: np.random.Generator

    @classmethod
    def from_seed(cls, seed: int) -> Streams:
        a, tr, te, ev = np.random.SeedSequence(seed).spawn(4)
        return cls(
            int(a.generate_state(1)[0]),
            np.random.default_rng(tr),
            np.random.default_rng(te),
            np.random.default_rng(ev),
        )


@dataclass(frozen=True)
class PhaseThreads:
    """Torch threads of each phase of a cycle: ``collect`` while the envs step (the actor's
    forward pass on one row per env; also the test and evaluation episodes), ``learn`` for
    the optimisation steps. None leaves torch's process-wide setting."""

    collect: int | None = 1
    learn: int | None = None

    @classmethod
    def for_cores(cls, cores: int) -> PhaseThreads:
        """The default for a run that has ``cores`` cores: one while collecting, all of
        them while learning."""
        return cls(collect=1, learn=max(1, int(cores)))


def reset_seeds(rng: np.random.Generator, n: int) -> np.ndarray:
    """``n`` episode reset seeds drawn from ``rng``."""
    return rng.integers(0, 2**31 - 1, size=n)


class TrainingLoop:
    """One run's training: ``learn(callbacks)`` runs the epochs left, then the evaluation.

    Resumed from a checkpoint, ``start_epoch``, ``env_steps``, ``grad_steps`` and
    ``wall_before`` are the checkpoint's (and the agent and streams were loaded from it).
    ``threads``: torch threads per phase (:class:`PhaseThreads`; default: one while collecting
    and testing, torch's setting while learning). Thread counts do not enter the run key (on
    this project's machine 1 and 2 threads gave bit-identical learners, ``batched.json``;
    other math libraries may split sums differently).
    """

    def __init__(
        self,
        spec: RunSpec,
        budget: Budget,
        pool,
        agent: DDPGHer,
        streams: Streams,
        start_epoch: int = 0,
        env_steps: int = 0,
        grad_steps: int = 0,
        wall_before: float = 0.0,
        threads: PhaseThreads | None = None,
    ):
        self.threads = threads or PhaseThreads()
        self.spec, self.budget, self.pool, self.agent, self.streams = spec, budget, pool, agent, streams
        self.start_epoch, self.env_steps, self.grad_steps = start_epoch, env_steps, grad_steps
        self.wall_before = wall_before
        self.steps_per_cycle = budget.episodes_per_cycle * pool.horizon
        self._t0 = time.perf_counter()

    def wall_time(self) -> float:
        """Seconds of training so far, resumes included."""
        return self.wall_before + time.perf_counter() - self._t0

    def _explore(self, o, g):
        return self.agent.act(o, g, explore=True)

    def _greedy(self, o, g):
        return self.agent.act(o, g, explore=False)

    def epoch(self) -> dict[str, float]:
        """One epoch: ``cycles`` x (collect, learn ``batches``, update targets), then the test
        episodes; returns its metrics (the store's and TensorBoard's names)."""
        losses, train_success = [], []
        t_epoch = time.perf_counter()
        for _ in range(self.budget.cycles):
            train_success.append(self.collect())
            losses += self.learn_cycle()
        return self.end_epoch(t_epoch, train_success, losses)

    def end_epoch(self, t_epoch: float, train_success: list[float], losses: list[dict]) -> dict[str, float]:
        """An epoch's test episodes, then its metrics, after its cycles (which started at
        ``t_epoch``, a ``time.perf_counter()``) collected ``train_success`` and learnt ``losses``."""
        b = self.budget
        test = evaluate_policy(
            self._greedy,
            seeds=reset_seeds(self.streams.test, b.test_episodes),
            pool=self.pool,
            threads=self.threads.collect,
        )
        return {
            "test_success": float(test.mean()),
            "train_success": float(np.mean(train_success)),
            "env_steps": int(self.env_steps),
            "grad_steps": int(self.grad_steps),
            "samples": int(self.grad_steps * self.agent.batch_size),
            "wall_time": float(self.wall_time()),
            "epoch_time": float(time.perf_counter() - t_epoch),
            **{k: float(np.mean([d[k] for d in losses])) for k in losses[0]},
        }

    def collect(self) -> float:
        """A cycle's collection: ``episodes_per_cycle`` exploring episodes into the buffer;
        returns their success rate."""
        with torch_threads(self.threads.collect):
            eps = self.pool.rollout(self._explore, self.collect_seeds())
            return self.keep(eps)

    def collect_seeds(self) -> np.ndarray:
        """The reset seeds of the next cycle's exploring episodes (drawn from the run's stream)."""
        return reset_seeds(self.streams.train, self.budget.episodes_per_cycle)

    def keep(self, eps) -> float:
        """A cycle's exploring episodes (:class:`~tactopt.training.collect.Episodes`) into the
        buffer, however they were stepped; returns their success rate."""
        self.agent.store_episodes(eps.o, eps.ag, eps.g, eps.u)
        self.env_steps += self.steps_per_cycle
        return float(eps.success.mean())

    def learn_cycle(self) -> list[dict[str, float]]:
        """A cycle's learning: ``batches`` optimisation steps, then the target update; returns
        each step's losses."""
        with torch_threads(self.threads.learn):
            losses = [self.agent.train_batch() for _ in range(self.budget.batches)]
            self.agent.update_targets()
        self.grad_steps += self.budget.batches
        return losses

    def final_evaluation(self) -> list[float]:
        """Section IV-D: the success rate of each of ``eval_epochs`` greedy evaluation epochs."""
        b = self.budget
        return [
            float(
                evaluate_policy(
                    self._greedy,
                    seeds=reset_seeds(self.streams.eval, b.eval_episodes),
                    pool=self.pool,
                    threads=self.threads.collect,
                ).mean()
            )
            for _ in range(b.eval_epochs)
        ]

    def state(self, epoch: int, wall_time: float) -> dict[str, Any]:
        """Everything a resume needs after ``epoch``: the checkpoint's contents."""
        return {
            "epoch": epoch,
            "agent": self.agent.state_dict(),
            "env_steps": self.env_steps,
            "grad_steps": self.grad_steps,
            "wall_time": wall_time,
            "streams": {
                "train": self.streams.train.bit_generator.state,
                "test": self.streams.test.bit_generator.state,
            },
            "spec": self.spec.to_dict(),
        }

    def learn(self, callbacks: Sequence[TrainingCallback] | CallbackList = ()) -> list[float]:
        """Train the epochs left, calling ``callbacks.on_epoch_end`` after each, then run and
        return the final evaluation (``on_eval_end`` after it)."""
        cb = callbacks if isinstance(callbacks, CallbackList) else CallbackList(callbacks)
        key = self.spec.key
        for epoch in range(self.start_epoch, self.budget.epochs):
            metrics = self.epoch()
            log.info("run %s epoch %d: test_success %.3f", key, epoch, metrics["test_success"])
            cb.on_epoch_end(key, epoch, metrics)
        eval_successes = self.final_evaluation()
        cb.on_eval_end(key, eval_successes)
        return eval_successes


class LogToStore(TrainingCallback):
    """Each epoch's metrics into the store (before the checkpoint: see the module docstring)."""

    def __init__(self, store: Store):
        self.store = store

    def on_epoch_end(self, key: str, epoch: int, metrics: Mapping[str, Any]) -> None:
        self.store.log_epoch(key, epoch, metrics)


class TensorBoardScalars(TrainingCallback):
    """Each epoch's metrics as TensorBoard scalars under ``folder``, at env steps.

    Steps are env steps (SB3's convention), so curves of runs with different budgets share an
    x axis. ``purge_step``: where a resumed run starts, so that the events a killed run wrote
    after its checkpoint (at steps past the checkpoint's env steps) are dropped.
    """

    def __init__(self, folder: Path, purge_step: int):
        from torch.utils.tensorboard import SummaryWriter  # pulls in TensorBoard's writer

        self.writer = SummaryWriter(str(folder), purge_step=purge_step)

    def on_epoch_end(self, key: str, epoch: int, metrics: Mapping[str, Any]) -> None:
        step = metrics["env_steps"]
        for k, v in metrics.items():
            self.writer.add_scalar(k, v, step)
        self.writer.add_scalar("epoch", epoch, step)
        self.writer.flush()

    def close(self) -> None:
        self.writer.close()


class SaveCheckpoint(TrainingCallback):
    """The loop's whole state after each epoch, written atomically to ``path``."""

    def __init__(self, path: Path, loop: TrainingLoop):
        self.path, self.loop = path, loop

    def on_epoch_end(self, key: str, epoch: int, metrics: Mapping[str, Any]) -> None:
        atomic_save(self.loop.state(epoch, metrics["wall_time"]), self.path)
