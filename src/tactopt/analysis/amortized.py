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
import os
import traceback
from collections.abc import Sequence

import numpy as np

from tactopt.analysis.evaluators import (
    ConfigResult,
    EvalRequest,
    EvaluationError,
    Evaluator,
    SeedResult,
    _canonical,
)
from tactopt.conditioning import ConditionedConfig, MaskDistribution, mask_observation, presence
from tactopt.configs import resolve
from tactopt.errors import InputError
from tactopt.store import RunRecord, RunSpec, RunState, Store

log = logging.getLogger(__name__)

EVALUATOR = "amortized"
FIDELITY = "amortized"
#: Episodes per configuration. At a success rate near 0.5 the standard error of 100
#: independent episodes is 0.05; paired differences between configurations (same episode
#: seeds) are tighter. Not yet chosen from a measured noise analysis of conditioned runs.
DEFAULT_EPISODES = 100
#: Base reset seed of the evaluation episodes (training draws its reset seeds at random
#: from [0, 2^31), so this block is as likely to overlap them as any other).
EPISODE_SEED = 2**30
N_BLOCKS = 50


class SourceRunError(InputError):
    """The conditioned source run is missing, incomplete, not conditioned or without its policy."""


def check_source(store: Store, key: str) -> RunRecord:
    """The complete, configuration-conditioned run ``key`` whose checkpoint is on this machine."""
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


def amortized_spec(source: RunRecord, config: str, episodes: int, episode_seed: int) -> RunSpec:
    """The spec of the amortized evaluation of ``config`` on ``source``'s conditioned policy."""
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


def _blocks(success: np.ndarray) -> list[float]:
    """The episodes' successes in :data:`N_BLOCKS` consecutive blocks (block ``k`` holds the same
    episode seeds for every configuration, so block-paired t-tests pair the same episodes)."""
    return [float(b) for b in success.reshape(N_BLOCKS, -1).mean(axis=1)]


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
    executor, jobs, progress, address : how source runs are trained (as for ``RLEvaluator``).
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
        self.conditioned = ConditionedConfig(resolve(base), mask_dist)  # validates
        self.base = self.conditioned.base
        self.mask_dist = mask_dist
        self.episodes, self.episode_seed = int(episodes), int(episode_seed)
        self.fallback = fallback
        self.executor, self.jobs, self.progress, self.address = executor, jobs, progress, address
        self.procs = procs
        self.n_computed = 0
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
        """Whether ``config`` is a subset of the base (and not a transfer request)."""
        if source_task is not None:
            return False
        try:
            presence(self.base, _canonical(config))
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
                presence(self.base, _canonical(c))  # raises, naming the configuration
        if self.source is not None and task is not None and task != self.source.spec.task:
            raise InputError(
                f"task {task!r}: source run {self.source.key} was trained on {self.source.spec.task!r}"
            )

    # -- sources ---------------------------------------------------------------------------

    def _source_spec(self, task: str, seed: int, budget: str) -> RunSpec:
        from tactopt.runner import make_spec

        return make_spec(task, self.base.name, int(seed), budget, conditioning=self.mask_dist)

    def _sources(self, wanted: set[tuple[str, int, str]]) -> dict[tuple[str, int, str], RunRecord]:
        """The complete conditioned run of each (task, seed, budget), trained where missing."""
        if self.source is not None:
            return {w: self.source for w in wanted}
        from tactopt.runner import run_specs

        specs = {w: self._source_spec(*w) for w in sorted(wanted)}
        todo = [
            s
            for s in specs.values()
            if (r := self.store.get(s.key)) is None or r.state is not RunState.COMPLETE
        ]
        if todo:
            run_specs(
                todo,
                self.store,
                executor=self.executor,
                jobs=self.jobs,
                address=self.address,
                progress=self.progress,
            )
        out, failed = {}, []
        for w, s in specs.items():
            rec = self.store.get(s.key)
            if rec is None or rec.state is not RunState.COMPLETE:
                failed.append(f"{s.task}/{s.config}/seed {s.seed}: {getattr(rec, 'error', None)}")
            else:
                out[w] = rec
        if failed:
            raise EvaluationError(
                f"{len(failed)} conditioned run(s) did not complete: {'; '.join(failed[:5])}"
            )
        return out

    def _policy(self, source: RunRecord):
        if source.key not in self._policies:
            from tactopt.training import load_policy

            self._policies[source.key] = load_policy(source.artifacts["checkpoint"])
        return self._policies[source.key]

    def _masked_policy(self, source: RunRecord, present: np.ndarray):
        """The conditioned policy told that exactly ``present`` channels exist.

        The pool's envs show every base channel (the fixed full subset); this re-masks their
        observation with :func:`~tactopt.conditioning.mask_observation`, the function the
        env wrapper applies, so the policy's input is exactly that of an env fixed to the
        configuration, and one pool serves every configuration (no env rebuilt for each).
        """
        policy, n = self._policy(source), self.base.n_channels

        def act(o, g):
            o = np.array(o, copy=True)
            o[..., -2 * n :] = mask_observation(o[..., -2 * n : -n], present)
            return policy(o, g)

        return act

    def _pool(self, source: RunRecord):
        from tactopt.training.evaluate import make_vec_env

        horizon = source.spec.params.get("budget", {}).get("max_episode_steps")
        touch = source.spec.params.get("touch", "boolean")
        key = (source.spec.task, touch, horizon)
        if key not in self._pools:
            self._pools[key] = make_vec_env(
                source.spec.task,
                ConditionedConfig.fixed(self.base, self.base),
                n_envs=min(10, self.episodes),
                procs=self.procs or min(2, os.cpu_count() or 1),
                touch=touch,
                max_episode_steps=horizon,
            )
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
        """The amortized result of ``config`` on ``source`` (computed once, then read back)."""
        from tactopt.training.evaluate import evaluate_policy, standard_error

        name = _canonical(config)
        presence(self.base, name)  # a subset of the base, or an InputError naming it
        spec = amortized_spec(source, name, self.episodes, self.episode_seed)
        rec = self.store.get(spec.key)
        if rec is not None and rec.state is RunState.COMPLETE:
            return rec
        self.store.submit(spec)
        self.store.claim(spec.key, f"{EVALUATOR}:{os.getpid()}", steal=True)
        try:
            success = evaluate_policy(
                self._masked_policy(source, presence(self.base, name)),
                episodes=self.episodes,
                seed=self.episode_seed,
                pool=self._pool(source),
            )
            result = {
                "final_success": float(success.mean()),
                "stderr": standard_error(success),
                "successes": [float(s) for s in success],
                "eval_successes": _blocks(success),
                "episodes": int(self.episodes),
                "episode_seed": int(self.episode_seed),
                "fidelity": FIDELITY,
                "source_key": source.key,
            }
            self.store.complete(spec.key, result, {"source_checkpoint": source.artifacts["checkpoint"]})
            self.n_computed += 1
        except Exception:
            self.store.fail(spec.key, traceback.format_exc())
            raise
        return self.store.get(spec.key)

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
            presence(self.base, _canonical(r.config))  # raises, naming the configuration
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
            done[i] = ConfigResult(_canonical(r.config), r.task, r.budget, tuple(per))
        if other:
            for i, res in zip(other, self.fallback.evaluate([requests[i] for i in other])):
                done[i] = res
        return [done[i] for i in range(len(requests))]
