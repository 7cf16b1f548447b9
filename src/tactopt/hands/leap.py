"""Kinematic facts of the LEAP Hand (right; Shaw, Agarwal, Pathak, RSS 2023), for :mod:`tactopt.hands._mjcf`.

Numbers read (not copied as a file) from MuJoCo Menagerie's ``leap_hand/right_hand.xml``
(derived from the public LEAP Hand URDF): body offsets and joint axes composed into joint
anchors and axes in the palm frame at the zero pose (x = along the fingers, y = across,
index side +, z = palm normal, front = -z), joint ranges, link masses, palm collision extent,
position gains. Motor: Dynamixel XC330-M288-T, stall torque 0.93 N m and no-load speed 81 rpm
at 5.0 V (ROBOTIS e-manual; the LEAP Hand API powers the hand at 5 V): with the API's
current limit (550 mA of the 1.80 A stall current) the actuators' force limit and, as stall
torque / no-load speed, the joint damping. That the LEAP Hand uses this
motor is the commonly reported build, not checked against a LEAP source here. Chain per
finger, as the paper's universal MCP joint: MCP flexion, then the side-to-side joint that
turns with it, then PIP and DIP flexion.
"""

from __future__ import annotations

from tactopt.hands.facts import Fact, FingerFacts, HandFacts

_M = "MuJoCo Menagerie leap_hand/right_hand.xml"
_FINGER_RANGES = Fact(
    [(-0.314, 2.23), (-1.047, 1.047), (-0.506, 1.885), (-0.366, 2.042)],
    f"{_M} classes mcp/rot/pip/dip",
)
_FINGER_MASSES = Fact([0.044, 0.032, 0.037, 0.016], f"{_M} inertials of *_bs, *_px, *_md, *_ds")
_FINGER_AXES = Fact(
    [(0, 1, 0), (0, 0, -1), (0, 1, 0), (0, 1, 0)], f"{_M} joint axes (0 0 -1) composed into the palm frame"
)
_FINGER_ANCHORS = (
    f"{_M}: MCP at the *_bs body position, then 0.0381 (MCP->rot), 0.015 (rot->PIP), 0.0361 (PIP->DIP) m "
    "along +x; the rot axis's 0.014 m sideways offset from the finger's centre line is dropped"
)
_FINGER_TIP = f"0.05 m past the DIP: about twice the distal link's centre-of-mass offset 0.027 m ({_M})"


def _finger(x0, y0):
    z = -0.019  # MCP -0.0187, PIP/DIP -0.0195 in the source
    a = [(x0, y0, z), (x0 + 0.0381, y0, z), (x0 + 0.0531, y0, z), (x0 + 0.0892, y0, z)]
    return FingerFacts(
        anchors=Fact(a, _FINGER_ANCHORS),
        axes=_FINGER_AXES,
        ranges=_FINGER_RANGES,
        tip=Fact((x0 + 0.1392, y0, z), _FINGER_TIP),
        segments={"proximal": 0, "middle": 2, "distal": 3},
        masses=_FINGER_MASSES,
    )


LEAP = HandFacts(
    name="leap",
    title="LEAP Hand, right hand, palm up, with 17 touch sites",
    fingers={
        "index": _finger(-0.007, 0.023),
        "middle": _finger(-0.0071, -0.0224),
        "ring": _finger(-0.00709, -0.0678),
        "thumb": FingerFacts(
            anchors=Fact(
                [
                    (-0.0693, -0.0012, -0.0216),
                    (-0.0823, 0.0131, -0.0216),
                    (-0.0823, 0.0301, -0.0071),
                    (-0.0823, 0.0767, -0.0069),
                ],
                f"{_M} th_mp/th_bs/th_px/th_ds pos/quat composed into the palm frame",
            ),
            axes=Fact(
                [(-1, 0, 0), (0, 1, 0), (0, 0, -1), (0, 0, -1)],
                f"{_M} th_cmc/th_axl/th_mcp/th_ipl axes composed into the palm frame",
            ),
            ranges=Fact(
                [(-0.349, 2.094), (-0.349, 2.094), (-0.47, 2.443), (-1.34, 1.88)],
                f"{_M} classes thumb_cmc/thumb_axl/thumb_mcp/thumb_ipl",
            ),
            tip=Fact(
                (-0.0823, 0.1267, -0.0069),
                f"0.05 m past the IP joint: about twice the thumb distal centre-of-mass offset 0.024 m ({_M})",
            ),
            segments={"proximal": 1, "middle": 2, "distal": 3},
            masses=Fact([0.032, 0.003, 0.038, 0.049], f"{_M} inertials of th_mp, th_bs, th_px, th_ds"),
        ),
    },
    palm_box=Fact(
        ((-0.052, -0.023, -0.0115), (0.048, 0.057, 0.023)),
        f"bounding box of {_M}'s palm collision boxes (front face z = -0.0345)",
    ),
    palm_front=Fact((0.0, 0.0, -1.0), "the side the fingers flex towards (-z)"),
    palm_quat=Fact((0.0, 1.0, 0.0, 0.0), f"{_M} palm quat (0 1 0 0): front -z -> world +z"),
    palm_pos=(0.0, 0.0, 0.15),
    palm_mass=Fact(0.237, f"{_M} palm inertial"),
    link_radius=Fact(0.011, f"{_M} proximal collision box half thickness 0.011"),
    kp=Fact(3.0, f"{_M} position kp"),
    kv=Fact(0.01, f"{_M} position kv"),
    # a motor's torque-speed line: stall torque / no-load speed = 0.93 N m / 8.48 rad/s (81 rpm at
    # 5.0 V, ROBOTIS e-manual), so a joint is no faster than its motor (Menagerie uses 0.03)
    damping=Fact(
        0.11, "XC330-M288-T stall torque 0.93 N m / no-load speed 81 rpm at 5.0 V (ROBOTIS e-manual)"
    ),
    # torque ~ current: 0.93 N m at the 1.80 A stall current (ROBOTIS e-manual, 5.0 V), limited
    # to the LEAP Hand API's current limit for a full hand, 550 mA: 0.93 * 0.55 / 1.80 = 0.28 N m
    forcerange=Fact(
        (-0.28, 0.28),
        "XC330-M288-T 0.93 N m at 1.80 A (ROBOTIS e-manual) at the 550 mA current limit (LEAP_Hand_API readme)",
    ),
)
