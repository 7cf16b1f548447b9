"""Sensor configurations: channels, the paper's A-configurations, subsets, masks, files.

A *configuration* is an ordered list of named *channels*; a channel reads 1 exactly when
at least one of its raw sensors is active (logical OR). Built-in configurations follow the
paper's coarse-pruning rules (Section IV-A), applied in sequence to the discovered sensors:

========  =====================================================================  ========
name      rule                                                                   channels
========  =====================================================================  ========
``A92``   every sensor its own channel                                           92
``A62``   dorsal (``_back_``) sensors removed                                    62
``A39``   the front sensors of each phalanx merged into one channel              39
``A29``   joint spheres removed except the fingertip ones                        29
``A21``   palm and metacarpal sensors merged into one ``Palm`` channel           21
``A0``    no touch (proprioception only)                                         0
========  =====================================================================  ========

The 21 channels of A21 are ``Thumb1..4, Fore1..4, Mid1..4, Ring1..4, Little1..4, Palm``
with 1 = proximal front, 2 = middle front, 3 = distal front, 4 = fingertip sphere.

A subset of a built-in is written ``A21[Thumb2,Ring2]`` (canonical form: channels in the
base's order, no spaces); a subset of A21 is also a 21-character 0/1 *mask* in that order.
The empty subset of A21 is ``A0`` and the full one ``A21``.

Other hands (:mod:`tactopt.hands`): every function here takes ``hand`` (a name or a
:class:`tactopt.hands.Hand`; default the Shadow Hand, whose behaviour above is unchanged).
A hand other than the Shadow has its base ``A<n>`` (its n channels, e.g. ``A17`` on the
Allegro and LEAP hands) and ``A0``; its subsets ``A17[Thumb4,Palm]`` and n-character masks
work as above. A :class:`Config` records its hand; a configuration of another hand is an
error that names the hand it belongs to.
"""

from __future__ import annotations

import functools
import re
from collections import Counter
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from tactopt.errors import InputError, clip, parse_table_file, read_user_file
from tactopt.hands import Hand, HandError, get_hand, hands
from tactopt.sensors import Face, Finger, Segment, SensorSet, shadow_hand_sensors


class ConfigError(InputError):
    """A configuration, channel, mask or config file is invalid; the message says why."""


FINGER_LABELS = {
    Finger.THUMB: "Thumb",
    Finger.FORE: "Fore",
    Finger.MIDDLE: "Mid",
    Finger.RING: "Ring",
    Finger.LITTLE: "Little",
}
FINGERS = (Finger.THUMB, Finger.FORE, Finger.MIDDLE, Finger.RING, Finger.LITTLE)
_POSITION_OF_SEGMENT = {Segment.PROXIMAL: 1, Segment.MIDDLE: 2, Segment.DISTAL: 3}

#: Channel names of A21, in order.
A21_CHANNELS: tuple[str, ...] = tuple(f"{FINGER_LABELS[f]}{k}" for f in FINGERS for k in (1, 2, 3, 4)) + (
    "Palm",
)
N_A21 = len(A21_CHANNELS)
BUILTIN_NAMES = ("A92", "A62", "A39", "A29", "A21", "A0")


@dataclass(frozen=True)
class Channel:
    """A named channel: the logical OR of its raw sensors (full MuJoCo names)."""

    name: str
    sensors: tuple[str, ...]

    def to_dict(self) -> dict:
        return {"name": self.name, "sensors": list(self.sensors)}


@dataclass(frozen=True)
class Config:
    """An ordered tuple of channels with a name.

    ``hand``: the name of the hand whose sensors the channels hold (default the Shadow Hand).
    """

    name: str
    channels: tuple[Channel, ...]
    hand: str = "shadow"

    def __post_init__(self):
        validate_channels(self.channels, config_name=self.name, sensors=_hand_sensors(self.hand))

    @property
    def n_channels(self) -> int:
        return len(self.channels)

    @property
    def channel_names(self) -> list[str]:
        return [c.name for c in self.channels]

    @property
    def sensor_names(self) -> list[str]:
        return [s for c in self.channels for s in c.sensors]

    def channel(self, name: str) -> Channel:
        for c in self.channels:
            if c.name == name:
                return c
        raise ConfigError(
            f"configuration {self.name!r} has no channel {name!r}; its channels are {self.channel_names}"
        )

    def touch_index_groups(self, sensors: SensorSet | None = None) -> list[np.ndarray]:
        """For each channel, the indices (0..91 on the Shadow) of its sensors among the touch values."""
        sensors = sensors or _hand_sensors(self.hand) or shadow_hand_sensors()
        return [np.array([sensors.get(s).touch_index for s in c.sensors]) for c in self.channels]

    def touch_matrix(self, sensors: SensorSet | None = None) -> np.ndarray:
        """Boolean matrix ``M`` (channels x touch sensors): channel i = OR_j (M[i, j] & touch[j])."""
        sensors = sensors or _hand_sensors(self.hand) or shadow_hand_sensors()
        m = np.zeros((self.n_channels, len(sensors)), dtype=bool)
        for i, idx in enumerate(self.touch_index_groups(sensors)):
            m[i, idx] = True
        return m

    def to_dict(self) -> dict:
        d = {"name": self.name, "channels": [c.to_dict() for c in self.channels]}
        if self.hand != "shadow":  # Shadow configs keep the dict (and run keys) they always had
            d["hand"] = self.hand
        return d


def _hand_sensors(hand) -> SensorSet | None:
    """The sensors of ``hand`` (None for the Shadow Hand: the callees' default)."""
    h = get_hand(hand)
    return None if h.name == "shadow" else h.sensors


def _owners(name: str, but: Hand) -> list[str]:
    """The hands other than ``but`` that have a built-in configuration ``name``."""
    out = []
    for h in hands():
        if h is but:
            continue
        try:
            if name in h.config_names:
                out.append(h.name)
        except HandError:  # a hand whose model is missing cannot own anything
            continue
    return out


def _not_this_hands(name: str, hand: Hand) -> str:
    """`` ('A17' is a configuration of hand(s) allegro, leap)`` or an empty string."""
    owners = _owners(name, hand)
    if not owners:
        return ""
    return f"; {name!r} is a configuration of hand(s) {', '.join(owners)}, not of hand {hand.name!r}"


def validate_channels(channels, config_name: str = "?", sensors: SensorSet | None = None) -> None:
    """Raise :class:`ConfigError` on an unknown sensor, an empty/duplicated channel, or a
    sensor in two channels."""
    sensors = sensors or shadow_hand_sensors()
    seen_names: set[str] = set()
    owner: dict[str, str] = {}
    cfg = clip(config_name)
    for ch in channels:
        if not ch.name:
            raise ConfigError(f"configuration {cfg}: a channel has an empty name")
        name = clip(ch.name)
        if ch.name in seen_names:
            raise ConfigError(f"configuration {cfg}: duplicated channel {name}")
        seen_names.add(ch.name)
        if not ch.sensors:
            raise ConfigError(f"configuration {cfg}: channel {name} has no sensors")
        for s in ch.sensors:
            if sensors.resolve_name(s) != s:
                full = sensors.resolve_name(s)
                why = f" (write it in full: {full!r})" if full else " (see `tactopt sensors`)"
                raise ConfigError(f"configuration {cfg}: channel {name} has unknown sensor {clip(s)}{why}")
            if owner.get(s) == ch.name:
                raise ConfigError(f"configuration {cfg}: sensor {s!r} is listed twice in channel {name}")
            if s in owner:
                raise ConfigError(
                    f"configuration {cfg}: sensor {s!r} is in two channels, {clip(owner[s])} and {name}"
                )
            owner[s] = ch.name


# ---------------------------------------------------------------------------------------
# The paper's A-configurations, derived by rules (Section IV-A)
# ---------------------------------------------------------------------------------------


def _single(sensor) -> Channel:
    return Channel(sensor.short, (sensor.name,))


def builtin(name: str, hand: str | Hand | None = None) -> Config:
    """One of the paper's configurations ``A92, A62, A39, A29, A21, A0``, or of another hand.

    Parameters
    ----------
    name : a built-in configuration of ``hand`` (:attr:`tactopt.hands.Hand.config_names`).
    hand : the hand (default the Shadow Hand).

    Returns
    -------
    Config

    Raises
    ------
    ConfigError
        ``name`` is not one of the hand's; the message names the hands it belongs to.
    """
    return _builtin(name, get_hand(hand))


@functools.cache
def _builtin(name: str, hand: Hand) -> Config:
    if hand.name != "shadow":
        if name not in hand.config_names:
            raise ConfigError(
                f"unknown built-in configuration {clip(name)} for hand {hand.name!r}; choose one of "
                f"{list(hand.config_names)}{_not_this_hands(name, hand)}"
            )
        if name == "A0":
            return Config("A0", (), hand=hand.name)
        return Config(name, tuple(Channel(n, m) for n, m in hand.base_channels), hand=hand.name)
    if name not in BUILTIN_NAMES:
        raise ConfigError(
            f"unknown built-in configuration {clip(name)}; choose one of {list(BUILTIN_NAMES)}"
            f"{_not_this_hands(name, hand)}"
        )
    s = shadow_hand_sensors()
    if name == "A0":
        return Config("A0", ())
    if name == "A92":
        return Config("A92", tuple(_single(x) for x in s))
    if name == "A62":  # dorsal sensors removed (-30)
        return Config("A62", tuple(_single(x) for x in s if x.face is not Face.BACK))

    # A39: front sensors of each phalanx merged (-23); joint spheres and palm kept single.
    def phalanx_front(f, seg) -> Channel:
        members = tuple(x.name for x in s.select(finger=f, segment=seg, face=Face.FRONT))
        return Channel(f"{FINGER_LABELS[f]}{_POSITION_OF_SEGMENT[seg]}", members)

    def joint(f, seg) -> Channel:
        (x,) = s.select(finger=f, segment=seg, face=Face.JOINT)
        label = "4" if x.is_fingertip else f"J{_POSITION_OF_SEGMENT[seg]}"
        return Channel(f"{FINGER_LABELS[f]}{label}", (x.name,))

    segs = (Segment.PROXIMAL, Segment.MIDDLE, Segment.DISTAL)
    palm = [x for x in s if x.face is Face.PALM]
    if name == "A39":
        chans = []
        for f in FINGERS:
            chans += [phalanx_front(f, g) for g in segs]
            chans += [joint(f, g) for g in segs]
        chans += [_single(x) for x in palm]
        return Config("A39", tuple(chans))
    # A29: joint spheres removed except fingertips (-10)
    fingers = [ch for f in FINGERS for ch in [phalanx_front(f, g) for g in segs] + [joint(f, Segment.DISTAL)]]
    if name == "A29":
        return Config("A29", tuple(fingers + [_single(x) for x in palm]))
    # A21: palm and metacarpal sensors consolidated into one channel (-8)
    return Config("A21", tuple(fingers + [Channel("Palm", tuple(x.name for x in palm))]))


# ---------------------------------------------------------------------------------------
# Subsets and masks
# ---------------------------------------------------------------------------------------

_SUBSET_RE = re.compile(r"^\s*(A\d+)\s*\[(.*)\]\s*$", re.S)
_MASK_RE = re.compile(r"^[01]+$")


def list_configs() -> list[Config]:
    """The built-in configurations (paper, Section IV-A), largest first.

    Returns
    -------
    list of Config
        ``A92``, ``A62``, ``A39``, ``A29``, ``A21``, ``A0`` (:data:`BUILTIN_NAMES`).
    """
    return [builtin(n) for n in BUILTIN_NAMES]


def subset(base: str, channel_names, hand: str | Hand | None = None) -> Config:
    """The subset of built-in ``base`` (of ``hand``) keeping ``channel_names``, in canonical form."""
    b = builtin(base, hand)
    wanted = list(channel_names)
    known = set(b.channel_names)
    for n in wanted:
        if n not in known:
            raise ConfigError(
                f"unknown channel {clip(n)} in {base}[...]; {base}'s channels are {b.channel_names}"
            )
    dup = sorted(n for n, k in Counter(wanted).items() if k > 1)  # Counter: linear in the list
    if dup:
        raise ConfigError(f"channel(s) {dup} listed twice in {base}[...]")
    keep = set(wanted)
    chans = tuple(c for c in b.channels if c.name in keep)
    return Config(canonical_subset_name(base, [c.name for c in chans], hand), chans, hand=b.hand)


def canonical_subset_name(base: str, ordered_names, hand: str | Hand | None = None) -> str:
    h = get_hand(hand)
    n = len(builtin(base, h).channels)
    if base == h.base_config and len(ordered_names) == 0:
        return "A0"
    if len(ordered_names) == n:
        return base
    return f"{base}[{','.join(ordered_names)}]"


def mask_to_config(mask, hand: str | Hand | None = None) -> Config:
    """A21 subset from a 21-element boolean sequence or a 21-character 0/1 string.

    Another ``hand``: the subset of its base (``A17`` ...) from an n-element mask.
    """
    h = get_hand(hand)
    m = parse_mask(mask, h)
    return subset(h.base_config, [n for n, bit in zip(h.channel_names, m) if bit], h)


def parse_mask(mask, hand: str | Hand | None = None) -> np.ndarray:
    """A 21-bool array from a 0/1 string, an int bit field (bit i = channel i) or a sequence.

    Another ``hand``: n bools, one per channel of its base.
    """
    h = get_hand(hand)
    base, names = h.base_config, h.channel_names
    N_A21 = len(names)  # noqa: N806  (the Shadow's messages, unchanged, say N_A21)
    if isinstance(mask, (int, np.integer)) and not isinstance(mask, bool):
        if not 0 <= int(mask) < 2**N_A21:
            raise ConfigError(f"integer mask {mask} is out of range [0, 2^{N_A21})")
        return ((int(mask) >> np.arange(N_A21)) & 1).astype(bool)
    if isinstance(mask, str):
        t = mask.strip()
        order = f"one 0/1 per {base} channel: {','.join(names)}"
        bad = next((i for i, c in enumerate(t) if c not in "01"), None)
        if bad is not None:
            raise ConfigError(
                f"mask {clip(mask)} has {t[bad]!r} at position {bad + 1}; a mask holds only 0s and 1s ({order})"
            )
        if len(t) != N_A21:
            raise ConfigError(f"mask {clip(mask)} has {len(t)} characters, a mask has {N_A21} ({order})")
        return np.array([c == "1" for c in t], dtype=bool)
    arr = np.asarray(mask)
    if arr.shape != (N_A21,):
        raise ConfigError(f"mask has shape {arr.shape}, expected ({N_A21},)")
    if not np.isin(arr, (0, 1)).all():
        raise ConfigError("mask entries must be 0/1 or booleans")
    return arr.astype(bool)


def mask_to_string(mask, hand: str | Hand | None = None) -> str:
    """The 0/1 string of a mask of ``hand``'s base (default the Shadow Hand's A21)."""
    return "".join("1" if b else "0" for b in parse_mask(mask, hand))


def mask_to_int(mask, hand: str | Hand | None = None) -> int:
    """The integer code (bit i = channel i) of a mask of ``hand``'s base (default A21)."""
    m = parse_mask(mask, hand).astype(np.int64)
    return int(np.dot(m, 1 << np.arange(len(m), dtype=np.int64)))


def config_to_mask(config: Config) -> np.ndarray:
    """The A21 mask of a configuration whose channels are A21 channels (A21, A0, A21[...]).

    Another hand's configuration: its mask over that hand's base channels.
    """
    h = get_hand(config.hand)
    a21 = {c.name: c for c in builtin(h.base_config, h).channels}
    for c in config.channels:
        if c.name not in a21 or a21[c.name] != c:
            raise ConfigError(
                f"configuration {config.name!r} is not a subset of {h.base_config} (channel {c.name!r})"
            )
    names = set(config.channel_names)
    return np.array([n in names for n in h.channel_names], dtype=bool)


# ---------------------------------------------------------------------------------------
# Config files and the one entry point, resolve()
# ---------------------------------------------------------------------------------------


def load_config_file(path: str | Path, hand: str | Hand | None = None) -> Config:
    """Load a user configuration from TOML or JSON.

    Two forms are accepted::

        # explicit channels (raw sensor names, with or without the robot0:TS_ prefix)
        name = "fingertips"
        [[channels]]
        name = "ThumbTip"
        sensors = ["thtip_tip"]

        # or a subset of a built-in
        name = "my-subset"
        base = "A21"
        channels = ["Thumb2", "Ring2"]

    An optional ``hand = "allegro"`` says whose sensors or base the file names (default
    ``hand``, else the Shadow Hand); a file for another hand than ``hand`` is an error.
    ``name``, ``base``, ``description`` and ``hand`` are strings; any other value, and any
    malformed entry, is a :class:`ConfigError` naming the file and the key.
    """
    p = Path(path)
    if p.suffix.lower() not in (".toml", ".json"):
        raise ConfigError(f"config file {clip(str(p))}: use a .toml or .json extension")
    text = read_user_file(p, "config file", ConfigError)
    raw = parse_table_file(text, p.suffix, f"config file {str(p)!r} is malformed", ConfigError)
    return config_from_dict(raw, source=str(p), hand=hand)


_CONFIG_KEYS = ("name", "base", "channels", "description", "hand")


def config_from_dict(raw: dict, source: str = "<dict>", hand: str | Hand | None = None) -> Config:
    """A configuration from its dict (:meth:`Config.to_dict`, a config file's table).

    ``hand``: the hand it must be for; the dict's own ``hand`` key (default the Shadow Hand)
    must agree with it.
    """
    if not isinstance(raw, dict):
        raise ConfigError(f"{source}: expected a table/object at top level")
    unknown = set(raw) - set(_CONFIG_KEYS)
    if unknown:
        raise ConfigError(
            f"{source}: unknown key(s) {clip(sorted(unknown))}; allowed: {', '.join(_CONFIG_KEYS)}"
        )
    for key in ("name", "base", "description", "hand"):
        if key in raw and not isinstance(raw[key], str):
            raise ConfigError(f"{source}: {key!r} must be a string, got {clip(raw[key])}")
    if "hand" in raw:
        try:
            own = get_hand(raw["hand"])
        except InputError:
            known = sorted(x.name for x in hands())
            raise ConfigError(
                f"{source}: 'hand': unknown hand {clip(raw['hand'])}; choose one of {known} (see `tactopt hands`)"
            ) from None
        if hand is not None and get_hand(hand) is not own:
            raise ConfigError(
                f"{source}: configuration is for hand {own.name!r}, not for hand {get_hand(hand).name!r}"
            )
        hand = own
    h = get_hand(hand)
    name = raw.get("name") or Path(source).stem
    channels = raw.get("channels")
    if channels is None or not isinstance(channels, list):
        raise ConfigError(f"{source}: 'channels' must be a list")
    try:
        if "base" in raw:
            base = raw["base"]
            if not all(isinstance(c, str) for c in channels):
                raise ConfigError(f"with 'base', 'channels' is a list of channel names of {clip(base)}")
            return Config(name, subset(base, channels, h).channels, hand=h.name)
        return Config(name, _channels_from_list(channels, h), hand=h.name)
    except ConfigError as e:
        raise ConfigError(f"{source}: {e}") from None


def _channels_from_list(channels: list, h: Hand) -> tuple[Channel, ...]:
    """The channels of a config file's ``[[channels]]`` tables (``name`` and ``sensors``)."""
    s = _hand_sensors(h) or shadow_hand_sensors()
    see = "`tactopt sensors`" if h.name == "shadow" else f"`tactopt sensors --hand {h.name}`"
    chans = []
    for i, ch in enumerate(channels):
        if not isinstance(ch, dict) or "name" not in ch or "sensors" not in ch:
            raise ConfigError(f"channel #{i + 1} needs 'name' and 'sensors'")
        unknown = sorted(str(k) for k in set(ch) - {"name", "sensors"})
        if unknown:  # a typo such as 'sensor' beside 'sensors' would otherwise pass unseen
            raise ConfigError(
                f"channel #{i + 1}: unknown key(s) {clip(unknown)}; a channel has only 'name' and 'sensors'"
            )
        if not isinstance(ch["name"], str) or not ch["name"]:
            raise ConfigError(f"channel #{i + 1}: 'name' must be a non-empty string, got {clip(ch['name'])}")
        name = clip(ch["name"])
        if not isinstance(ch["sensors"], list) or not all(isinstance(x, str) for x in ch["sensors"]):
            raise ConfigError(f"channel {name}: 'sensors' must be a list of sensor names")
        full = []
        for sname in ch["sensors"]:
            r = s.resolve_name(sname)
            if r is None:
                raise ConfigError(f"channel {name} has unknown sensor {clip(sname)} (see {see})")
            full.append(r)
        chans.append(Channel(ch["name"], tuple(full)))
    return tuple(chans)


def resolve(spec: str | Config, hand: str | Hand | None = None) -> Config:
    """A configuration from a built-in name, ``BASE[ch,...]``, a 21-char A21 mask, or a file.

    Parameters
    ----------
    spec : the configuration (a :class:`Config` is returned as is, after the hand check).
    hand : the hand it is for (default the Shadow Hand), e.g. ``resolve("A17", hand="allegro")``.

    Returns
    -------
    Config

    Raises
    ------
    ConfigError
        An invalid configuration, or one of another hand (the message names that hand).
    """
    h = get_hand(hand)
    if isinstance(spec, Config):
        if hand is not None and spec.hand != h.name:
            raise ConfigError(
                f"configuration {spec.name!r} is for hand {spec.hand!r}, not for hand {h.name!r}"
            )
        return spec
    builtins = h.config_names
    t = str(spec).strip()
    if t in builtins:
        return builtin(t, h)
    m = _SUBSET_RE.match(t)
    if m:
        base, body = m.group(1), m.group(2)
        if base not in builtins:
            raise ConfigError(
                f"unknown base configuration {clip(base)}; choose one of {list(builtins)}{_not_this_hands(base, h)}"
            )
        names = [x.strip() for x in body.split(",")]
        if names == [""]:
            names = []  # `A21[]`: the empty subset
        elif "" in names:
            raise ConfigError(f"configuration {clip(t)} has an empty channel name (two commas in a row?)")
        return subset(base, names, h)
    if t.isdigit():  # all digits: meant as a mask; parse_mask says what is wrong with it
        return mask_to_config(t, h)
    p = Path(t)
    if p.suffix.lower() in (".toml", ".json"):
        return load_config_file(p, h)
    example = "A21[Thumb2,Ring2]" if h.name == "shadow" else f"{h.base_config}[{h.channel_names[-1]}]"
    raise ConfigError(
        f"cannot read configuration {clip(spec)}: give a built-in ({', '.join(builtins)}), "
        f"a subset like '{example}', a {h.n_channels}-character"
        f" 0/1 mask, or a .toml/.json file{_not_this_hands(t, h)}"
    )


def canonical_name(spec: str | Config, hand: str | Hand | None = None) -> str:
    return resolve(spec, hand).name


def is_named(config: Config) -> bool:
    """Whether ``config.name`` alone rebuilds ``config`` without reading a file.

    True for the built-ins, ``BASE[...]`` subsets and A21 masks in canonical form. A run spec
    stores such a configuration by its name only, which keeps the run keys it had before
    specs carried channels; any other one (a config file's, a hand-built :class:`Config`) is
    stored with its channels, since its name may not resolve again or may be shared by a
    different configuration.

    Parameters
    ----------
    config : the configuration to test.

    Returns
    -------
    bool
        True when ``resolve(config.name) == config``, names ending in ``.toml``/``.json``
        excluded (resolving those would read whatever file has that name).
    """
    name = config.name
    if Path(name).suffix.lower() in (".toml", ".json"):
        return False
    try:
        return resolve(name, hand=config.hand) == config
    except ConfigError:
        return False
