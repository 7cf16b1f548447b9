"""Policy evaluation, separated from training: N deterministic episodes with seeded resets.

:func:`evaluate_policy` is the one evaluation routine: training's test epochs, the paper's
50 evaluation epochs (Section IV-D), zero-shot transfer (Section V-B) and the amortized
evaluator (:mod:`tactopt.analysis.evaluators`) all call it. It returns the final-step
success of every episode, not a mean, so callers can form paired differences and standard
errors.

Common random numbers: with ``seed=base`` episode ``i`` starts from ``reset(seed=base + i)``
(:func:`episode_seeds`), so two configurations (or two policies) evaluated with the same
``base`` meet the same goals and initial object poses, and the difference of their successes
is paired episode by episode.

:func:`make_vec_env` is the one place evaluation (and training) builds its batch of envs:
the batched stepper (:mod:`tactopt.envs.batched`) by default, the Gymnasium-Robotics envs
with ``stepper="gym"``.
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Callable, Iterator, Sequence

import numpy as np

from tactopt.training.collect import EnvPool

Policy = Callable[[np.ndarray, np.ndarray], np.ndarray]


def make_vec_env(
    task: str,
    config,
    n_envs: int,
    procs: int = 1,
    touch: str = "boolean",
    max_episode_steps: int | None = None,
    stepper="batched",
):
    """The batch of envs that training and evaluation step (an :class:`EnvPool`).

    Parameters
    ----------
    task : short task name.
    config : a configuration (name or :class:`tactopt.configs.Config`) or a
        :class:`tactopt.conditioning.ConditionedConfig` (base layout + presence mask).
    n_envs : envs stepped together.
    procs : cores stepping them (threads of the batched stepper, processes of the gym one);
        results do not depend on it.
    touch, max_episode_steps : as for :func:`tactopt.envs.make_env`.
    stepper : :class:`tactopt.envs.batched.Stepper` or its value: ``batched`` (default) or
        ``gym`` (the Gymnasium-Robotics envs); the episodes are the same.

    Returns
    -------
    EnvPool
        Has ``episodes(policy, seeds) -> successes``, ``rollout``, ``close`` and the env's
        dimensions; use it as a context manager.
    """
    return EnvPool(
        task,
        config,
        n_envs=n_envs,
        procs=procs,
        touch=touch,
        max_episode_steps=max_episode_steps,
        stepper=stepper,
    )


@contextlib.contextmanager
def torch_threads(n: int | None) -> Iterator[None]:
    """Run the block with ``torch.set_num_threads(n)``, then restore torch's setting.

    ``None`` leaves torch's own. Torch has no scoped setting of its own; the count is
    process-wide, so this is for the code that owns the process's torch work (evaluation).
    """
    import torch

    old = torch.get_num_threads()
    if n is None or int(n) == old:
        yield
        return
    torch.set_num_threads(int(n))
    try:
        yield
    finally:
        torch.set_num_threads(old)


def episode_seeds(episodes: int, seed: int = 0) -> np.ndarray:
    """Reset seeds ``seed, seed + 1, ..., seed + episodes - 1`` (episode ``i`` gets ``seed + i``)."""
    if episodes < 1:
        raise ValueError(f"episodes must be a positive integer, got {episodes}")
    if seed < 0:
        raise ValueError(f"seed must be a non-negative integer, got {seed}")
    return int(seed) + np.arange(int(episodes), dtype=np.int64)


def evaluate_policy(
    policy: Policy,
    task: str | None = None,
    config=None,
    episodes: int | None = None,
    seed: int = 0,
    *,
    seeds: Sequence[int] | np.ndarray | None = None,
    pool=None,
    touch: str = "boolean",
    max_episode_steps: int | None = None,
    procs: int | None = None,
    n_envs: int = 10,
    stepper="batched",
    threads: int | None = 1,
) -> np.ndarray:
    """Final-step success (0.0 / 1.0) of each of ``episodes`` deterministic episodes of ``policy``.

    Parameters
    ----------
    policy : ``policy(o, g) -> u`` on batches (e.g. a greedy actor).
    task, config : what to evaluate on (ignored when ``pool`` is given). ``config`` may be a
        :class:`tactopt.conditioning.ConditionedConfig` for a configuration-conditioned policy.
    episodes : number of episodes; their reset seeds are ``seed + i`` (:func:`episode_seeds`).
    seed : base reset seed: the same ``seed`` gives every configuration the same episodes.
    seeds : explicit reset seeds instead of ``episodes`` and ``seed`` (training draws them
        from its run's evaluation stream).
    pool : an open :func:`make_vec_env` pool to reuse (left open); else one is made and closed.
    touch, max_episode_steps : env options (when no ``pool`` is given).
    procs : env processes (default: up to 2 cores); does not change results.
    n_envs : envs stepped together (when no ``pool`` is given).
    stepper : ``batched`` (default) or ``gym`` (when no ``pool`` is given); see
        :func:`make_vec_env`.
    threads : torch threads for the policy's forward passes (:func:`torch_threads`; ``None``:
        torch's own). One by default, for two reasons measured by
        ``benchmarks/bench_eval_threads.py`` (two cores, load average about 4): a batch of 10
        observations through the actor took 42 ms on torch's default two threads against 1.07
        ms on one (one configuration's 100 episodes: 48.5 against 18.6 CPU-seconds); and the
        actions differ between thread counts in float32's last bits (up to 1.6e-7), so with
        torch's default (the machine's core count) a result would depend on the machine.

    Returns
    -------
    numpy.ndarray
        ``(episodes,)`` float array, in seed order.
    """
    if seeds is None:
        if episodes is None:
            raise ValueError("give episodes (with seed) or seeds")
        seeds = episode_seeds(episodes, seed)
    seeds = np.asarray(seeds, dtype=np.int64)
    if seeds.ndim != 1 or len(seeds) == 0:
        raise ValueError("seeds must be a non-empty 1-d sequence")
    if pool is not None:
        with torch_threads(threads):
            return np.asarray(pool.episodes(policy, seeds), dtype=np.float64)
    if task is None or config is None:
        raise ValueError("give task and config, or an open pool")
    procs = procs or min(2, os.cpu_count() or 1)
    with (
        torch_threads(threads),
        make_vec_env(
            task,
            config,
            n_envs=min(n_envs, len(seeds)),
            procs=procs,
            touch=touch,
            max_episode_steps=max_episode_steps,
            stepper=stepper,
        ) as p,
    ):
        return np.asarray(p.episodes(policy, seeds), dtype=np.float64)


def standard_error(successes: Sequence[float] | np.ndarray) -> float:
    """Standard error of the mean success (sample std with ddof 1 over sqrt(n); 0 for n < 2)."""
    x = np.asarray(successes, dtype=np.float64)
    if x.size < 2:
        return 0.0
    return float(x.std(ddof=1) / np.sqrt(x.size))
