"""Configured Shadow Hand environments.

:func:`make_env` builds a Gymnasium-Robotics ``HandManipulate*_{Boolean,Continuous}TouchSensors-v1``
env and wraps it in :class:`ConfiguredTouchObservation`, which replaces the 92 raw touch
entries of ``observation`` with the configuration's channels.

Importing this package registers the Gymnasium ids ``tactopt/<Task>-v0``
(:mod:`tactopt.envs.registration`), e.g. ``gym.make("tactopt/BlockRotateZ-v0", config="A21")``.
"""

from tactopt.envs.registration import gym_id, register_envs
from tactopt.envs.tasks import TASKS, Task, TouchMode, env_id, resolve_task
from tactopt.envs.wrappers import ConfiguredTouchObservation, make_env

register_envs()

__all__ = [
    "TASKS",
    "Task",
    "TouchMode",
    "env_id",
    "gym_id",
    "resolve_task",
    "ConfiguredTouchObservation",
    "make_env",
]
