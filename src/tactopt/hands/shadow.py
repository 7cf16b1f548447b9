"""The Shadow Hand as a :class:`tactopt.hands.Hand`.

Nothing new is derived here: the sensors are :func:`tactopt.sensors.shadow_hand_sensors`
(the Gymnasium-Robotics model's 92 ``robot0:TS_*`` sensors, checked against the paper's
category counts), the observation layout is ``HandManipulate*_TouchSensors-v1``'s (61
entries, then the 92 touch values) and the configurations are the paper's ``A92 .. A0``
(:mod:`tactopt.configs`). The generic base-channel rule of :class:`~tactopt.hands.Hand`
reproduces A21 on these sensors (``tests/hands/test_hands.py`` checks it).
"""

from __future__ import annotations

from tactopt.hands.base import Hand
from tactopt.sensors.shadow import (
    NON_TOUCH_OBS_DIM,
    SENSOR_PREFIX,
    Finger,
    classify,
    model_path,
    shadow_hand_sensors,
)

#: The paper's configurations (Section IV-A), largest first.
SHADOW_CONFIGS = ("A92", "A62", "A39", "A29", "A21", "A0")


def _classify(name: str):
    if not name.startswith(SENSOR_PREFIX):
        return None
    try:
        return classify(name[len(SENSOR_PREFIX) :])
    except ValueError:
        return None


def _load_model():
    import mujoco

    return mujoco.MjModel.from_xml_path(str(model_path()))


SHADOW = Hand(
    name="shadow",
    description="Shadow Dexterous Hand (Gymnasium-Robotics): 5 fingers, 92 touch sensors, A21 channels",
    model=_load_model,
    fingers=(Finger.THUMB, Finger.FORE, Finger.MIDDLE, Finger.RING, Finger.LITTLE),
    classify=_classify,
    palm_body="robot0:palm",
    object="block, egg, pen, pentagonal prism, capsule",
    goal="position + orientation (per task)",
    sensor_source=shadow_hand_sensors,
    builtin_configs=SHADOW_CONFIGS,
    obs_non_touch=NON_TOUCH_OBS_DIM,
)
