"""N Shadow Hand envs stepped at once on MuJoCo Warp (the optional ``warp`` extra).

:class:`WarpHandEnv` is :class:`~tactopt.envs.batched.BatchedHandEnv` with the physics of
``step`` moved to `MuJoCo Warp <https://github.com/google-deepmind/mujoco_warp>`_: one
``mujoco_warp`` model and one ``Data`` of ``n_envs`` worlds, all advanced by each
``mujoco_warp.step`` call (``n_substeps`` calls a control step; on CUDA they are captured
once as a graph and replayed; that path has not been run, there was no GPU). Everything else is the C stepper's own code, inherited:

* ``reset`` runs on the host with C MuJoCo, exactly as ``BatchedHandEnv.reset`` does
  (upstream's ``_reset_sim`` and ``_sample_goal``, the 10 settling steps, the retry when the
  object falls), then copies the reset envs' state (``qpos``, ``qvel``, ``act``, ``ctrl``,
  ``qacc_warmstart``, ``time``) into their worlds. Resets are rare (one per episode), so
  they are not worth porting. Before it, the worlds' warm start and controls are copied back
  into the host ``MjData``, so what carries across episodes on the C stepper carries here.
* ``step`` writes the controls into the worlds, steps, and reads ``qpos``, ``qvel`` and the
  touch sensors' ``sensordata`` from the Warp arrays as torch tensors (``wp.to_torch``,
  zero-copy; on CPU they are host memory). Observations, the configuration's touch
  channels, conditioning masks, rewards and success then go through the same numpy code as
  the C stepper (``BatchedHandEnv._observation`` and ``_reward_success``), so a
  configuration is still applied in one place.

The model Warp steps is :func:`warp_model` of the reference env's: the same physics in a
form ``mujoco_warp.put_model`` accepts and steps as C does. Two collision flags are set
(Warp refuses the thumb boxes' 0.5 mm margins without them; C MuJoCo 3.11 steps this model
the same either way), and the contact pair the Shadow Hand's MJCF lists twice
(``C_rfdistal``/``C_lfdistal``) gets its second listing pointed at a massless copy of the
geom: C MuJoCo makes two equal contacts of a pair listed twice, Warp keeps one pair per
pair of geoms. C MuJoCo steps the changed model bit for bit as the original
(``tests/envs/test_warp_stepper.py`` checks it), so what is left between the steppers is
Warp's engine: float32 where C computes in float64, and other summation orders. Started
from the same state, one control step agrees to float32 rounding for almost every env
step; where a contact starts or ends within a step (a touch reading at its threshold) the
two can differ much more, and over an episode these differences grow (measured in the
test's docstring and docs/training.md).

:meth:`WarpHandEnv.step_device` keeps a step on the device: the configured observations,
reward and success as torch tensors computed there, never copied to the host (the training
loop's replay buffer is numpy, so training uses ``step``).

What Warp does not do as C does, and is refused rather than hidden: C MuJoCo resets an env
whose accelerations blow up (with a warning) and carries on, Warp would carry NaNs on, so a
non-finite state raises :class:`RuntimeError`; a world that overflows the contact or
constraint capacity (:attr:`WarpHandEnv.nconmax`, :attr:`WarpHandEnv.njmax`) raises too,
where Warp would silently drop contacts.
"""

from __future__ import annotations

import copy

import mujoco
import numpy as np

from tactopt.envs.batched import BatchedHandEnv
from tactopt.errors import InputError

INSTALL_HINT = "pip install 'tactopt[warp]' (in a checkout: make warp)"


def _import_warp():
    """``(warp, mujoco_warp)``; an :class:`InputError` naming the fix when they are missing."""
    try:
        import mujoco_warp  # heavy: Warp and its kernels, only for this stepper
        import warp
    except ImportError as e:
        raise InputError(
            f"stepper 'warp' needs MuJoCo Warp, and {e.name or 'mujoco_warp'} is not installed: "
            f"{INSTALL_HINT}"
        ) from None
    # library code does not print: Warp logs its greeting and each kernel module it loads
    # to stdout at INFO level
    warp.config.log_level = max(warp.config.log_level, warp.LOG_WARNING)
    return warp, mujoco_warp


#: the collision flags the Warp model sets (see the module docstring)
WARP_DISABLE = mujoco.mjtDisableBit.mjDSBL_MULTICCD | mujoco.mjtDisableBit.mjDSBL_NATIVECCD
# what a copy of a geom takes from it: its shape, place and contact parameters
_GEOM_COPY = (
    "type", "size", "pos", "quat", "alt", "fromto", "meshname", "margin", "gap", "condim",
    "friction", "solref", "solimp", "solmix", "priority", "group",
)  # fmt: skip


def _array_fields(model: mujoco.MjModel) -> dict[str, np.ndarray]:
    return {
        n: a for n in dir(model) if not n.startswith("_") and isinstance(a := getattr(model, n), np.ndarray)
    }


def warp_model(model: mujoco.MjModel, path: str | None = None) -> mujoco.MjModel:
    """The model MuJoCo Warp steps for ``model``: the same physics, in a form Warp accepts.

    Two changes, each checked to leave C MuJoCo's episodes bit for bit as they were
    (``tests/envs/test_warp_stepper.py``):

    * the collision flags :data:`WARP_DISABLE` are set (Warp refuses the thumb's 0.5 mm box
      margins with them clear; C MuJoCo 3.11 steps this model the same either way);
    * an explicit contact pair listed twice (the Shadow Hand's MJCF lists
      ``C_rfdistal``/``C_lfdistal`` twice) is made once more as a pair with a copy of its
      second geom: C MuJoCo makes two equal contacts of a pair given twice, Warp keeps one
      pair per geom pair, so without the copy every ring-little fingertip contact would be
      half as stiff on Warp. The copy is massless (the body's inertia is explicit),
      collides only through that pair, and needs ``path``, the MJCF the model was compiled
      from, which must compile to ``model`` exactly.

    Raises
    ------
    NotImplementedError
        When a pair is listed twice and ``path`` is missing or compiles to another model.
    """
    pairs = [frozenset((int(a), int(b))) for a, b in zip(model.pair_geom1, model.pair_geom2)]
    if len(set(pairs)) == len(pairs):
        out = copy.deepcopy(model)
        out.opt.disableflags |= WARP_DISABLE
        return out
    if path is None:
        raise NotImplementedError("a contact pair listed twice needs the model's MJCF path (see warp_model)")
    spec = mujoco.MjSpec.from_file(str(path))
    mine, theirs = _array_fields(spec.compile()), _array_fields(model)
    if mine.keys() != theirs.keys() or any(
        not np.array_equal(mine[k], theirs[k], equal_nan=True) for k in mine
    ):
        raise NotImplementedError(f"the model differs from the MJCF it names ({path}); cannot copy its pairs")
    seen: set[frozenset] = set()
    for i, pair in enumerate(spec.pairs):
        key = frozenset((pair.geomname1, pair.geomname2))
        if key not in seen:
            seen.add(key)
            continue
        geom = spec.geom(pair.geomname2)
        twin = geom.parent.add_geom()
        for attr in _GEOM_COPY:
            setattr(twin, attr, getattr(geom, attr))
        twin.name, twin.contype, twin.conaffinity, twin.mass = f"{geom.name}:pair{i}", 0, 0, 0.0
        pair.geomname2 = twin.name
    out = spec.compile()
    if not np.array_equal(out.body_mass, model.body_mass) or not np.array_equal(
        out.body_inertia, model.body_inertia
    ):
        raise NotImplementedError("a geom copied for a repeated contact pair changed a body's inertia")
    out.opt.disableflags |= WARP_DISABLE
    return out


class WarpHandEnv(BatchedHandEnv):
    """``n_envs`` envs of one configured touch task, stepped as worlds of one MuJoCo Warp ``Data``.

    Parameters
    ----------
    task, config, n_envs, touch, dense, max_episode_steps, env_kwargs : as for
        :class:`~tactopt.envs.batched.BatchedHandEnv`.
    threads : threads of the host's C MuJoCo, which runs the resets' settling steps.
    device : Warp device: ``"cpu"``, ``"cuda"``, ``"cuda:N"``; ``None``: CUDA when Warp sees
        a GPU, else the CPU.

    Attributes
    ----------
    reference, horizon, action_space, observation_space : as for ``BatchedHandEnv``.
    device : the Warp device the worlds live on.
    nconmax, njmax : contacts and constraint rows a world may hold (C MuJoCo's most in a
        random-action episode of ``block-rotate-z``: 11 contacts, under 100 rows).
    """

    nconmax = 64
    njmax = 256

    def __init__(
        self,
        task: str,
        config="A92",
        n_envs: int = 1,
        threads: int = 1,
        touch: str = "boolean",
        dense: bool = False,
        max_episode_steps: int | None = None,
        device: str | None = None,
        **env_kwargs,
    ):
        wp, mjw = _import_warp()  # first: a missing extra fails before any env is built
        super().__init__(
            task,
            config,
            n_envs=n_envs,
            threads=threads,
            touch=touch,
            dense=dense,
            max_episode_steps=max_episode_steps,
            **env_kwargs,
        )
        self._wp, self._mjw = wp, mjw
        self.device = wp.get_device(
            device if device is not None else ("cuda" if wp.is_cuda_available() else "cpu")
        )
        mjm = warp_model(self.model, getattr(self._env, "fullpath", None))
        start = mujoco.MjData(mjm)  # every world starts in the initial state; reset overwrites it
        start.time, start.qpos[:], start.qvel[:] = self._data[0].time, self._data[0].qpos, self._data[0].qvel
        mujoco.mj_forward(mjm, start)
        with wp.ScopedDevice(self.device):
            self._wmodel = mjw.put_model(mjm)
            self._wdata = mjw.put_data(mjm, start, nworld=self.n_envs, nconmax=self.nconmax, njmax=self.njmax)
        self._fields = {
            name: wp.to_torch(getattr(self._wdata, name))
            for name in ("qpos", "qvel", "act", "ctrl", "qacc_warmstart", "time", "sensordata", "overflow")
        }
        self._graph = None  # CUDA: the graph of one control step's launches
        self._stepped = np.zeros(self.n_envs, dtype=bool)  # worlds ahead of their host MjData
        self._tables = None  # step_device's index tensors, built at its first call
        self._goal_t = None  # the goals on the device, uploaded after each reset

    def _simulate(self) -> None:
        """``n_substeps`` Warp steps of every world."""
        import torch  # heavy: only this stepper's data transfers need it

        wp, mjw = self._wp, self._mjw
        with wp.ScopedDevice(self.device):
            if not self.device.is_cuda:
                for _ in range(self.n_substeps):
                    mjw.step(self._wmodel, self._wdata)
                return
            torch.cuda.synchronize(self.device.ordinal)  # the controls torch wrote, then Warp's stream
            if self._graph is not None:
                wp.capture_launch(self._graph)
            else:  # the first step runs (and compiles) as it comes; a capture records, it does not run
                for _ in range(self.n_substeps):
                    mjw.step(self._wmodel, self._wdata)
                with wp.ScopedCapture() as capture:
                    for _ in range(self.n_substeps):
                        mjw.step(self._wmodel, self._wdata)
                self._graph = capture.graph
            wp.synchronize_device(self.device)

    def _put(self, envs: list[int]) -> None:
        """Copy the host state of ``envs`` into their worlds."""
        import torch  # heavy: only this stepper's data transfers need it

        rows = torch.as_tensor(envs, dtype=torch.long, device=self._fields["qpos"].device)
        for name in ("qpos", "qvel", "act", "ctrl", "qacc_warmstart"):
            host = np.stack([getattr(self._data[i], name) for i in envs])
            self._fields[name][rows] = torch.as_tensor(host, dtype=self._fields[name].dtype).to(rows.device)
        times = torch.as_tensor([self._data[i].time for i in envs], dtype=self._fields["time"].dtype)
        self._fields["time"][rows] = times.to(rows.device)
        self._fields["overflow"][rows] = 0
        self._stepped[envs] = False

    def _get(self, envs: list[int]) -> None:
        """Copy the warm start and controls of the stepped worlds among ``envs`` to the host."""
        worlds = [i for i in envs if self._stepped[i]]
        if not worlds:
            return
        warm = self._fields["qacc_warmstart"].cpu().numpy()
        ctrl = self._fields["ctrl"].cpu().numpy()
        for i in worlds:
            self._data[i].qacc_warmstart[:] = warm[i]
            self._data[i].ctrl[:] = ctrl[i]

    def copy_state_from(self, source: BatchedHandEnv, envs=None) -> None:
        """Give ``envs`` (default: all of ``source``'s) the state and goal of ``source``'s same envs.

        For comparing the steppers one step at a time from the same state
        (``tests/envs/test_warp_stepper.py``); the episodes' generators are not copied.
        """
        envs = list(range(source.n_envs)) if envs is None else [int(i) for i in envs]
        if source.model.nq != self.model.nq or not all(
            0 <= i < min(source.n_envs, self.n_envs) for i in envs
        ):
            raise ValueError(f"envs {envs} of a stepper of {source.n_envs} envs, here {self.n_envs}")
        for i in envs:
            mujoco.mj_copyData(self._data[i], self.model, source._data[i])
            self.goal[i] = source.goal[i]
            if self._cond is not None:
                self._present[i] = source._present[i]
        self._put(envs)
        self._goal_t = None

    def reset(self, seeds) -> dict[str, np.ndarray]:
        """Reset the first ``len(seeds)`` envs on the host (C MuJoCo), then upload them
        (:meth:`step_device` uploads their goals at its next step).

        See :meth:`BatchedHandEnv.reset`; the observations are those of the host reset.
        """
        k = len(seeds)
        if not 1 <= k <= self.n_envs:
            raise ValueError(f"reset of {k} envs on a batch of {self.n_envs}")
        self._get(list(range(k)))
        obs = super().reset(seeds)
        self._put(list(range(k)))
        self._goal_t = None
        return obs

    def step(self, actions: np.ndarray) -> tuple[dict[str, np.ndarray], np.ndarray, np.ndarray]:
        """One control step of every world; the first ``len(actions)`` envs are returned.

        Worlds beyond ``len(actions)`` step too (Warp steps all worlds), on their last
        controls; their results are not read.

        Returns
        -------
        ``(obs, reward, success)`` as :meth:`BatchedHandEnv.step` returns them.
        """
        import torch  # heavy: only this stepper's data transfers need it

        actions = self._clip(actions)
        k = len(actions)
        f = self._fields
        f["ctrl"][:k] = torch.as_tensor(self._ctrl(actions), dtype=f["ctrl"].dtype)
        self._simulate()
        self._stepped[:] = True
        qpos, qvel = f["qpos"][:k].cpu().numpy(), f["qvel"][:k].cpu().numpy()
        touch = f["sensordata"][:k].cpu().numpy()[:, self._touch]
        overflow = f["overflow"][:k].cpu().numpy()
        if overflow.any():
            raise RuntimeError(
                f"MuJoCo Warp: envs {np.flatnonzero(overflow).tolist()} overflowed their contact or "
                f"constraint capacity (nconmax={self.nconmax}, njmax={self.njmax}; flags "
                f"{overflow[overflow != 0].tolist()}, mujoco_warp.OverflowType)"
            )
        if not (np.isfinite(qpos).all() and np.isfinite(qvel).all()):
            bad = np.flatnonzero(~(np.isfinite(qpos).all(1) & np.isfinite(qvel).all(1)))
            raise RuntimeError(
                f"MuJoCo Warp: the simulation of envs {bad.tolist()} diverged (non-finite state); "
                "C MuJoCo would have reset them with a warning"
            )
        obs = self._observation(qpos.astype(np.float64), qvel.astype(np.float64), touch.astype(np.float64))
        return obs, *self._reward_success(obs)

    # -- the device path: observations, rewards and success as torch tensors on the device --

    def _device_tables(self) -> dict:
        """What :meth:`step_device` indexes with, as tensors on the Warp device (built once)."""
        import torch  # heavy: only this stepper's data transfers need it

        if self._tables is not None:
            return self._tables
        env = self._env
        if self._cond is not None:
            raise NotImplementedError(
                "step_device: configuration-conditioned envs (their masks are host-side)"
            )
        if env.ignore_z_target_rotation:
            raise NotImplementedError("step_device: ignore_z_target_rotation (the pen tasks)")
        member = self.reference.get_wrapper_attr("_member")  # the ConfiguredTouchObservation's
        dev = self._fields["qpos"].device
        idx = lambda a: torch.as_tensor(np.asarray(a), dtype=torch.long, device=dev)  # noqa: E731
        self._tables = {
            "robot_qpos": idx(self._robot_qpos),
            "robot_qvel": idx(self._robot_qvel),
            "object_qpos": idx(self._object_qpos),
            "object_qvel": idx(self._object_qvel),
            "touch": idx(self._touch),
            "member": torch.as_tensor(np.asarray(member), dtype=torch.bool, device=dev),
            "hidden": idx(self.reference.get_wrapper_attr("_hidden")),
            # the controls in float64, as the host path computes them: the same worlds' inputs
            "center": torch.as_tensor(self._act_center, dtype=torch.float64, device=dev),
            "range": torch.as_tensor(self._act_range, dtype=torch.float64, device=dev),
            "lo": torch.as_tensor(self._ctrl_lo, dtype=torch.float64, device=dev),
            "hi": torch.as_tensor(self._ctrl_hi, dtype=torch.float64, device=dev),
            "max_u": float(self.action_space.high[0]),
        }
        return self._tables

    def step_device(self, actions):
        """:meth:`step` kept on the Warp device: ``actions`` (a torch tensor there, or an
        array) in; the observation dict, reward and success out as torch tensors on the same
        device, float32, never copied to the host (issue 27; on the CPU they are host memory
        anyway). The same quantities as :meth:`step`, computed by torch in float32 where
        ``step`` upcasts Warp's float32 state to float64 for numpy
        (``tests/envs/test_warp_stepper.py`` compares the two). Every world steps; the first
        ``len(actions)`` are returned. Not for configuration-conditioned envs or the pen
        tasks' ``ignore_z_target_rotation`` (NotImplementedError). The divergence and
        overflow checks read one flag a world from the device."""
        import torch  # heavy: only this stepper's data transfers need it

        tb, f = self._device_tables(), self._fields
        dev = f["qpos"].device
        u = torch.as_tensor(actions, dtype=torch.float64, device=dev)
        k = u.shape[0]
        if not 1 <= k <= self.n_envs or tuple(u.shape[1:]) != self.action_space.shape:
            raise ValueError(f"actions of shape {tuple(u.shape)} for a batch of {self.n_envs} envs")
        u = u.clamp(-tb["max_u"], tb["max_u"])
        f["ctrl"][:k] = torch.maximum(torch.minimum(tb["center"] + u * tb["range"], tb["hi"]), tb["lo"]).to(
            f["ctrl"].dtype
        )
        self._simulate()
        self._stepped[:] = True
        qpos, qvel = f["qpos"][:k], f["qvel"][:k]
        bad = (f["overflow"][:k] != 0) | ~torch.isfinite(qpos).all(1) | ~torch.isfinite(qvel).all(1)
        if bool(bad.any()):  # one flag a world: on the rare failure, the host path says which
            raise RuntimeError(
                f"MuJoCo Warp: envs {torch.nonzero(bad).flatten().tolist()} overflowed or diverged"
            )
        touch = f["sensordata"][:k][:, tb["touch"]].float()
        mode = self._env.touch_get_obs
        if mode == "boolean":
            touch = (touch > 0.0).float()
        elif mode == "log":
            touch = torch.log(touch + 1.0)
        # a channel is the max of its sensors (OR for 0/1), at least 0, as ``channels`` does
        member = tb["member"]
        ch = (
            torch.where(member[None], touch[:, None, :], torch.zeros((), device=dev)).amax(-1)
            if len(member)
            else touch[:, :0]
        )
        achieved = qpos[:, tb["object_qpos"]].float()
        obs = torch.cat(
            [qpos[:, tb["robot_qpos"]], qvel[:, tb["robot_qvel"]], qvel[:, tb["object_qvel"]], achieved],
            dim=1,
        ).float()
        obs = torch.cat([obs, ch], dim=1)
        if len(tb["hidden"]):
            obs[:, tb["hidden"]] = 0.0
        if self._goal_t is None:
            self._goal_t = torch.as_tensor(self.goal, dtype=torch.float32, device=dev)
        goal = self._goal_t[:k]
        reward, success = self._reward_success_t(achieved, goal)
        return {"observation": obs, "achieved_goal": achieved, "desired_goal": goal.clone()}, reward, success

    def _reward_success_t(self, achieved, goal):
        """:meth:`_reward_success` (``goal_distance`` without ``ignore_z``) in torch."""
        import torch  # heavy: only this stepper's data transfers need it

        env = self._env
        d_pos = torch.zeros_like(achieved[:, 0])
        d_rot = torch.zeros_like(achieved[:, 0])
        if env.target_position != "ignore":
            d_pos = torch.linalg.norm(achieved[:, :3] - goal[:, :3], dim=-1)
        if env.target_rotation != "ignore":
            w = (achieved[:, 3:] * goal[:, 3:]).sum(-1)
            d_rot = 2 * torch.arccos(w.clamp(-1.0, 1.0))
        success = ((d_pos < env.distance_threshold) & (d_rot < env.rotation_threshold)).float()
        reward = success - 1.0 if env.reward_type == "sparse" else -(10.0 * d_pos + d_rot)
        return reward, success

    def close(self) -> None:
        self._graph = None
        super().close()
