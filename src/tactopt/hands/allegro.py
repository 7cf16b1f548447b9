"""Kinematic facts of the Wonik Robotics Allegro Hand v4 (right), for :mod:`tactopt.hands._mjcf`.

Numbers read (not copied as a file) from Wonik Robotics' v4 robot description
(``simlabrobotics/allegro_hand_ros_v4``, ``allegro_hand_description_right.xacro``: link
lengths, finger offsets and splay, joint axes and limits, link masses, damping), from Wonik's
v4 control program (the torque command limit) and from MuJoCo Menagerie's
``wonik_allegro/right_hand.xml`` (derived from the v3 description, whose numbers are the
same): its frames, composed here into joint anchors and axes in the palm frame at the zero
pose (x = palm normal, front; y = across the fingers, index side +; z = along the fingers),
and its MuJoCo position gain. The joint ranges are the xacro's limits less its 0.1 rad safety
margin (= Menagerie's ranges). The palm frame is turned so that the palm faces up. Fingers:
index (xacro finger 0, Menagerie ``ff``), middle (1, ``mf``), ring (2, ``rf``), thumb (3,
``th``).
"""

from __future__ import annotations

from tactopt.hands.facts import Fact, FingerFacts, HandFacts

_M = "MuJoCo Menagerie wonik_allegro/right_hand.xml"
_W = "Wonik allegro_hand_ros_v4 allegro_hand_description_right.xacro"
_FINGER_RANGES = Fact(
    [(-0.47, 0.47), (-0.196, 1.61), (-0.174, 1.709), (-0.227, 1.618)],
    f"{_W} limit_0..3 less joint_safety_margin 0.1 (= {_M} classes base/proximal/medial/distal)",
)
_FINGER_AXES = (
    f"{_W} / {_M}: j0 about the finger's long axis (z), j1-j3 about y; index/ring splayed -+5 deg about x"
)
_FINGER_ANCHORS = (
    f"{_W}: offset_origin (0, +-0.0435, -0.001542) (middle z 0.0007), link0..2_z 0.0164, 0.054, 0.0384 m"
)
_RADIUS = 0.011
# the capsule's round end reaches the fingertip: link3_z (joint to tip, 0.0387 m) less the radius
_FINGER_TIP = f"{_W} link3_z 0.0387 m from j3 to the tip, less the capsule radius {_RADIUS}"
_FINGER_MASSES = Fact(
    [0.0119, 0.065, 0.0355, 0.0096 + 0.0168],
    f"{_W} link masses: link_0..link_3 (+ the fingertip's 0.0168 on link 3)",
)


def _finger(y0, z0, s):
    # s = (sin, cos) of the finger's splay about the palm normal, from Menagerie's base quats
    import numpy as np

    d = np.array([0.0, s[0], s[1]])
    a0 = np.array([0.0, y0, z0])
    a1 = a0 + 0.0164 * d
    a2 = a1 + 0.054 * d
    a3 = a2 + 0.0384 * d
    flex = np.array([0.0, s[1], -s[0]])
    return FingerFacts(
        anchors=Fact([a0, a1, a2, a3], _FINGER_ANCHORS),
        axes=Fact([d, flex, flex, flex], _FINGER_AXES),
        ranges=_FINGER_RANGES,
        tip=Fact(a3 + (0.0387 - _RADIUS) * d, _FINGER_TIP),
        segments={"proximal": 1, "middle": 2, "distal": 3},
        masses=_FINGER_MASSES,
    )


# 5 deg splay: Menagerie's base quats (0.999048, -+0.0436194, 0, 0) = rotation by -+0.0873 rad about x
_SPLAY = (0.0871557, 0.9961947)

ALLEGRO = HandFacts(
    name="allegro",
    title="Wonik Robotics Allegro Hand v4, right hand, palm up, with 17 touch sites",
    fingers={
        "index": _finger(0.0435, -0.001542, _SPLAY),
        "middle": _finger(0.0, 0.0007, (0.0, 1.0)),
        "ring": _finger(-0.0435, -0.001542, (-_SPLAY[0], _SPLAY[1])),
        "thumb": FingerFacts(
            anchors=Fact(
                [
                    (-0.0182, 0.019333, -0.045987),
                    (-0.0132, 0.0567, -0.0764),
                    (-0.0132, 0.0744, -0.0779),
                    (-0.0132, 0.1256, -0.0824),
                ],
                f"{_W} thumb offset (-0.0182, 0.019333, -0.045987) rpy (0, -95, -90) deg, then (-0.027, 0.005, "
                f"0.0399), link1_t_z 0.0177, link2_t_z 0.0514 m; composed as {_M} does",
            ),
            axes=Fact(
                [(0, -0.0872, -0.9962), (0, 0.9962, -0.0872), (1, 0, 0), (1, 0, 0)],
                f"{_W} joint_12 (-1 0 0), joint_13 (0 0 1), joint_14/15 (0 1 0) in their frames, composed",
            ),
            ranges=Fact(
                [(0.263, 1.396), (-0.105, 1.163), (-0.189, 1.644), (-0.162, 1.719)],
                f"{_W} limit_0..3_t less joint_safety_margin 0.1 (= {_M} thumb classes)",
            ),
            tip=Fact(
                (-0.0132, 0.1687, -0.0862),
                f"{_W} link3_t_z 0.0543 m from joint_15 to the tip, less the capsule radius {_RADIUS}",
            ),
            segments={"proximal": 1, "middle": 2, "distal": 3},
            masses=Fact(
                [0.0176, 0.0119, 0.038, 0.0388 + 0.0168], f"{_W} link masses: link_12..link_15 (+ tip 0.0168)"
            ),
            # the one-capsule-per-link rule draws link_12 as a capsule from joint_12 to joint_13's
            # anchor, which at mid thumb rotation rises 22 mm above the palm face mid-palm and
            # shoves the cube off; the real link_12 is a housing at the palm's heel corner (Menagerie's
            # thumb_base_collision box), so the capsule is kept for mass and posture only
            no_contact=Fact(
                (0,),
                f"thumb_l0 (link_12): its capsule is a stand-in, not the housing's shape ({_M} "
                "thumb_base_collision box); links 13-15 and the tip collide",
            ),
        ),
    },
    palm_box=Fact(
        ((-0.0093, 0.0, -0.0475), (0.0204, 0.0565, 0.0475)),
        f"{_W} palm collision box 0.0408 x 0.113 x 0.095 m",
    ),
    palm_front=Fact((1.0, 0.0, 0.0), "the side the fingers flex towards (+x, flexion about +y)"),
    # model v4, a task choice (as Gymnasium-Robotics' Shadow block task tilts its palm so the
    # block rests against the hand): the palm up (palm x -> world +z, fingers -> world -x, as v3's
    # quat (0.70710678, 0, -0.70710678, 0)), then tilted 0.15 rad about world x, the ring side up,
    # so the cube leans towards the thumb. On v3 the cube fell off over the ring side's edge
    # (the palm edge with no finger beside it), pushed by the thumb: 7 of 8 drops under smoothed
    # random actions (a 30-episode scratch run). A scratch sweep (30-100 episodes) of tilts about
    # x of -0.1..-0.45 rad and about y of -0.3..0.3 rad kept this one; larger tilts wedge the
    # cube against the thumb (it no longer turns) or drop it over the wrist or fingers' edge.
    # benchmarks/results/cube_rotation.json has v3 tilted by 0.15 and 0.3 rad (docs/hands.md).
    palm_quat=Fact(
        (0.70511897, -0.0529833, -0.70511897, 0.0529833),
        "palm x (front) -> world +z, fingers (z) -> world -x, then 0.15 rad about world x (ring side up)",
    ),
    palm_pos=(0.0, 0.0, 0.15),
    palm_mass=Fact(0.4154, f"{_W} palm_link mass"),
    link_radius=Fact(_RADIUS, f"between {_W}'s link box half sizes links_x/2 0.0098 and links_y/2 0.01375"),
    kp=Fact(10, f"{_M} position kp 10 (class allegro_right)"),
    # model v4, a task choice: a denser cube, 2200 kg/m^3 (0.475 kg) instead of the Shadow
    # block's 567 (0.122 kg): the Allegro's joints push with up to 1 N m (kp 10) and flicked the
    # light cube off the palm. Measured with the tilt above (100 episodes, smoothed random
    # actions): drop rate 0.18 at density 1180 and 0.10 at 2200 with v4's home (v3: 0.24); see
    # benchmarks/results/cube_rotation.json and docs/hands.md
    cube_density=2200.0,
    # Menagerie's damping 1, not the description's 3: with the +-1 torque limit below, damping d
    # caps joint speed at 1 / d rad/s; the description's 3 gave 0.33 rad/s (a full command left
    # joints up to 1.25 rad off target after 1 s), Menagerie's 1 gives 1 rad/s (0.64 rad off;
    # benchmarks/results/cube_rotation.json). Menagerie sets no armature or frictionloss; neither
    # does this table.
    damping=Fact(1, f"{_M} joint damping 1 (class allegro_right)"),
    # the description's nominal effort limit is 15; Wonik's own v4 control program sends at most
    # +-1.0 per joint (main.cpp: tau_des clamped to +-1.0, then x tau_cov_const_v4 = 1200 -> PWM)
    forcerange=Fact(
        (-1.0, 1.0), "Wonik Allegro Hand v4 grasp program: joint torque commands clamped to +-1.0 (N m)"
    ),
    # a task choice, not a published fact (as Gymnasium-Robotics' Shadow tasks start from their
    # own initial_qpos with the fingers curled over the block): the fingers start curled over the
    # cube and actions are centred on this pose. Measured under random actions (model v3,
    # benchmarks/results/cube_rotation.json "allegro_home"): kept-episode median yaw change
    # 0.14 / 0.23 rad (uniform / smoothed) against v2's 0.0 / 0.09, HER's achieved-goal spread
    # 0.094 / 0.116 against 0.001 / 0.093, drops 0.37 / 0.27 against 0.13 / 0.33.
    # Model v4 curls the thumb further (j1-j3 0.7 rad, from 0.35 of their ranges), over the
    # cube's top edge: with v3's thumb on the tilted palm the cube leans on the thumb and barely
    # turns (kept episodes' median largest yaw 0.08 / 0.16 rad, uniform / smoothed), with v4's it
    # turns 0.29 / 0.23 (v3 0.08 / 0.21; benchmarks/results/cube_rotation.json, 100 episodes).
    # Model v5 (home pose only): thumb j1-j3 0.6 rad and index/middle/ring j1-j3 at 0.5 of their
    # ranges (v4: 0.7 rad and 0.35). Measured on v4 (scratch scripts, 20-50 episodes; notes in
    # docs/hands.md "model v5"): with zero actions the thumb over the cube's top edge made the
    # cube creep out of its resting pose (non-yaw rotation after 4 s: median 0.08 rad, 30 % of
    # episodes past the 0.1 rad success threshold; v5 0.019, 10 %), and index/middle/ring rested
    # more than 5 cm from the cube, so only the thumb turned it (spread of the cube's turn under
    # 1 s of random actions 0.03 rad; v5 0.055; LEAP 0.08); drops under uniform / smoothed random
    # actions 0.16 / 0.14 -> 0.08 / 0.02 (50 episodes).
    home=Fact(
        {
            "thumb": (1.256, 0.6, 0.6, 0.6),
            "index": (0.0, 0.707, 0.768, 0.696),
            "middle": (0.0, 0.707, 0.768, 0.696),
            "ring": (0.0, 0.707, 0.768, 0.696),
        },
        "tactopt's choice: thumb j0 at 0.9 of its range, j1..j3 0.6 rad, fingers j1..j3 at 0.5 of"
        " their ranges (v5; allegro_diag measurements in docs/hands.md)",
    ),
)
