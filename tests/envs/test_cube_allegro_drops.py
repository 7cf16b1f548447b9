"""The packaged Allegro model (v5) keeps its cube on the hand, and in its resting pose.

On model v3 (palm flat, Shadow-density cube) the thumb pushed the cube off the palm's ring-side
edge in about a third of the episodes of uniform random actions (DDPG+HER's random-action
share), so much of the replay held a cube lying beside the hand. v4 tilts the palm 0.15 rad
(ring side up), makes the cube denser (2200 kg/m^3) and curls the thumb further. On these 20
seeded episodes v3 drops the cube in 8, v4 in 2 (benchmarks/results/cube_rotation.json has
100-episode rates). v5 keeps v4 but for its home pose (thumb j1-j3 0.6 rad, the other
fingers j1-j3 at 0.5 of their ranges): v4's thumb, curled over the cube's top edge, made the
resting cube creep out of its pose after reset, where its goal is taken from.
"""

from __future__ import annotations

import numpy as np
import pytest
from gymnasium_robotics.utils import rotations

from tactopt.envs.cube import EPISODE_STEPS, CubeEnv
from tactopt.hands import get_hand

EPISODES = 20
#: a drop: the cube's centre 5 cm below where it settled (as diag_cube_rotation), i.e. off the palm
DROP_Z = 0.05


@pytest.fixture(scope="module")
def env():
    e = CubeEnv(hand="allegro")
    yield e
    e.close()


def test_packaged_allegro_is_model_v5():
    assert get_hand("allegro").model_version == 5


def test_cube_stays_on_the_hand_under_uniform_random_actions(env):
    rng = np.random.default_rng(0)
    dropped = []
    for episode in range(EPISODES):
        obs, _ = env.reset(seed=episode)
        z0 = obs["achieved_goal"][2]
        low = False
        for _ in range(EPISODE_STEPS):
            obs, *_ = env.step(rng.uniform(-1.0, 1.0, env.action_space.shape))
            low = low or bool(obs["achieved_goal"][2] < z0 - DROP_Z)
        dropped.append(low)
    # v3 dropped 8 of these 20, v4 2; the bound leaves one episode of slack
    assert sum(dropped) <= 3, f"dropped in episodes {np.flatnonzero(dropped).tolist()}"


def test_cube_rests_on_the_tilted_palm_under_zero_action(env):
    # zero action holds the home pose: for a whole episode the cube neither slides off the
    # tilted palm nor rolls away (it leans towards the thumb and stays within 2 cm)
    for episode in range(3):
        obs, _ = env.reset(seed=episode)
        start = obs["achieved_goal"][:3].copy()
        for _ in range(EPISODE_STEPS):
            obs, *_ = env.step(np.zeros(env.action_space.shape))
        assert np.linalg.norm(obs["achieved_goal"][:3] - start) < 0.02


def test_the_resting_cube_keeps_its_pose_under_zero_action(env):
    # the goal is the cube's pose after reset turned about the palm normal, so a cube that
    # tilts away from that pose by itself leaves the 0.1 rad success ball with no policy to
    # blame; measured on these 20 episodes: v4 6 past 0.1 rad (median tilt 0.080 rad), v5 2
    # (median 0.019)
    normal = env._palm_normal
    tilt = []
    for episode in range(EPISODES):
        obs, _ = env.reset(seed=episode)
        q0 = obs["achieved_goal"][3:].copy()
        for _ in range(EPISODE_STEPS):
            obs, *_ = env.step(np.zeros(env.action_space.shape))
        turn = rotations.quat_mul(obs["achieved_goal"][3:], rotations.quat_conjugate(q0))
        tilt.append(float(np.arccos(np.clip(normal @ rotations.quat2mat(turn) @ normal, -1.0, 1.0))))
    assert sum(t > 0.1 for t in tilt) <= 3 and np.median(tilt) < 0.04, np.round(tilt, 3).tolist()
