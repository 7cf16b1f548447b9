"""The hand type: :class:`Hand` (a model, its touch sensors' taxonomy, its channel layout).

What a hand *is*, apart from which hands exist: the registry and the packaged hands are in
:mod:`tactopt.hands` (its ``__init__``), which re-exports every name here. See that
module's docstring for the rules a :class:`Hand` derives its sensors and layout by.
"""

from __future__ import annotations

import functools
import re
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from tactopt.errors import InputError
from tactopt.sensors.shadow import Category, Face, Finger, Segment, SensorSet, sensor_at


class HandError(InputError):
    """A hand that cannot be used: unknown name, a model that does not load, unplaceable sensors."""


#: ``(finger, segment, face, category, is_fingertip)`` of one touch sensor.
Anatomy = tuple[Finger, Segment, Face, Category, bool]
#: A hand's naming rule: a sensor name -> its anatomy, or None when the rule cannot place it.
Classifier = Callable[[str], "Anatomy | None"]

#: Finger names a hand may use (``palm`` is not a finger).
FINGER_NAMES = tuple(f.value for f in Finger if f is not Finger.PALM)
#: Segment names in sensor names and hand specs; ``tip`` is the fingertip sensor.
SEGMENT_NAMES = ("proximal", "middle", "distal", "tip")
#: The naming convention of tactopt's four-fingered hands (named groups ``finger``, ``segment``).
CONVENTION_PATTERN = (
    r"^touch_(?P<finger>thumb|index|middle|ring|little)_(?P<segment>proximal|middle|distal|tip)$"
)
#: Palm sensors under that convention.
CONVENTION_PALM_PATTERN = r"^touch_palm(?:_\w+)?$"

#: Channel name prefix of each finger (the Shadow's are those of the paper's A21).
FINGER_LABELS = {
    Finger.THUMB: "Thumb",
    Finger.FORE: "Fore",
    Finger.INDEX: "Index",
    Finger.MIDDLE: "Mid",
    Finger.RING: "Ring",
    Finger.LITTLE: "Little",
}
_FRONT_POSITION = {Segment.PROXIMAL: 1, Segment.MIDDLE: 2, Segment.DISTAL: 3}
PALM_CHANNEL = "Palm"


def anatomy(finger: str, segment: str) -> Anatomy:
    """The anatomy of a finger sensor from its finger and segment names.

    Parameters
    ----------
    finger : one of :data:`FINGER_NAMES`.
    segment : one of :data:`SEGMENT_NAMES`; ``tip`` is the fingertip sensor (distal segment,
        face ``joint``, as the Shadow Hand's fingertip sphere), the others front pads.

    Returns
    -------
    Anatomy

    Raises
    ------
    ValueError
        An unknown finger or segment; the message lists the allowed ones.
    """
    if finger not in FINGER_NAMES:
        raise ValueError(f"unknown finger {finger!r}; choose one of {list(FINGER_NAMES)}")
    if segment not in SEGMENT_NAMES:
        raise ValueError(f"unknown segment {segment!r}; choose one of {list(SEGMENT_NAMES)}")
    if segment == "tip":
        return Finger(finger), Segment.DISTAL, Face.JOINT, Category.JOINTS, True
    return Finger(finger), Segment(segment), Face.FRONT, Category.KNUCKLES_FRONT, False


PALM_ANATOMY: Anatomy = (Finger.PALM, Segment.PALM, Face.PALM, Category.PALM, False)


def pattern_classifier(
    pattern: str = CONVENTION_PATTERN, palm_pattern: str = CONVENTION_PALM_PATTERN
) -> Classifier:
    """A naming rule from a regex with named groups ``finger`` and ``segment`` and a palm regex.

    Raises
    ------
    ValueError
        A pattern that does not compile, or lacks the named groups.
    """
    rx, palm = re.compile(pattern), re.compile(palm_pattern)
    missing = {"finger", "segment"} - set(rx.groupindex)
    if missing:
        raise ValueError(f"pattern {pattern!r} lacks the named group(s) {sorted(missing)}")

    def classify(name: str) -> Anatomy | None:
        if palm.fullmatch(name):
            return PALM_ANATOMY
        m = rx.fullmatch(name)
        if m is None:
            return None
        return anatomy(m.group("finger"), m.group("segment"))

    return classify


def touch_sensor_names(model) -> list[str]:
    """Names of a loaded ``mujoco.MjModel``'s ``<touch>`` sensors, in sensor-id order."""
    import mujoco

    return [
        model.sensor(i).name
        for i in range(model.nsensor)
        if model.sensor_type[i] == mujoco.mjtSensor.mjSENS_TOUCH
    ]


def robot_obs_dim(model) -> int:
    """Entries before the touch values in the observation: robot qpos + qvel, object qvel, goal.

    The robot's entries are those of every joint but free ones (the object's).
    """
    import mujoco

    free = mujoco.mjtJoint.mjJNT_FREE
    n_q = n_v = 0
    for j in range(model.njnt):
        if model.jnt_type[j] == free:
            continue
        n_q += {mujoco.mjtJoint.mjJNT_BALL: 4}.get(model.jnt_type[j], 1)
        n_v += {mujoco.mjtJoint.mjJNT_BALL: 3}.get(model.jnt_type[j], 1)
    return n_q + n_v + 6 + 7


@dataclass(frozen=True)
class ObsLayout:
    """Where the touch values sit in a hand env's ``observation``: after ``non_touch`` entries."""

    non_touch: int
    n_touch: int

    @property
    def touch(self) -> slice:
        return slice(self.non_touch, self.non_touch + self.n_touch)

    @property
    def size(self) -> int:
        return self.non_touch + self.n_touch


@dataclass(frozen=True, eq=False)
class Hand:
    """A robot hand: its model, naming rule and finger order; the rest is derived from the model.

    Attributes
    ----------
    name : registry name (``shadow``, ``allegro``, ``leap``, or a spec's).
    description : one line for ``tactopt hands``.
    model : path of the MJCF file, or a function returning a ``mujoco.MjModel``.
    fingers : finger order of the channel layout (thumb first).
    classify : the naming rule (:func:`pattern_classifier`).
    palm_body : body whose frame sensor positions are given in (default: world frame).
    object, goal : the manipulated object and goal type (from a hand spec; informative).
    source : the hand spec file it was read from, if any.
    digest : a hand spec's content hash (sha256 of the spec and its MJCF file); its runs carry
        it in their key, and a worker process loads the spec file whose hash matches
        (:func:`tactopt.envs.spec_tasks.ensure_spec_task`).
    """

    name: str
    description: str
    model: Path | Callable[[], Any]
    fingers: tuple[Finger, ...]
    classify: Classifier = field(default_factory=pattern_classifier, repr=False)
    palm_body: str | None = None
    object: str | None = None
    goal: str | None = None
    source: str | None = None
    digest: str | None = None
    #: the packaged model's version: bumped whenever its MJCF changes, and (above 1) part of
    #: its runs' keys, so a run trained on an older model is never read back as this one's
    model_version: int = 1
    # the Shadow Hand keeps its own discovery (tactopt.sensors.shadow) and the paper's configs
    sensor_source: Callable[[], SensorSet] | None = field(default=None, repr=False)
    builtin_configs: tuple[str, ...] | None = None
    obs_non_touch: int | None = None

    # -- the model -------------------------------------------------------------------

    @property
    def model_path(self) -> Path | None:
        """The MJCF file (None for a builder)."""
        return None if callable(self.model) else Path(self.model)

    def load_model(self):
        """The hand's ``mujoco.MjModel``.

        Raises
        ------
        HandError
            The file is missing or MuJoCo cannot load it (MuJoCo's reason in the message).
        """
        import mujoco

        if callable(self.model):
            return self.model()
        path = Path(self.model)
        if not path.is_file():
            raise HandError(f"hand {self.name!r}: model file {str(path)!r} does not exist")
        try:
            return mujoco.MjModel.from_xml_path(str(path))
        except ValueError as e:  # MuJoCo's parse / compile errors
            reason = " ".join(str(e).split())
            raise HandError(f"hand {self.name!r}: model {str(path)!r} does not load: {reason}") from None

    # -- sensors ---------------------------------------------------------------------

    @functools.cached_property
    def sensors(self) -> SensorSet:
        """The hand's touch sensors, discovered from its model (sensor-id order).

        Raises
        ------
        HandError
            The model does not load, has no touch sensor, or has one the naming rule cannot place.
        """
        if self.sensor_source is not None:
            return self.sensor_source()
        import mujoco

        model = self.load_model()
        data = mujoco.MjData(model)
        mujoco.mj_forward(model, data)
        non_touch = self.obs_layout_of(model).non_touch
        if self.palm_body is not None:
            body = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, self.palm_body)
            if body < 0:
                raise HandError(f"hand {self.name!r}: the model has no body {self.palm_body!r} (palm_body)")
            rot, origin = data.xmat[body].reshape(3, 3), data.xpos[body]
        else:
            rot, origin = None, None
        out = []
        for sid in range(model.nsensor):
            if model.sensor_type[sid] != mujoco.mjtSensor.mjSENS_TOUCH:
                continue
            name = model.sensor(sid).name
            try:
                a = self.classify(name)
            except ValueError as e:
                raise HandError(f"hand {self.name!r}: touch sensor {name!r}: {e}") from None
            if a is None:
                raise HandError(
                    f"hand {self.name!r}: touch sensor {name!r} matches none of the hand's naming rules"
                )
            p = data.site_xpos[int(model.sensor(sid).objid[0])]
            if rot is not None:
                p = rot.T @ (p - origin)  # world -> palm frame
            out.append(sensor_at(name, a, len(out), non_touch, p))
        if not out:
            raise HandError(f"hand {self.name!r}: the model has no <touch> sensor")
        return SensorSet(out)

    def obs_layout_of(self, model) -> ObsLayout:
        non_touch = self.obs_non_touch if self.obs_non_touch is not None else robot_obs_dim(model)
        return ObsLayout(non_touch, len(touch_sensor_names(model)))

    @functools.cached_property
    def obs_layout(self) -> ObsLayout:
        """Where the touch values sit in the hand's observation, and how many there are."""
        if self.obs_non_touch is not None:
            return ObsLayout(self.obs_non_touch, len(self.sensors))
        return ObsLayout(self.sensors[0].obs_index, len(self.sensors))

    # -- channels and configurations ---------------------------------------------------

    @functools.cached_property
    def base_channels(self) -> tuple[tuple[str, tuple[str, ...]], ...]:
        """The base channel layout: ``(channel name, member sensor names)`` in order.

        Per finger (the hand's order): 1..3 = front sensors of proximal / middle / distal
        (merged), 4 = fingertip; then ``Palm`` = every palm sensor. Empty channels are left out.
        """
        s = self.sensors
        chans: list[tuple[str, tuple[str, ...]]] = []
        for f in self.fingers:
            for seg, k in _FRONT_POSITION.items():
                members = tuple(x.name for x in s.select(finger=f, segment=seg, face=Face.FRONT))
                if members:
                    chans.append((f"{FINGER_LABELS[f]}{k}", members))
            tips = tuple(x.name for x in s if x.finger is f and x.is_fingertip)
            if tips:
                chans.append((f"{FINGER_LABELS[f]}4", tips))
        palm = tuple(x.name for x in s if x.face is Face.PALM)
        if palm:
            chans.append((PALM_CHANNEL, palm))
        return tuple(chans)

    @functools.cached_property
    def channel_names(self) -> tuple[str, ...]:
        return tuple(n for n, _ in self.base_channels)

    @functools.cached_property
    def n_channels(self) -> int:
        return len(self.base_channels)

    @property
    def base_config(self) -> str:
        """Name of the all-channel configuration: ``A21`` (Shadow), ``A17`` (four fingers)."""
        return f"A{self.n_channels}"

    @property
    def config_names(self) -> tuple[str, ...]:
        """The built-in (pruned) configurations of this hand, largest first."""
        if self.builtin_configs is not None:
            return self.builtin_configs
        return (self.base_config, "A0")

    def to_dict(self) -> dict:
        return {
            "name": self.name,
            "description": self.description,
            "model": str(self.model_path) if self.model_path is not None else "<builder>",
            "fingers": [f.value for f in self.fingers],
            "object": self.object,
            "goal": self.goal,
            "source": self.source,
        }


# ---------------------------------------------------------------------------------------
# The registry
