"""Zero-shot transfer (paper, Section V-B): deploy a trained policy on a new object, untrained.

The paper trains on Block and Egg and evaluates those policies directly on a pentagonal
prism and a capsule (:mod:`tactopt.envs.objects`), 1,000 trials each. Here a transfer is a
run of its own in the store (``evaluator="zero-shot"``), keyed by its source run and the
number of trials, so it is never redone and survives interruption like a training run:

* ``result["final_success"]``: success rate over all trials (final-step success, as in
  training's evaluation);
* ``result["eval_successes"]``: the trials split into 50 equal blocks, one success rate per
  block, so the paired t-tests of Section IV-D read transfer runs like trained ones.
"""

from __future__ import annotations

import os
import traceback

import numpy as np

from tactopt.errors import InputError
from tactopt.store import RunRecord, RunSpec, RunState, Store, StoreError
from tactopt.training.evaluate import evaluate_policy
from tactopt.training.policy import load_policy
from tactopt.training.spec import spec_config

EVALUATOR = "zero-shot"
N_BLOCKS = 50


def zero_shot(
    checkpoint: str,
    task: str,
    config: str,
    episodes: int = 1000,
    seed: int = 0,
    max_episode_steps: int | None = None,
    procs: int | None = None,
    n_envs: int = 10,
    stepper: str = "batched",
) -> dict:
    """Success of the policy in ``checkpoint`` on ``task`` over ``episodes`` deterministic trials.

    Parameters
    ----------
    checkpoint : a training checkpoint (``artifacts["checkpoint"]`` of a complete run).
    task : target task (e.g. ``pentagonal-prism``); its observation layout must match the
        source task's (every Shadow Hand touch task shares it).
    config : the configuration the policy was trained with.
    episodes : trials; a multiple of 50 (the blocks of ``eval_successes``).
    stepper : ``batched`` (default) or ``gym``; see :func:`tactopt.training.evaluate.make_vec_env`.
    """
    if episodes < N_BLOCKS or episodes % N_BLOCKS:
        raise InputError(f"episodes must be a positive multiple of {N_BLOCKS}, got {episodes}")
    policy = load_policy(checkpoint)
    rng = np.random.default_rng(seed)
    seeds = rng.integers(0, 2**31 - 1, size=episodes)
    success = evaluate_policy(
        policy,
        task,
        config,
        seeds=seeds,
        procs=procs,
        n_envs=n_envs,
        max_episode_steps=max_episode_steps,
        stepper=stepper,
    )
    blocks = success.reshape(N_BLOCKS, -1).mean(axis=1)
    return {
        "final_success": float(success.mean()),
        "eval_successes": [float(b) for b in blocks],
        "episodes": int(episodes),
    }


def transfer_spec(source: RunRecord, task: str, episodes: int = 1000) -> RunSpec:
    """The spec of the zero-shot transfer of ``source``'s policy to ``task``."""
    return RunSpec(
        task=task,
        config=source.spec.config,
        seed=source.spec.seed,
        budget=source.spec.budget,
        evaluator=EVALUATOR,
        params={"source_key": source.key, "source_task": source.spec.task, "episodes": int(episodes)},
    )


def run_zero_shot(
    store: Store, source_key: str, task: str, episodes: int = 1000, procs: int | None = None
) -> RunRecord:
    """Transfer the policy of complete run ``source_key`` to ``task`` (once; then read back).

    A failure is recorded with its traceback in the transfer run and returned, like a
    failed training run.
    """
    src = store.get(source_key)
    if src is None or src.state is not RunState.COMPLETE:
        raise StoreError(f"source run {source_key} is not complete; train it first")
    ckpt = (src.artifacts or {}).get("checkpoint")
    if not ckpt or not os.path.exists(ckpt):
        raise StoreError(f"source run {source_key} has no checkpoint on this machine ({ckpt!r})")
    spec = transfer_spec(src, task, episodes)
    rec = store.submit(spec)
    if rec.state is RunState.COMPLETE:
        return rec
    if not store.claim(spec.key, steal=True):
        return store.get(spec.key)
    try:
        horizon = src.spec.params.get("budget", {}).get("max_episode_steps")
        result = zero_shot(
            ckpt,
            task,
            spec_config(src.spec),
            episodes=episodes,
            seed=int(src.spec.seed),
            max_episode_steps=horizon,
            procs=procs,
        )
        result["source_task"] = src.spec.task
        store.complete(spec.key, result, {"source_checkpoint": ckpt})
    except Exception:
        store.fail(spec.key, traceback.format_exc())
    return store.get(spec.key)
