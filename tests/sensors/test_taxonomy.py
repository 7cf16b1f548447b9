import collections

import mujoco
import numpy as np
import pytest

from tactopt.sensors import CATEGORY_COUNTS, Category, Face, Finger, Segment, shadow_hand_sensors
from tactopt.sensors.shadow import classify, model_path


def test_92_sensors_with_paper_category_counts():
    s = shadow_hand_sensors()
    assert len(s) == 92
    counts = collections.Counter(x.category for x in s)
    assert counts == CATEGORY_COUNTS
    assert counts[Category.JOINTS] == 15 and counts[Category.KNUCKLES_FRONT] == 38
    assert counts[Category.KNUCKLES_BACK] == 30 and counts[Category.PALM] == 9


def test_discovered_from_model_in_sensor_id_order():
    model = mujoco.MjModel.from_xml_path(str(model_path()))
    names = [
        model.sensor(i).name for i in range(model.nsensor) if model.sensor(i).name.startswith("robot0:TS_")
    ]
    s = shadow_hand_sensors()
    assert s.names == names
    assert [x.obs_index for x in s] == list(range(61, 153))
    assert [x.touch_index for x in s] == list(range(92))


def test_observation_index_matches_env_order():
    """The env writes sensordata[_touch_sensor_id] at the end of observation."""
    import gymnasium as gym

    from tactopt.envs.wrappers import _register

    _register()
    env = gym.make("HandManipulateBlock_BooleanTouchSensors-v1")
    u = env.unwrapped
    id2name = {v: k for k, v in u._model_names.sensor_name2id.items()}
    assert [id2name[i] for i in u._touch_sensor_id] == shadow_hand_sensors().names
    env.close()


def test_per_finger_anatomy():
    s = shadow_hand_sensors()
    for f in (Finger.FORE, Finger.MIDDLE, Finger.RING, Finger.LITTLE):
        assert len(s.select(finger=f, face=Face.FRONT)) == 8
        assert len(s.select(finger=f, face=Face.BACK)) == 6
        assert len(s.select(finger=f, face=Face.JOINT)) == 3
    assert len(s.select(finger=Finger.THUMB, face=Face.FRONT)) == 6
    tips = [x for x in s if x.is_fingertip]
    assert sorted(x.short for x in tips) == sorted(f"{c}tip_tip" for c in ("th", "ff", "mf", "rf", "lf"))
    assert s.get("lfmetacarpal_front").segment is Segment.METACARPAL
    assert s.get("lfmetacarpal_front").category is Category.PALM


def test_positions_are_plausible_hand_geometry():
    s = shadow_hand_sensors()
    pos = np.array([x.position for x in s])
    assert np.all(np.abs(pos) < 0.25)  # all within 25 cm of the palm
    # fingertips are farther from the palm origin than the palm sensors
    tip = np.mean([np.linalg.norm(x.position) for x in s if x.is_fingertip])
    palm = np.mean([np.linalg.norm(x.position) for x in s if x.finger is Finger.PALM])
    assert tip > palm + 0.05


def test_unknown_names():
    s = shadow_hand_sensors()
    with pytest.raises(KeyError, match="unknown touch sensor 'fftip_nope'"):
        s.get("fftip_nope")
    with pytest.raises(ValueError, match="naming rules"):
        classify("wrist_front")
    assert s.get("thtip_tip").name == "robot0:TS_thtip_tip"
