"""The Allegro model's joint speed and thumb-base contact (what kept allegro-cube from turning its cube)."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from tactopt.envs.cube import CubeEnv


@pytest.fixture(scope="module")
def env():
    e = CubeEnv(hand="allegro")
    yield e
    e.close()


def test_full_command_held_one_second_reaches_near_target(env):
    # damping 3 with the +-1 torque limit capped joints at 0.33 rad/s: after 1 s of a full
    # command a joint was still up to 1.25 rad off its target; damping 1 caps them at 1 rad/s.
    # Each joint covers its way to the target, less 0.1 rad, or at least 0.8 rad in the second
    # (the v4 thumb's home puts its j2 1.8 rad from one full command's target to the other's)
    m, d = env.model, env.data
    env.reset(seed=0)
    flags = m.opt.disableflags
    m.opt.disableflags = flags | int(mujoco.mjtDisableBit.mjDSBL_CONTACT)
    try:
        for value in (1.0, -1.0):
            a = np.full(m.nu, value)
            start = d.qpos[env._hand_qpos].copy()
            for _ in range(25):  # 25 env steps of 0.04 s
                env.step(a)
            target = np.clip(env._ctrl_center + a * env._ctrl_half, *m.actuator_ctrlrange.T)
            moved = np.abs(d.qpos[env._hand_qpos] - start)
            assert np.all(moved >= np.minimum(np.abs(target - start) - 0.1, 0.8)), moved
    finally:
        m.opt.disableflags = flags


def test_thumb_base_does_not_touch_the_cube_but_the_rest_of_the_thumb_does(env):
    m = env.model
    cube = m.geom("object").id

    def collides(g):
        return bool(
            (m.geom_contype[g] & m.geom_conaffinity[cube]) or (m.geom_contype[cube] & m.geom_conaffinity[g])
        )

    assert not collides(m.geom("thumb_g0").id)
    assert all(collides(m.geom(f"thumb_g{k}").id) for k in (1, 2, 3))
