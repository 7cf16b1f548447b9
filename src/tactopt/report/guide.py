"""The deployment guide of a stored pipeline (Sec. VI-G): what `tactopt guide` shows, as one object.

:func:`build_guide` reads a pipeline's result from the store, re-ranks its cost gap under a
user's cost model (performance per sensor budget does not depend on cost, so nothing is
retrained), picks the best configuration within a sensor budget, and, given a failure
probability, evaluates each budget's configuration with failing sensors on the pipeline's
configuration-conditioned run (:mod:`tactopt.analysis.robustness`). When the pipeline's data
cannot separate configurations (its :class:`~tactopt.analysis.signal.SignalVerdict`), the
guide withholds every recommendation and keeps the rows in budget order, since an order of
noise would read as a ranking. :func:`tactopt.report.text.print_guide` prints it.
"""

from __future__ import annotations

import contextlib
import dataclasses
from dataclasses import dataclass
from pathlib import Path

from tactopt.analysis import robustness as R
from tactopt.analysis.costgap import CostGap, CostModel, check_budget, cost_gap_from_dict
from tactopt.analysis.result import PipelineResult
from tactopt.analysis.signal import SignalVerdict, signal_from_result
from tactopt.configs import resolve
from tactopt.envs.tasks import task_hand
from tactopt.hands import get_hand
from tactopt.report.data import load_pipeline_result, source_runs
from tactopt.training.policy import load_policy


@dataclass(frozen=True)
class Guide:
    """A pipeline's deployment guide: its cost gap (re-ranked), verdict and picks."""

    pipeline: str
    evaluator: str
    signal: SignalVerdict
    cost_gap: CostGap
    #: the sensor budget asked for (``--sensors``) and the best configuration within it
    sensors: int | None = None
    recommendation: dict | None = None
    #: each budget's success with every sensor failing with probability ``failure_p``
    failure_p: float | None = None
    robustness: dict | None = None

    @property
    def synthetic(self) -> bool:
        return self.evaluator == "synthetic"

    @property
    def withheld(self) -> bool:
        """No recommendation: the data cannot separate configurations."""
        return bool(self.cost_gap.withheld)

    def order(self) -> list:
        """The rows' sensor budgets: most robust first with a robustness column, except when
        the guide is withheld; else in budget order."""
        budgets = list(self.cost_gap.to_dict()["budgets"])
        if self.robustness is not None and not self.withheld:
            budgets.sort(key=lambda k: -self.robustness[k].mean)
        return budgets

    def to_dict(self) -> dict:
        """`tactopt guide --format json`."""
        return {
            "pipeline": self.pipeline,
            "evaluator": self.evaluator,
            "signal": self.signal.to_dict(),
            "cost_gap": self.cost_gap.to_dict(),
            "recommendation": self.recommendation,
            "robustness": None
            if self.robustness is None
            else {str(k): dataclasses.asdict(e) for k, e in self.robustness.items()},
        }


def cost_model_for(cost_file: str | Path | None, exponent: float = 1.0, hand=None) -> CostModel:
    """A cost model from a cost file (TOML/JSON) and a super-linear ``exponent``; with another
    ``hand`` than the Shadow (a Hand or its name), its channels are the costed ones."""
    h = get_hand(hand)
    channels = None if h.name == "shadow" else h.channel_names
    if cost_file is None:
        return CostModel(exponent=exponent)
    cm = CostModel.from_file(cost_file, channels)
    if exponent != 1.0:
        cm = CostModel(costs=cm.costs, exponent=exponent, default=cm.default, channels=channels)
    return cm


def check_guide_options(sensors: int | None, failure_p: float | None, exponent: float) -> None:
    """What :func:`build_guide` would refuse, checked before the store is read."""
    if sensors is not None:
        check_budget(sensors)
    if failure_p is not None:
        R.check_probability(failure_p, "--failure-p")
    if exponent != 1.0:
        CostModel(exponent=exponent)  # the exponent's own check


def build_guide(
    store,
    pipeline_id: str | None = None,
    *,
    sensors: int | None = None,
    cost_file: str | Path | None = None,
    cost_exponent: float = 1.0,
    failure_p: float | None = None,
    progress=None,
) -> Guide:
    """The guide of ``pipeline_id``'s result (default the latest) in ``store``.

    ``cost_file`` / ``cost_exponent``: re-rank under this cost model (over the pipeline's
    hand's channels); ``sensors``: also the best configuration within that many sensors;
    ``failure_p``: also each budget's expected success when every sensor fails with this
    probability (needs the pipeline's conditioned run); ``progress(text)`` is a context
    manager shown while those episodes run.
    """
    check_guide_options(sensors, failure_p, cost_exponent)
    pid, result = load_pipeline_result(store, pipeline_id)
    data = result.to_dict()
    hand = result.hand  # a pipeline of another hand: its masks and channels (None: the Shadow)
    custom = cost_file is not None or cost_exponent != 1.0
    cm = cost_model_for(cost_file, cost_exponent, hand) if custom else None
    sig = signal_from_result(data)
    cg = cost_gap_from_dict(data["cost_gap"], cm, signal=sig, hand=hand)
    pick = cg.recommend(sensors) if sensors is not None else None
    robust = None
    if failure_p is not None:
        robust = _robustness(store, result, cg, failure_p, progress)
    return Guide(pid, result.evaluator, sig, cg, sensors, pick, failure_p, robust)


def _robustness(store, result: PipelineResult, cg: CostGap, p: float, progress) -> dict:
    """Each budget's configuration at failure probability ``p``, on the pipeline's conditioned run."""
    sources = source_runs(store, result.task)  # the report's rule: the pipeline task's, lowest seed first
    if not sources:
        raise R.RobustnessError(
            "--failure-p needs the configuration-conditioned run an amortized pipeline was evaluated "
            f"from; store {getattr(store, 'path', 'the store')!r} has none (run `tactopt pipeline "
            "--evaluator amortized` first)"
        )
    policy = load_policy(sources[0], store)
    hand = task_hand(policy.task)
    d = cg.to_dict()
    guide = {k: resolve(d["configs"][k], hand=hand).channel_names for k in d["budgets"]}
    with (progress or (lambda _: contextlib.nullcontext()))(
        f"evaluating {len(guide)} configurations at failure probability {p:g}"
    ):
        return R.guide_robustness(R.env_runner(policy), policy, R.policy_layout(policy), guide, p)
