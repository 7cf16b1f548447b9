"""What the pipeline writes: a versioned, typed :class:`PipelineResult`.

The result is a tree of frozen dataclasses; :meth:`PipelineResult.to_dict` gives the JSON
stored in store meta ``("pipeline", <id>)`` and :meth:`PipelineResult.from_dict` reads it
back. The report (:mod:`tactopt.report.data`) reads exactly this type.

Schema versions
---------------
``tactopt.pipeline/3`` (``schema_version = 3``, written now)
    Version 2 with its ``multifidelity`` section named ``retrain`` (:class:`RetrainResult`),
    as the stage that writes it (:mod:`tactopt.analysis.stages.retrain`, id ``retrain``, class
    ``Retrain``).
``tactopt.pipeline/2`` (read, migrated on read by :func:`migrate`: ``multifidelity`` becomes
``retrain``)
    Every section whose numbers come from an evaluator says their *fidelity*
    (:class:`Fidelity`): ``retrained`` (a policy trained per configuration, the paper's
    protocol), ``amortized`` (one configuration-conditioned policy evaluated under each
    configuration, :mod:`tactopt.analysis.evaluators.amortized`) or ``synthetic`` (the known-answer
    landscape). A section mixing two says both, e.g. ``amortized+retrained`` (the amortized
    evaluator retrains configurations outside its base). ``cross_robot`` is new.
    ``multifidelity`` (optional, now :class:`RetrainResult`): written only by a pipeline with
    ``retrains > 0``; a result without it reads as before.
``tactopt.pipeline/1`` (read, migrated on read by :func:`migrate`)
    The same fields without ``fidelity`` and ``cross_robot``. Fidelity is filled in from
    the evaluator: ``synthetic`` -> synthetic, ``rl`` -> retrained, ``amortized`` ->
    amortized for A21 subsets trained on the task itself and retrained for the coarse
    configurations beyond A21 and for transfer rows (what that evaluator delegates).

JSON conventions: non-finite floats are ``null``; timestamps are seconds since the epoch
(UTC) in JSON and :class:`datetime.datetime` (UTC) in Python; masks are 21-character 0/1
strings in ``tactopt.configs.A21_CHANNELS`` order (``hand``, written for another hand than
the Shadow: n-character strings over that hand's base channels, e.g. 17 on ``allegro``).
"""

from __future__ import annotations

import dataclasses
import enum
import json
import math
import types
import typing
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from datetime import UTC, datetime
from functools import cache
from typing import Any

import numpy as np

from tactopt.errors import InputError

SCHEMA_VERSION = 3
SCHEMA = f"tactopt.pipeline/{SCHEMA_VERSION}"
#: Schema strings this module reads (older ones are migrated on read).
READABLE_SCHEMAS = ("tactopt.pipeline/1", "tactopt.pipeline/2", SCHEMA)


class ResultSchemaError(InputError):
    """A stored pipeline result that this version cannot read; the message names the field."""


class Fidelity(enum.StrEnum):
    """Where an evaluation's numbers come from (issue 13 item 3: every figure says which)."""

    retrained = "retrained"
    amortized = "amortized"
    synthetic = "synthetic"


#: ``Importance.groups_from`` / ``CostGapResult.scale`` when D1..D6 and the guide come from
#: the multi-fidelity model (:mod:`tactopt.analysis.stages.retrain`) rather than the amortized Lasso.
BIAS_CORRECTED = "bias-corrected"


def combine_fidelity(values: Iterable[str | None]) -> str | None:
    """One label for a section: ``"amortized"``, or ``"amortized+retrained"`` when mixed."""
    present = sorted({str(v) for v in values if v})
    return "+".join(present) or None


def _omit_none(**kw) -> Any:
    """A dataclass field left out of the JSON while it is None (optional sections)."""
    return field(metadata={"omit_none": True}, **kw)


# -- sections ------------------------------------------------------------------------------


@dataclass(frozen=True)
class SeedRun:
    seed: int
    final_success: float | None
    key: str


@dataclass(frozen=True)
class Curve:
    """Mean and std over seeds of ``test_success`` per epoch."""

    epoch: tuple[int, ...] = ()
    mean: tuple[float | None, ...] = ()
    std: tuple[float | None, ...] = ()


@dataclass(frozen=True)
class Stage1Config:
    config: str
    n_channels: int
    mean_success: float | None
    std_success: float | None
    P: float | None  # Eq. (1): S / S_max over the six coarse configurations
    per_seed: tuple[SeedRun, ...]
    curve: Curve
    keys: tuple[str, ...]
    fidelity: str | None = None


@dataclass(frozen=True)
class Stage1:
    configs: tuple[Stage1Config, ...]
    s_max: float | None

    @property
    def fidelity(self) -> str | None:
        return combine_fidelity(c.fidelity for c in self.configs)


@dataclass(frozen=True)
class DesignRow:
    label: str
    config: str
    mask: str
    n_channels: int
    mean_success: float | None
    per_seed: tuple[float | None, ...]
    order: int
    fidelity: str | None = None


@dataclass(frozen=True)
class ActiveLearning:
    max_std_history: tuple[tuple[float, ...], ...] = ()
    mean_std_history: tuple[tuple[float, ...], ...] = ()
    length_scale_history: tuple[tuple[float, ...], ...] = ()
    stop_reason: str = "max_evals"
    stop_detail: str | None = None


@dataclass(frozen=True)
class ChannelImportance:
    name: str
    coef: float | None
    normalized: float | None
    cls: str = field(metadata={"json": "class"})
    ci: tuple[float | None, ...]
    rank: int


@dataclass(frozen=True)
class Group:
    config: str
    mask: str
    channels: tuple[str, ...]
    n: int


@dataclass(frozen=True)
class Importance:
    alpha: float
    intercept: float | None
    n_configs: int
    n_observations: int
    channels: tuple[ChannelImportance, ...]
    ranking: tuple[str, ...]
    groups: Mapping[str, Group]
    classify: str | None = None  # "interval" | "sign" | "posterior"; None before issue 14
    ci_level: float | None = None
    resample: str | None = None
    fidelity: str | None = None
    # where D1..D6 come from: None, this Lasso's coefficients; "bias-corrected", the
    # multi-fidelity model's effects on the retrained scale (``retrains`` >= 2, issue 13)
    groups_from: str | None = _omit_none(default=None)


@dataclass(frozen=True)
class VerificationRow:
    config: str
    mean_success: float | None
    std_success: float | None
    normalized: float | None  # S / S(A92), the paper's Fig. 5b
    P: float | None  # S / max over this task's labels
    per_seed: tuple[float | None, ...]
    source_task: str | None = _omit_none(default=None)  # zero-shot transfer: trained there
    fidelity: str | None = None


@dataclass(frozen=True)
class StatRow:
    task: str
    a: str
    b: str
    comparison: str
    t: float | None
    p: float | None
    stars: str
    n: int | None = None
    mean_a: float | None = None
    mean_b: float | None = None
    diff: float | None = None
    unit: str | None = None
    t_seeds: float | None = None
    p_seeds: float | None = None
    stars_seeds: str | None = None
    n_seeds_a: int | None = None
    n_seeds_b: int | None = None
    unit_seeds: str | None = None
    fidelity: str | None = None


@dataclass(frozen=True)
class CostGapResult:
    budgets: tuple[int, ...]
    success: tuple[float | None, ...]
    performance: tuple[float | None, ...]
    cost: tuple[float | None, ...]
    gap: tuple[float | None, ...]
    configs: tuple[str, ...]
    recommended_budget: int | None
    recommended_config: str | None
    source: tuple[str, ...] = ()  # "measured" | "predicted", per budget
    masks: tuple[str, ...] = ()
    normalization: str = "minmax"
    cost_model: Mapping[str, Any] = field(default_factory=dict)
    fidelity: str | None = None  # of the measured budgets; predicted ones come from the Lasso
    # None: the amortized (or retrained) Lasso's ranking and scale; "bias-corrected": the
    # multi-fidelity model's ranking and predictions, measured budgets only where retrained
    scale: str | None = _omit_none(default=None)


@dataclass(frozen=True)
class CrossRobotRun:
    robot: str
    config: str
    successes: tuple[float, ...]
    fidelity: str | None = None


@dataclass(frozen=True)
class CrossRobot:
    """Sec. V-C: the ranking carried to a four-fingered hand, and the runs of other hands found."""

    channels: tuple[Mapping[str, Any], ...] = ()  # tactopt.analysis.crossrobot.four_finger_importance
    groups: Mapping[str, tuple[str, ...]] = field(default_factory=dict)
    runs: tuple[CrossRobotRun, ...] = ()
    # filled by the pipeline's cross-robot stage (``cross_robot=("allegro", ...)``); empty when
    # the runs were only found in the store: hand -> its task, its all-sensor label (the 100 %
    # of Fig. 7, e.g. "A17"), and label -> trained configuration; the t-tests on the hand's labels
    tasks: Mapping[str, str] = field(default_factory=dict)
    references: Mapping[str, str] = field(default_factory=dict)
    labels: Mapping[str, Mapping[str, str]] = field(default_factory=dict)
    stats: tuple[StatRow, ...] = ()
    # None: the mapping starts from the Lasso's coefficients; "bias-corrected": from the
    # multi-fidelity model's effects (``retrains`` >= 2), as D1..D6 and the guide do
    ranking_from: str | None = _omit_none(default=None)


@dataclass(frozen=True)
class RetrainRow:
    """One configuration retrained by the retrain stage (``--retrains K``, issue 13 item 4)."""

    label: str  # the multi-fidelity strategy's: A21, A0, M1, M2 ...
    config: str
    mask: str
    n_channels: int
    mean_success: float | None  # retrained: mean final success over the pipeline's seeds
    per_seed: tuple[float | None, ...]
    keys: tuple[str, ...]  # the rl runs in the store
    amortized: float | None  # the amortized estimate of the same configuration, if evaluated
    predicted: float | None  # the bias-corrected model's prediction after every retrain
    fidelity: str | None = "retrained"


@dataclass(frozen=True)
class BiasCorrectedChannel:
    name: str
    coef: float | None  # effect on the retrained scale: rho x amortized_coef + bias
    sd: float | None  # posterior sd
    ci: tuple[float | None, ...]  # 95 % posterior interval
    amortized_coef: float | None  # the amortized data's least-squares effect
    bias: float | None  # the per-channel correction d_j
    rank: int


@dataclass(frozen=True)
class Prediction:
    """An amortized configuration's estimate and its bias-corrected prediction."""

    config: str
    amortized: float | None
    predicted: float | None
    sd: float | None


@dataclass(frozen=True)
class RetrainResult:
    """The retrain stage's section: retrained rows and the bias-corrected estimates
    (:mod:`tactopt.analysis.stages.retrain`).

    ``used``: whether the ranking shown is the bias-corrected one (``retrains >=
    min_retrains``); ``reason`` says why or why not.
    """

    strategy: str
    retrains: int
    min_retrains: int
    used: bool
    reason: str
    n_amortized: int
    intercept: float | None
    rho: float | None
    tau: float | None
    sigma: float | None
    channels: tuple[BiasCorrectedChannel, ...]
    ranking: tuple[str, ...]
    retrained: tuple[RetrainRow, ...]
    predictions: tuple[Prediction, ...] = ()
    fidelity: str | None = "amortized+retrained"


@dataclass(frozen=True)
class Provenance:
    version: str
    synthetic: bool
    wall_time_s: float | None
    n_evaluations: int
    started_at: datetime | None
    finished_at: datetime | None
    method: str | None = None
    stage2_stop: str | None = None
    landscape: Mapping[str, Any] | None = None


@dataclass(frozen=True)
class PipelineResult:
    """Everything a pipeline produced, as stored (see the module docstring)."""

    id: str
    task: str
    budget: str
    evaluator: str
    seeds: tuple[int, ...]
    strategy: str
    max_evals: int
    batch_size: int
    verify_tasks: tuple[str, ...]
    transfer: tuple[tuple[str, str], ...]
    stage1: Stage1
    design: tuple[DesignRow, ...]
    active_learning: ActiveLearning
    importance: Importance
    verification: Mapping[str, Mapping[str, VerificationRow]]
    stats: tuple[StatRow, ...]
    cost_gap: CostGapResult
    provenance: Provenance
    # tactopt.analysis.signal.SignalVerdict.to_dict(); None in results written before verdicts
    signal: Mapping[str, Any] | None = None
    method: str = "default"
    cross_robot: CrossRobot = field(default_factory=CrossRobot)
    paper_cost_gap: Mapping[str, Any] | None = _omit_none(default=None)  # method paper only
    runs_budget: int | None = _omit_none(default=None)  # stage 2's budget in training runs, if given
    # the retrain stage (``--retrains K``): absent without retrains, and in results written before it
    retrain: RetrainResult | None = _omit_none(default=None)
    # the robot of a pipeline of another hand than the Shadow (``--hand allegro``): its masks are
    # over that hand's base channels; absent for the Shadow Hand, and in results written before
    hand: str | None = _omit_none(default=None)
    schema: str = SCHEMA
    schema_version: int = SCHEMA_VERSION

    @property
    def synthetic(self) -> bool:
        return bool(self.provenance.synthetic)

    @property
    def hand_name(self) -> str:
        """The pipeline's robot hand (``shadow`` unless :attr:`hand` says otherwise)."""
        return self.hand or "shadow"

    @property
    def design_fidelity(self) -> str | None:
        return combine_fidelity(r.fidelity for r in self.design)

    @property
    def verification_fidelity(self) -> str | None:
        return combine_fidelity(r.fidelity for by in self.verification.values() for r in by.values())

    @property
    def stats_fidelity(self) -> str | None:
        return combine_fidelity(r.fidelity for r in self.stats)

    def to_dict(self) -> dict:
        """The JSON-safe dict stored in the store (``schema`` first)."""
        d = _dump(self)
        return {"schema": d.pop("schema"), "schema_version": d.pop("schema_version"), **d}

    def to_json(self, indent: int | None = 2) -> str:
        return json.dumps(self.to_dict(), indent=indent)

    @classmethod
    def from_dict(cls, d: Mapping) -> PipelineResult:
        """Read a stored result of any :data:`READABLE_SCHEMAS` (older ones migrated)."""
        return _load(cls, migrate(d), "result")

    @classmethod
    def from_json(cls, text: str) -> PipelineResult:
        return cls.from_dict(json.loads(text))


# -- migration -----------------------------------------------------------------------------

_RETRAINED_BY_AMORTIZED = ("A92", "A62", "A39", "A29")


def migrate(d: Mapping) -> dict:
    """A stored result dict in the current schema (``tactopt.pipeline/1`` gains fidelity,
    ``tactopt.pipeline/2``'s ``multifidelity`` is named ``retrain``)."""
    if not isinstance(d, Mapping):
        raise ResultSchemaError(f"a pipeline result must be a JSON object, got {type(d).__name__}")
    schema = d.get("schema")
    if schema == SCHEMA:
        return dict(d)
    if schema not in READABLE_SCHEMAS:
        raise ResultSchemaError(f"schema {schema!r}: this version reads {list(READABLE_SCHEMAS)}")
    d = json.loads(json.dumps(d))  # a deep copy: the caller's dict is left as stored
    if schema == "tactopt.pipeline/1":
        _fidelity_from_evaluator(d)
    if "multifidelity" in d:  # version 2's name of the retrain stage's section
        d["retrain"] = d.pop("multifidelity")
    d["schema"], d["schema_version"] = SCHEMA, SCHEMA_VERSION
    return d


def _fidelity_from_evaluator(d: dict) -> None:
    """Version 1 -> 2: every section's fidelity, from the evaluator that wrote it (in place)."""
    ev = d.get("evaluator")

    def fid(config: str, source_task: str | None = None) -> str:
        if ev == "synthetic":
            return Fidelity.synthetic
        if ev == "amortized" and source_task is None and config not in _RETRAINED_BY_AMORTIZED:
            return Fidelity.amortized
        return Fidelity.retrained

    # a field missing here is left missing: PipelineResult.from_dict then names it
    def rows(*path):
        x = d
        for k in path:
            x = x.get(k) if isinstance(x, Mapping) else None
        return x if isinstance(x, (list, Mapping)) else []

    for c in rows("stage1", "configs"):
        c["fidelity"] = fid(c["config"])
    for r in rows("design"):
        r["fidelity"] = fid(r["config"])
    imp_fid = combine_fidelity([r["fidelity"] for r in rows("design")] + [fid("A21"), fid("A0")])
    if isinstance(d.get("importance"), Mapping):
        d["importance"]["fidelity"] = imp_fid
    for by in rows("verification").values():
        for r in by.values():
            r["fidelity"] = fid(r["config"], r.get("source_task"))
    for r in rows("stats"):
        by = rows("verification").get(r["task"], {})
        r["fidelity"] = combine_fidelity(by[x]["fidelity"] for x in (r["a"], r["b"]) if x in by)
    if isinstance(d.get("cost_gap"), Mapping):
        d["cost_gap"]["fidelity"] = imp_fid


# -- JSON <-> dataclasses (generic, driven by the type hints above) --------------------------


def _dump(o):
    if dataclasses.is_dataclass(o) and not isinstance(o, type):
        out = {}
        for f in dataclasses.fields(o):
            v = getattr(o, f.name)
            if v is None and f.metadata.get("omit_none"):
                continue
            out[f.metadata.get("json", f.name)] = _dump(v)
        return out
    if isinstance(o, enum.Enum):
        return o.value
    if isinstance(o, datetime):
        return o.timestamp()
    if isinstance(o, Mapping):
        return {str(k): _dump(v) for k, v in o.items()}
    if isinstance(o, (list, tuple, np.ndarray)):
        return [_dump(v) for v in o]
    if isinstance(o, (bool, np.bool_)):
        return bool(o)
    if isinstance(o, np.integer):
        return int(o)
    if isinstance(o, (float, np.floating)):
        return float(o) if math.isfinite(float(o)) else None
    return o


@cache
def _hints(cls) -> dict:
    return typing.get_type_hints(cls)


def _load(tp, v, where: str):
    """``v`` (parsed JSON) as type ``tp``; a missing or mistyped field names its path."""
    if tp is Any:
        return v
    origin, args = typing.get_origin(tp), typing.get_args(tp)
    if origin in (typing.Union, types.UnionType):
        if v is None and type(None) in args:
            return None
        (inner,) = [a for a in args if a is not type(None)]
        return _load(inner, v, where)
    if v is None:
        raise ResultSchemaError(f"pipeline result: {where} is missing (null)")
    if dataclasses.is_dataclass(tp):
        if not isinstance(v, Mapping):
            raise ResultSchemaError(f"pipeline result: {where} must be an object")
        kw = {}
        for f in dataclasses.fields(tp):
            name = f.metadata.get("json", f.name)
            if name in v:
                kw[f.name] = _load(_hints(tp)[f.name], v[name], f"{where}.{name}")
            elif f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING:
                raise ResultSchemaError(f"pipeline result: {where}.{name} is missing")
        return tp(**kw)
    if origin is tuple:
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(_load(args[0], x, f"{where}[{i}]") for i, x in enumerate(v))
        return tuple(_load(a, x, f"{where}[{i}]") for i, (a, x) in enumerate(zip(args, v)))
    if origin in (Mapping, dict):
        return {str(k): _load(args[1], x, f"{where}.{k}") for k, x in v.items()}
    if tp is datetime:
        return datetime.fromtimestamp(float(v), UTC)
    if tp in (int, float, str, bool):
        if tp is not str and isinstance(v, str) or tp is int and isinstance(v, float) and v != int(v):
            raise ResultSchemaError(f"pipeline result: {where} must be {tp.__name__}, got {v!r}")
        return tp(v)
    return v


__all__ = [
    "SCHEMA",
    "SCHEMA_VERSION",
    "READABLE_SCHEMAS",
    "ActiveLearning",
    "BIAS_CORRECTED",
    "BiasCorrectedChannel",
    "RetrainResult",
    "Prediction",
    "RetrainRow",
    "ChannelImportance",
    "CostGapResult",
    "CrossRobot",
    "CrossRobotRun",
    "Curve",
    "DesignRow",
    "Fidelity",
    "Group",
    "Importance",
    "PipelineResult",
    "Provenance",
    "ResultSchemaError",
    "SeedRun",
    "Stage1",
    "Stage1Config",
    "StatRow",
    "VerificationRow",
    "combine_fidelity",
    "migrate",
]
