"""Evaluators: "evaluate configuration c on task t with seeds S at budget b".

An evaluator turns :class:`EvalRequest` objects into :class:`ConfigResult` objects, one
:class:`SeedResult` per seed (the final success and the 50 post-convergence evaluation
epochs used by the paired t-tests of Sec. IV-D). Every result lives in the store: an
evaluation whose run is already complete is read back, never redone, which is what makes
the pipeline resumable.

Backends (see :data:`EVALUATORS`):

``synthetic``
    :class:`SyntheticEvaluator`, the known-answer landscape of
    :mod:`tactopt.analysis.landscape`. Runs are stored with ``evaluator="synthetic"`` and
    ``params={"synthetic": True, "landscape": <id>, ...}``; per-epoch ``test_success``
    curves are logged like real runs. The landscape's parameters are stored in meta
    namespace ``"landscape"`` under its id.
``rl``
    :class:`RLEvaluator`, real DDPG+HER training through ``tactopt.runner.run_specs``.
``amortized``
    :class:`tactopt.analysis.amortized.AmortizedEvaluator`, the success of one
    configuration-conditioned policy under each configuration, all on the same episodes;
    results stored with ``evaluator="amortized"``, ``fidelity="amortized"`` and their source run.
"""

from __future__ import annotations

import logging
import time
import traceback
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from tactopt.analysis.landscape import COARSE_CHANNELS, SyntheticLandscape
from tactopt.configs import N_A21, config_to_mask, mask_to_config, resolve
from tactopt.envs.tasks import TASKS, task_hand
from tactopt.errors import EvaluationError, InputError, StorageError
from tactopt.hands import Hand, get_hand
from tactopt.store import RunSpec, RunState, Store, StoreError
from tactopt.store.workers import default_worker

#: Keys of the runs this process is computing now (a run it holds but is not computing was
#: left by an evaluation stopped by a storage fault, and is taken over by the next claim).
_COMPUTING: set[str] = set()

log = logging.getLogger(__name__)

#: Epochs of one synthetic run per budget name (the last 50 are the evaluation epochs).
#: Every training budget preset has an entry (a test checks), so ``--budget demo`` is valid
#: with the synthetic evaluator too.
SYNTHETIC_EPOCHS = {"smoke": 60, "demo": 60, "quick": 100, "paper": 250}


@dataclass(frozen=True)
class EvalRequest:
    """Evaluate ``config`` (canonical name) on ``task`` with ``seeds`` at ``budget``.

    With ``source_task``, the policies are trained on ``source_task`` and deployed on
    ``task`` without training (zero-shot transfer, Sec. V-B).
    """

    config: str
    task: str
    seeds: tuple[int, ...]
    budget: str
    source_task: str | None = None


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
    """All seeds of one configuration on one task."""

    config: str
    task: str
    budget: str
    per_seed: tuple[SeedResult, ...] = field(default_factory=tuple)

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


def _canonical(config, task: str | None = None, hand: str | Hand | None = None) -> str:
    """Canonical name of a configuration given by name or mask.

    It is read as ``hand``'s; without one, as ``task``'s hand's (``task`` given), else the
    Shadow Hand's (an A21 mask).
    """
    if hand is None and task is not None:
        # the hand's own names: "A17[Thumb1,...]" is an Allegro/LEAP config (cross-robot runs)
        hand = task_hand(task)
    if isinstance(config, str):
        return resolve(config, hand=hand).name
    return mask_to_config(config, hand).name


def _record_to_seed_result(rec) -> SeedResult:
    res = rec.result or {}
    return SeedResult(
        config=rec.spec.config,
        task=rec.spec.task,
        seed=int(rec.spec.seed),
        final_success=float(res["final_success"]),
        eval_successes=tuple(float(v) for v in res.get("eval_successes", [res["final_success"]])),
        key=rec.key,
    )


class SyntheticEvaluator:
    """Evaluate configurations on a :class:`SyntheticLandscape`, recording runs in ``store``.

    Parameters
    ----------
    store : Store
        Where runs, epochs and the landscape parameters go.
    landscape : SyntheticLandscape, optional
        Defaults to ``SyntheticLandscape(seed=0)``.
    log_epochs : bool
        Log the per-epoch ``test_success`` curve (on by default; learning-curve figures need it).
    on_evaluate : callable, optional
        Called as ``on_evaluate(spec)`` before each run that is actually computed (not read
        back from the store); tests use it to count work or to interrupt.
    wait_s, poll_s : float
        A run another live process is computing (a second pipeline on the same store) is
        waited for, polling every ``poll_s`` seconds, for at most ``wait_s`` seconds.
    hand : str or Hand, optional
        Whose configurations are evaluated (default the Shadow Hand). Another hand needs a
        landscape over its channels (:meth:`SyntheticLandscape.for_hand`, the default for
        it); its runs are stored with ``params["hand"]``, as real runs of that hand are.
    """

    name = "synthetic"
    synthetic = True

    def __init__(
        self,
        store: Store,
        landscape: SyntheticLandscape | None = None,
        log_epochs: bool = True,
        on_evaluate: Callable[[RunSpec], None] | None = None,
        wait_s: float = 600.0,
        poll_s: float = 0.05,
        hand: str | Hand | None = None,
    ):
        self.wait_s = float(wait_s)
        self.poll_s = float(poll_s)
        self.store = store
        self.hand = get_hand(hand)
        if landscape is None:
            landscape = SyntheticLandscape.for_hand(self.hand, 0, self.hand_tasks())
        if landscape.n_channels != self.hand.n_channels:
            raise InputError(
                f"the synthetic landscape has {landscape.n_channels} channels, "
                f"hand {self.hand.name!r} has {self.hand.n_channels}"
            )
        self.landscape = landscape
        self.log_epochs = log_epochs
        self.on_evaluate = on_evaluate
        self.n_computed = 0
        self._meta_done = False

    def spec(self, config: str, task: str, seed: int, budget: str, source_task: str | None = None) -> RunSpec:
        """The run spec of one synthetic evaluation (labelled synthetic in evaluator and params).

        A transfer (``source_task`` set) is simulated on the target task's profile."""
        if budget not in SYNTHETIC_EPOCHS:
            raise InputError(
                f"unknown budget {budget!r} for the synthetic evaluator; "
                f"choose one of {sorted(SYNTHETIC_EPOCHS)}"
            )
        name = _canonical(config, hand=self.hand)
        params = {
            "synthetic": True,
            "landscape": self.landscape.id,
            "landscape_seed": self.landscape.seed,
            "n_epochs": SYNTHETIC_EPOCHS[budget],
        }
        if source_task is not None:
            params["source_task"] = source_task
        if self.hand.name != "shadow":  # as real runs of another hand (Shadow keys unchanged)
            params["hand"] = self.hand.name
        return RunSpec(
            task=task, config=name, seed=int(seed), budget=budget, evaluator="synthetic", params=params
        )

    def hand_tasks(self) -> list[str]:
        """The registered tasks whose robot is this evaluator's hand."""
        return [t.name for t in TASKS.values() if t.hand == self.hand.name]

    def _mask(self, name: str):
        if name in COARSE_CHANNELS and self.hand.name == "shadow":
            return None, COARSE_CHANNELS[name]
        m = config_to_mask(resolve(name, self.hand))
        return m.astype(float), int(m.sum())

    def _claim_or_wait(self, spec: RunSpec):
        """Claim ``spec``'s run for this process, or return its record once another computed it.

        Two pipelines on one store evaluate the same runs: the first to claim a run computes
        it, the other waits for it (polling the store) and reads it back, so nothing is
        computed twice. A run left ``running`` by a dead process on this host is taken over
        (a run this process was interrupted in is released as failed). Returns None once
        claimed; raises :class:`EvaluationError` after waiting ``wait_s`` in vain.
        """
        me = default_worker()
        deadline = time.monotonic() + self.wait_s

        def gone(holder: str | None) -> bool:
            # "synthetic" was the worker name before workers were host:pid; a run held by this
            # very process but not being computed in it was left by an evaluation that a
            # storage fault stopped before it could release the run (see _run_one)
            return holder == "synthetic" or (holder == me and spec.key not in _COMPUTING)

        while True:
            got = self.store.acquire(spec, me, holder_gone=gone)
            if got.claimed:
                if got.record.state is RunState.RUNNING:
                    log.info("run %s: took it over from worker %s", spec.key, got.record.worker)
                return None
            if got.done:
                return got.record
            holder = got.record.worker
            if time.monotonic() >= deadline:
                raise EvaluationError(
                    f"run {spec.key} ({spec.config}/{spec.task}/seed {spec.seed}) is being computed by "
                    f"worker {holder} in store {getattr(self.store, 'path', '')}; waited {self.wait_s:g} s"
                )
            time.sleep(self.poll_s)

    def _run_one(self, spec: RunSpec) -> SeedResult:
        rec = self._claim_or_wait(spec)
        if rec is not None:
            return _record_to_seed_result(rec)
        _COMPUTING.add(spec.key)
        try:
            if self.on_evaluate is not None:
                self.on_evaluate(spec)
            x, n_ch = self._mask(spec.config)
            out = self.landscape.simulate(spec.config, x, n_ch, spec.task, spec.seed, spec.params["n_epochs"])
            if self.log_epochs:
                for e, v in enumerate(out["curve"]):
                    self.store.log_epoch(spec.key, e, {"test_success": v})
            result = {
                "final_success": out["final_success"],
                "eval_successes": out["eval_successes"],
                "synthetic": True,
                "true_success": out["true_success"],
            }
            self.store.complete(spec.key, result, {})
        except BaseException:
            # released as failed: a resumed or concurrent pipeline claims it again. On a full
            # disk the release fails too; the run then stays held by this process, which is
            # gone at the next command and, within this process, not in _COMPUTING: either way
            # the next claim takes it over.
            try:
                self.store.fail(spec.key, traceback.format_exc())
            except (StoreError, StorageError):  # completed elsewhere, or no space to say so
                pass
            raise
        finally:
            _COMPUTING.discard(spec.key)
        self.n_computed += 1
        return _record_to_seed_result(self.store.get(spec.key))

    def evaluate(self, requests: Sequence[EvalRequest]) -> list[ConfigResult]:
        """Evaluate each request (reading completed runs back from the store)."""
        if not self._meta_done:
            self.store.put_meta("landscape", self.landscape.id, self.landscape.to_dict(include_truth=True))
            self._meta_done = True
        out = []
        for r in requests:
            per = tuple(
                self._run_one(self.spec(r.config, r.task, s, r.budget, r.source_task)) for s in r.seeds
            )
            name = _canonical(r.config, hand=self.hand)
            out.append(ConfigResult(config=name, task=r.task, budget=r.budget, per_seed=per))
        return out


class RLEvaluator:
    """Real training through ``tactopt.runner`` (imported lazily, so analysis works without it).

    Parameters
    ----------
    store : Store
    executor : str
        Passed to ``tactopt.runner.run_specs`` (``"pool"``, ``"inline"``, ``"ray"`` ...).
    jobs : int, optional
    progress : bool
    transfer_episodes : int
        Trials per transferred policy (zero-shot requests).
    address : str, optional
        Ray only: ``"auto"`` or ``HOST:PORT`` of a running cluster.
    device, runs_per_gpu : the learners' device and how many runs share a GPU
        (:class:`tactopt.runner.RunOptions`).
    """

    name = "rl"
    synthetic = False

    def __init__(
        self,
        store: Store,
        executor: str = "pool",
        jobs: int | None = None,
        progress: bool = False,
        transfer_episodes: int = 1000,
        address: str | None = None,
        device: str = "auto",
        runs_per_gpu: int = 1,
    ):
        self.store = store
        self.address = address
        self.device, self.runs_per_gpu = device, runs_per_gpu
        self.executor = executor
        self.jobs = jobs
        self.progress = progress
        self.transfer_episodes = transfer_episodes

    def evaluate(self, requests: Sequence[EvalRequest]) -> list[ConfigResult]:
        """Run every (config, seed) not yet complete in one batch, then read all results.

        Transfer requests first train (or read back) their source runs in the same batch,
        then deploy each source policy on the target task (:mod:`tactopt.training.transfer`).
        """
        from tactopt.runner import make_spec, run_specs

        specs = {}
        for r in requests:
            for s in r.seeds:
                t = r.source_task or r.task
                sp = make_spec(t, _canonical(r.config, t), int(s), r.budget)
                specs[sp.key] = sp
        records = run_specs(
            list(specs.values()),
            self.store,
            executor=self.executor,
            jobs=self.jobs,
            address=self.address,
            progress=self.progress,
            device=self.device,
            runs_per_gpu=self.runs_per_gpu,
        )
        failed = [rec for rec in records if rec.state is not RunState.COMPLETE]
        self._raise_if_failed(failed)
        out = []
        for r in requests:
            per = []
            for s in r.seeds:
                rec = self.store.get(
                    make_spec(
                        r.source_task or r.task,
                        _canonical(r.config, r.source_task or r.task),
                        int(s),
                        r.budget,
                    ).key
                )
                if r.source_task is not None:
                    from tactopt.training.transfer import run_zero_shot

                    rec = run_zero_shot(self.store, rec.key, r.task, episodes=self.transfer_episodes)
                    self._raise_if_failed([rec] if rec.state is not RunState.COMPLETE else [])
                per.append(_record_to_seed_result(rec))
            name = _canonical(r.config, r.source_task or r.task)
            out.append(ConfigResult(config=name, task=r.task, budget=r.budget, per_seed=tuple(per)))
        return out

    @staticmethod
    def _raise_if_failed(failed) -> None:
        if failed:
            msg = "; ".join(
                f"{f.spec.config}/{f.spec.task}/seed {f.spec.seed}: {f.error}" for f in failed[:5]
            )
            raise EvaluationError(f"{len(failed)} run(s) did not complete: {msg}")


def evaluate_config(
    evaluator: Evaluator, config, task: str, seeds: Sequence[int], budget: str
) -> ConfigResult:
    """Evaluate configuration ``config`` (name or A21 mask) on ``task`` with ``seeds`` at ``budget``.

    An evaluator with a ``hand`` (the synthetic one of another hand) reads ``config`` as that hand's.
    """
    name = _canonical(config, hand=getattr(evaluator, "hand", None))
    (res,) = evaluator.evaluate([EvalRequest(name, task, tuple(int(s) for s in seeds), budget)])
    return res


#: Evaluator names accepted by :func:`make_evaluator`.
EVALUATORS = ("synthetic", "rl", "amortized")


__all__ = [
    "EvalRequest",
    "SeedResult",
    "ConfigResult",
    "Evaluator",
    "EvaluationError",
    "SyntheticEvaluator",
    "RLEvaluator",
    "EVALUATORS",
    "evaluate_config",
    "SYNTHETIC_EPOCHS",
    "N_A21",
]
