"""Robot hands as data: a model, its touch sensors' taxonomy, its channel layout, its configs.

A :class:`Hand` is a description, not code: where its MuJoCo model is, how the names of its
touch sensors map to finger / segment / face, the finger order of its channels (a task says
which hand is its robot: :attr:`tactopt.envs.Task.hand`). Everything else is derived from
the model by documented rules:

* **sensors**: every MuJoCo ``<touch>`` sensor of the model, in sensor-id order (the order
  the envs append their readings to ``observation``), classified by the hand's naming rule.
  A touch sensor the rule cannot place is an error naming it, never silently dropped (the
  observation would no longer line up).
* **base channel layout**: for each finger in the hand's order, channel 1..3 = the front
  sensors of the proximal, middle and distal segment (merged), 4 = the fingertip, then one
  ``Palm`` channel with every palm sensor; channels with no sensor are left out. On the Shadow
  Hand this rule gives exactly the paper's A21; on a four-fingered hand ``4 x 4 + palm = 17``
  channels ``Thumb1..4, Index1..4, Mid1..4, Ring1..4, Palm``.
* **observation layout**: ``[robot qpos, robot qvel, object qvel (6), achieved goal (7),
  touch values]``; the robot's entries are counted from the model's non-free joints.
* **pruned configurations**: the Shadow Hand keeps the paper's ``A92 .. A0``; any other hand
  has its base ``A<n>`` (all n channels) and ``A0`` (no touch), and subsets / masks of the
  base (:mod:`tactopt.configs`).

The four-fingered hands follow one naming convention (:data:`CONVENTION_PATTERN`):
``touch_<finger>_<segment>`` with finger in ``thumb index middle ring`` and segment in
``proximal middle distal tip``; palm sensors ``touch_palm`` or ``touch_palm_<k>``.
A user's own MJCF hand is described by a TOML hand spec (:mod:`tactopt.hands.spec`).

The type is :mod:`tactopt.hands.base`; this module is the registry of hands (the Shadow
Hand, the packaged four-fingered hands, then users' spec hands) and re-exports the type's
names.
"""

from __future__ import annotations

from pathlib import Path

from tactopt.errors import NotFoundError
from tactopt.hands.base import (
    CONVENTION_PALM_PATTERN,
    CONVENTION_PATTERN,
    FINGER_LABELS,
    Hand,
    HandError,
    ObsLayout,
    anatomy,
    pattern_classifier,
    robot_obs_dim,
    touch_sensor_names,
)
from tactopt.hands.shadow import SHADOW
from tactopt.sensors.shadow import Finger

_HANDS: dict[str, Hand] = {}
MODELS_DIR = Path(__file__).parent / "models"
FOUR_FINGERS = (Finger.THUMB, Finger.INDEX, Finger.MIDDLE, Finger.RING)


def register_hand(hand: Hand, replace: bool = False) -> Hand:
    """Add ``hand`` to the registry (``get_hand(hand.name)`` then finds it).

    Raises
    ------
    HandError
        A different hand of that name is registered and ``replace`` is False.
    """
    old = _HANDS.get(hand.name)
    if old is not None and old is not hand and not replace:
        raise HandError(f"a hand named {hand.name!r} is already registered ({old.description})")
    _HANDS[hand.name] = hand
    return hand


def get_hand(hand: str | Hand | None) -> Hand:
    """The registered hand of that name (``None``: the Shadow Hand, tactopt's default).

    Raises
    ------
    NotFoundError
        An unknown name; the message lists the registered hands.
    """
    if isinstance(hand, Hand):
        return hand
    name = "shadow" if hand is None else str(hand)
    try:
        return _HANDS[name]
    except KeyError:
        raise NotFoundError(
            f"unknown hand {name!r}; choose one of {sorted(_HANDS)} (see `tactopt hands`)"
        ) from None


def hands() -> list[Hand]:
    """Every registered hand, in registration order (Shadow, Allegro, LEAP, then users')."""
    return list(_HANDS.values())


def spec_hand_files() -> tuple[str, ...]:
    """The spec files (absolute paths) of the hand spec hands registered in this process."""
    return tuple(h.source for h in _HANDS.values() if h.source is not None)  # resolved at load


def is_shadow(hand: str | Hand | None) -> bool:
    return get_hand(hand).name == "shadow"


register_hand(SHADOW)
#: sha256 of each packaged model's MJCF at its ``model_version``; a test checks the files
#: against it, so an edited model fails until its version is bumped (and its runs' keys change)
MODEL_DIGESTS = {
    ("allegro", 1): "051ceb2ff431bd737a0ab927c0ece168e57093e82be7bdccda7d9c9e47bac0c3",
    # v2: Menagerie's joint damping 1 (was the description's 3), the thumb base off the cube
    ("allegro", 2): "ffdc903bf4ec73c6bd645a98f9bec17031485cbabb674cbda5d7e1847a608b77",
    ("allegro", 3): "289f9795f8a2f22aca4b05e3072b021e9b9eeb72fe475e355deead2d99711217",
    # v4: the palm tilted 0.15 rad (ring side up), a denser cube (2200), the thumb curled further
    ("allegro", 4): "7b9b0872d4f1d9e327ac68f4f1def6dc72c6c5bbcd2533f6856a42a4f3a72d26",
    # v5: the home pose only (thumb j1-j3 0.6 rad, index/middle/ring j1-j3 at 0.5 of their ranges)
    ("allegro", 5): "6ad449d24e568b6af964be85ee0a58587a73b39321bf510a55006f2fbac50557",
    ("leap", 1): "f5e539a58f8358d503799c4232eb3dc5869a1a6cd16d97ba52dff28461e7121e",
}
# the packaged four-fingered hands: generated models (tactopt.hands._mjcf), palm frame, cube task
for _name, _description, _version in (
    ("allegro", "Wonik Allegro Hand v4 (right): 4 fingers, 16 joints, 17 touch channels", 5),
    ("leap", "LEAP Hand (right): 4 fingers, 16 joints, 17 touch channels", 1),
):
    register_hand(
        Hand(
            name=_name,
            description=_description,
            model=MODELS_DIR / f"{_name}.xml",
            palm_body="palm",
            fingers=FOUR_FINGERS,
            object="cube",
            goal="orientation",
            model_version=_version,
        )
    )
del _name, _description, _version

__all__ = [
    "CONVENTION_PALM_PATTERN",
    "CONVENTION_PATTERN",
    "FINGER_LABELS",
    "FOUR_FINGERS",
    "Hand",
    "HandError",
    "ObsLayout",
    "SHADOW",
    "anatomy",
    "get_hand",
    "hands",
    "is_shadow",
    "pattern_classifier",
    "register_hand",
    "robot_obs_dim",
    "spec_hand_files",
    "touch_sensor_names",
]
