"""The packaged Allegro model (v4) keeps its cube on the hand under random actions.

On model v3 (palm flat, Shadow-density cube) the thumb pushed the cube off the palm's ring-side
edge in about a third of the episodes of uniform random actions (DDPG+HER's random-action
share), so much of the replay held a cube lying beside the hand. v4 tilts the palm 0.15 rad
(ring side up), makes the cube denser (2200 kg/m^3) and curls the thumb further. On these 20
seeded episodes v3 drops the cube in 8, v4 in 2 (benchmarks/results/cube_rotation.json has
100-episode rates).
"""

from __future__ import annotations

import numpy as np
import pytest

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


def test_packaged_allegro_is_model_v4():
    assert get_hand("allegro").model_version == 4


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
    # v3 dropped 8 of these 20, v4 drops 2; the bound leaves one episode of slack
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
