"""Observation wrapper mapping the 92 raw touch values to a configuration's channels."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from tactopt.configs import Config, is_named, resolve
from tactopt.hands import get_hand
from tactopt.sensors import SensorSet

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


def _resolve_config(config) -> Config:
    """A :class:`Config` from what :func:`tactopt.configs.resolve` takes, or a ``to_dict()``."""
    if isinstance(config, dict):
        from tactopt.configs import config_from_dict

        return config_from_dict(config)
    return resolve(config)


def _config_arg(config: Config) -> str | dict:
    """``config`` as a JSON-able argument: its name where that alone rebuilds it
    (:func:`tactopt.configs.is_named`; a config file's is sent as its dict), else its dict."""
    return config.name if config.hand == "shadow" and is_named(config) else config.to_dict()


class ConfiguredTouchObservation(gym.ObservationWrapper, gym.utils.RecordConstructorArgs):
    """Replace ``observation[61:153]`` (the 92 touch values) by one value per channel.

    Observation layout after wrapping: ``[robot qpos (24), robot qvel (24), object qvel (6),
    achieved goal (7), channels (n)]``, length ``61 + n``. ``achieved_goal``,
    ``desired_goal`` pass through untouched; ``compute_reward`` is the env's reward, batched
    correctly on every task (:mod:`tactopt.envs.reward`), so HER relabels as usual.

    Boolean envs: channel = OR of its sensors (1.0 / 0.0). Continuous envs: channel = max of
    its sensors' readings (the continuous analogue of OR).

    Configuration-conditioned (``config`` a :class:`tactopt.conditioning.ConditionedConfig`):
    the base's ``n`` channels keep their places, the channels absent in this episode are
    zeroed, and the presence mask follows: length ``61 + 2n``. Each ``reset(seed=s)`` draws
    the episode's subset from ``s`` (:meth:`draw_present`); :attr:`present` holds it.

    ``hidden``: parts of the object's state (:data:`tactopt.envs.tasks.OBJECT_OBS`) zeroed in
    ``observation`` (a task's :attr:`~tactopt.envs.tasks.Task.hidden`); ``achieved_goal``
    keeps the true pose.
    """

    def __init__(self, env: gym.Env, config, sensors: SensorSet | None = None, hidden: tuple[str, ...] = ()):
        from tactopt.conditioning import ConditionedConfig
        from tactopt.envs.tasks import hidden_indices

        self.conditioning = config if isinstance(config, ConditionedConfig) else None
        config = self.conditioning.base if self.conditioning is not None else _resolve_config(config)
        # the spec records a JSON-able config, so EnvSpec.to_json works (Gymnasium checkers)
        # (``hidden`` as a list, as JSON returns it; only when set, so other specs are unchanged)
        extra = {"hidden": list(hidden)} if hidden else {}
        gym.utils.RecordConstructorArgs.__init__(
            self, config=self.conditioning or _config_arg(config), **extra
        )
        super().__init__(env)
        self.config = config
        # the hand's touch sensors and observation layout (the Shadow's: 61 entries, 92 values)
        hand = get_hand(config.hand)
        sensors = sensors or hand.sensors
        obs_space = env.observation_space["observation"]
        n_touch = len(sensors)
        non_touch = self._non_touch = hand.obs_layout.non_touch
        if obs_space.shape != (non_touch + n_touch,):
            raise ValueError(
                f"env observation has shape {obs_space.shape}; expected ({non_touch + n_touch},)"
                + (
                    " from a HandManipulate*_TouchSensors-v1 env"
                    if hand.name == "shadow"
                    else f" ({hand.name!r})"
                )
            )
        # (channels x 92) membership; a channel is the max over its members (= OR for 0/1)
        self._member = self.config.touch_matrix(sensors)
        self._n = self._member.shape[0]
        # disjoint, non-empty channels (every validated configuration): a channel's max is one
        # np.maximum.reduceat over the sensors sorted by channel; for A92 on 24 envs 44 us
        # against 1.6 ms for the (channels x 92) masked max (timeit, loaded machine)
        groups = [np.flatnonzero(row) for row in self._member]
        self._disjoint = all(len(g) for g in groups) and self._member.sum(axis=0).max(initial=0) <= 1
        if self._disjoint and groups:
            self._order = np.concatenate(groups)
            self._starts = np.cumsum([0] + [len(g) for g in groups[:-1]])
        self._touch_slice = slice(non_touch, non_touch + n_touch)
        self.hidden = tuple(hidden)
        self._hidden = hidden_indices(self.hidden, non_touch)  # an unknown part: InputError
        n_obs = non_touch + self._n * (2 if self.conditioning is not None else 1)
        self.observation_space = spaces.Dict(
            {
                **{k: v for k, v in env.observation_space.spaces.items() if k != "observation"},
                "observation": spaces.Box(-np.inf, np.inf, shape=(n_obs,), dtype="float64"),
            }
        )
        #: this episode's presence mask (conditioned envs; all present until the first reset)
        self.present = np.ones(self._n, dtype=bool)
        self._mask_rng = self.conditioning.episode_rng(None) if self.conditioning is not None else None

    def draw_present(self, seed: int | None) -> np.ndarray:
        """The presence mask of an episode reset with ``seed`` (``None``: the next of an unseeded stream).

        Drawn from its own stream, never the env's ``np_random``, so a conditioned env meets
        exactly the goals and initial poses of an unconditioned one for the same seed.
        """
        if seed is not None:
            self._mask_rng = self.conditioning.episode_rng(seed)
        return self.conditioning.sample(self._mask_rng)

    def reset(self, *, seed=None, options=None):
        if self.conditioning is not None:
            self.present = self.draw_present(seed)
        return super().reset(seed=seed, options=options)

    def channels(self, touch: np.ndarray) -> np.ndarray:
        """Channel values for a raw touch vector (or a batch of them, last axis 92)."""
        t = np.asarray(touch, dtype=np.float64)
        if self._n == 0:
            return np.zeros(t.shape[:-1] + (0,))
        if self._disjoint:  # the same values: max(0, max of the members), as below
            return np.maximum(np.maximum.reduceat(t[..., self._order], self._starts, axis=-1), 0.0)
        return np.max(np.where(self._member, t[..., None, :], 0.0), axis=-1)

    def configure(self, observation: np.ndarray, present: np.ndarray | None = None) -> np.ndarray:
        """The configured ``observation`` for raw ones (last axis ``61 + 92``), batched or not.

        The one place a configuration is applied to the touch values:
        :class:`tactopt.envs.batched.BatchedHandEnv` calls it for its whole batch. A
        conditioned env also zeroes absent channels and appends the mask: ``present`` (one
        row per observation of a batch, or one for all; default :attr:`present`).
        """
        o = np.asarray(observation)
        ch = self.channels(o[..., self._touch_slice])
        if self.conditioning is not None:
            from tactopt.conditioning import mask_observation

            ch = mask_observation(ch, self.present if present is None else present)
        out = np.concatenate([o[..., : self._non_touch], ch], axis=-1)
        if self._hidden.size:  # a copy above, so the raw observation is left as it was
            out[..., self._hidden] = 0.0
        return out

    def observation(self, observation):
        obs = dict(observation)
        obs["observation"] = self.configure(observation["observation"])
        return obs

    def step(self, action):
        obs, reward, terminated, truncated, info = super().step(action)
        # a Python float, as SB3's check_env asks (upstream returns a numpy float32)
        return obs, float(reward), terminated, truncated, info

    def compute_reward(self, achieved_goal, desired_goal, info):
        """The goal reward, batched over leading axes (HER relabels through this).

        Not the upstream method: Gymnasium-Robotics 1.4.2 gets batches wrong on the pen tasks
        (see :mod:`tactopt.envs.reward`).
        """
        if self.config.hand != "shadow":  # the cube envs' own reward is batched (tactopt.envs.cube)
            return self.env.unwrapped.compute_reward(achieved_goal, desired_goal, info)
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
    """A configured touch env, e.g. ``make_env("block", "A21[Thumb2,Ring2]")``.

    ``config`` may be a :class:`tactopt.conditioning.ConditionedConfig` (a conditioned env).
    """
    from tactopt.envs.tasks import env_id, resolve_task, task_hand

    _register()
    kw = dict(env_kwargs)
    if max_episode_steps is not None:
        kw["max_episode_steps"] = max_episode_steps
    env = gym.make(env_id(task, touch, dense), **kw)
    if isinstance(config, str):  # the task's hand says what "A17" means
        config = resolve(config, hand=task_hand(task))
    return ConfiguredTouchObservation(env, config, hidden=resolve_task(task).hidden)
