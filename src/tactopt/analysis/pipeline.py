"""The two-stage selection pipeline, end to end, resumable (the ask/tell file helpers:
:mod:`tactopt.analysis.asktell`).

:func:`run_pipeline` runs, in order (every evaluation goes through the store, so a restart
redoes nothing that completed; the design chosen so far is kept in store meta
``("pipeline_state", <id>)`` and replayed):

1. **stage 1** (Sec. IV-A): A92, A62, A39, A29, A21, A0 on ``task``; ``P = S / S_max`` (Eq. 1).
2. **stage 2** (Sec. IV-B): the sampling strategy's initial design and acquisitions.
3. **importance** (Sec. IV-C, Eq. 4): Lasso on every A21 subset measured on ``task``
   (A21, A0 and the design: the paper's A21, A0, B1-B10, C1-C10).
4. **verification groups** D1..D6 (Sec. V-A), evaluated with A92, A21, A0 on ``verify_tasks``;
   with ``transfer``, the same configurations trained on a source task are deployed on a new
   object without training (zero-shot, Sec. V-B).
5. **statistics** (Sec. IV-D): paired t-tests A92 vs A21, A21 vs D1, D1 vs D6 per task.
6. **cost gap** (Sec. VI-G) on ``task``, with a recommendation only when
   :func:`~tactopt.analysis.signal.assess_signal` finds that the data separate
   configurations (``signal`` in the result says why or why not).

The final result is stored with ``store.put_meta("pipeline", <id>, result)``.

The stages are objects of :mod:`tactopt.analysis.stages`, run by
:class:`Pipeline` from a validated :class:`PipelineConfig` (parsed once); :func:`run_pipeline`
is the keyword-argument entry point over them::

    cfg = PipelineConfig(task="block", budget="smoke", seeds=(0, 1, 2), evaluator="synthetic")
    run = Pipeline(store, cfg).run()             # resumable: rerun after an interruption
    run.result                                   # tactopt.analysis.result.PipelineResult

The pipeline keeps its stages' state (what the store cannot give back: the design asked so
far and the strategy's ``state_dict``) in store meta ``("pipeline_state", <id>)``. The
stored result is a :class:`tactopt.analysis.result.PipelineResult` (schema
``tactopt.pipeline/3``; the fields, their fidelity and the migration of older results are
documented there).
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import logging
import time
from collections.abc import Mapping
from dataclasses import dataclass, field, fields
from datetime import UTC, datetime
from typing import Any

from tactopt.analysis import paper as paper_method
from tactopt.analysis.costgap import CostGap, CostModel
from tactopt.analysis.crossrobot import FOUR_FINGER_CHANNELS, hand_task
from tactopt.analysis.designs import b_design
from tactopt.analysis.evaluators import EVALUATORS, SYNTHETIC_EPOCHS, Evaluator, make_evaluator
from tactopt.analysis.importance import LassoImportance
from tactopt.analysis.landscape import SyntheticLandscape
from tactopt.analysis.multifidelity import MIN_LOW_CONFIGS
from tactopt.analysis.result import PipelineResult, Provenance, _dump
from tactopt.analysis.stages import (
    CoarsePruning,
    CostGapStage,
    CrossRobotStage,
    Design,
    ImportanceStage,
    PipelineContext,
    ProgressFn,
    Retrain,
    Statistics,
    Transfer,
    Verification,
    hand_comparisons,
    n_amortized_configs,
)
from tactopt.analysis.strategies import (
    DEFAULT_STRATEGY,
    STRATEGIES,
    UNREGISTERED,
    Strategy,
    make_strategy,
    runs_plan,
)
from tactopt.conditioning import ConditionedConfig, MaskDistribution
from tactopt.configs import ConfigError, canonical_name
from tactopt.envs.tasks import task_hand
from tactopt.errors import FieldError, InputError
from tactopt.hands import get_hand
from tactopt.method import Method, parse_method
from tactopt.runner import Executor, RunOptions
from tactopt.store import Store
from tactopt.training.budget import BUDGETS
from tactopt.version import __version__

log = logging.getLogger(__name__)

DEFAULT_MAX_EVALS = 24
STAGE1_CONFIGS = ("A92", "A62", "A39", "A29", "A21", "A0")
VERIFY_TASKS = ("block", "egg", "pen")
VERIFY_BASELINES = ("A92", "A21", "A0")
#: Version of the ``pipeline_state`` meta layout (1: before stages had a state_dict).
STATE_VERSION = 2


class PipelineConfigError(FieldError):
    """An invalid pipeline setting; the message starts with the field's name (and the value
    given, where ``value`` is: ``"retrains 2: needs ..."``)."""


@dataclass(frozen=True)
class PipelineConfig:
    """Every setting of a pipeline, validated once (see :func:`run_pipeline`'s parameters).

    ``method="paper"`` fixes ``strategy``, ``max_evals`` and ``alpha`` to Sec. IV's values
    (a ``strategy``, ``max_evals`` or ``runs_budget`` given is refused). Every rule of a
    pipeline's settings is here, once: the CLI only splits its options' lists and maps a
    field's error to its option.
    ``evaluator_params`` and ``pipeline_key`` do not enter :meth:`pipeline_id` unless the
    evaluator says they change results (its ``id_params``).
    """

    task: str = "block"
    budget: str = "quick"
    evaluator: str = "synthetic"
    seeds: tuple[int, ...] = (0, 1, 2)
    #: None: ``budget`` with a ``runs_budget``, else DEFAULT_STRATEGY (``paper``: Sec. IV-B's)
    strategy: str | None = None
    #: None: DEFAULT_MAX_EVALS (``paper``: B1..B10 and at most C10)
    max_evals: int | None = None
    batch_size: int = 1
    #: None: the hand's default (:meth:`hand_defaults`); so is None for the two below
    verify_tasks: tuple[str, ...] | None = None
    transfer: tuple[tuple[str, str], ...] = ()
    landscape: int | None = None  # seed of the synthetic landscape
    cost_model: CostModel | None = None
    alpha: float = 0.001
    n_bootstrap: int = 200
    random_state: int = 0
    strategy_params: Mapping[str, Any] = field(default_factory=dict)
    evaluator_params: Mapping[str, Any] = field(default_factory=dict)
    method: Method = Method.default
    stage1_configs: tuple[str, ...] | None = None
    verify_baselines: tuple[str, ...] | None = None
    pipeline_key: str | None = None
    #: stage 2's budget in training runs (issue 14): the strategy decides configurations and
    #: seeds per configuration (:func:`~tactopt.analysis.strategies.runs_plan`); excludes max_evals
    runs_budget: int | None = None
    #: hands of the cross-robot stage (Sec. V-C), e.g. ("allegro", "leap"): each trains A17, A0,
    #: D1 and D6 mapped from the Shadow Hand's ranking on its cube task (needs a training evaluator)
    cross_robot: tuple[str, ...] = ()
    #: full retrains chosen by the multi-fidelity strategy after stage 2 (amortized evaluator
    #: only, :mod:`tactopt.analysis.stages.retrain`); 0: none
    retrains: int = 0
    #: the robot (:mod:`tactopt.hands`): every configuration is a subset of its base channels.
    #: Another hand than the Shadow has no coarse configurations: its stage 1 and baselines
    #: default to its base ``A<n>`` and ``A0``, its verification to the main task alone
    #: (:meth:`hand_defaults`); given ones are checked against the hand, never replaced.
    hand: str = "shadow"

    def __post_init__(self):
        def put(name, value):
            object.__setattr__(self, name, value)

        try:
            put("method", parse_method(self.method))
        except InputError as e:
            raise PipelineConfigError("method", str(e)) from None
        for name in ("task", "budget", "evaluator"):
            if not isinstance(getattr(self, name), str) or not getattr(self, name):
                raise PipelineConfigError(name, f"must be a non-empty string, got {getattr(self, name)!r}")
        # here, not in the first evaluation: nothing is written for a budget that cannot run
        if self.budget not in BUDGETS:
            raise PipelineConfigError("budget", f"unknown {self.budget!r}; choose one of {sorted(BUDGETS)}")
        if self.evaluator == "synthetic" and self.budget not in SYNTHETIC_EPOCHS:
            raise PipelineConfigError(
                "budget",
                f"{self.budget!r} has no synthetic counterpart; choose one of {sorted(SYNTHETIC_EPOCHS)}",
            )
        self._check_stage2_given(put)
        if self.verify_tasks is not None:
            put("verify_tasks", tuple(str(t) for t in self.verify_tasks))
            if not self.verify_tasks:
                raise PipelineConfigError(
                    "verify_tasks",
                    "names no task: give one or more (e.g. block,egg), or leave it out for the hand's"
                    " default tasks",
                )
            if len(set(self.verify_tasks)) != len(self.verify_tasks):
                raise PipelineConfigError(
                    "verify_tasks", "a task is listed twice", value=list(self.verify_tasks)
                )
        self._check_hand(put)
        put("seeds", _ints("seeds", self.seeds))
        if not self.seeds:
            raise PipelineConfigError("seeds", "at least one seed is needed")
        if any(s < 0 for s in self.seeds):
            raise PipelineConfigError(
                "seeds", "give non-negative integers, e.g. 0,1,2", value=list(self.seeds)
            )
        if dup := sorted({s for s in self.seeds if self.seeds.count(s) > 1}):
            # a seed counted twice would enter the paired t-tests as two independent samples
            raise PipelineConfigError(
                "seeds", f"seed(s) {dup} listed twice; give each seed once", value=list(self.seeds)
            )
        pairs = tuple(tuple(p) for p in self.transfer)
        if any(len(p) != 2 for p in pairs):
            raise PipelineConfigError("transfer", f"must be (source_task, target_task) pairs, got {pairs}")
        put("transfer", tuple((str(a), str(b)) for a, b in pairs))
        for name in ("stage1_configs", "verify_baselines"):
            try:
                put(name, tuple(canonical_name(c, self.hand) for c in getattr(self, name)))
            except (ConfigError, KeyError, ValueError) as e:
                raise PipelineConfigError(name, str(e)) from None
            if not getattr(self, name):
                raise PipelineConfigError(name, "needs at least one configuration")
        if self.batch_size < 1:
            raise PipelineConfigError("batch_size", f"must be at least 1, got {self.batch_size}")
        if self.n_bootstrap < 0:
            raise PipelineConfigError("n_bootstrap", f"must be >= 0, got {self.n_bootstrap}")
        put("strategy_params", dict(self.strategy_params or {}))
        put("evaluator_params", dict(self.evaluator_params or {}))
        if self.method is Method.paper:
            if self.stage1_configs != STAGE1_CONFIGS or self.verify_baselines != VERIFY_BASELINES:
                raise PipelineConfigError(
                    "method",
                    "'paper' runs the paper's stage 1 and baselines (A92..A0); leave them at the default",
                )
            put("alpha", paper_method.ALPHA)  # its strategy and max_evals: _check_stage2_given
        elif self.strategy in UNREGISTERED:
            raise PipelineConfigError(
                "strategy", f"{self.strategy!r} is not a stage-2 strategy: {UNREGISTERED[self.strategy]}"
            )
        elif self.strategy not in STRATEGIES:
            raise PipelineConfigError(
                "strategy", f"unknown {self.strategy!r}; choose one of {sorted(STRATEGIES)}"
            )
        if self.max_evals < 1:
            raise PipelineConfigError("max_evals", f"must be at least 1, got {self.max_evals}")
        if self.runs_budget is not None:
            self._check_runs_budget()
        elif not self.paper:  # a strategy's own cap on max_evals (uncertainty: 200)
            try:
                make_strategy(self.strategy, max_evals=self.max_evals)
            except InputError as e:
                raise PipelineConfigError("max_evals", str(e)) from None
        put("cross_robot", _hands(self.cross_robot, self.evaluator))
        if self.retrains != 0:
            self._check_retrains()

    def _check_stage2_given(self, put) -> None:
        """``strategy``, ``max_evals`` and ``runs_budget`` set stage 2's design, which
        ``method="paper"`` fixes (Sec. IV-B): given, they are refused there (its own values,
        as a stored paper config holds them, pass) and its own are set; left at None
        otherwise, the defaults."""
        if self.method is Method.paper:
            own = {"strategy": "paper", "max_evals": len(b_design()[0]) + paper_method.N_ACQUISITIONS}
            for name in ("strategy", "max_evals", "runs_budget"):
                v = getattr(self, name)
                if v is not None and v != own.get(name):
                    raise PipelineConfigError(
                        name, f"does not apply to method 'paper' ({paper_method.STAGE2})", value=repr(v)
                    )
            for name, v in own.items():
                put(name, v)
            return
        if self.strategy is None:
            put("strategy", "budget" if self.runs_budget is not None else DEFAULT_STRATEGY)
        if self.max_evals is None:
            put("max_evals", DEFAULT_MAX_EVALS)

    def _check_retrains(self) -> None:
        k = self.retrains
        if isinstance(k, bool) or not isinstance(k, int) or k < 0:
            raise PipelineConfigError("retrains", f"must be a non-negative integer, got {k!r}")
        if self.evaluator != "amortized":
            why = (
                "every configuration is retrained already"
                if self.evaluator == "rl"
                else "the synthetic landscape has no second fidelity"
            )
            raise PipelineConfigError(
                "retrains", f"needs --evaluator amortized (with {self.evaluator!r} {why})"
            )
        if self.paper:
            raise PipelineConfigError(
                "retrains", "does not apply to method 'paper' (Sec. IV has no amortized stage)"
            )
        n2 = self.max_evals if self.runs_budget is None else self.stage2_plan["n_configs"]
        if k > n2:
            raise PipelineConfigError(
                "retrains", f"{k} is more than the {n2} stage-2 configurations; give at most {n2}"
            )
        n_low = n_amortized_configs(self.stage1_configs, n2)
        if n_low < MIN_LOW_CONFIGS:
            raise PipelineConfigError(
                "retrains",
                f"the bias-corrected model needs at least {MIN_LOW_CONFIGS} amortized configurations; "
                f"stages 1 and 2 guarantee {n_low} (raise --max-evals)",
            )

    def _check_hand(self, put) -> None:
        """The hand exists and owns every task; another hand's defaults (see :attr:`hand`)."""
        try:
            h = get_hand(self.hand)
        except InputError as e:
            raise PipelineConfigError("hand", str(e)) from None
        put("hand", h.name)
        # the one place a field left at None becomes the hand's default
        defaults = self.hand_defaults(h.name, self.task)
        if self.stage1_configs is not None and self.verify_baselines is None:
            self._baselines_of_stage1(put, h.name, defaults["verify_baselines"])
        for name, value in defaults.items():
            if getattr(self, name) is None:
                put(name, value)
        put("verify_tasks", tuple(str(t) for t in self.verify_tasks))
        if h.name != "shadow":
            if parse_method(self.method) is Method.paper:
                raise PipelineConfigError(
                    "method", f"'paper' is the Shadow Hand's Sec. IV (A92..A0); not for hand {h.name!r}"
                )
            if self.cross_robot:
                raise PipelineConfigError(
                    "cross_robot", f"maps the Shadow Hand's ranking to other hands; not for hand {h.name!r}"
                )
            if self.evaluator == "amortized":  # its conditioned policies are over A21 subsets
                raise PipelineConfigError(
                    "evaluator", f"'amortized' conditions the Shadow Hand's A21; not for hand {h.name!r}"
                )
        fields_tasks = [("task", self.task), *(("verify_tasks", t) for t in self.verify_tasks)]
        fields_tasks += [("transfer", t) for p in self.transfer for t in p]
        for name, t in fields_tasks:
            try:
                owner = task_hand(t).name  # an unregistered task: an error listing the tasks
            except InputError as e:
                raise PipelineConfigError(name, str(e)) from None
            if owner != h.name:
                raise PipelineConfigError(
                    name, f"task {t!r} is a task of hand {owner!r}, not of hand {h.name!r}"
                )

    def _baselines_of_stage1(self, put, hand: str, known: tuple[str, ...]) -> None:
        """Stage 1 given, baselines not: the baselines are the hand's among stage 1's."""
        try:
            s1 = tuple(canonical_name(c, hand) for c in self.stage1_configs)
        except (ConfigError, KeyError, ValueError) as e:
            raise PipelineConfigError("stage1_configs", str(e)) from None
        if not s1 or len(set(s1)) != len(s1):
            raise PipelineConfigError(
                "stage1_configs", "give each configuration once, at least one", value=list(s1)
            )
        baselines = tuple(c for c in known if c in s1)
        if not baselines:
            raise PipelineConfigError(
                "stage1_configs",
                f"include at least one of {', '.join(known)} (the baselines)",
                value=list(s1),
            )
        put("stage1_configs", s1)
        put("verify_baselines", baselines)

    @staticmethod
    def hand_defaults(hand: str, task: str) -> dict[str, tuple[str, ...]]:
        """The fields a pipeline leaves at None, as the hand's defaults.

        Parameters
        ----------
        hand : str
            A registered hand's name.
        task : str
            The pipeline's main task (another hand's verification task).

        Returns
        -------
        dict
            ``stage1_configs``, ``verify_baselines`` and ``verify_tasks``: the paper's
            (Sec. IV-A, V-A) on the Shadow Hand; on another hand, which has no coarse
            configurations, its base ``A<n>`` and ``A0``, and ``task`` alone.
        """
        if hand == "shadow":
            return {
                "stage1_configs": STAGE1_CONFIGS,
                "verify_baselines": VERIFY_BASELINES,
                "verify_tasks": VERIFY_TASKS,
            }
        base = get_hand(hand).base_config
        return {"stage1_configs": (base, "A0"), "verify_baselines": (base, "A0"), "verify_tasks": (task,)}

    def _check_runs_budget(self) -> None:
        if isinstance(self.runs_budget, bool) or not isinstance(self.runs_budget, int):
            raise PipelineConfigError("runs_budget", f"must be an integer, got {self.runs_budget!r}")
        # (with method paper a runs budget is refused before: _check_stage2_given)
        if self.max_evals != DEFAULT_MAX_EVALS:  # (a stored config holds the default: it passes)
            raise PipelineConfigError(
                "runs_budget",
                f"conflicts with max_evals={self.max_evals}: both set stage 2's budget; give one of them",
            )
        try:
            runs_plan(self.strategy, self.runs_budget, self.strategy_params.get("seeds_per_config"))
        except InputError as e:
            raise PipelineConfigError("runs_budget", str(e)) from None

    @property
    def stage2_plan(self) -> dict | None:
        """:func:`runs_plan` of ``runs_budget`` (None without one)."""
        if self.runs_budget is None:
            return None
        return runs_plan(self.strategy, self.runs_budget, self.strategy_params.get("seeds_per_config"))

    @property
    def paper(self) -> bool:
        return self.method is Method.paper

    def to_dict(self) -> dict:
        """JSON-safe form; :meth:`from_dict` gives an equal config back."""
        d = {f.name: getattr(self, f.name) for f in fields(self)}
        d["cost_model"] = None if self.cost_model is None else self.cost_model.to_dict()
        return _dump(d)

    @classmethod
    def from_dict(cls, d: Mapping) -> PipelineConfig:
        known = {f.name for f in fields(cls)}
        unknown = set(d) - known
        if unknown:
            raise PipelineConfigError(sorted(unknown)[0], f"unknown setting; known: {sorted(known)}")
        d = dict(d)
        if d.get("cost_model") is not None:
            d["cost_model"] = CostModel.from_dict(d["cost_model"])
        return cls(**d)

    def pipeline_id(self, evaluator: Evaluator) -> str:
        """A stable id from what changes the result (ids of earlier versions kept as they were)."""
        if self.pipeline_key:
            return self.pipeline_key
        land = getattr(evaluator, "landscape", None)
        params = dict(
            task=self.task,
            budget=self.budget,
            evaluator=getattr(evaluator, "name", self.evaluator),
            seeds=list(self.seeds),
            strategy=self.strategy,
            max_evals=self.max_evals,
            batch_size=self.batch_size,
            verify_tasks=list(self.verify_tasks),
            landscape=land.id if land else None,
            alpha=self.alpha,
            n_bootstrap=self.n_bootstrap,
            random_state=self.random_state,
            strategy_params=dict(self.strategy_params),
            cost_model=(self.cost_model or CostModel()).to_dict(),
            # the amortized evaluator's base, mask distribution and episodes change every result
            **({"evaluator_params": evaluator.id_params} if hasattr(evaluator, "id_params") else {}),
            **({"transfer": [list(p) for p in self.transfer]} if self.transfer else {}),
            **({"method": self.method.value} if self.paper else {}),  # default ids stay as they were
            **({"runs_budget": self.runs_budget} if self.runs_budget is not None else {}),
            **({"cross_robot": list(self.cross_robot)} if self.cross_robot else {}),
            **({"hand": self.hand} if self.hand != "shadow" else {}),  # Shadow ids unchanged
            **({"retrains": self.retrains} if self.retrains else {}),
            **(
                {"stage1_configs": list(self.stage1_configs)} if self.stage1_configs != STAGE1_CONFIGS else {}
            ),
            **(
                {"verify_baselines": list(self.verify_baselines)}
                if self.verify_baselines != VERIFY_BASELINES
                else {}
            ),
        )
        return _hash_id(params)


def _hands(names, evaluator: str) -> tuple[str, ...]:
    """The cross-robot hands, validated before anything is written (each has a cube task).

    The synthetic evaluator is refused: its landscapes are the Shadow Hand's 21 channels, and
    Fig. 7 is the one figure whose point is that the ranking holds on *real* other robots.
    """
    if isinstance(names, str):
        names = [n for n in names.split(",")]
    hands = tuple(str(n).strip() for n in names)
    if not hands:
        return ()
    if any(not h for h in hands) or len(set(hands)) != len(hands):
        raise PipelineConfigError("cross_robot", f"give each hand once, got {list(hands)}")
    if evaluator == "synthetic":
        raise PipelineConfigError(
            "cross_robot",
            "the synthetic evaluator has no landscape for other hands' tasks; use the rl evaluator",
        )
    for h in hands:
        try:
            hand = get_hand(h)
            hand_task(hand.name)
            missing = [n for n in FOUR_FINGER_CHANNELS if n not in hand.channel_names]
        except InputError as e:
            raise PipelineConfigError("cross_robot", str(e)) from None
        if h == "shadow" or missing:
            raise PipelineConfigError(
                "cross_robot", f"hand {h!r} is not a four-fingered hand with the 17 channels of Sec. V-C"
            )
    return tuple(get_hand(h).name for h in hands)


def _ints(name: str, values) -> tuple[int, ...]:
    try:
        return tuple(int(s) for s in values)
    except (TypeError, ValueError):
        raise PipelineConfigError(name, f"must be integers, got {values!r}") from None


def _hash_id(params: Mapping) -> str:
    """A stable id from the parameters that change the pipeline's result
    (:meth:`PipelineConfig.pipeline_id`, the one public name)."""
    h = hashlib.sha256(json.dumps(_dump(params), sort_keys=True).encode()).hexdigest()[:12]
    return f"p-{h}"


def make_pipeline_evaluator(cfg: PipelineConfig, store: Store, landscape=None) -> Evaluator:
    """The evaluator named by ``cfg.evaluator``, built by the one factory (:func:`make_evaluator`).

    The synthetic one gets ``landscape`` (a :class:`SyntheticLandscape`), else the landscape
    of seed ``cfg.landscape``. The rl and amortized ones get ``cfg.evaluator_params``, checked
    first (:func:`check_evaluator_options`: its keys are those of :data:`RUN_DEFAULTS` and
    :data:`AMORTIZED_DEFAULTS`, plus the evaluators' own); an amortized one without a
    ``fallback`` gets the rl evaluator with the same run options as its retraining
    fallback, for configurations outside its base (stage 1's A92..A29) and transfers.
    """
    params = dict(cfg.evaluator_params)
    if cfg.evaluator not in EVALUATORS:
        raise PipelineConfigError("evaluator", f"unknown {cfg.evaluator!r}; choose one of {list(EVALUATORS)}")
    if cfg.evaluator == "synthetic":
        if not isinstance(landscape, SyntheticLandscape):
            # another hand: a generated landscape over its channels (SYNTHETIC, seeded)
            tasks = dict.fromkeys([cfg.task, *cfg.verify_tasks, *(t for p in cfg.transfer for t in p)])
            landscape = SyntheticLandscape.for_hand(cfg.hand, int(cfg.landscape or 0), list(tasks))
        params["landscape"] = landscape
        if cfg.hand != "shadow":
            params["hand"] = cfg.hand
        return make_evaluator(cfg.evaluator, store, **params)
    runs = {k: params[k] for k in (*RUN_DEFAULTS, "progress") if k in params}
    check_evaluator_options(cfg, runs, {k: params[k] for k in AMORTIZED_DEFAULTS if k in params})
    if cfg.evaluator == "amortized" and "fallback" not in params:
        params["fallback"] = make_evaluator("rl", store, **runs)
        params.pop("transfer_episodes", None)  # the fallback's: it answers the transfers
    return make_evaluator(cfg.evaluator, store, **params)


#: How the rl and amortized evaluators' runs execute, where a caller gives none (the
#: `pipeline` command's defaults; its options have these names with dashes).
RUN_DEFAULTS: Mapping[str, Any] = {
    "executor": "pool",
    "jobs": None,
    "address": None,
    "device": "auto",
    "runs_per_gpu": 1,
    "transfer_episodes": 1000,
}
#: The amortized evaluator's settings where a caller gives none (``amortized_`` + ``episodes``
#: is the command's ``--amortized-episodes``).
AMORTIZED_DEFAULTS: Mapping[str, Any] = {
    "base": "A21",
    "mask_dist": "keep-p",
    "episodes": 100,
    "source": None,
}


def check_retrains_base(retrains: int, base: str) -> None:
    """The bias-corrected model is over A21's 21 channels: its amortized data need base A21."""
    if retrains and canonical_name(base) != "A21":
        raise PipelineConfigError(
            "retrains",
            f"needs the conditioned base A21 (got {base!r}); the bias-corrected "
            "model estimates all 21 channels of A21",
            value=retrains,
        )


def check_evaluator_options(
    config: PipelineConfig, runs: Mapping | None = None, amortized: Mapping | None = None
):
    """What the evaluators check only once they run, checked before a store is written.

    ``runs``: how runs execute (:data:`RUN_DEFAULTS`' keys); ``amortized``: the amortized
    evaluator's settings (:data:`AMORTIZED_DEFAULTS`' keys). Errors name the field
    (``transfer_episodes``, ``amortized_episodes``, ``retrains``) or the value.
    """
    runs = {**RUN_DEFAULTS, **(runs or {})}
    amortized = {**AMORTIZED_DEFAULTS, **(amortized or {})}
    check_retrains_base(config.retrains, amortized["base"])
    if runs["transfer_episodes"] % 50:
        raise PipelineConfigError(
            "transfer_episodes",
            "use a multiple of 50 (the t-tests' 50 blocks)",
            value=runs["transfer_episodes"],
        )
    Executor.parse(runs["executor"])
    if config.evaluator != "synthetic":  # e.g. device cuda on a machine without one
        RunOptions(executor=runs["executor"], device=runs["device"], runs_per_gpu=runs["runs_per_gpu"])
    if config.evaluator == "amortized":
        if amortized["episodes"] % 50:
            raise PipelineConfigError(
                "amortized_episodes",
                f"{amortized['episodes']}: use a multiple of 50 (the t-tests' 50 blocks)",
            )
        # an unsamplable distribution (or a list entry outside the base) fails here
        ConditionedConfig(amortized["base"], MaskDistribution.parse(amortized["mask_dist"]))


def prepare_pipeline(
    config: PipelineConfig, store: Store, runs: Mapping | None = None, amortized: Mapping | None = None
) -> tuple[Evaluator, PipelineConfig]:
    """The evaluator of a checked ``config`` (from the one factory), and the config it runs.

    ``synthetic``: :func:`make_pipeline_evaluator`. ``rl``: real training, executed as
    ``runs`` says. ``amortized``: one conditioned policy (``amortized``'s settings), with the
    ``rl`` evaluator as its retraining fallback for configurations outside the base (stage
    1's A92..A29) and for transfers; with a ``source`` run the config takes that run's seed.
    """
    if config.evaluator == "synthetic":
        return make_pipeline_evaluator(config, store), config
    params = {**RUN_DEFAULTS, **(runs or {})}
    if config.evaluator == "amortized":
        params.update({**AMORTIZED_DEFAULTS, **(amortized or {})})
    ev = make_pipeline_evaluator(dataclasses.replace(config, evaluator_params=params), store)
    if getattr(ev, "source", None) is not None:
        ev.check([], config.task)
        check_retrains_base(config.retrains, ev.base.name)
        config = dataclasses.replace(config, seeds=(int(ev.source.spec.seed),))
    return ev, config


def pipeline_strategy(c: PipelineConfig) -> Strategy:
    """Stage 2's strategy of ``c``, fresh: what the pipeline asks with (and the estimate plans).

    ``method="paper"``: :class:`~tactopt.analysis.paper.PaperStrategy` (Sec. IV-B); else the
    registered strategy, with ``runs_budget`` (its plan decides configurations and seeds each)
    or ``max_evals``.
    """
    if c.paper:
        return paper_method.PaperStrategy(random_state=c.random_state, **c.strategy_params)
    return make_strategy(
        c.strategy,
        # a budget in runs: the strategy's plan decides configurations and seeds each
        **({"runs_budget": c.runs_budget} if c.runs_budget is not None else {"max_evals": c.max_evals}),
        random_state=c.random_state,
        hand=c.hand,
        **c.strategy_params,
    )


@dataclass(frozen=True)
class PipelineRun:
    """A finished pipeline: the stored :class:`PipelineResult` and the fitted objects behind it."""

    result: PipelineResult
    data: dict  # result.to_dict(), as stored
    importance: LassoImportance
    cost_gap: CostGap
    stats: Any  # pandas.DataFrame
    strategy: Strategy

    @property
    def id(self) -> str:
        return self.result.id

    def to_json(self, indent: int | None = 2) -> str:
        return json.dumps(self.data, indent=indent)


def _migrate_state(state: Mapping | None) -> dict | None:
    """A ``pipeline_state`` of version 1 (design and GP diagnostics at top level) as version 2."""
    if state is None or state.get("version") == STATE_VERSION:
        return None if state is None else dict(state)
    sampling = {"design": state.get("design", []), "active_learning": state.get("active_learning", {})}
    return {
        "version": STATE_VERSION,
        "stage": state.get("stage", "start"),
        "started_at": state.get("started_at"),
        "stages": {"design": sampling},
    }


class Pipeline:
    """Runs the stages of :mod:`tactopt.analysis.stages` for one :class:`PipelineConfig`.

    Parameters
    ----------
    store : Store
    config : PipelineConfig
    evaluator : Evaluator, optional
        A ready backend (custom ones, tests); default built from ``config.evaluator``.
    progress : callable, optional
        ``progress(event, info)`` with events ``stage`` and ``evaluated``.
    """

    def __init__(
        self, store: Store, config: PipelineConfig, evaluator: Evaluator | None = None, progress=None
    ):
        self.store, self.config = store, config
        self.evaluator = evaluator if evaluator is not None else make_pipeline_evaluator(config, store)
        self.id = config.pipeline_id(self.evaluator)
        self.ctx = PipelineContext(
            store, self.evaluator, config.seeds, config.budget, self.id, progress, hand=config.hand
        )
        self.ctx.checkpoint = self.save
        c = config
        strat = pipeline_strategy(c)
        self.stages = {
            "stage1": CoarsePruning(c.task, c.stage1_configs),
            "design": Design(c.task, strat, c.batch_size, c.max_evals, c.paper, c.runs_budget),
            "retrain": Retrain(c.task, c.retrains, c.batch_size, c.random_state),
            "importance": ImportanceStage(c.alpha, c.n_bootstrap, c.random_state, c.paper),
            "verification": Verification(c.task, c.verify_tasks, c.verify_baselines),
            "transfer": Transfer(c.task, (), c.verify_baselines, c.transfer),
            "stats": Statistics(hand_comparisons(c.hand)),
            "cost_gap": CostGapStage(c.cost_model, c.paper),
            "cross_robot": CrossRobotStage(c.cross_robot),
        }
        self.stage = "start"
        self.started_at = time.time()

    # -- state ------------------------------------------------------------------------------

    def state_dict(self) -> dict:
        return {
            "version": STATE_VERSION,
            "stage": self.stage,
            "started_at": self.started_at,
            "stages": {k: s.state_dict() for k, s in self.stages.items() if s.state_dict()},
        }

    def load_state_dict(self, state: Mapping) -> None:
        state = _migrate_state(state)
        self.stage = state.get("stage", "start")
        self.started_at = state.get("started_at") or self.started_at
        for k, s in state.get("stages", {}).items():
            self.stages[k].load_state_dict(s)

    def save(self) -> None:
        self.store.put_meta("pipeline_state", self.id, self.state_dict())

    def _enter(self, name: str) -> None:
        self.stage = name
        self.save()
        log.info("pipeline %s: %s", self.id, name)
        self.ctx.emit("stage", name=name, pipeline=self.id)

    # -- run --------------------------------------------------------------------------------

    def run(self) -> PipelineRun:
        """Run (or resume) every stage; store and return the result."""
        t0 = time.time()
        saved = self.store.get_meta("pipeline_state", self.id, None)
        if saved is not None:
            self.load_state_dict(saved)
        st, ctx, c = self.stages, self.ctx, self.config
        self._enter("stage1")
        s1, stage1 = st["stage1"].run(ctx)
        self._enter("design")
        design = st["design"].run(ctx, s1)
        if c.retrains:  # full retrains chosen by the multi-fidelity strategy (issue 13 item 4)
            self._enter("retrain")
        retrained = st["retrain"].run(ctx, s1, design.results)
        # the bias-corrected effects, once there are enough retrains to fix the scale between
        # the fidelities, choose D1..D6 and draw the guide (tactopt.analysis.stages.retrain)
        corrected = retrained.model if retrained is not None and retrained.section.used else None
        self._enter("importance")
        imp = st["importance"].run(ctx, s1, design, corrected)
        self._enter("verification")
        ver = st["verification"].run(ctx, imp.groups)
        if c.transfer:
            self._enter("transfer")
            ver = st["transfer"].run(ctx, imp.groups, ver)
        self._enter("stats")
        stats_df, stats = st["stats"].run(ver)
        self._enter("cost_gap")
        gap = st["cost_gap"].run(
            ctx, s1, design, imp, ver, corrected, retrained.results if retrained is not None else ()
        )
        labels = {r.label: r.config for r in design.rows}
        labels.update({lab: g.config for lab, g in imp.section.groups.items()})
        if c.cross_robot:  # trains runs (Sec. V-C); else it only reads the store
            self._enter("cross_robot")
        cross = st["cross_robot"].run(ctx, imp, labels)
        result = self._result(stage1, design, imp, ver, stats, gap, cross, t0)
        if retrained is not None:
            result = dataclasses.replace(result, retrain=retrained.section)
        data = result.to_dict()
        self.store.put_meta("pipeline", self.id, data)
        self.stage = "done"
        self.save()
        ctx.emit("stage", name="done", pipeline=self.id)
        return PipelineRun(result, data, imp.model, gap.cost_gap, stats_df, st["design"].strategy)

    def _result(self, stage1, design, imp, ver, stats, gap, cross, t0) -> PipelineResult:
        c, ev = self.config, self.evaluator
        land = getattr(ev, "landscape", None)
        t1 = time.time()
        al = design.active_learning
        return PipelineResult(
            id=self.id,
            method=c.method.value,
            task=c.task,
            budget=c.budget,
            evaluator=getattr(ev, "name", c.evaluator),
            seeds=c.seeds,
            strategy=c.strategy,
            max_evals=c.max_evals if c.runs_budget is None else c.stage2_plan["n_configs"],
            batch_size=c.batch_size,
            verify_tasks=c.verify_tasks,
            transfer=c.transfer,
            runs_budget=c.runs_budget,
            stage1=stage1,
            design=tuple(design.rows),
            active_learning=al,
            importance=imp.section,
            verification=ver.rows,
            stats=stats,
            signal=gap.signal.to_dict(),
            cost_gap=gap.section,
            paper_cost_gap=gap.paper_cost_gap,
            cross_robot=cross,
            hand=None if c.hand == "shadow" else c.hand,
            provenance=Provenance(
                version=__version__,
                method=c.method.value + (" (the paper's Sec. IV)" if c.paper else " (tactopt's own)"),
                stage2_stop=al.stop_detail,
                synthetic=bool(getattr(ev, "synthetic", False)),
                landscape=land.to_dict(include_truth=True, task=c.task) if land is not None else None,
                wall_time_s=t1 - t0,
                n_evaluations=self.ctx.n_evaluations,
                started_at=datetime.fromtimestamp(self.started_at, UTC),
                finished_at=datetime.fromtimestamp(t1, UTC),
            ),
        )


def run_pipeline(
    store,
    task: str = "block",
    budget: str = "quick",
    evaluator: str | Evaluator = "synthetic",
    *,
    landscape: SyntheticLandscape | int | None = None,
    progress: ProgressFn | None = None,
    **fields,
) -> PipelineRun:
    """Run every stage of the selection pipeline (see the module docstring).

    A keyword front end of :class:`Pipeline`: the pipeline's settings
    are the fields of :class:`PipelineConfig` (``seeds``, ``strategy``, ``max_evals``,
    ``verify_tasks``, ``transfer``, ``method``, ``stage1_configs``, ``runs_budget``,
    ``cross_robot``, ``retrains`` ...), documented there once and checked there (an invalid
    one is a :class:`~tactopt.analysis.pipeline.PipelineConfigError` naming the field, an
    unknown one a ``TypeError``); lists are accepted where the field is a tuple.

    Parameters
    ----------
    store : Store
        Holds every evaluation, the pipeline state and the result.
    task, budget : str
        The main task and each evaluation's training budget preset.
    evaluator : {"synthetic", "rl", "amortized"} or Evaluator
        Backend by name, or an object (custom backends, e.g. in tests).
    landscape : SyntheticLandscape or int, optional
        The synthetic landscape (or its seed); synthetic evaluator only.
    progress : callable, optional
        ``progress(event, info)`` with events ``stage`` and ``evaluated``.
    **fields
        Any other :class:`PipelineConfig` field.

    Returns
    -------
    PipelineRun
    """
    ev, name = (
        (None, evaluator) if isinstance(evaluator, str) else (evaluator, getattr(evaluator, "name", "custom"))
    )
    fields = {k: tuple(v) if isinstance(v, list) else v for k, v in fields.items()}
    cfg = PipelineConfig(
        task=task,
        budget=budget,
        evaluator=name,
        landscape=None if isinstance(landscape, SyntheticLandscape) else landscape,
        **fields,
    )
    if ev is None:
        ev = make_pipeline_evaluator(cfg, store, landscape)
    return Pipeline(store, cfg, ev, progress).run()


__all__ = [
    "STAGE1_CONFIGS",
    "VERIFY_BASELINES",
    "Pipeline",
    "PipelineConfig",
    "PipelineConfigError",
    "PipelineResult",
    "PipelineRun",
    "make_pipeline_evaluator",
    "pipeline_strategy",
    "prepare_pipeline",
    "run_pipeline",
]
