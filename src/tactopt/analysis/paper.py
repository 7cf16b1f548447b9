"""The paper's Section IV, exactly: its stage-2 loop, its Lasso settings and its cost gap.

``--method paper`` (:class:`tactopt.method.Method`) selects everything here; the default
method (Plackett-Burman design, bootstrap-interval partition, ``minmax`` cost gap) is
tactopt's own. Where the paper is ambiguous and what was chosen: docs/method.md.

* **Stage 2** (Sec. IV-B): ``B1..B10`` (:func:`~tactopt.analysis.designs.b_design`), then
  GP maximum-variance acquisition (Eq. 3) over all 2^21 subsets, until the largest
  predictive std is below 0.05 or the paper's ten configurations ``C1..C10`` are spent
  (:class:`PaperStrategy`). The GP is trained on every evaluated configuration, A21 and
  A0 of stage 1 included when they were measured.
* **Importance** (Sec. IV-C): Lasso with ``lambda = 0.001``, 1000 iterations, tol 1e-4,
  and the sign of each coefficient as the three-way partition.
* **Cost gap** (Sec. VI-G, Fig. 6): over the verification configurations (A92, A21, D1..D6,
  A0), performance is the success normalized to A92 (Fig. 5b) averaged over every task
  they were evaluated on; cost is linear in the sensor count, normalized to the full
  92-sensor array; the optimum maximizes performance minus cost (:func:`paper_cost_gap`).
"""

from __future__ import annotations

import numpy as np

from tactopt.analysis.designs import anchors, b_design
from tactopt.analysis.strategies import MAX_GP_EVALS, UncertaintyStrategy
from tactopt.analysis.surrogate import masks_to_ints
from tactopt.hands import get_hand

#: Sec. IV-B: stop when the largest predictive std is below this.
STD_THRESHOLD = 0.05
#: The paper's acquisitions C1..C10 (Sec. VI-B): the loop's cap.
N_ACQUISITIONS = 10
#: why the paper's method refuses a stage-2 setting (a strategy, max_evals, a runs budget)
STAGE2 = "its stage 2 is Sec. IV-B: B1..B10, then GP picks to std < 0.05 or C10"
#: Sec. IV-C: lambda of Eq. (4) and the sign rule of the three-way partition.
ALPHA = 0.001
CLASSIFY = "sign"
#: Full array size: the cost normalization of :func:`paper_cost_gap`.
N_FULL = 92

STOP_STD = "max_std_below_threshold"
STOP_CAP = "c_configurations_exhausted"


class PaperStrategy(UncertaintyStrategy):
    """Sec. IV-B: ``B1..B10``, then GP uncertainty sampling until std < 0.05 or ``C10``.

    A21 and A0 (stage 1) may be told; they train the GP (they are evaluated
    configurations) but are neither proposed nor counted as ``C`` acquisitions.

    Parameters
    ----------
    n_acquisitions : int
        The cap on ``C`` configurations (10 in the paper).
    std_threshold : float
        Stop when the largest latent predictive std over all subsets is below this.
    gp_params : dict, optional
        Keyword arguments of :class:`~tactopt.analysis.surrogate.GPSurrogate`.
    random_state : int, Generator or None

    Attributes
    ----------
    stop_reason : str or None
        :data:`STOP_STD` or :data:`STOP_CAP` once :meth:`should_stop` is true.
    """

    name = "paper"

    def __init__(
        self,
        n_acquisitions: int = N_ACQUISITIONS,
        std_threshold: float = STD_THRESHOLD,
        gp_params: dict | None = None,
        random_state=None,
        hand=None,
    ):
        self.n_acquisitions = int(n_acquisitions)
        self.stop_reason: str | None = None
        labels, X = anchors(get_hand(hand).n_channels)
        self._anchor_label = dict(zip(masks_to_ints(X).tolist(), labels))
        super().__init__(
            max_evals=MAX_GP_EVALS,
            std_threshold=std_threshold,
            gp_params=gp_params,
            random_state=random_state,
            hand=hand,
        )

    def initial_design(self):
        return b_design(self.channel_names)

    def _is_c(self, z: int) -> bool:
        return z not in self._initial_label and z not in self._anchor_label

    @property
    def n_c(self) -> int:
        """``C`` configurations told so far."""
        return sum(self._is_c(z) for z in self._told)

    def _record(self, z: int, value: float) -> None:
        if z in self._anchor_label and z not in self._labels:
            self._labels[z] = self._anchor_label[z]  # an anchor is not a C acquisition
        super()._record(z, value)

    def ask(self, n: int = 1):
        # B1..B10 first (the base class proposes the initial design first), then at most
        # n_acquisitions C configurations in all
        taken = self._taken()
        b_left = sum(z not in set(taken) for z, _ in self._initial)
        c_left = self.n_acquisitions - sum(self._is_c(z) for z in taken)
        room = b_left + max(c_left, 0)
        if n < 1 or room > 0:
            return super().ask(n if n < 1 else min(n, room))  # n < 1: the base class's error
        return []

    def should_stop(self) -> bool:
        if any(z not in self._told for z, _ in self._initial):
            return False  # the paper fits its first GP on B1..B10
        # the std check first: it also records the last GP's max std, C10's included
        if super().should_stop():
            self.stop_reason = STOP_STD
            return True
        if self.n_c >= self.n_acquisitions:
            self.stop_reason = STOP_CAP
            return True
        return False

    def stop_detail(self) -> str | None:
        """The stop reason in words, with the last max std."""
        if self.stop_reason is None:
            return None
        ms = self.max_std_history[-1][1] if self.max_std_history else float("nan")
        if self.stop_reason == STOP_STD:
            return f"max predictive std {ms:.4f} < {self.std_threshold} after {self.n_c} C configurations"
        return f"{self.n_c} C configurations evaluated (the paper's cap); max predictive std {ms:.4f}"


def paper_cost_gap(verification: dict, n_channels: dict[str, int]) -> dict:
    """The paper's performance-cost gap (Sec. VI-G, Fig. 6) from the verification results.

    Parameters
    ----------
    verification : dict
        ``{task: {label: {"config", "mean_success", ...}}}`` as in the pipeline result; every
        task must hold ``A92`` (the 100 % reference of Fig. 5b).
    n_channels : dict
        Label -> number of sensors of its configuration (A92 = 92).

    Returns
    -------
    dict
        ``{"labels", "n_sensors", "performance", "cost", "gap", "tasks", "optimum",
        "optimum_config", "normalization", "cost_model"}``; labels by sensor count, descending.
    """
    tasks = [t for t, rows in verification.items() if rows.get("A92", {}).get("mean_success")]
    if not tasks:
        return {"labels": [], "tasks": [], "optimum": None, "optimum_config": None}
    labels = [lab for lab in verification[tasks[0]] if all(lab in verification[t] for t in tasks)]
    labels.sort(key=lambda lab: (-n_channels[lab], lab))
    perf = np.array(
        [
            np.mean(
                [verification[t][lab]["mean_success"] / verification[t]["A92"]["mean_success"] for t in tasks]
            )
            for lab in labels
        ]
    )
    cost = np.array([n_channels[lab] / N_FULL for lab in labels])
    gap = perf - cost
    k = int(np.argmax(gap))
    return {
        "labels": labels,
        "configs": [verification[tasks[0]][lab]["config"] for lab in labels],
        "n_sensors": [int(n_channels[lab]) for lab in labels],
        "performance": perf.tolist(),
        "cost": cost.tolist(),
        "gap": gap.tolist(),
        "tasks": tasks,
        "optimum": labels[k],
        "optimum_config": verification[tasks[0]][labels[k]]["config"],
        "normalization": "S / S(A92) per task (Fig. 5b), averaged over tasks",
        "cost_model": f"linear: n_sensors / {N_FULL}",
    }
