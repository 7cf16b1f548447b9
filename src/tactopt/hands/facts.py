"""The kinematic facts of a four-fingered hand, as data: :class:`HandFacts` and its parts.

The fact tables (:mod:`tactopt.hands.allegro`, :mod:`tactopt.hands.leap`) are written in
these types, and :mod:`tactopt.hands._mjcf` builds each hand's MJCF from them; the types
live apart from the builder so that the tables and the builder each import them, and the
builder can list the tables without either importing the other back.
"""

from __future__ import annotations

from dataclasses import dataclass, field

FINGERS = ("thumb", "index", "middle", "ring")
SEGMENTS = ("proximal", "middle", "distal")


@dataclass(frozen=True)
class Fact:
    """A number (or vector) and where it comes from."""

    value: object
    source: str


@dataclass(frozen=True)
class FingerFacts:
    """One finger's chain, all in the palm frame at the zero pose.

    ``anchors[k]`` / ``axes[k]`` / ``ranges[k]``: joint ``<finger>_j<k>``; ``tip``: the
    fingertip end; ``segments``: segment name -> index of the link (link k runs from anchor k
    to anchor k+1, the last link to ``tip``); ``masses``: one per link (kg) or None (density).
    """

    anchors: Fact
    axes: Fact
    ranges: Fact
    tip: Fact
    segments: dict[str, int]
    masses: Fact | None = None
    # link indices whose geom does not touch the cube (the value) and why (the source)
    no_contact: Fact | None = None


@dataclass(frozen=True)
class HandFacts:
    name: str
    title: str
    fingers: dict[str, FingerFacts]
    palm_box: Fact  # (center xyz, half sizes xyz) in the palm frame
    palm_front: Fact  # unit normal of the palm's front face, palm frame
    palm_quat: Fact  # palm frame -> world (w x y z)
    palm_pos: tuple[float, float, float]
    palm_mass: Fact
    link_radius: Fact
    kp: Fact
    kv: Fact | None = None
    damping: Fact | None = None
    forcerange: Fact | None = None
    density: Fact | None = None
    # the cube: 6 cm edge (the Shadow block is 5 cm; these hands are larger), the Shadow block's density
    cube_half: float = 0.03
    cube_density: float = 567.0
    # the rest pose (rad, per finger, FINGERS order inside each): the home keyframe's joint
    # positions and controls, and the cube env centres actions on it; None: the zero pose
    # clipped into the joint ranges, with no keyframe controls (actions centred on mid-range)
    home: Fact | None = None
    notes: tuple[str, ...] = field(default_factory=tuple)
