"""Short task names -> Gymnasium-Robotics env ids."""

from __future__ import annotations

import enum
from dataclasses import dataclass

import numpy as np

from tactopt.errors import InputError
from tactopt.hands import Hand, HandError, get_hand, hands


class TouchMode(str, enum.Enum):
    BOOLEAN = "boolean"  # the paper's setting (Section III-B): 1 on contact, else 0
    CONTINUOUS = "continuous"


#: The object's part of every hand env's ``observation`` (Gymnasium-Robotics' layout, kept by
#: :mod:`tactopt.envs.cube`): the 13 entries before the touch values are the object's linear
#: and angular velocity, then its pose (position, quaternion: the achieved goal). Offsets from
#: the start of those 13 entries.
OBJECT_OBS: dict[str, slice] = {
    "linear-velocity": slice(0, 3),
    "angular-velocity": slice(3, 6),
    "position": slice(6, 9),
    "orientation": slice(9, 13),
}
OBJECT_OBS_SIZE = 13


def hidden_indices(hidden: tuple[str, ...], non_touch: int, task: str | None = None) -> np.ndarray:
    """Indices into ``observation`` of the object's ``hidden`` parts (:data:`OBJECT_OBS`).

    ``non_touch``: the entries before the touch values (the hand's ``obs_layout``); the
    object's 13 entries end there. An unknown part is an :class:`InputError` naming it.
    """
    unknown = [h for h in hidden if h not in OBJECT_OBS]
    if unknown:
        where = f"task {task!r}: " if task else ""
        raise InputError(f"{where}unknown hidden part(s) {unknown}; choose from {list(OBJECT_OBS)}")
    start = non_touch - OBJECT_OBS_SIZE
    idx = [np.arange(start + OBJECT_OBS[h].start, start + OBJECT_OBS[h].stop) for h in hidden]
    return np.concatenate(idx) if idx else np.zeros(0, dtype=np.intp)


@dataclass(frozen=True)
class Task:
    name: str
    env_stem: str  # e.g. "HandManipulateBlock"
    description: str
    hand: str = "shadow"  # the robot (tactopt.hands); the cube tasks' envs are tactopt.envs.cube
    #: parts of the object's state (:data:`OBJECT_OBS`) zeroed in ``observation``, so the policy
    #: must infer them from touch and the hand's own joints. ``achieved_goal`` (the reward's and
    #: HER's input) keeps the true pose: only what the policy sees changes.
    hidden: tuple[str, ...] = ()

    def __post_init__(self):
        hidden_indices(self.hidden, OBJECT_OBS_SIZE, task=self.name)  # unknown part: InputError

    def env_id(self, touch: TouchMode = TouchMode.BOOLEAN, dense: bool = False) -> str:
        if dense and self.env_stem.startswith("Tactopt"):
            raise InputError(f"task {self.name!r} has no dense-reward variant")
        kind = "BooleanTouchSensors" if TouchMode(touch) is TouchMode.BOOLEAN else "ContinuousTouchSensors"
        return f"{self.env_stem}_{kind}{'Dense' if dense else ''}-v1"


TASKS: dict[str, Task] = {
    t.name: t
    for t in [
        Task("block", "HandManipulateBlock", "block: full position + rotation goal (paper's main task)"),
        Task("block-rotate-z", "HandManipulateBlockRotateZ", "block: rotate about z"),
        # block-rotate-z with parts of the block's state hidden from the policy, so that touch
        # has something to add: block-rotate-z's observation holds the block's full pose and
        # velocity, and its configurations' amortized successes differ by no more than their
        # noise (benchmarks/results/amortized_validation.json, between_config_signal). How the
        # block moves (pose-only: a pose tracker without velocities), and also where it sits in
        # the hand (orientation-only), must come from touch and the hand's joints. Measured at
        # `quick`: they do not separate configurations either (benchmarks/results/touch_tasks.json).
        Task(
            "block-rotate-z-pose-only",
            "HandManipulateBlockRotateZ",
            "block: rotate about z; the policy sees the block's pose, not its velocity",
            hidden=("linear-velocity", "angular-velocity"),
        ),
        Task(
            "block-rotate-z-orientation-only",
            "HandManipulateBlockRotateZ",
            "block: rotate about z; the policy sees the block's orientation only",
            hidden=("position", "linear-velocity", "angular-velocity"),
        ),
        Task("block-rotate-parallel", "HandManipulateBlockRotateParallel", "block: z + parallel rotation"),
        Task("block-rotate-xyz", "HandManipulateBlockRotateXYZ", "block: full rotation"),
        Task("egg", "HandManipulateEgg", "egg: full position + rotation goal"),
        Task("egg-rotate", "HandManipulateEggRotate", "egg: rotation only"),
        Task("pen", "HandManipulatePen", "pen: full position + rotation goal"),
        Task("pen-rotate", "HandManipulatePenRotate", "pen: rotation only"),
        # new objects for zero-shot transfer (tactopt.envs.objects)
        Task(
            "pentagonal-prism",
            "TactoptHandManipulatePentagonalPrism",
            "pentagonal prism (transfer from block)",
        ),
        Task("capsule", "TactoptHandManipulateCapsule", "capsule (transfer from egg)"),
        # four-fingered hands (tactopt.envs.cube): the block-rotate-z goal on a cube
        Task("allegro-cube", "TactoptAllegroCube", "Allegro Hand v4: rotate a cube about z", hand="allegro"),
        Task("leap-cube", "TactoptLeapCube", "LEAP Hand: rotate a cube about z", hand="leap"),
    ]
}


def resolve_task(name: str) -> Task:
    """The :class:`Task` for a short name; an unknown name is an error listing the known ones."""
    try:
        return TASKS[name]
    except KeyError:
        raise InputError(f"unknown task {name!r}; choose one of {sorted(TASKS)}") from None


def task_hand(task: str) -> Hand:
    """The robot hand of ``task`` (its :attr:`Task.hand`, a :class:`tactopt.hands.Hand`)."""
    return get_hand(resolve_task(task).hand)


def env_id(task: str, touch: TouchMode | str = TouchMode.BOOLEAN, dense: bool = False) -> str:
    return resolve_task(task).env_id(TouchMode(touch), dense)


def hand_rows() -> list[dict]:
    """Every registered hand as a JSON-able row: its facts, sensors, channels, configurations
    and tasks (`tactopt hands`). A hand whose model cannot be read says why in ``problem``."""
    rows = []
    for h in hands():
        try:
            info = {
                "touch_sensors": len(h.sensors),
                "channels": h.n_channels,
                "configs": list(h.config_names),
            }
        except HandError as e:  # a built-in hand whose model file is missing: say so, list the rest
            info = {"touch_sensors": None, "channels": None, "configs": [], "problem": str(e)}
        rows.append({**h.to_dict(), **info, "tasks": [t.name for t in TASKS.values() if t.hand == h.name]})
    return rows
