"""The hand's touch sensors, discovered from the MuJoCo model.

There is no hand-typed index list anywhere in tactopt: :func:`shadow_hand_sensors`
loads the Gymnasium-Robotics Shadow Hand model, takes every sensor whose name starts
with ``robot0:TS_`` (in MuJoCo sensor-id order, the order the env writes them into
``observation``) and derives each sensor's anatomy from its name by the rules in
:mod:`tactopt.sensors.shadow`.
"""

from tactopt.sensors.shadow import (
    CATEGORY_COUNTS,
    Category,
    Face,
    Finger,
    Segment,
    Sensor,
    SensorSet,
    shadow_hand_sensors,
)

__all__ = [
    "CATEGORY_COUNTS",
    "Category",
    "Face",
    "Finger",
    "Segment",
    "Sensor",
    "SensorSet",
    "shadow_hand_sensors",
]
