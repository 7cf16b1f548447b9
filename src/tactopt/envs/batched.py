"""N Shadow Hand envs stepped together: N ``MjData`` of one ``MjModel``, numpy for the rest.

:class:`BatchedHandEnv` is the Gymnasium-Robotics touch-sensor manipulation env of a task, as
:func:`tactopt.envs.make_env` builds it, for ``n_envs`` envs at once. It builds that env once
(the *reference*) and reads from it every parameter that decides a step: the model, the
substeps, the control ranges, relative control, the target modes and ranges, the goal
thresholds, the reward type, the touch sensor ids and the initial state. Then:

* ``step`` sets all controls in one numpy expression, advances each ``MjData`` with
  ``mujoco.mj_step(model, data, n_substeps)`` on a small thread pool (``mj_step`` releases the
  GIL), and computes observations, achieved goals, rewards and success for the whole batch
  from stacked ``qpos``/``qvel``/``sensordata`` with indices resolved once;
* ``reset`` follows ``MujocoManipulateEnv._reset_sim`` and ``_sample_goal`` line by line,
  one env at a time, from a generator made by ``gymnasium.utils.seeding.np_random(seed)`` as
  ``Env.reset(seed=...)`` does; the 10 settling steps run on the thread pool. Like upstream it
  does not call ``mj_resetData``, so what ``MjData`` carries across episodes (the solver's warm
  start, the controls) is carried here too.

The same seeds and actions therefore give the same observations, goals, rewards and success
as the reference env through :class:`~tactopt.envs.ConfiguredTouchObservation` (asserted
by ``tests/envs/test_batched.py`` over every task). The touch channels are computed by that
wrapper's :meth:`~tactopt.envs.ConfiguredTouchObservation.configure`, so the configuration
is applied in exactly one place for both paths.

Rewards and success come from :mod:`tactopt.envs.reward`, upstream's goal distance batched
correctly (upstream's own is wrong for batches on the pen tasks, Gymnasium-Robotics PR #338).
"""

from __future__ import annotations

import enum
from concurrent.futures import ThreadPoolExecutor

import mujoco
import numpy as np
from gymnasium.utils import seeding

from tactopt.envs.reward import compute_reward, goal_distance
from tactopt.errors import InputError

N_SETTLE = 10  # MujocoManipulateEnv._reset_sim: "run the simulation for a bunch of timesteps"
ON_PALM_Z = 0.04  # ... and the reset succeeds if the object's centre stays above this height


class Stepper(str, enum.Enum):
    """Which code steps the envs: the batched stepper (default), Gymnasium-Robotics itself, or
    MuJoCo Warp (:class:`tactopt.envs.warp.WarpHandEnv`, the optional ``warp`` extra)."""

    BATCHED = "batched"
    GYM = "gym"
    WARP = "warp"

    @classmethod
    def _missing_(cls, value):
        raise InputError(f"unknown stepper {value!r}; choose one of {[s.value for s in cls]}")


def _addresses(model, names: list[str], kind: str) -> np.ndarray:
    """qpos (``kind="qpos"``) or qvel addresses of the named joints, in order."""
    size = {"qpos": {0: 7, 1: 4, 2: 1, 3: 1}, "qvel": {0: 6, 1: 3, 2: 1, 3: 1}}[kind]
    out = []
    for name in names:
        j = model.joint(name)
        adr = int(j.qposadr[0] if kind == "qpos" else j.dofadr[0])
        out.extend(range(adr, adr + size[int(j.type[0])]))
    return np.asarray(out, dtype=np.intp)


class BatchedHandEnv:
    """``n_envs`` envs of one configured touch task, stepped together (see module docstring).

    Parameters
    ----------
    task, config, touch, dense, max_episode_steps, env_kwargs : as for
        :func:`tactopt.envs.make_env`; they build the reference env.
    n_envs : envs held; ``reset`` and ``step`` act on the first ``k`` of them.
    threads : threads that run ``mj_step`` (1: the calling thread only).

    Attributes
    ----------
    reference : the configured Gymnasium env the parameters come from (never stepped here).
    horizon : ``max_episode_steps`` of the reference env.
    """

    def __init__(
        self,
        task: str,
        config="A92",
        n_envs: int = 1,
        threads: int = 1,
        touch: str = "boolean",
        dense: bool = False,
        max_episode_steps: int | None = None,
        **env_kwargs,
    ):
        from gymnasium_robotics.envs.shadow_dexterous_hand.manipulate import MujocoManipulateEnv

        from tactopt.envs.wrappers import make_env

        if n_envs < 1 or threads < 1:
            raise InputError(f"n_envs and threads must be >= 1; got {n_envs}, {threads}")
        self.reference = make_env(
            task, config, touch=touch, dense=dense, max_episode_steps=max_episode_steps, **env_kwargs
        )
        env = self._env = self.reference.unwrapped
        if not isinstance(env, MujocoManipulateEnv) or not hasattr(env, "_touch_sensor_id"):
            raise TypeError(f"{type(env).__name__} is not a Gymnasium-Robotics touch manipulation env")
        if env.target_rotation not in ("z", "parallel", "xyz"):
            # upstream reads the goal quaternion through MjData.get_joint_qpos, which the
            # mujoco bindings do not have: there is no reference to be equal to
            raise NotImplementedError(f"target_rotation {env.target_rotation!r}")
        if env.target_position not in ("random", "ignore", "fixed"):
            raise NotImplementedError(f"target_position {env.target_position!r}")
        if env.relative_control:  # upstream's relative control also calls MjData.get_joint_qpos
            raise NotImplementedError("relative_control=True")
        self.n_envs, self.threads = int(n_envs), min(int(threads), int(n_envs))
        self.horizon = int(self.reference.spec.max_episode_steps)
        self.model = m = env.model
        self.n_substeps = int(env.n_substeps)
        self.action_space = self.reference.action_space
        self.observation_space = self.reference.observation_space

        # indices, resolved once (upstream looks names up on every step)
        names = env._model_names
        self._robot_qpos = _addresses(m, [n for n in names.joint_names if n.startswith("robot")], "qpos")
        self._robot_qvel = _addresses(m, [n for n in names.joint_names if n.startswith("robot")], "qvel")
        self._object_qpos = _addresses(m, ["object:joint"], "qpos")
        self._object_qvel = _addresses(m, ["object:joint"], "qvel")
        self._obj_adr = int(self._object_qpos[0])
        self._touch = np.asarray(env._touch_sensor_id, dtype=np.intp)  # upstream indexes sensordata by id
        self._center_site = int(names._site_name2id["object:center"])
        ctrlrange = m.actuator_ctrlrange
        self._ctrl_lo, self._ctrl_hi = ctrlrange[:, 0], ctrlrange[:, 1]
        self._act_range = (ctrlrange[:, 1] - ctrlrange[:, 0]) / 2.0
        self._act_center = (ctrlrange[:, 1] + ctrlrange[:, 0]) / 2.0

        self._data = [mujoco.MjData(m) for _ in range(self.n_envs)]
        for d in self._data:  # as BaseRobotEnv.__init__ leaves its MjData before the first reset
            d.time = env.initial_time
            d.qpos[:] = env.initial_qpos
            d.qvel[:] = env.initial_qvel
            mujoco.mj_forward(m, d)
        self._rngs: list[np.random.Generator | None] = [None] * self.n_envs
        # configuration-conditioned envs: each env's presence mask and its stream, kept as
        # ConfiguredTouchObservation.reset/draw_present keep them for one env
        self._cond = getattr(self.reference, "conditioning", None)
        if self._cond is not None:
            self._mask_rngs = [self._cond.episode_rng(None) for _ in range(self.n_envs)]
            self._present = np.ones((self.n_envs, self._cond.base.n_channels), dtype=bool)
        self.goal = np.zeros((self.n_envs, 7))
        #: observations left unconfigured (the ``61 + 92`` raw values): set by a joint stepper
        #: (:class:`tactopt.training.collect.JointCollector`), whose runs configure their rows
        self.raw = False
        self._pool = ThreadPoolExecutor(self.threads) if self.threads > 1 else None

    # -- upstream's pieces, batched ----------------------------------------------------------

    def _ctrl(self, actions: np.ndarray) -> np.ndarray:
        """``MujocoHandEnv._set_action`` (absolute control) for a batch of actions (rows)."""
        ctrl = self._act_center + actions * self._act_range
        return np.clip(ctrl, self._ctrl_lo, self._ctrl_hi)

    def _advance(self, envs: list[int], ctrl: np.ndarray | None, steps: int) -> list[int]:
        """``steps`` control steps of the listed envs; ``ctrl=None``: zero action each step.

        Returns the envs whose ``mj_step`` raised (upstream's reset treats that as a failure).
        """

        if ctrl is None:  # _set_action(np.zeros(20)): the centre of each control range
            ctrl = np.broadcast_to(self._ctrl(np.zeros((1, 20))), (len(envs), 20))

        def run(part: list[tuple[int, int]]) -> list[int]:
            failed = []
            for k, i in part:
                d = self._data[i]
                try:
                    for _ in range(steps):
                        d.ctrl[:] = ctrl[k]
                        mujoco.mj_step(self.model, d, nstep=self.n_substeps)
                except Exception:  # noqa: BLE001  (upstream: `except Exception: return False`)
                    failed.append(i)
            return failed

        work = list(enumerate(envs))
        if self._pool is None or len(work) < 2:
            return run(work)
        bounds = np.linspace(0, len(work), self.threads + 1).round().astype(int)
        parts = [work[a:b] for a, b in zip(bounds[:-1], bounds[1:]) if b > a]
        return [i for failed in self._pool.map(run, parts) for i in failed]

    def _randomize(self, i: int) -> None:
        """The first half of ``MujocoManipulateEnv._reset_sim`` for env ``i`` (before settling)."""
        from gymnasium_robotics.envs.shadow_dexterous_hand.manipulate import quat_from_angle_and_axis
        from gymnasium_robotics.utils import rotations

        env, d, rng = self._env, self._data[i], self._rngs[i]
        d.time = env.initial_time
        d.qpos[:] = np.copy(env.initial_qpos)
        d.qvel[:] = np.copy(env.initial_qvel)
        if self.model.na != 0:
            d.act[:] = None
        mujoco.mj_forward(self.model, d)
        initial_qpos = d.qpos[self._object_qpos].copy()
        initial_pos, initial_quat = initial_qpos[:3], initial_qpos[3:]
        if env.randomize_initial_rotation:
            if env.target_rotation == "z":
                angle = rng.uniform(-np.pi, np.pi)
                offset_quat = quat_from_angle_and_axis(angle, np.array([0.0, 0.0, 1.0]))
                initial_quat = rotations.quat_mul(initial_quat, offset_quat)
            elif env.target_rotation == "parallel":
                angle = rng.uniform(-np.pi, np.pi)
                z_quat = quat_from_angle_and_axis(angle, np.array([0.0, 0.0, 1.0]))
                parallel_quat = env.parallel_quats[rng.integers(len(env.parallel_quats))]
                offset_quat = rotations.quat_mul(z_quat, parallel_quat)
                initial_quat = rotations.quat_mul(initial_quat, offset_quat)
            elif env.target_rotation == "xyz":
                angle = rng.uniform(-np.pi, np.pi)
                axis = rng.uniform(-1.0, 1.0, size=3)
                offset_quat = quat_from_angle_and_axis(angle, axis)
                initial_quat = rotations.quat_mul(initial_quat, offset_quat)
        if env.randomize_initial_position and env.target_position != "fixed":
            initial_pos += rng.normal(size=3, scale=0.005)
        initial_quat /= np.linalg.norm(initial_quat)
        d.qpos[self._object_qpos] = np.concatenate([initial_pos, initial_quat])

    def _sample_goal(self, i: int) -> np.ndarray:
        """``MujocoManipulateEnv._sample_goal`` for env ``i``."""
        from gymnasium_robotics.envs.shadow_dexterous_hand.manipulate import quat_from_angle_and_axis
        from gymnasium_robotics.utils import rotations

        env, d, rng = self._env, self._data[i], self._rngs[i]
        object_pos = d.qpos[self._object_qpos][:3]
        if env.target_position == "random":
            offset = rng.uniform(env.target_position_range[:, 0], env.target_position_range[:, 1])
            target_pos = object_pos + offset
        else:
            target_pos = object_pos
        angle = rng.uniform(-np.pi, np.pi)
        if env.target_rotation in ("z", "parallel"):
            target_quat = quat_from_angle_and_axis(angle, np.array([0.0, 0.0, 1.0]))
            if env.target_rotation == "parallel":
                parallel_quat = env.parallel_quats[rng.integers(len(env.parallel_quats))]
                target_quat = rotations.quat_mul(target_quat, parallel_quat)
        else:  # "xyz"
            axis = rng.uniform(-1.0, 1.0, size=3)
            target_quat = quat_from_angle_and_axis(angle, axis)
        target_quat /= np.linalg.norm(target_quat)
        return np.concatenate([target_pos, target_quat])

    def _observe(self, k: int) -> dict[str, np.ndarray]:
        """Configured observations of the first ``k`` envs (``MujocoManipulateTouchSensorsEnv._get_obs``)."""
        qpos = np.stack([d.qpos for d in self._data[:k]])
        qvel = np.stack([d.qvel for d in self._data[:k]])
        touch = np.stack([d.sensordata for d in self._data[:k]])[:, self._touch]
        return self._observation(qpos, qvel, touch)

    def _observation(self, qpos: np.ndarray, qvel: np.ndarray, touch: np.ndarray) -> dict[str, np.ndarray]:
        """The observation dict from stacked ``qpos``, ``qvel`` and raw touch readings (rows: envs)."""
        k = len(qpos)
        mode = self._env.touch_get_obs
        if mode == "boolean":
            touch = (touch > 0.0).astype(np.float64)
        elif mode == "log":
            touch = np.log(touch + 1.0)
        achieved = qpos[:, self._object_qpos]
        raw = np.concatenate(
            [
                qpos[:, self._robot_qpos],
                qvel[:, self._robot_qvel],
                qvel[:, self._object_qvel],
                achieved,
                touch,
            ],
            axis=1,
        )
        if self.raw:  # a joint stepper's: each run configures its own envs' rows
            configured = raw
        elif self._cond is not None:
            configured = self.reference.configure(raw, present=self._present[:k])
        else:
            configured = self.reference.configure(raw)
        return {
            "observation": configured,
            "achieved_goal": achieved,
            "desired_goal": self.goal[:k].copy(),
        }

    # -- the batch API -----------------------------------------------------------------------

    def reset(self, seeds) -> dict[str, np.ndarray]:
        """Reset the first ``len(seeds)`` envs, env ``i`` as ``reset(seed=seeds[i])`` would.

        A seed of ``None`` continues that env's generator (as ``reset()`` does).

        Returns
        -------
        ``{"observation", "achieved_goal", "desired_goal"}``, each with a leading axis of
        ``len(seeds)``.
        """
        k = len(seeds)
        if not 1 <= k <= self.n_envs:
            raise ValueError(f"reset of {k} envs on a batch of {self.n_envs}")
        for i, s in enumerate(seeds):
            if s is not None or self._rngs[i] is None:
                self._rngs[i], _ = seeding.np_random(None if s is None else int(s))
            if self._cond is not None:
                if s is not None:
                    self._mask_rngs[i] = self._cond.episode_rng(int(s))
                self._present[i] = self._cond.sample(self._mask_rngs[i])
        pending = list(range(k))
        while pending:  # BaseRobotEnv.reset: `while not did_reset_sim: ...`
            for i in pending:
                self._randomize(i)
            failed = set(self._advance(pending, None, N_SETTLE))
            again = []
            for i in pending:
                if i in failed:
                    again.append(i)
                    continue
                d = self._data[i]
                mujoco.mj_forward(self.model, d)  # is_on_palm()
                if not d.site_xpos[self._center_site][2] > ON_PALM_Z:
                    again.append(i)
            pending = again
        for i in range(k):
            self.goal[i] = self._sample_goal(i)
        return self._observe(k)

    def step(self, actions: np.ndarray) -> tuple[dict[str, np.ndarray], np.ndarray, np.ndarray]:
        """One control step of the first ``len(actions)`` envs.

        Returns
        -------
        ``(obs, reward, success)``: the observation dict as :meth:`reset` returns it, and
        per-env reward and ``is_success`` (float32 0/1).
        """
        actions = self._clip(actions)
        k = len(actions)
        self._advance(list(range(k)), self._ctrl(actions), 1)
        obs = self._observe(k)
        return obs, *self._reward_success(obs)

    def _clip(self, actions) -> np.ndarray:
        """``actions`` checked against the batch and clipped to the action space."""
        actions = np.asarray(actions)
        k = actions.shape[0]
        if not 1 <= k <= self.n_envs or actions.shape[1:] != self.action_space.shape:
            raise ValueError(f"actions of shape {actions.shape} for a batch of {self.n_envs} envs")
        return np.clip(actions, self.action_space.low, self.action_space.high)

    def _reward_success(self, obs: dict[str, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
        """Per-env reward and ``is_success`` of an observation dict."""
        env = self._env
        d_pos, d_rot = goal_distance(env, obs["achieved_goal"], obs["desired_goal"])
        # MujocoManipulateEnv._is_success, then its compute_reward from the same distances
        success = (d_pos < env.distance_threshold).astype(np.float32) * (
            d_rot < env.rotation_threshold
        ).astype(np.float32)
        reward = success - 1.0 if env.reward_type == "sparse" else -(10.0 * d_pos + d_rot)
        return reward, success

    def compute_reward(self, achieved_goal, desired_goal, info=None) -> np.ndarray:
        """The task's reward for any batch of goals (HER relabels through this)."""
        return compute_reward(self._env, achieved_goal, desired_goal)

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown()
            self._pool = None
        self.reference.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
