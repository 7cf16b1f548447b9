"""The amortized evaluator: a configuration's success from one configuration-conditioned policy.

One conditioned run (:mod:`tactopt.conditioning`, ``tactopt train --conditioned``) learns a
policy for every subset of a base configuration. The *amortized* success of a configuration
``c`` is that policy's success with exactly ``c``'s channels present, over ``episodes``
deterministic episodes (:func:`tactopt.training.evaluate.evaluate_policy`). Every
configuration is evaluated on the same episode seeds (``episode_seed + i``: common random
numbers), so differences between configurations are paired episode by episode.

What it measures, honestly: how much a policy trained to use any subset of the base's
channels gains from having ``c``'s; not what a policy trained with ``c`` alone would reach
(the paper's retraining). The paper's "detrimental" sensors are a learning effect that a
conditioned policy cannot show. The stored result says so: ``fidelity = "amortized"``.

Each evaluation is a run of its own in the store (``evaluator = "amortized"``), keyed by the
configuration, the source run's key, the number of episodes and the episode seed, so it is
computed once and read back after. Its ``result`` holds ``final_success`` (the mean),
``stderr`` (its standard error), ``successes`` (per episode), ``eval_successes`` (the
episodes in 50 consecutive blocks, like training's 50 evaluation epochs; the t-tests then
pair the same episodes across configurations), ``fidelity`` and ``source_key``. The number
of episodes is therefore a multiple of 50.
"""

from __future__ import annotations

import logging
from collections.abc import Sequence

import tactopt.runner as runner  # its module attributes: a test or a plug-in may replace run_specs
from tactopt.analysis.evaluators.base import (
    ConfigResult,
    EvalRequest,
    Evaluator,
    SeedResult,
    as_config,
)
from tactopt.conditioning import ConditionedConfig, MaskDistribution, presence
from tactopt.configs import Config
from tactopt.errors import EvaluationError, InputError

# SourceRunError and check_source live in the runner, whose `evaluate` jobs check the source
# too; imported here for this module's users
from tactopt.runner.jobs import (  # noqa: F401
    SourceRunError,
    check_source,
    evaluate_spec,
    evaluation_pool,
)
from tactopt.runner.options import RunOptions
from tactopt.store import RunRecord, RunSpec, RunState, Store
from tactopt.store.workers import worker_is_dead
from tactopt.training import load_policy

log = logging.getLogger(__name__)

EVALUATOR = "amortized"
FIDELITY = "amortized"
#: Episodes per configuration. At a success rate near 0.5 the standard error of 100
#: independent episodes is 0.05; paired differences between configurations (same episode
#: seeds) are tighter. Measured on two conditioned quick runs (benchmarks/results/
#: conditioned.json, "noise"): at 100 episodes a paired difference has a standard error of
#: 0.037-0.040 (0.065-0.067 unpaired); 0.02 would need about 350-410 episodes. 100 is kept so
#: `make demo` fits its hour; pass more for finer differences.
DEFAULT_EPISODES = 100
#: Base reset seed of the evaluation episodes (training draws its reset seeds at random
#: from [0, 2^31), so this block is as likely to overlap them as any other).
EPISODE_SEED = 2**30
N_BLOCKS = 50


def amortized_spec(source: RunRecord, config: str, episodes: int, episode_seed: int) -> RunSpec:
    """The spec of the amortized evaluation of ``config`` on ``source``'s conditioned policy.

    An ``evaluate`` job (:mod:`tactopt.runner.jobs`): any executor runs it with
    ``tactopt.runner.run_specs``, into the same store as training runs.
    """
    return RunSpec(
        task=source.spec.task,
        config=config,
        seed=int(source.spec.seed),
        budget=source.spec.budget,
        evaluator=EVALUATOR,
        params={
            "fidelity": FIDELITY,
            "source_key": source.key,
            "base": source.spec.config,
            "episodes": int(episodes),
            "episode_seed": int(episode_seed),
        },
    )


class AmortizedEvaluator:
    """Evaluate configurations on configuration-conditioned policies (see the module docstring).

    Parameters
    ----------
    store : Store
        Holds the conditioned source runs and every amortized result.
    base : str
        The conditioned runs' base configuration (default ``A21``): requests for its subsets
        are amortized.
    mask_dist : str or MaskDistribution
        The subset distribution the source runs train with (``keep-p``, ``uniform``, ``list:...``).
    episodes : int
        Episodes per configuration (and per source seed); a positive multiple of 50.
    episode_seed : int
        Base reset seed of those episodes (the same for every configuration).
    source : str, optional
        Key of one complete conditioned run to evaluate on (its task, seed, budget and base).
        Without it, a conditioned run per (task, seed, budget) of the requests is trained
        through ``tactopt.runner`` (or read back) first.
    fallback : Evaluator, optional
        Evaluates requests that cannot be amortized (a configuration outside ``base``, such
        as the paper's A92..A29; a zero-shot transfer) by its own means, e.g. an
        :class:`~tactopt.analysis.evaluators.RLEvaluator` that retrains. Without it such a
        request is an :class:`~tactopt.errors.InputError`.
    executor, jobs, progress, address, device, runs_per_gpu : how source runs are trained
        (:class:`~tactopt.runner.RunOptions`).
    procs : env processes per evaluation (default: up to 2 cores); does not change results.

    Raises
    ------
    MaskDistributionError
        ``mask_dist`` cannot be sampled over ``base``.
    SourceRunError
        ``source`` is missing, incomplete, not conditioned or has no checkpoint here.
    """

    name = EVALUATOR
    synthetic = False

    def __init__(
        self,
        store: Store,
        base: str = "A21",
        mask_dist: str | MaskDistribution = "keep-p",
        episodes: int = DEFAULT_EPISODES,
        episode_seed: int = EPISODE_SEED,
        source: str | None = None,
        fallback: Evaluator | None = None,
        executor: str = "pool",
        jobs: int | None = None,
        progress: bool = False,
        address: str | None = None,
        procs: int | None = None,
        device: str = "auto",
        runs_per_gpu: int = 1,
    ):
        if (
            not isinstance(episodes, int)
            or isinstance(episodes, bool)
            or episodes < N_BLOCKS
            or episodes % N_BLOCKS
        ):
            # the t-tests (Sec. IV-D) pair 50 blocks of each configuration with 50 of another
            raise InputError(
                f"amortized episodes must be a positive multiple of {N_BLOCKS}, got {episodes!r}"
            )
        if not isinstance(episode_seed, int) or episode_seed < 0:
            raise InputError(f"episode seed must be a non-negative integer, got {episode_seed!r}")
        self.store = store
        self.source = check_source(store, source) if source is not None else None
        if self.source is not None:
            base = self.source.spec.config
            mask_dist = MaskDistribution.from_dict(self.source.spec.params["conditioning"])
        elif not isinstance(mask_dist, MaskDistribution):
            mask_dist = MaskDistribution.parse(str(mask_dist))
        self.conditioned = ConditionedConfig(base, mask_dist)  # reads and validates the base
        self.base = self.conditioned.base
        self.mask_dist = mask_dist
        self.episodes, self.episode_seed = int(episodes), int(episode_seed)
        self.fallback = fallback
        # how source runs train, checked now (a bad device is refused before anything runs)
        self.run_options = RunOptions(
            executor=executor,
            jobs=jobs,
            address=address,
            progress=progress,
            device=device,
            runs_per_gpu=runs_per_gpu,
        )
        self.procs = procs
        self.n_computed = 0
        self.poll_s = 10.0  # how often a rerun looks whether another process finished a source run
        self.stall_s = 1800.0  # ... and how long it waits for one that records no epoch
        self._policies: dict[str, object] = {}
        self._pools: dict[tuple, object] = {}

    @property
    def id_params(self) -> dict:
        """What changes this evaluator's results (for pipeline ids)."""
        return {
            "base": self.base.name,
            "mask_dist": self.mask_dist.to_dict(),
            "episodes": self.episodes,
            "episode_seed": self.episode_seed,
            "source": self.source.key if self.source is not None else None,
        }

    def amortizable(self, config, source_task: str | None = None) -> bool:
        """Whether ``config`` is a subset of the base (and not a transfer request).

        A :class:`Config` of another hand never is, even where its name reads as one of the
        base's (the Allegro's ``A0`` is not the Shadow Hand's: the cross-robot stage's runs
        go to the fallback)."""
        if source_task is not None:
            return False
        if isinstance(config, Config) and config.hand != self.base.hand:
            return False
        try:
            presence(self.base, as_config(config, hand=self.base.hand))
        except InputError:
            return False
        return True

    def check(self, configs: Sequence[str], task: str | None = None) -> None:
        """Raise :class:`InputError` for a configuration (or task) this evaluator cannot answer.

        Call it before anything is written: without a fallback every configuration must be
        a subset of the base, and with a ``source`` the task must be the source's.
        """
        for c in configs:
            if self.fallback is None:
                presence(self.base, as_config(c, hand=self.base.hand))  # raises, naming the configuration
        if self.source is not None and task is not None and task != self.source.spec.task:
            raise InputError(
                f"task {task!r}: source run {self.source.key} was trained on {self.source.spec.task!r}"
            )

    # -- sources ---------------------------------------------------------------------------

    def _source_spec(self, task: str, seed: int, budget: str) -> RunSpec:
        # the resolved base and distribution, not their names: nothing is parsed again
        return runner.make_spec(task, self.base, int(seed), budget, conditioning=self.mask_dist)

    def _sources(self, wanted: set[tuple[str, int, str]]) -> dict[tuple[str, int, str], RunRecord]:
        """The complete conditioned run of each (task, seed, budget), trained where missing."""
        if self.source is not None:
            return {w: self.source for w in wanted}
        specs = {w: self._source_spec(*w) for w in sorted(wanted)}
        todo = [
            s
            for s in specs.values()
            if (r := self.store.get(s.key)) is None or r.state is not RunState.COMPLETE
        ]
        if todo:
            runner.run_specs(
                todo,
                self.store,
                self.run_options,
            )
        self._wait_for_others([s for s in specs.values()])
        out, failed = {}, []
        for w, s in specs.items():
            rec = self.store.get(s.key)
            if rec is None or rec.state is not RunState.COMPLETE:
                why = getattr(rec, "error", None) or (
                    f"{rec.state.value} (worker {rec.worker})" if rec is not None else "not in the store"
                )
                failed.append(f"{s.task}/{s.config}/seed {s.seed}: {why}")
            else:
                out[w] = rec
        if failed:
            raise EvaluationError(
                f"{len(failed)} conditioned run(s) did not complete: {'; '.join(failed[:5])}"
            )
        return out

    def _wait_for_others(self, specs: Sequence[RunSpec]) -> None:
        """Wait while another live process trains one of ``specs`` (e.g. the worker of an
        earlier, interrupted call that outlived it); take the run over if that process ends.

        A conditioned run takes most of a pipeline's time, so waiting is what a rerun should do
        (the other process's result is read back, nothing is trained twice).
        """
        import time

        told: set[str] = set()
        seen: dict[str, tuple[int, float]] = {}  # key -> (epochs recorded, when that changed)
        while True:
            busy = [
                s for s in specs if (r := self.store.get(s.key)) is not None and r.state is RunState.RUNNING
            ]
            if not busy:
                return
            dead = [s for s in busy if worker_is_dead(self.store.get(s.key).worker)]
            if dead:  # its holder ended meanwhile: train it here, from its checkpoint
                runner.run_specs(
                    dead,
                    self.store,
                    self.run_options,
                )
                continue
            now = time.monotonic()
            for s in busy:
                n = len(self.store.epochs(s.key))
                if seen.get(s.key, (None,))[0] != n:
                    seen[s.key] = (n, now)
                elif now - seen[s.key][1] > self.stall_s:  # e.g. a worker of another host that died
                    raise EvaluationError(
                        f"conditioned run {s.key} ({s.task}/{s.config}/seed {s.seed}) is held by worker "
                        f"{self.store.get(s.key).worker}, which recorded no epoch for {self.stall_s:g} s; "
                        "if that process is gone, rerun on its host (a run held by an ended process of "
                        "the same host is taken over and resumes from its checkpoint)"
                    )
                if s.key not in told:
                    told.add(s.key)
                    log.warning(
                        "conditioned run %s (%s/%s/seed %d) is being trained by worker %s; waiting for it",
                        s.key,
                        s.task,
                        s.config,
                        s.seed,
                        self.store.get(s.key).worker,
                    )
            time.sleep(self.poll_s)

    def _policy(self, source: RunRecord):
        if source.key not in self._policies:
            self._policies[source.key] = load_policy(source.artifacts["checkpoint"])
        return self._policies[source.key]

    def _pool(self, source: RunRecord):
        horizon = source.spec.params.get("budget", {}).get("max_episode_steps")
        touch = source.spec.params.get("touch", "boolean")
        key = (source.spec.task, touch, horizon)
        if key not in self._pools:
            self._pools[key] = evaluation_pool(source, self.episodes, procs=self.procs)
        return self._pools[key]

    def close(self) -> None:
        """Close the env pools kept between evaluations."""
        for p in self._pools.values():
            p.close()
        self._pools.clear()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    # -- one amortized evaluation ------------------------------------------------------------

    def evaluate_one(self, source: RunRecord, config: str) -> RunRecord:
        """The amortized result of ``config`` on ``source`` (computed once, then read back).

        The runner's ``evaluate`` job (:func:`tactopt.runner.jobs.evaluate_spec`) computes it,
        in this process, with this evaluator's loaded policy and env pool kept between
        configurations.
        """
        config = as_config(config, hand=self.base.hand)
        presence(self.base, config)  # a subset of the base, or an InputError naming it
        spec = amortized_spec(source, config.name, self.episodes, self.episode_seed)
        rec = self.store.get(spec.key)
        if rec is not None and rec.state is RunState.COMPLETE:
            return rec
        rec = evaluate_spec(
            spec, self.store, policy=self._policy(source), pool=self._pool(source), steal=True
        )
        self.n_computed += 1
        return rec

    def evaluate(self, requests: Sequence[EvalRequest]) -> list[ConfigResult]:
        """Amortize every request on a subset of the base; pass the others to ``fallback``."""
        requests = list(requests)
        amort = [i for i, r in enumerate(requests) if self.amortizable(r.config, r.source_task)]
        other = [i for i in range(len(requests)) if i not in set(amort)]
        if other and self.fallback is None:
            r = requests[other[0]]
            if r.source_task is not None:
                raise InputError(
                    f"the amortized evaluator has no zero-shot transfer ({r.source_task} -> {r.task})"
                )
            presence(self.base, r.config)  # raises, naming the configuration
        for i in amort:
            self.check([requests[i].config], requests[i].task)

        def seeds_of(r: EvalRequest) -> tuple[int, ...]:
            return (
                (int(self.source.spec.seed),) if self.source is not None else tuple(int(s) for s in r.seeds)
            )

        sources = self._sources(
            {(requests[i].task, s, requests[i].budget) for i in amort for s in seeds_of(requests[i])}
        )
        done: dict[int, ConfigResult] = {}
        for i in amort:
            r = requests[i]
            per = []
            for s in seeds_of(r):
                rec = self.evaluate_one(sources[(r.task, s, r.budget)], r.config)
                res = rec.result
                per.append(
                    SeedResult(
                        config=rec.spec.config,
                        task=rec.spec.task,
                        seed=int(rec.spec.seed),
                        final_success=float(res["final_success"]),
                        eval_successes=tuple(float(v) for v in res["eval_successes"]),
                        key=rec.key,
                    )
                )
            done[i] = ConfigResult(r.config.name, r.task, r.budget, tuple(per))
        if other:
            for i, res in zip(other, self.fallback.evaluate([requests[i] for i in other])):
                done[i] = res
        return [done[i] for i in range(len(requests))]
