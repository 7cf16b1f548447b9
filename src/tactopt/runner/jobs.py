"""Job kinds: what an executor does with a spec (train it, or evaluate a stored policy).

Every executor (:mod:`tactopt.runner.executors`) runs a spec through :func:`run_job`, which
chooses by the spec's kind (:func:`job_kind`, read from ``RunSpec.evaluator``, so no key
changes):

* ``train`` (``evaluator = "rl"``): DDPG+HER training, :func:`tactopt.training.train_spec`;
* ``evaluate`` (``evaluator = "amortized"``): the amortized evaluation of one configuration on
  a configuration-conditioned source run's policy, :func:`evaluate_spec` (issue 13). Its spec
  is built by :func:`tactopt.analysis.evaluators.amortized.amortized_spec`; its params hold
  ``source_key``, ``base``, ``episodes`` and ``episode_seed``.

Both write into the same store, and both record a job that raises as ``failed`` with its
traceback.
"""

from __future__ import annotations

import enum
import logging
import os
import traceback
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np

from tactopt.conditioning import ConditionedConfig, mask_observation, presence
from tactopt.configs import Config
from tactopt.envs.spec_tasks import ensure_spec_task
from tactopt.errors import InputError, StorageError
from tactopt.runner.options import RunOptions
from tactopt.store import RunRecord, RunSpec, RunState, Store, artifacts
from tactopt.training import RunBusy, TrainingCallback, train_spec
from tactopt.training.evaluate import evaluate_policy, make_vec_env, standard_error
from tactopt.training.policy import load_policy
from tactopt.training.run import CHECKPOINT, claim_run, record_failure
from tactopt.training.spec import spec_config

log = logging.getLogger(__name__)

#: ``RunSpec.evaluator`` of an amortized evaluation, and its result's ``fidelity``.
AMORTIZED = "amortized"
#: The episodes of an evaluation in this many consecutive blocks (like training's 50
#: evaluation epochs, Sec. IV-D), so the t-tests pair the same episodes across configurations.
N_BLOCKS = 50


class JobKind(str, enum.Enum):
    """What a job does with its spec."""

    TRAIN = "train"
    EVALUATE = "evaluate"


#: ``RunSpec.evaluator`` -> job kind (``synthetic`` specs are computed by their evaluator, not run).
_KINDS = {"rl": JobKind.TRAIN, AMORTIZED: JobKind.EVALUATE}


def job_kind(spec: RunSpec) -> JobKind:
    """The kind of job ``spec`` is; an evaluator no executor runs is an :class:`InputError`."""
    try:
        return _KINDS[spec.evaluator]
    except KeyError:
        raise InputError(
            f"run {spec.key}: evaluator {spec.evaluator!r} is not a job the runner executes;"
            f" runnable: {sorted(_KINDS)}"
        ) from None


class SourceRunError(InputError):
    """The conditioned source run is missing, incomplete, not conditioned or without its policy."""


def check_source(store: Store, key: str) -> RunRecord:
    """The complete, configuration-conditioned run ``key`` whose checkpoint is on this machine.

    Raises
    ------
    SourceRunError
        Naming the run and what is wrong with it.
    """
    rec = store.get(key)
    if rec is None:
        raise SourceRunError(f"source run {key!r} is not in store {getattr(store, 'path', '')}")
    if rec.state is not RunState.COMPLETE:
        raise SourceRunError(f"source run {key!r} is {rec.state.value}, not complete; train it first")
    if rec.spec.params.get("conditioning") is None:
        raise SourceRunError(
            f"source run {key!r} ({rec.spec.config}) is not configuration-conditioned; "
            "train one with `tactopt train --conditioned`"
        )
    ckpt = (rec.artifacts or {}).get("checkpoint")
    if not ckpt or not os.path.exists(ckpt):
        raise SourceRunError(f"source run {key!r} has no checkpoint on this machine ({ckpt!r})")
    return rec


def masked_policy(policy: Callable, base: Config, present: np.ndarray) -> Callable:
    """The conditioned ``policy`` told that exactly ``present`` of ``base``'s channels exist.

    The evaluation pool's envs show every base channel (the fixed full subset); this re-masks
    their observation with :func:`~tactopt.conditioning.mask_observation`, the function the
    env wrapper applies, so the policy's input is exactly that of an env fixed to the
    configuration, and one pool serves every configuration (no env rebuilt for each).
    """
    n = base.n_channels

    def act(o, g):
        o = np.array(o, copy=True)
        o[..., -2 * n :] = mask_observation(o[..., -2 * n : -n], present)
        return policy(o, g)

    return act


def evaluation_pool(source: RunRecord, episodes: int, procs: int | None = None, stepper="batched"):
    """The env pool an amortized evaluation of ``source`` steps: every base channel present.

    The caller closes it (or keeps it for the next configuration of the same source).
    """
    base = spec_config(source.spec)
    return make_vec_env(
        source.spec.task,
        ConditionedConfig.fixed(base, base),
        n_envs=min(10, int(episodes)),
        procs=procs or min(2, os.cpu_count() or 1),
        touch=source.spec.params.get("touch", "boolean"),
        max_episode_steps=source.spec.params.get("budget", {}).get("max_episode_steps"),
        stepper=stepper,
    )


def _blocks(success: np.ndarray) -> list[float]:
    """The episodes' successes in :data:`N_BLOCKS` consecutive blocks (block ``k`` holds the same
    episode seeds for every configuration, so block-paired t-tests pair the same episodes)."""
    return [float(b) for b in success.reshape(N_BLOCKS, -1).mean(axis=1)]


def evaluate_spec(
    spec: RunSpec,
    store: Store,
    *,
    policy: Callable | None = None,
    pool=None,
    procs: int | None = None,
    stepper="batched",
    steal: bool = False,
) -> RunRecord:
    """Run the ``evaluate`` job ``spec``: the amortized success of ``spec.config`` on its source.

    Parameters
    ----------
    spec : an amortized evaluation spec (:func:`tactopt.analysis.evaluators.amortized.amortized_spec`).
    store : holds the source run; the result is written there.
    policy : the source's greedy actor, already loaded (``load_policy(checkpoint)``), to
        share between evaluations; default: loaded from the source's checkpoint.
    pool : an open :func:`evaluation_pool` of the source to reuse (left open); default: one is
        made and closed.
    procs, stepper : of the pool made here; neither changes results.
    steal : take the job over from a live worker that holds it.

    Returns
    -------
    RunRecord
        ``complete``, with ``final_success`` (the mean), ``stderr``, ``successes`` (per
        episode), ``eval_successes`` (:data:`N_BLOCKS` blocks), ``episodes``,
        ``episode_seed``, ``fidelity`` and ``source_key``. A complete job is returned as it is.

    Raises
    ------
    RunBusy if a live worker holds the job; whatever the evaluation raised (after recording
    the job as failed), e.g. :class:`SourceRunError` or a configuration outside the base.
    """
    if job_kind(spec) is not JobKind.EVALUATE:
        raise InputError(f"run {spec.key} is a {job_kind(spec).value} job, not an evaluation")
    done = claim_run(store, spec, steal=steal)
    if done is not None:
        return done
    own_pool = None
    try:
        p = spec.params
        source = check_source(store, p["source_key"])
        base = spec_config(source.spec)
        present = presence(base, spec.config)  # a subset of the base, or an InputError naming it
        if policy is None:
            policy = load_policy(source.artifacts["checkpoint"])
        if pool is None:
            pool = own_pool = evaluation_pool(source, p["episodes"], procs=procs, stepper=stepper)
        success = evaluate_policy(
            masked_policy(policy, base, present),
            episodes=int(p["episodes"]),
            seed=int(p["episode_seed"]),
            pool=pool,
        )
        result = {
            "final_success": float(success.mean()),
            "stderr": standard_error(success),
            "successes": [float(s) for s in success],
            "eval_successes": _blocks(success),
            "episodes": int(p["episodes"]),
            "episode_seed": int(p["episode_seed"]),
            "fidelity": p.get("fidelity", AMORTIZED),
            "source_key": source.key,
        }
    except BaseException:
        record_failure(store, spec.key)
        raise
    finally:
        if own_pool is not None:
            own_pool.close()
    store.complete(spec.key, result, {"source_checkpoint": source.artifacts["checkpoint"]})
    return store.get(spec.key)


def _ensure_task(spec: RunSpec, store: Store, options: RunOptions) -> None:
    """A spec hand's task registered here (a spawned or Ray worker starts without it).

    A complete run needs no env (it is read back), so nothing is checked; a failure is
    recorded on the run only when no other worker holds it (a run being trained elsewhere is
    left as it is, as :func:`tactopt.training.run.claim_run` leaves it)."""
    if "hand_spec" not in spec.params:
        return
    rec = store.get(spec.key)
    if rec is not None and rec.state is RunState.COMPLETE:
        return
    try:
        ensure_spec_task(spec.task, spec.params, options.hand_specs)
    except BaseException:
        if rec is None or rec.state is not RunState.RUNNING:
            record_failure(store, spec.key)
        raise


def run_job(
    spec: dict | RunSpec, store: Store, options: RunOptions, callbacks: Sequence[TrainingCallback] = ()
) -> str | None:
    """Run one job of either kind. Returns None, or the error text (already in the store).

    Only a spec of no runnable kind raises (an :class:`InputError`, before anything runs),
    and a full or failing disk (a :class:`~tactopt.errors.StorageError`: the job is recorded
    as failed where the store can still be written, and resumes when rerun); whatever else
    the job raises is recorded and returned.

    Parameters
    ----------
    spec : the job's spec (or its dict, as sent to a pool or Ray worker); its kind must be
        runnable (:func:`job_kind`).
    store : where it is recorded.
    options : resolved options (:meth:`RunOptions.resolved`): ``artifacts_root``, env
        processes, torch threads, ``steal``, TensorBoard and the stepper.
    callbacks : training hooks (train jobs only).
    """
    s = spec if isinstance(spec, RunSpec) else RunSpec.from_dict(spec)
    kind = job_kind(s)  # run_specs refuses other evaluators before submitting anything
    try:
        _ensure_task(s, store, options)
    except BaseException:
        return traceback.format_exc()
    try:
        if kind is JobKind.EVALUATE:
            evaluate_spec(s, store, procs=options.env_procs, stepper=options.stepper, steal=options.steal)
            return None
        run_dir = Path(options.artifacts_root) / s.key
        rec = store.get(s.key)
        if rec is not None and rec.state is not RunState.COMPLETE:
            artifacts.adopt_legacy_run(store, s.key, run_dir, CHECKPOINT)
        train_spec(
            s,
            store,
            run_dir,
            env_procs=options.env_procs or 1,
            torch_threads=options.torch_threads,
            callbacks=callbacks,
            tensorboard=options.tensorboard,
            steal=options.steal,
            stepper=options.stepper.value,
            device=options.device,
        )
        return None
    except RunBusy as e:  # someone else is running it; leave it to them
        log.warning("%s", e)
        return str(e)
    except StorageError:  # the disk is full or failing: every other job would fail too
        raise
    except BaseException:  # recorded by train_spec / evaluate_spec as failed
        return traceback.format_exc()
