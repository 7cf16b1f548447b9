"""Observation wrapper mapping the 92 raw touch values to a configuration's channels."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from tactopt.configs import Config, resolve
from tactopt.sensors import SensorSet, shadow_hand_sensors
from tactopt.sensors.shadow import NON_TOUCH_OBS_DIM

_registered = False


def _register():
    global _registered
    if not _registered:
        from tactopt._compat import import_gymnasium_robotics

        gymnasium_robotics = import_gymnasium_robotics()
        gym.register_envs(gymnasium_robotics)
        from tactopt.envs.objects import register_object_envs

        register_object_envs()
        _registered = True


class ConfiguredTouchObservation(gym.ObservationWrapper, gym.utils.RecordConstructorArgs):
    """Replace ``observation[61:153]`` (the 92 touch values) by one value per channel.

    Observation layout after wrapping: ``[robot qpos (24), robot qvel (24), object qvel (6),
    achieved goal (7), channels (n)]``, length ``61 + n``. ``achieved_goal``,
    ``desired_goal`` pass through untouched; ``compute_reward`` is the env's reward, batched
    correctly on every task (:mod:`tactopt.envs.reward`), so HER relabels as usual.

    Boolean envs: channel = OR of its sensors (1.0 / 0.0). Continuous envs: channel = max of
    its sensors' readings (the continuous analogue of OR).
    """

    def __init__(self, env: gym.Env, config: Config | str, sensors: SensorSet | None = None):
        config = resolve(config)
        gym.utils.RecordConstructorArgs.__init__(self, config=config)
        super().__init__(env)
        self.config = config
        sensors = sensors or shadow_hand_sensors()
        obs_space = env.observation_space["observation"]
        n_touch = len(sensors)
        if obs_space.shape != (NON_TOUCH_OBS_DIM + n_touch,):
            raise ValueError(
                f"env observation has shape {obs_space.shape}; expected ({NON_TOUCH_OBS_DIM + n_touch},)"
                " from a HandManipulate*_TouchSensors-v1 env"
            )
        # (channels x 92) membership; a channel is the max over its members (= OR for 0/1)
        self._member = self.config.touch_matrix(sensors)
        self._n = self._member.shape[0]
        self._touch_slice = slice(NON_TOUCH_OBS_DIM, NON_TOUCH_OBS_DIM + n_touch)
        self.observation_space = spaces.Dict(
            {
                **{k: v for k, v in env.observation_space.spaces.items() if k != "observation"},
                "observation": spaces.Box(
                    -np.inf, np.inf, shape=(NON_TOUCH_OBS_DIM + self._n,), dtype="float64"
                ),
            }
        )

    def channels(self, touch: np.ndarray) -> np.ndarray:
        """Channel values for a raw touch vector (or a batch of them, last axis 92)."""
        t = np.asarray(touch, dtype=np.float64)
        if self._n == 0:
            return np.zeros(t.shape[:-1] + (0,))
        return np.max(np.where(self._member, t[..., None, :], 0.0), axis=-1)

    def observation(self, observation):
        obs = dict(observation)
        o = observation["observation"]
        obs["observation"] = np.concatenate([o[:NON_TOUCH_OBS_DIM], self.channels(o[self._touch_slice])])
        return obs

    def compute_reward(self, achieved_goal, desired_goal, info):
        """The goal reward, batched over leading axes (HER relabels through this).

        Not the upstream method: Gymnasium-Robotics 1.4.2 gets batches wrong on the pen tasks
        (see :mod:`tactopt.envs.reward`).
        """
        from tactopt.envs.reward import compute_reward

        return compute_reward(self.env.unwrapped, achieved_goal, desired_goal, info)


def make_env(
    task: str,
    config: Config | str = "A92",
    touch: str = "boolean",
    dense: bool = False,
    max_episode_steps: int | None = None,
    **env_kwargs,
) -> gym.Env:
    """A configured touch env, e.g. ``make_env("block", "A21[Thumb2,Ring2]")``."""
    from tactopt.envs.tasks import env_id

    _register()
    kw = dict(env_kwargs)
    if max_episode_steps is not None:
        kw["max_episode_steps"] = max_episode_steps
    env = gym.make(env_id(task, touch, dense), **kw)
    return ConfiguredTouchObservation(env, config)
