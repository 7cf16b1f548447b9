"""The SYNTHETIC evaluator: configurations scored on a known-answer landscape
(:mod:`tactopt.analysis.landscape`), recorded in the store like real runs.
"""

from __future__ import annotations

import logging
import time
import traceback
from collections.abc import Callable, Sequence

from tactopt.analysis.evaluators.base import (
    COMPUTING,
    ConfigResult,
    EvalRequest,
    SeedResult,
    config_name,
    seed_result,
)
from tactopt.analysis.landscape import COARSE_CHANNELS, SyntheticLandscape
from tactopt.configs import Config, config_to_mask
from tactopt.envs.tasks import TASKS
from tactopt.errors import EvaluationError, InputError, StorageError
from tactopt.hands import Hand, get_hand
from tactopt.store import RunSpec, RunState, Store, StoreError
from tactopt.store.workers import default_worker
from tactopt.training.budget import Budget

log = logging.getLogger(__name__)


#: Epochs of one synthetic run per budget name (the last 50 are the evaluation epochs).
#: Every training budget preset has an entry (a test checks), so ``--budget demo`` is valid
#: with the synthetic evaluator too.
SYNTHETIC_EPOCHS = {"smoke": 60, "demo": 60, "quick": 100, "paper": 250}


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

    def spec(
        self, config: str, task: str, seed: int, budget: str | Budget, source_task: str | None = None
    ) -> RunSpec:
        """The run spec of one synthetic evaluation (labelled synthetic in evaluator and params).

        A transfer (``source_task`` set) is simulated on the target task's profile."""
        budget = budget.name if isinstance(budget, Budget) else budget
        if budget not in SYNTHETIC_EPOCHS:
            raise InputError(
                f"unknown budget {budget!r} for the synthetic evaluator; "
                f"choose one of {sorted(SYNTHETIC_EPOCHS)}"
            )
        name = config_name(config, hand=self.hand)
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

    def _mask(self, config: Config):
        if config.name in COARSE_CHANNELS and self.hand.name == "shadow":
            return None, COARSE_CHANNELS[config.name]
        m = config_to_mask(config)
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
            return holder == "synthetic" or (holder == me and spec.key not in COMPUTING)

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

    def _run_one(self, spec: RunSpec, config: Config) -> SeedResult:
        """``spec``'s result; ``config`` is its configuration (the request's, not re-read)."""
        rec = self._claim_or_wait(spec)
        if rec is not None:
            return seed_result(rec)
        COMPUTING.add(spec.key)
        try:
            if self.on_evaluate is not None:
                self.on_evaluate(spec)
            x, n_ch = self._mask(config)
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
            # gone at the next command and, within this process, not in COMPUTING: either way
            # the next claim takes it over.
            try:
                self.store.fail(spec.key, traceback.format_exc())
            except (StoreError, StorageError):  # completed elsewhere, or no space to say so
                pass
            raise
        finally:
            COMPUTING.discard(spec.key)
        self.n_computed += 1
        return seed_result(self.store.get(spec.key))

    def evaluate(self, requests: Sequence[EvalRequest]) -> list[ConfigResult]:
        """Evaluate each request (reading completed runs back from the store)."""
        if not self._meta_done:
            self.store.put_meta("landscape", self.landscape.id, self.landscape.to_dict(include_truth=True))
            self._meta_done = True
        out = []
        for r in requests:
            per = tuple(
                self._run_one(self.spec(r.config, r.task, s, r.budget, r.source_task), r.config)
                for s in r.seeds
            )
            out.append(ConfigResult(config=r.config.name, task=r.task, budget=r.budget, per_seed=per))
        return out
