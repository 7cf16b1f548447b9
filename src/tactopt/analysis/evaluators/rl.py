"""The RL evaluator: each configuration trained for real (DDPG+HER through
:func:`tactopt.runner.run_specs`), one run a seed.
"""

from __future__ import annotations

from collections.abc import Sequence

import tactopt.runner as runner  # its module attributes: a test or a plug-in may replace run_specs
from tactopt.analysis.evaluators.base import ConfigResult, EvalRequest, seed_result
from tactopt.errors import EvaluationError
from tactopt.store import RunState, Store
from tactopt.training.transfer import run_zero_shot


class RLEvaluator:
    """Real training through ``tactopt.runner``.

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
        specs = {}
        for r in requests:
            for s in r.seeds:
                t = r.source_task or r.task
                sp = runner.make_spec(t, r.config, int(s), r.budget)
                specs[sp.key] = sp
        records = runner.run_specs(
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
                    runner.make_spec(r.source_task or r.task, r.config, int(s), r.budget).key
                )
                if r.source_task is not None:
                    rec = run_zero_shot(self.store, rec.key, r.task, episodes=self.transfer_episodes)
                    self._raise_if_failed([rec] if rec.state is not RunState.COMPLETE else [])
                per.append(seed_result(rec))
            out.append(ConfigResult(config=r.config.name, task=r.task, budget=r.budget, per_seed=tuple(per)))
        return out

    @staticmethod
    def _raise_if_failed(failed) -> None:
        if failed:
            msg = "; ".join(
                f"{f.spec.config}/{f.spec.task}/seed {f.spec.seed}: {f.error}" for f in failed[:5]
            )
            raise EvaluationError(f"{len(failed)} run(s) did not complete: {msg}")
