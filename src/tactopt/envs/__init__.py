"""Configured Shadow Hand environments.

:func:`make_env` builds a Gymnasium-Robotics ``HandManipulate*_{Boolean,Continuous}TouchSensors-v1``
env and wraps it in :class:`ConfiguredTouchObservation`, which replaces the 92 raw touch
entries of ``observation`` with the configuration's channels.
"""

from tactopt.envs.tasks import TASKS, Task, TouchMode, env_id, resolve_task
from tactopt.envs.wrappers import ConfiguredTouchObservation, make_env

__all__ = ["TASKS", "Task", "TouchMode", "env_id", "resolve_task", "ConfiguredTouchObservation", "make_env"]
