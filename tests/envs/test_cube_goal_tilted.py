"""Goals on a tilted palm (Allegro model v4): reachable by turning the cube about the palm.

With world-z goals, a cube lying on a palm tilted 0.15 rad is at least about 0.15 rad from
every goal, above the 0.1 rad success threshold: no policy that keeps the cube on the palm
could succeed. The env turns the resting cube about the palm normal instead; a level palm
(LEAP) keeps the Shadow task's world-z goals exactly.
"""

from __future__ import annotations

import numpy as np
import pytest
from gymnasium_robotics.utils import rotations

from tactopt.envs.cube import CubeEnv, rotation_distance


def _axis_angle(q):
    q = q if q[0] >= 0 else -q
    angle = 2 * np.arccos(np.clip(q[0], -1, 1))
    return q[1:] / max(np.linalg.norm(q[1:]), 1e-12), angle


def test_the_allegro_goal_is_the_resting_cube_turned_about_the_palm_normal():
    env = CubeEnv(hand="allegro")
    normal = env._palm_normal
    assert normal is not None and np.arccos(normal[2]) == pytest.approx(0.15, abs=1e-6)
    angles = []
    for seed in range(20):
        obs, _ = env.reset(seed=seed)
        cube, goal = obs["achieved_goal"][3:], obs["desired_goal"][3:]
        axis, angle = _axis_angle(rotations.quat_mul(goal, rotations.quat_conjugate(cube)))
        angles.append(angle)
        if angle > 0.05:
            assert abs(axis @ normal) > 1 - 1e-9  # a pure turn about the palm normal
    # the turn is uniform over the circle: angles spread over (0, pi]
    assert min(angles) < 0.6 and max(angles) > 2.5
    env.close()


def test_world_z_goals_would_be_out_of_reach_on_the_tilted_palm():
    # the reason for the rule above, measured on the model: the resting cube against the
    # nearest of 721 world-z goals
    env = CubeEnv(hand="allegro")
    grid = np.linspace(-np.pi, np.pi, 721)
    zgoals = np.stack([np.cos(grid / 2), 0 * grid, 0 * grid, np.sin(grid / 2)], axis=1)
    far = 0
    for seed in range(10):
        obs, _ = env.reset(seed=seed)
        g = obs["achieved_goal"]
        cand = np.concatenate([np.repeat(g[None, :3], len(grid), 0), zgoals], axis=1)
        far += rotation_distance(np.repeat(g[None], len(grid), 0), cand).min() > 0.1
    assert far >= 8
    env.close()


def test_a_level_palm_keeps_world_z_goals():
    env = CubeEnv(hand="leap")
    assert env._palm_normal is None
    for seed in range(5):
        obs, _ = env.reset(seed=seed)
        q = obs["desired_goal"][3:]
        assert q[1] == 0.0 and q[2] == 0.0 and q[0] >= 0
    env.close()
