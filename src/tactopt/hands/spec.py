"""Hand specs: any MJCF hand described in a TOML file, with no code.

A hand spec names the model and says which finger and segment each touch sensor is on,
either one by one or by a naming pattern::

    name = "my-gripper"
    description = "two-fingered gripper"          # optional
    model = "gripper.xml"                          # MJCF; relative to the spec file
    fingers = ["thumb", "index"]                   # optional: channel order (default: the
                                                   # fingers that have sensors, thumb first)
    object = "cube"                                # the manipulated object
    goal = "orientation"                           # the goal type
    palm_body = "palm"                             # optional: frame of the sensor positions

    # either a naming pattern (named groups `finger` and `segment`) ...
    pattern = '^touch_(?P<finger>[a-z]+)_(?P<segment>[a-z]+)$'
    palm_pattern = '^touch_palm(_\\w+)?$'          # optional (this is the default)

    # ... or, for names that follow no pattern, one entry per sensor (these win over it)
    [sensors]
    pad_left = { finger = "thumb", segment = "distal" }
    nail_left = { finger = "thumb", segment = "tip" }
    base_plate = "palm"

Without ``pattern`` and ``[sensors]`` the names must follow tactopt's convention
(:data:`tactopt.hands.CONVENTION_PATTERN`). Fingers are ``thumb fore index middle ring
little``; segments ``proximal middle distal`` (front pads) and ``tip`` (the fingertip).

Loading checks everything before the hand is used: the model loads, every touch sensor of
the model is placed by the spec, every sensor the spec names is a touch sensor of the model,
and every finger listed has sensors. Each problem is a :class:`HandSpecError` naming the file
and the entry; ``description``, ``palm_body``, ``pattern`` and ``palm_pattern`` are strings,
and a value of another type is such an error too.
"""

from __future__ import annotations

import enum
import hashlib
import re
from pathlib import Path

from tactopt.errors import clip, parse_table_file, read_user_file
from tactopt.hands import register_hand
from tactopt.hands.base import (
    CONVENTION_PALM_PATTERN,
    CONVENTION_PATTERN,
    FINGER_NAMES,
    PALM_ANATOMY,
    Hand,
    HandError,
    anatomy,
    touch_sensor_names,
)
from tactopt.sensors.shadow import Finger


class HandSpecError(HandError):
    """A hand spec that cannot be used; the message names the file and the entry."""


class ObjectKind(str, enum.Enum):
    CUBE = "cube"  # the cube of the Allegro / LEAP reorientation tasks


class GoalKind(str, enum.Enum):
    ORIENTATION = "orientation"  # a random target orientation, as the block-rotate tasks


_KEYS = {
    "name",
    "description",
    "model",
    "fingers",
    "object",
    "goal",
    "palm_body",
    "pattern",
    "palm_pattern",
    "sensors",
}
_NAME_RE = re.compile(r"^[a-z][a-z0-9_-]*$")
#: The optional keys whose value is a string.
_STRING_KEYS = ("description", "palm_body", "pattern", "palm_pattern")


def _enum(kind: type[enum.Enum], value, what: str, err) -> enum.Enum:
    try:
        return kind(value)
    except ValueError:
        raise err(f"{what} {clip(value)} is not supported; choose one of {[k.value for k in kind]}") from None


def load_hand_spec(path: str | Path, register: bool = True) -> Hand:
    """The :class:`Hand` a TOML hand spec describes, checked against its model.

    Parameters
    ----------
    path : the ``.toml`` file.
    register : add the hand to the registry (:func:`tactopt.hands.get_hand` then finds it;
        a spec loaded again replaces its earlier version).

    Returns
    -------
    Hand

    Raises
    ------
    HandSpecError
        A malformed file, an unknown key, finger, segment, object or goal, a model that does not
        load, a sensor the model lacks, a touch sensor the spec does not place, a finger with
        no sensors; the message names the file and the entry.
    """
    p = Path(path)
    where = f"hand spec {str(p)!r}"

    def err(msg: str) -> HandSpecError:
        return HandSpecError(f"{where}: {msg}")

    if p.suffix.lower() != ".toml":
        raise HandSpecError(f"{where}: use a .toml file")
    text = read_user_file(p, "hand spec", HandSpecError)
    raw = parse_table_file(text, ".toml", f"{where}: malformed TOML", HandSpecError)
    unknown = set(raw) - _KEYS
    if unknown:
        raise err(f"unknown key(s) {clip(sorted(unknown))}; allowed: {', '.join(sorted(_KEYS))}")
    for key in ("name", "model", "object", "goal"):
        if not isinstance(raw.get(key), str) or not raw[key].strip():
            raise err(f"'{key}' is required (a string)")
    for key in _STRING_KEYS:
        if key in raw and not isinstance(raw[key], str):
            raise err(f"'{key}' must be a string, got {clip(raw[key])}")
    name = raw["name"].strip()
    if not _NAME_RE.match(name):
        raise err(f"name {clip(name)}: use lower-case letters, digits, '-' and '_', starting with a letter")
    if name == "shadow":
        raise err("name 'shadow' is the built-in Shadow Hand's; choose another")
    obj = _enum(ObjectKind, raw["object"], "object", err)
    goal = _enum(GoalKind, raw["goal"], "goal", err)

    model_path = Path(raw["model"])
    if not model_path.is_absolute():
        model_path = p.parent / model_path
    probe = Hand(name=name, description="", model=model_path, fingers=())
    try:
        found = model_path.is_file()
    except OSError as e:  # a name the OS refuses (too long)
        raise err(f"model: model file {clip(str(model_path))} cannot be read: {e.strerror or e}") from None
    if not found:  # as load_model says it, with the name clipped
        raise err(f"model: model file {clip(str(model_path))} does not exist")
    try:
        model = probe.load_model()
    except HandError as e:
        raise err(f"model: {str(e).split(': ', 1)[1]}") from None
    in_model = touch_sensor_names(model)

    classify = _classifier(raw, in_model, err)
    placed = {}
    for s in in_model:
        try:
            a = classify(s)
        except ValueError as e:
            raise err(f"touch sensor {s!r}: {e}") from None
        if a is None:
            raise err(
                f"touch sensor {s!r} of the model is placed neither by [sensors] nor by the pattern"
                " (every touch sensor must be: the observation holds them all)"
            )
        placed[s] = a
    has_sensors = {a[0] for a in placed.values()}
    if "fingers" in raw:
        fl = raw["fingers"]
        if not isinstance(fl, list) or not fl or not all(isinstance(f, str) for f in fl):
            raise err("'fingers' must be a non-empty list of finger names")
        fingers = []
        for f in fl:
            if f not in FINGER_NAMES:
                raise err(f"fingers: unknown finger {clip(f)}; choose from {list(FINGER_NAMES)}")
            if Finger(f) not in has_sensors:
                raise err(f"fingers: finger {f!r} has no touch sensors in the model")
            fingers.append(Finger(f))
        if len(set(fingers)) != len(fingers):
            raise err("fingers: a finger is listed twice")
        missing = sorted(f.value for f in has_sensors - set(fingers) - {Finger.PALM})
        if missing:
            raise err(f"fingers: finger(s) {missing} have sensors but are not listed")
    else:
        fingers = [Finger(f) for f in FINGER_NAMES if Finger(f) in has_sensors]
    if not fingers:
        raise err("no touch sensor is on a finger")

    hand = Hand(
        name=name,
        description=raw.get("description") or f"{len(fingers)}-fingered hand from {p.name}",
        model=model_path,
        fingers=tuple(fingers),
        classify=classify,
        palm_body=raw.get("palm_body"),
        object=obj.value,
        goal=goal.value,
        source=str(p.resolve()),  # absolute: workers and a later chdir find the same file
        digest=spec_digest(text, model_path),
    )
    try:
        hand.sensors  # noqa: B018  (discovers and checks now, not at first use)
    except HandError as e:
        raise err(str(e)) from None
    if register:
        register_hand(hand, replace=True)
    return hand


def spec_digest(text: str, model_path: Path) -> str:
    """The content hash a spec hand's runs carry in their key: sha256 of the spec's text and
    its MJCF file's bytes (files the MJCF includes are not hashed)."""
    h = hashlib.sha256(text.encode())
    h.update(b"\0")
    h.update(Path(model_path).read_bytes())
    return h.hexdigest()


def _compile(pattern: str, key: str, err) -> re.Pattern:
    """``re.compile(pattern)``; a pattern that is not a regular expression is ``err`` naming ``key``."""
    try:
        return re.compile(pattern)
    except (re.error, OverflowError) as e:  # OverflowError: a repetition count like a{99999999999}
        raise err(f"{key}: not a regular expression ({e})") from None
    except RecursionError:
        raise err(f"{key}: not a regular expression (nested too deeply)") from None


def _classifier(raw: dict, in_model: list[str], err):
    """The spec's naming rule: ``[sensors]`` entries first, then the pattern (or the convention)."""
    table = raw.get("sensors", {})
    if not isinstance(table, dict):
        raise err("[sensors] must be a table of sensor = {finger, segment} or sensor = 'palm'")
    explicit = {}
    model_set = set(in_model)
    for s, v in table.items():
        if s not in model_set:
            close = [n for n in in_model if s.lower() in n.lower() or n.lower() in s.lower()][:3]
            hint = f"; did you mean {close}?" if close else ""
            raise err(f"[sensors] {clip(s)}: the model has no touch sensor of that name{hint}")
        if v == "palm":
            explicit[s] = PALM_ANATOMY
            continue
        if (
            not isinstance(v, dict)
            or set(v) != {"finger", "segment"}
            or not all(isinstance(x, str) for x in v.values())
        ):
            raise err(f'[sensors] {s!r}: give {{ finger = ..., segment = ... }} or "palm"')
        try:
            explicit[s] = anatomy(v["finger"], v["segment"])
        except ValueError as e:
            raise err(f"[sensors] {s!r}: {e}") from None
    pattern = raw.get("pattern")
    palm_pattern = raw.get("palm_pattern", CONVENTION_PALM_PATTERN)
    if pattern is None and explicit:
        rx = None
    else:
        rx = _compile(pattern or CONVENTION_PATTERN, "pattern", err)
        palm_rx = _compile(palm_pattern, "palm_pattern", err)
        missing = {"finger", "segment"} - set(rx.groupindex)
        if missing:
            raise err(f"pattern {clip(rx.pattern)} lacks the named group(s) {sorted(missing)}")

    def classify(name: str):
        if name in explicit:
            return explicit[name]
        if rx is None:
            return None
        if palm_rx.fullmatch(name):
            return PALM_ANATOMY
        m = rx.fullmatch(name)
        return None if m is None else anatomy(m.group("finger"), m.group("segment"))

    return classify
