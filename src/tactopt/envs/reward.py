"""Batched goal rewards for the Shadow Hand manipulation envs, correct on every task.

Gymnasium-Robotics 1.4.2 (``BaseManipulateEnv._goal_distance``) ignores the z rotation of the
pen tasks (``ignore_z_target_rotation=True``) with ``euler_a[2] = euler_b[2]``. On one goal
(shape ``(7,)``) that sets the z angle; on a batch (shape ``(n, 7)``) it overwrites *row 2*
with the desired goal's angles instead, so row 2 of every batch scores as if its rotation
matched, and batches of fewer than 3 rows raise ``IndexError`` (upstream PR #338, open at the
time of writing). HER relabels rewards in batches, so pen training with the upstream method
learns from wrong rewards.

:func:`compute_reward` is the upstream computation with the z angle set on the last axis, for
any leading batch shape; on one goal it gives the upstream result.
"""

from __future__ import annotations

import numpy as np

from tactopt._compat import import_gymnasium_robotics

import_gymnasium_robotics()
from gymnasium_robotics.utils import rotations  # noqa: E402


def goal_distance(env, goal_a: np.ndarray, goal_b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Position distance and rotation angle between goals, batched over leading axes.

    Parameters
    ----------
    env : the unwrapped Gymnasium-Robotics manipulate env (reads its ``target_position``,
        ``target_rotation`` and ``ignore_z_target_rotation``).
    goal_a, goal_b : arrays of the same shape ``(..., 7)``: position then ``wxyz`` quaternion.

    Returns
    -------
    d_pos, d_rot : arrays of shape ``goal_a.shape[:-1]`` (metres, radians).
    """
    goal_a, goal_b = np.asarray(goal_a), np.asarray(goal_b)
    if goal_a.shape != goal_b.shape or goal_a.shape[-1:] != (7,):
        raise ValueError(f"goals must have one shape (..., 7); got {goal_a.shape} and {goal_b.shape}")
    # dtypes follow the upstream code so single goals give its result bit for bit
    d_pos = np.zeros_like(goal_a[..., 0])
    d_rot = np.zeros_like(goal_b[..., 0])
    if env.target_position != "ignore":
        d_pos = np.linalg.norm(goal_a[..., :3] - goal_b[..., :3], axis=-1)
    if env.target_rotation != "ignore":
        quat_a, quat_b = goal_a[..., 3:], goal_b[..., 3:]
        if env.ignore_z_target_rotation:
            euler_a = rotations.quat2euler(quat_a)
            euler_b = rotations.quat2euler(quat_b)
            euler_a[..., 2] = euler_b[..., 2]  # the fix: the z angle, not row 2 of a batch
            quat_a = rotations.euler2quat(euler_a)
        # w of quat_a * conj(quat_b), written out because rotations.quat_mul takes at most
        # one batch axis; the same products and sums as quat_mul's w, in the same order
        w = (
            quat_a[..., 0] * quat_b[..., 0]
            + quat_a[..., 1] * quat_b[..., 1]
            + quat_a[..., 2] * quat_b[..., 2]
            + quat_a[..., 3] * quat_b[..., 3]
        )
        d_rot = 2 * np.arccos(np.clip(w, -1.0, 1.0))
    return d_pos, d_rot


def compute_reward(env, achieved_goal: np.ndarray, desired_goal: np.ndarray, info=None) -> np.ndarray:
    """The env's sparse (``-1``/``0``) or dense reward, batched over leading axes.

    Parameters
    ----------
    env : the unwrapped Gymnasium-Robotics manipulate env (reads its ``reward_type``,
        ``distance_threshold`` and ``rotation_threshold`` as well).
    achieved_goal, desired_goal : arrays of shape ``(..., 7)``.
    info : ignored (the goal envs' signature).

    Returns
    -------
    Rewards of shape ``achieved_goal.shape[:-1]``.
    """
    d_pos, d_rot = goal_distance(env, achieved_goal, desired_goal)
    if env.reward_type == "sparse":
        achieved_pos = (d_pos < env.distance_threshold).astype(np.float32)
        achieved_rot = (d_rot < env.rotation_threshold).astype(np.float32)
        return (achieved_pos * achieved_rot).astype(np.float32) - 1.0
    # dense: upstream weighs metres against radians this way
    return -(10.0 * d_pos + d_rot)
