"""One training run: (task, configuration, seed, budget) -> per-epoch metrics, checkpoints, result.

:func:`train_spec` is the whole life of a run in the store:

1. claim the run (a complete run is returned as it is);
2. resume from ``<artifacts>/checkpoint.pt`` if there is one, dropping the store's epochs after
   it, so a resumed run holds every epoch exactly once;
3. the Baselines HER epoch loop (cycles of collection + ``batches`` optimisation steps + one
   target update; then deterministic test episodes), logging each epoch to the store and to
   TensorBoard and writing an atomic checkpoint (temp file + rename);
4. the paper's evaluation (Section IV-D): ``eval_epochs`` (50) evaluation epochs of
   ``eval_episodes`` deterministic episodes with the final policy;
5. ``store.complete(key, result)`` with ``final_success``, ``eval_successes``, ``env_steps``,
   ``wall_time_s`` and more; or ``store.fail(key, traceback)`` if anything raised.

Randomness: one :class:`numpy.random.SeedSequence` from the run's seed feeds four independent
streams (network init + exploration + HER sampling; training env resets; test env resets;
evaluation env resets). Their states are in the checkpoint, so a resumed run continues exactly
as an uninterrupted one would (on the same machine and thread count).
"""

from __future__ import annotations

import functools
import logging
import os
import time
import traceback
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import torch

from tactopt.errors import StorageError, storage_error
from tactopt.store import RunRecord, RunSpec, Store, StoreError
from tactopt.training.budget import Budget
from tactopt.training.callbacks import CallbackList, TrainingCallback
from tactopt.training.ddpg_her import DDPGHer, DDPGHerArgs
from tactopt.training.device import resolve_device
from tactopt.training.evaluate import make_vec_env
from tactopt.training.loop import (
    LogToStore,
    PhaseThreads,
    SaveCheckpoint,
    Streams,
    TensorBoardScalars,
    TrainingLoop,
)
from tactopt.training.policy import POLICY_FILE, save_policy
from tactopt.training.spec import bool_entries, env_config, masked_channels

log = logging.getLogger(__name__)

ALGO = "ddpg_her"
#: The learner's behaviour version, in every run's params (so in its key). 2: Xavier init,
#: actor and critic gradients from the pre-update nets, Baselines' random replay replacement
#: with bit-packed Boolean entries. Runs of another version are not resumed by this code.
LEARNER_VERSION = 2
CHECKPOINT = "checkpoint.pt"


class RunBusy(StoreError):
    """The run is claimed by a live worker elsewhere."""


def run_params(
    budget: Budget, args: DDPGHerArgs, n_channels: int, touch: str = "boolean", conditioning=None
) -> dict:
    """The ``RunSpec.params`` of a training run: everything that changes its result.

    ``conditioning``: a :class:`tactopt.conditioning.MaskDistribution` for a
    configuration-conditioned run (the run's config is then its base); it enters the key.
    """
    params = {
        "algo": ALGO,
        "learner": LEARNER_VERSION,
        "args": args.to_dict(),
        "budget": budget.to_dict(),
        "touch": touch,
        "n_channels": int(n_channels),
    }
    if conditioning is not None:
        params["conditioning"] = conditioning.to_dict()
    return params


def _quarantine(path: Path, key: str, why: str) -> Path:
    """Rename an unusable checkpoint aside (kept for inspection) so the run can start over."""
    aside = path.with_name(
        f"{path.stem}.quarantined-{time.strftime('%Y%m%dT%H%M%S')}-{os.getpid()}{path.suffix}"
    )
    os.replace(path, aside)
    log.warning(
        "run %s: checkpoint %s %s; moved it to %s and training the run from scratch", key, path, why, aside
    )
    return aside


def _load_checkpoint(path: Path, spec: RunSpec, store: Store) -> dict | None:
    """The checkpoint to resume ``spec`` from, or None (none, or quarantined).

    A checkpoint that cannot be read (a torn or corrupted file) or whose epochs are not all
    in ``store`` (written by a run of another store) is quarantined rather than failing the
    run on every retry: epochs are logged before each checkpoint is written, so a
    checkpoint of this run in this store always has its epochs there.
    """
    if not path.exists():
        return None
    try:
        # a corrupted file can raise nearly anything from the unpickler or the zip reader
        ck = torch.load(path, weights_only=False, map_location="cpu")  # any device resumes it
        owner = RunSpec.from_dict(ck["spec"]).key
        epoch = int(ck["epoch"])
        _ = (ck["agent"], ck["streams"], ck["env_steps"], ck["grad_steps"], ck["wall_time"])
    except Exception as e:
        _quarantine(path, spec.key, f"is unreadable ({type(e).__name__}: {e})")
        return None
    if owner != spec.key:
        raise ValueError(f"{path} belongs to run {owner}, not {spec.key}")
    logged = {e["epoch"] for e in store.epochs(spec.key)}
    if not set(range(epoch + 1)) <= logged:
        _quarantine(
            path,
            spec.key,
            f"holds epochs 0-{epoch} but the store {getattr(store, 'path', '')} has {len(logged)} of them"
            " (another store's run?)",
        )
        return None
    return ck


def claim_run(store: Store, spec: RunSpec, steal: bool = False) -> RunRecord | None:
    """Submit ``spec`` and claim it for this process (every job kind starts here).

    Returns the complete record when there is nothing to do, else None (claimed). A run held
    by a dead process on this host is taken over (:meth:`Store.acquire`); one held by a live
    worker only with ``steal``, else :class:`RunBusy`.
    """
    got = store.acquire(spec, steal=steal)
    if got.claimed:
        return None
    if got.done:
        return got.record
    raise RunBusy(f"run {spec.key} is {got.record.state.value} on worker {got.record.worker}")


def record_failure(store: Store, key: str) -> None:
    """Record run ``key`` as failed with the traceback being handled (call it in ``except``).

    Every job kind does this before re-raising, so the run can be retried or resumed.
    """
    try:
        store.fail(key, traceback.format_exc())
    except StoreError:  # pragma: no cover - completed concurrently
        pass
    except StorageError:  # the disk is full: the run stays resumable (release_dead marks it)
        log.warning("run %s: could not record its failure: the store's disk is full or failing", key)


def train_spec(
    spec: RunSpec,
    store: Store,
    artifacts_dir: str | Path,
    env_procs: int = 1,
    torch_threads: int | None = None,
    callbacks: Sequence[TrainingCallback] = (),
    tensorboard: bool = True,
    steal: bool = False,
    stepper: str = "batched",
    device: str = "auto",
) -> RunRecord:
    """Train (or resume) the run ``spec`` and return its final record.

    Parameters
    ----------
    spec : a spec from :func:`tactopt.runner.make_spec` (its ``params`` hold the budget and
        hyperparameters).
    store : where the run, its epochs and its result go.
    artifacts_dir : folder of this run's checkpoint and TensorBoard logs.
    env_procs : processes stepping the envs (the calling one included); does not change
        results.
    torch_threads : torch threads of the learner (default: ``env_procs``, the run's cores);
        collection and evaluation run the actor on one (:class:`~tactopt.training.loop.PhaseThreads`).
    callbacks : :class:`TrainingCallback` hooks; one that raises aborts the run (recorded as
        failed, resumable).
    tensorboard : write TensorBoard scalars under ``artifacts_dir/tb``.
    steal : claim the run even if another live worker holds it.
    stepper : what steps the envs: ``batched`` (:mod:`tactopt.envs.batched`, default) or
        ``gym`` (the Gymnasium-Robotics envs); does not change results.
    device : the learner's device, ``auto`` (CUDA when present), ``cpu`` or ``cuda[:N]``
        (:mod:`tactopt.training.device`); not in the run key. Refused (a ``DeviceError``)
        before the run is claimed when this machine lacks it.

    Returns
    -------
    The run's :class:`RunRecord` (``complete``). A complete run is returned untouched.

    Raises
    ------
    RunBusy if a live worker holds the run; whatever the training raised (after recording
    the run as failed).
    """
    dev = resolve_device(device)
    done = claim_run(store, spec, steal=steal)
    if done is not None:
        return done
    try:
        result, artifacts = _train(
            spec,
            store,
            Path(artifacts_dir),
            env_procs,
            torch_threads,
            CallbackList(callbacks),
            tensorboard,
            stepper=stepper,
            device=dev,
        )
    except BaseException as e:
        record_failure(store, spec.key)
        if not isinstance(e, StorageError) and (fault := storage_error(e, artifacts_dir, "artifact folder")):
            raise fault from None  # e.g. TensorBoard's writer
        raise
    store.complete(spec.key, result, artifacts)
    rec = store.get(spec.key)
    CallbackList(callbacks).on_run_end(spec.key, result)
    return rec


def _train(*args, **kwargs) -> tuple[dict, dict]:
    """One run's training, ``RunSession``'s arguments; its result and artifacts (a seam the
    tests replace to kill a worker mid-run)."""
    with RunSession(*args, **kwargs) as run:
        return run.finish(run.loop.learn(run.callbacks()))


class RunSession:
    """One claimed run's training, from its spec to its result: ``with RunSession(...) as run``
    builds the env pool, the agent and the :class:`TrainingLoop` (resumed from the
    checkpoint), ``run.callbacks()`` are the loop's callbacks (the store, TensorBoard, the
    checkpoint, then the user's), ``run.finish(eval_successes)`` saves the policy and returns
    the result and artifacts. Leaving closes the pool and the TensorBoard writer.

    :func:`train_spec` trains one; :func:`tactopt.training.batched.train_specs_batched` runs
    several sessions' loops in lockstep with one learner.
    """

    def __init__(
        self,
        spec,
        store,
        out: Path,
        env_procs,
        torch_threads,
        cb: CallbackList,
        tensorboard: bool,
        stepper="batched",
        device=None,
    ):
        self.spec, self.store, self.out, self.cb = spec, store, Path(out), cb
        self.env_procs, self.torch_threads, self.tensorboard = env_procs, torch_threads, tensorboard
        self.stepper, self.device = stepper, device
        self.pool = self.tb = None

    def __enter__(self) -> RunSession:
        try:
            self._build()
        except BaseException:
            self.__exit__(None, None, None)
            raise
        return self

    def __exit__(self, *exc) -> None:
        try:
            if self.tb is not None:
                self.tb.close()
        finally:
            if self.pool is not None:
                self.pool.close()

    def _build(self) -> None:
        spec, store, out = self.spec, self.store, self.out
        params = spec.params
        if params.get("algo") != ALGO:
            raise ValueError(f"run {spec.key}: params['algo'] is {params.get('algo')!r}, expected {ALGO!r}")
        if params.get("learner", 1) != LEARNER_VERSION:  # runs before the version was recorded: 1
            raise ValueError(
                f"run {spec.key} was started by learner version {params.get('learner', 1)}; this tactopt"
                f" trains version {LEARNER_VERSION} and does not resume it (start a new run)"
            )
        budget = Budget.from_dict(params["budget"])
        args = DDPGHerArgs(**params["args"])
        threads = PhaseThreads(collect=1, learn=int(self.torch_threads or self.env_procs or 1))
        out.mkdir(parents=True, exist_ok=True)
        self.ckpt_path = ckpt_path = out / CHECKPOINT
        for stale in out.glob(f".{CHECKPOINT}.*.tmp"):  # a save cut short by a kill; we hold the claim
            stale.unlink(missing_ok=True)
        streams = Streams.from_seed(int(spec.seed))

        self.pool = pool = make_vec_env(
            spec.task,
            env_config(spec),
            n_envs=budget.episodes_per_cycle,
            procs=self.env_procs,
            touch=params.get("touch", "boolean"),
            max_episode_steps=budget.max_episode_steps,
            stepper=self.stepper,
        )
        T = pool.horizon
        steps_per_cycle = budget.episodes_per_cycle * T
        buffer_size = min(budget.buffer_size, budget.epochs * budget.cycles * steps_per_cycle)
        # a factory: a checkpoint that fails half-way through loading leaves a fresh agent
        new_agent = functools.partial(
            DDPGHer,
            pool.obs_dim,
            pool.goal_dim,
            pool.act_dim,
            T,
            args,
            batch_size=args.batch_size * budget.workers,
            buffer_size=buffer_size,
            reward_fn=pool.compute_reward,
            seed=streams.agent,
            max_u=pool.max_u,
            masked_channels=masked_channels(params),
            replacement=budget.replacement,
            n_bool=bool_entries(params, pool.obs_dim),
            device=self.device or "cpu",
        )
        agent = new_agent()

        start_epoch, env_steps, grad_steps, wall_before = 0, 0, 0, 0.0
        ck = _load_checkpoint(ckpt_path, spec, store)
        if ck is not None:
            try:
                agent.load_state_dict(ck["agent"])
                for name in ("train", "test"):
                    getattr(streams, name).bit_generator.state = ck["streams"][name]
            except (KeyError, TypeError, ValueError, RuntimeError) as e:
                _quarantine(ckpt_path, spec.key, f"does not fit this run ({type(e).__name__}: {e})")
                agent, streams, ck = new_agent(), Streams.from_seed(int(spec.seed)), None
        if ck is not None:
            start_epoch = ck["epoch"] + 1
            env_steps, grad_steps, wall_before = ck["env_steps"], ck["grad_steps"], ck["wall_time"]
            log.info("run %s: resuming after epoch %d from %s", spec.key, ck["epoch"], ckpt_path)
        store.truncate_epochs(spec.key, after=start_epoch - 1)
        self.cb.on_run_start(spec.key, start_epoch, budget.epochs)

        if self.tensorboard:
            self.tb = TensorBoardScalars(out / "tb", purge_step=env_steps + 1 if ck is not None else 0)
        self.loop = TrainingLoop(
            spec, budget, pool, agent, streams, start_epoch, env_steps, grad_steps, wall_before, threads
        )

    def callbacks(self) -> CallbackList:
        """The store first (a checkpoint is trusted only with its epochs logged), then
        TensorBoard, the checkpoint, and the user's callbacks."""
        return CallbackList(
            [
                LogToStore(self.store),
                *([self.tb] if self.tb else []),
                SaveCheckpoint(self.ckpt_path, self.loop),
                *self.cb.callbacks,
            ]
        )

    def finish(self, eval_successes: list[float]) -> tuple[dict, dict]:
        """The run's result and artifacts after its final evaluation; the policy file saved."""
        loop, out, budget = self.loop, self.out, self.loop.budget
        wall = loop.wall_time()
        last = self.store.epochs(self.spec.key)
        result = {
            "final_success": float(np.mean(eval_successes)),
            "eval_successes": eval_successes,
            "eval_episodes": int(budget.eval_episodes),
            "env_steps": int(loop.env_steps),
            "grad_steps": int(loop.grad_steps),
            "wall_time_s": float(wall),
            "epochs": int(budget.epochs),
            "last_test_success": float(last[-1]["test_success"]) if last else None,
            "horizon": int(self.pool.horizon),
        }
        # the policy alone (actor + normalisers), loadable with weights_only=True
        policy = save_policy(loop.agent, self.spec, out / POLICY_FILE)
        artifacts = {
            "checkpoint": str(self.ckpt_path),
            "policy": str(policy),
            **({"tensorboard": str(out / "tb")} if self.tensorboard else {}),
        }
        return result, artifacts


def summarize(metrics: Mapping[str, Any]) -> str:
    """A one-line summary of an epoch's metrics (for progress displays)."""
    return f"success {metrics.get('test_success', float('nan')):.2f}  steps {metrics.get('env_steps', 0):,}"
