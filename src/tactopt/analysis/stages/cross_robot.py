"""Stage ``cross_robot`` (Sec. V-C): the Shadow Hand's ranking carried to the four-fingered
hands (A17, D1, D6, A0 of each), and the runs the report's Fig. 7 reads.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from tactopt.analysis.crossrobot import cross_robot_configs, four_finger_importance, hand_task
from tactopt.analysis.result import (
    CrossRobot,
    CrossRobotRun,
    StatRow,
    combine_fidelity,
)
from tactopt.analysis.stages.base import PipelineContext, Stage, run_fidelity
from tactopt.analysis.stages.importance import ImportanceOutput
from tactopt.analysis.stats import DEFAULT_COMPARISONS, significance_table
from tactopt.hands import get_hand


def cross_robot_runs(records, labels: dict[str, str]) -> list[CrossRobotRun]:
    """Runs of another hand (``params.hand``) per hand and configuration label.

    A configuration stands for every label it has (D1 and D2 can be the same subset) and
    for its own name.
    """
    names: dict[str, list[str]] = {}
    for label, cfg in labels.items():
        names.setdefault(cfg, []).append(label)
    by: dict[tuple[str, str], list[float]] = {}
    fid: dict[tuple[str, str], set[str]] = {}
    for r in records:
        hand = (r.spec.params or {}).get("hand")
        if hand in (None, "shadow") or "final_success" not in (r.result or {}):
            continue
        by.setdefault((str(hand), r.spec.config), []).append(float(r.result["final_success"]))
        fid.setdefault((str(hand), r.spec.config), set()).add(run_fidelity(r.spec.evaluator))
    return [
        CrossRobotRun(hand, label, tuple(v), combine_fidelity(fid[hand, cfg]))
        for (hand, cfg), v in by.items()
        for label in dict.fromkeys([cfg, *names.get(cfg, [])])
    ]


def hand_runs(records, cross: CrossRobot, budget: str, seeds: Sequence[int]) -> list[CrossRobotRun]:
    """The runs the cross-robot stage trained, read from ``records`` (the store's) by its labels.

    Per hand of ``cross.labels``: every label's configuration on the hand's task at ``budget``
    with ``seeds`` (so other pipelines' runs in the same store do not mix in). A label with no
    complete run is left out.
    """
    by: dict[tuple[str, str, str], dict[int, tuple[float, str]]] = {}
    seeds = {int(s) for s in seeds}
    for r in records:
        hand = (r.spec.params or {}).get("hand")
        if hand not in cross.labels or r.spec.task != cross.tasks.get(hand) or r.spec.budget != budget:
            continue
        if int(r.spec.seed) not in seeds or "final_success" not in (r.result or {}):
            continue
        key = (str(hand), r.spec.task, r.spec.config)
        by.setdefault(key, {})[int(r.spec.seed)] = (float(r.result["final_success"]), r.spec.evaluator)
    out = []
    for hand, labels in cross.labels.items():
        for label, cfg in labels.items():
            got = by.get((hand, cross.tasks[hand], cfg))
            if got:
                vals = [got[s] for s in sorted(got)]
                fid = combine_fidelity(run_fidelity(ev) for _, ev in vals)
                out.append(CrossRobotRun(hand, label, tuple(v for v, _ in vals), fid))
    return out


#: The bars of Fig. 7 besides the hand's all-sensor base (the 100 %), in the figure's order.
CROSS_ROBOT_LABELS = ("A0", "D1", "D6")


def cross_robot_comparisons(reference: str) -> tuple[tuple[str, str], ...]:
    """The t-tests of the cross-robot runs: all vs D1, D1 vs D6 (Table I's), and D6 vs A0 (Fig. 7)."""
    return ((reference, "D1"), ("D1", "D6"), ("D6", "A0"))


def hand_comparisons(hand) -> tuple[tuple[str, str], ...]:
    """The t-tests of a pipeline of ``hand`` (a Hand or its name).

    The paper's on the Shadow Hand (Table I); on another hand, which has no A92, the first
    two of :func:`cross_robot_comparisons`: all sensors vs D1 and D1 vs D6.
    """
    h = get_hand(hand)
    return DEFAULT_COMPARISONS if h.name == "shadow" else cross_robot_comparisons(h.base_config)[:2]


@dataclass
class CrossRobotStage(Stage):
    """The four-finger ranking and groups; with ``hands``, their Fig. 7 runs (Sec. V-C).

    Without hands, the other hands' runs found in the store are reported as they are. With
    hands, each hand's all-sensor base (``A17``), ``A0``, ``D1`` and ``D6`` -- the groups
    of :func:`~tactopt.analysis.crossrobot.cross_robot_configs`, mapped from the Shadow Hand's
    coefficients -- are trained on the hand's task through the pipeline's evaluator (same budget
    and seeds), and the paired t-tests of :func:`cross_robot_comparisons` run on the hand's
    labels. Two labels naming one configuration (D6 empty = A0) are trained once.
    """

    hands: tuple[str, ...] = ()
    name = "cross_robot"

    def run(self, ctx: PipelineContext, imp: ImportanceOutput, labels: dict[str, str]) -> CrossRobot:
        """Map the Shadow Hand's channel effects to the four-fingered hands.

        The effects are those that chose the Shadow Hand's D1..D6 (``imp.effects``: the Lasso,
        or the bias-corrected model when retrains are used), so the hands get the same ranking.
        """
        if ctx.hand != "shadow":  # the mapping of Sec. V-C starts from the Shadow Hand's ranking
            return CrossRobot()
        coef = imp.effects.coef_
        ranking_from = imp.section.groups_from
        ff = four_finger_importance(coef)
        channels = tuple(ff["channels"])
        groups = {k: tuple(v) for k, v in ff["groups"].items()}
        if not self.hands:
            runs = cross_robot_runs(ctx.store.runs(state="complete"), labels)
            return CrossRobot(channels=channels, groups=groups, runs=tuple(runs), ranking_from=ranking_from)
        runs, tasks, refs, hand_labels, stats = [], {}, {}, {}, []
        for hand in self.hands:
            h = get_hand(hand)
            task = hand_task(h)
            configs = cross_robot_configs(coef, h)
            wanted = (h.base_config, *CROSS_ROBOT_LABELS)
            lab = {k: configs[k].name for k in wanted}
            distinct = list(dict.fromkeys(lab.values()))
            by_name = dict(zip(distinct, ctx.evaluate(distinct, task)))
            for k, cfg in lab.items():
                r = by_name[cfg]
                fid = ctx.fidelity(ctx.config(cfg, h.name))  # the hand's, not a Shadow name's
                runs.append(CrossRobotRun(h.name, k, tuple(r.successes.tolist()), fid))
            samples = {task: {k: by_name[cfg].eval_matrix for k, cfg in lab.items()}}
            _, rows = significance_table(samples, cross_robot_comparisons(h.base_config))
            fid = combine_fidelity(ctx.fidelity(ctx.config(c, h.name)) for c in distinct)
            stats += [StatRow(**r, fidelity=fid) for r in rows]
            tasks[h.name], refs[h.name], hand_labels[h.name] = task, h.base_config, lab
        return CrossRobot(
            channels=channels,
            groups=groups,
            runs=tuple(runs),
            tasks=tasks,
            references=refs,
            labels=hand_labels,
            stats=tuple(stats),
            ranking_from=ranking_from,
        )
