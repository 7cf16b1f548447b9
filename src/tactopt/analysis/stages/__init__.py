"""The stages of the pipeline, one module each, named by the stage's id.

:class:`~tactopt.analysis.pipeline.Pipeline` runs them in this order (the paper's
sections in brackets); each is a small object with ``run`` and ``state_dict``, takes the
outputs of earlier stages as arguments and returns its own, so no stage reaches into
another:

================  ====================  ===================================================
module (= id)     class                 what it does
================  ====================  ===================================================
``stage1``        ``CoarsePruning``     A92, A62, A39, A29, A21, A0; ``P = S / S_max``
                                        (Sec. IV-A, Eq. 1)
``design``        ``Design``            the strategy's initial design and acquisitions
                                        (Sec. IV-B)
``retrain``       ``Retrain``           ``retrains`` full retrains chosen by the
                                        multi-fidelity strategy (amortized evaluator only)
``importance``    ``ImportanceStage``   Lasso on every A21 subset measured (Sec. IV-C, Eq. 4)
``verification``  ``Verification``,     D1..D6 with the baselines on ``verify_tasks``
                  ``Transfer``          (Sec. V-A); the same configurations deployed
                                        zero-shot on other tasks (Sec. V-B)
``stats``         ``Statistics``        paired t-tests A92 vs A21, A21 vs D1, D1 vs D6
                                        (Sec. IV-D)
``cost_gap``      ``CostGapStage``      performance-cost gap, gated by the signal verdict
                                        (Sec. VI-G)
``cross_robot``   ``CrossRobotStage``   the ranking carried to a four-fingered hand
                                        (Sec. V-C)
================  ====================  ===================================================

``base`` holds what they share: :class:`PipelineContext` (the store, the evaluator, the hand,
the progress callback) and the :class:`Stage` type.

Every evaluation goes through the store, so a stage re-run after an interruption reads
back what finished. The only state that cannot be read back is the sampling stage's (the
design asked so far and the strategy's own state, :meth:`Strategy.state_dict`) and the
retrain stage's (the configurations asked so far): that is what ``state_dict`` saves.
"""

from tactopt.analysis.stages.base import (
    PipelineContext,
    ProgressFn,
    Stage,
    base_of,
    fidelity_of,
    run_fidelity,
)
from tactopt.analysis.stages.cost_gap import CostGapOutput, CostGapStage
from tactopt.analysis.stages.cross_robot import (
    CROSS_ROBOT_LABELS,
    CrossRobotStage,
    cross_robot_comparisons,
    cross_robot_runs,
    hand_comparisons,
    hand_runs,
)
from tactopt.analysis.stages.design import Design, DesignOutput
from tactopt.analysis.stages.importance import ImportanceOutput, ImportanceStage
from tactopt.analysis.stages.retrain import Retrain, RetrainOutput, n_amortized_configs
from tactopt.analysis.stages.stage1 import CoarsePruning
from tactopt.analysis.stages.stats import Statistics
from tactopt.analysis.stages.verification import Transfer, Verification, VerificationOutput

__all__ = [
    "CROSS_ROBOT_LABELS",
    "CoarsePruning",
    "CostGapOutput",
    "CostGapStage",
    "CrossRobotStage",
    "ImportanceOutput",
    "ImportanceStage",
    "ProgressFn",
    "RetrainOutput",
    "Retrain",
    "Design",
    "DesignOutput",
    "Stage",
    "Statistics",
    "PipelineContext",
    "Transfer",
    "Verification",
    "VerificationOutput",
    "base_of",
    "cross_robot_comparisons",
    "cross_robot_runs",
    "fidelity_of",
    "hand_comparisons",
    "hand_runs",
    "n_amortized_configs",
    "run_fidelity",
]
