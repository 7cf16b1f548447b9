"""The Allegro / LEAP models and their cube GoalEnvs (tactopt.envs.cube)."""

from __future__ import annotations

import re
import warnings
from types import SimpleNamespace

import gymnasium as gym
import mujoco
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env as gym_check_env
from gymnasium_robotics.envs.shadow_dexterous_hand.manipulate import MujocoManipulateEnv
from scipy.spatial.transform import Rotation
from stable_baselines3.common.env_checker import check_env as sb3_check_env

import tactopt.envs  # noqa: F401  (registers the ids)
from tactopt.envs.cube import CubeEnv, rotation_distance
from tactopt.envs.tasks import resolve_task
from tactopt.hands import _mjcf

HANDS = ("allegro", "leap")
FINGERS = ("thumb", "index", "middle", "ring")
SEGMENTS = ("proximal", "middle", "distal", "tip")
STEM = {"allegro": "TactoptAllegroCube", "leap": "TactoptLeapCube"}


def _model(hand):
    return mujoco.MjModel.from_xml_path(str(_mjcf.model_path(hand)))


@pytest.mark.parametrize("facts", _mjcf.all_facts(), ids=lambda f: f.name)
def test_packaged_model_is_the_builders_output(facts):
    # the XML in the package is regenerated from the fact tables, not edited by hand
    assert _mjcf.model_path(facts.name).read_text() == _mjcf.build_xml(facts)


@pytest.mark.parametrize("hand", HANDS)
def test_model_follows_the_naming_convention_with_primitive_geoms(hand):
    m = _model(hand)
    joints = [m.joint(j).name for j in range(m.njnt) if m.jnt_type[j] == mujoco.mjtJoint.mjJNT_HINGE]
    assert joints == [f"{f}_j{k}" for f in FINGERS for k in range(4)]
    assert m.nu == 16
    for a in range(m.nu):
        f, k = re.fullmatch(r"act_(\w+)_(\d)", m.actuator(a).name).groups()
        assert m.joint(m.actuator_trnid[a, 0]).name == f"{f}_j{k}"
        assert (
            m.actuator_gaintype[a] == mujoco.mjtGain.mjGAIN_FIXED and m.actuator_biasprm[a, 1] < 0
        )  # position
        # ctrl range = joint range, so actions span the joint's whole range
        np.testing.assert_array_equal(m.actuator_ctrlrange[a], m.jnt_range[m.actuator_trnid[a, 0]])
    touch = [s for s in range(m.nsensor) if m.sensor_type[s] == mujoco.mjtSensor.mjSENS_TOUCH]
    names = [m.sensor(s).name for s in touch]
    assert names == [f"touch_{f}_{s}" for f in FINGERS for s in SEGMENTS] + ["touch_palm"]
    for s, name in zip(touch, names):
        assert m.site(m.sensor_objid[s]).name == name.replace("touch_", "site_", 1)
    allowed = {mujoco.mjtGeom.mjGEOM_CAPSULE, mujoco.mjtGeom.mjGEOM_BOX, mujoco.mjtGeom.mjGEOM_PLANE}
    assert {int(t) for t in m.geom_type} <= {int(t) for t in allowed}
    assert m.nmesh == 0
    assert m.opt.timestep == 0.002
    assert m.jnt_type[m.joint("object:joint").id] == mujoco.mjtJoint.mjJNT_FREE


@pytest.mark.parametrize("hand", HANDS)
def test_registered_env_passes_both_checkers(hand):
    assert resolve_task(f"{hand}-cube").hand == hand
    env = gym.make(f"{STEM[hand]}_BooleanTouchSensors-v1")
    assert env.spec.max_episode_steps == 100
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        gym_check_env(env.unwrapped, skip_render_check=True)
        sb3_check_env(env.unwrapped, warn=True)  # Gymnasium 1.x wrappers hide compute_reward
    obs, info = env.reset(seed=1)
    assert obs["observation"].shape == (16 + 16 + 6 + 7 + 17,)
    touch = obs["observation"][-17:]
    assert set(np.unique(touch)) <= {0.0, 1.0}
    np.testing.assert_array_equal(obs["observation"][-24:-17], obs["achieved_goal"])
    _, reward, terminated, truncated, info = env.step(env.action_space.sample())
    assert type(reward) is float and reward in (0.0, -1.0) and not terminated
    assert info["is_success"] in (0.0, 1.0)
    n = 1
    while not truncated:
        *_, truncated, _ = env.step(np.zeros(16, dtype=np.float32))
        n += 1
    assert n == 100
    env.close()
    # the continuous variant: the same env with the raw (non-negative) readings
    cont = gym.make(f"{STEM[hand]}_ContinuousTouchSensors-v1")
    assert cont.unwrapped.touch_get_obs == "sensordata" and cont.spec.max_episode_steps == 100
    cont.reset(seed=1)
    for _ in range(5):  # settle: the cube comes to rest on the palm
        obs, *_ = cont.step(np.zeros(16, dtype=np.float32))
    raw = cont.unwrapped.data.sensordata[cont.unwrapped._touch_adr]
    np.testing.assert_array_equal(obs["observation"][-17:], raw)
    assert obs["observation"][-1] > 0 and obs["observation"][-1] != 1.0  # the palm's force, not a flag
    cont.close()


def _random_quats(rng, n):
    q = rng.normal(size=(n, 4))
    return q / np.linalg.norm(q, axis=1, keepdims=True)


@pytest.mark.parametrize("hand", HANDS)
def test_compute_reward_batched_equals_row_wise_and_the_rotation_threshold(hand):
    env = CubeEnv(hand)
    rng = np.random.default_rng(0)
    n = 200
    desired = np.concatenate([rng.normal(size=(n, 3)), _random_quats(rng, n)], axis=1)
    # half the pairs a small rotation away (either side of 0.1 rad), half random; positions differ
    angles = rng.uniform(0.0, 0.2, size=n)
    axes = rng.normal(size=(n, 3))
    small = Rotation.from_rotvec(axes / np.linalg.norm(axes, axis=1, keepdims=True) * angles[:, None])
    r_desired = Rotation.from_quat(desired[:, [4, 5, 6, 3]])
    near = (small * r_desired).as_quat()[:, [3, 0, 1, 2]]
    quats = np.where((np.arange(n) % 2 == 0)[:, None], near, _random_quats(rng, n))
    achieved = np.concatenate([rng.normal(size=(n, 3)), quats], axis=1)
    batched = env.compute_reward(achieved, desired, None)
    rows = np.array([env.compute_reward(a, d, {}) for a, d in zip(achieved, desired)])
    assert batched.shape == (n,)
    np.testing.assert_array_equal(batched, rows)
    # the Shadow Hand block's own distance and success (Gymnasium-Robotics), target "ignore"/"z"
    upstream = SimpleNamespace(
        target_position="ignore",
        target_rotation="z",
        ignore_z_target_rotation=False,
        distance_threshold=0.01,
        rotation_threshold=0.1,
    )
    upstream._goal_distance = lambda a, b: MujocoManipulateEnv._goal_distance(upstream, a, b)
    up_d = np.array(
        [MujocoManipulateEnv._goal_distance(upstream, a, b)[1] for a, b in zip(achieved, desired)]
    )
    up_r = np.array(
        [MujocoManipulateEnv._is_success(upstream, a, b) - 1.0 for a, b in zip(achieved, desired)]
    )
    np.testing.assert_allclose(rotation_distance(achieved, desired), up_d, atol=1e-12)
    np.testing.assert_array_equal(batched, up_r)
    # and geometrically: up to the double cover (q, -q: upstream keeps the sign), the rotation angle
    ref_angle = (Rotation.from_quat(achieved[:, [4, 5, 6, 3]]) * r_desired.inv()).magnitude()
    np.testing.assert_allclose(np.minimum(up_d, 2 * np.pi - up_d), ref_angle, atol=1e-6)
    clear = np.abs(up_d - 0.1) > 1e-6
    assert 0 < (batched == 0).sum() < n  # both outcomes occur
    # float32 goals (the replay buffer's) give the same rewards away from the threshold
    b32 = env.compute_reward(achieved.astype(np.float32), desired.astype(np.float32), None)
    np.testing.assert_array_equal(b32[clear], batched[clear])


@pytest.mark.parametrize("hand", HANDS)
def test_goal_is_a_random_z_rotation_and_success_when_reached(hand):
    env = CubeEnv(hand)
    obs, _ = env.reset(seed=3)
    obs2, _ = CubeEnv(hand).reset(seed=3)
    np.testing.assert_array_equal(obs["desired_goal"], obs2["desired_goal"])
    goals = [env.reset(seed=s)[0]["desired_goal"] for s in range(8)]
    for g in goals:
        if env._palm_normal is None:  # a level palm; a tilted one: test_cube_goal_tilted.py
            np.testing.assert_allclose(g[4:6], 0.0, atol=1e-12)  # about z only
        assert abs(np.linalg.norm(g[3:]) - 1) < 1e-12
    assert len({round(float(g[6]), 6) for g in goals}) == len(goals)
    # the goal set to where the cube already is: success, reward 0 (a reset whose cube is at
    # rest: on the Allegro v5, seed 4's cube is still settling and turns 0.13 rad in one step)
    env.reset(seed=5)
    env.goal = env.data.qpos[env._obj_qpos].copy()
    obs, reward, *_, info = env.step(np.zeros(16))
    assert info["is_success"] == 1.0 and reward == 0.0
    # and a half turn away: failure
    half_turn = Rotation.from_euler("z", np.pi) * Rotation.from_quat(obs["achieved_goal"][[4, 5, 6, 3]])
    env.goal[3:] = half_turn.as_quat()[[3, 0, 1, 2]]
    _, reward, *_, info = env.step(np.zeros(16))
    assert info["is_success"] == 0.0 and reward == -1.0


def _hold_straight_action(env):
    """The action whose targets are the zero pose (straight fingers), clipped into the ranges."""
    lo, hi = env.model.actuator_ctrlrange.T
    return (np.clip(0.0, lo, hi) - env._ctrl_center) / env._ctrl_half


def _readings(env):
    return dict(zip(env.touch_sensor_names, env.touch_values()))


@pytest.mark.parametrize("hand", HANDS)
def test_touch_sites_fire_on_the_cube_resting_on_the_palm(hand):
    env = CubeEnv(hand, touch_get_obs="sensordata")
    env.reset(seed=0)
    for _ in range(5):
        env.step(np.zeros(16))
    r = _readings(env)
    assert r["touch_palm"] > 0  # the cube's weight on the palm
    for f in FINGERS:  # the fingertips are clear of a cube lying in the middle of the palm
        assert r[f"touch_{f}_tip"] == 0, f


@pytest.mark.parametrize("hand", HANDS)
def test_touch_sites_fire_on_the_cube_dropped_on_two_fingers(hand):
    env = CubeEnv(hand, touch_get_obs="sensordata")
    env.reset(seed=0)
    m, d = env.model, env.data
    hold = _hold_straight_action(env)
    for _ in range(10):  # straighten the fingers (the cube stays on the palm meanwhile)
        env.step(hold)
    # drop the cube from 5 mm onto the middle phalanges of index and middle finger, beyond the
    # palm, its bottom face parallel to the palm's (the Allegro v4 palm is tilted; a level cube
    # would land on one edge and rock from one finger to the other)
    sites = [d.site_xpos[m.site(f"site_{f}_middle").id] for f in ("index", "middle")]
    radius = float(m.site_size[m.site("site_index_middle").id][0])
    palm = m.site("site_palm").id
    normal = d.site_xmat[palm].reshape(3, 3)[:, int(np.argmin(m.site_size[palm]))]
    normal = normal if normal[2] > 0 else -normal
    level = Rotation.align_vectors([normal], [[0.0, 0.0, 1.0]])[0].as_quat()[[3, 0, 1, 2]]
    pos = np.mean(sites, axis=0) + normal * (radius + env._cube_half + 0.005)
    d.qpos[env._obj_qpos] = np.concatenate([pos, level])
    d.qvel[env._obj_qvel] = 0.0
    mujoco.mj_forward(m, d)
    assert _readings(env)["touch_palm"] == 0  # lifted off the palm: nothing touches it
    for _ in range(5):
        obs, *_ = env.step(hold)
    r = _readings(env)
    front = ("proximal", "middle", "distal")
    for f in ("index", "middle"):  # the fingers the cube lies on
        assert any(r[f"touch_{f}_{s}"] > 0 for s in front), (f, r)
    # sensors far from the cube read exactly 0
    assert r["touch_palm"] == 0
    assert all(r[f"touch_{f}_{s}"] == 0 for f in ("ring", "thumb") for s in SEGMENTS), r
    # the boolean observation shows the same contacts (both read at this state: a step's
    # sensors are those of its last substep's start, and the cube may still rock)
    mujoco.mj_forward(m, d)
    b = CubeEnv(hand)
    b.reset(seed=0)
    b.data.qpos[:] = d.qpos
    b.data.qvel[:] = d.qvel
    b.data.ctrl[:] = d.ctrl
    # the solver's warm start too: from another one, a near-zero contact force can come out 0
    b.data.qacc_warmstart[:] = d.qacc_warmstart
    mujoco.mj_forward(b.model, b.data)
    np.testing.assert_array_equal(b.touch_values(), (env.touch_values() > 0).astype(float))


def test_bad_arguments_name_the_offender():
    from tactopt.errors import InputError

    with pytest.raises(InputError, match="'shadow'"):
        CubeEnv("shadow")
    with pytest.raises(InputError, match="'log'"):
        CubeEnv("leap", touch_get_obs="log")
