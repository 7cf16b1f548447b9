"""The MuJoCo Warp stepper (WarpHandEnv, on CPU) against the C stepper (BatchedHandEnv).

Same task (``block-rotate-z``, A92 with continuous touch so the readings are forces in
newtons, dense reward so rewards are numbers), same seeds, same random actions: one 100-step
episode of 4 envs, then the next reset.

* **Resets** run on the host in C MuJoCo: equal bit for bit, the second episode's too (after
  Warp has stepped every env and handed its warm start back).
* **The model.** ``warp_model`` changes the model so that Warp takes it and makes the
  contacts C makes (two collision flags; a copy of the geom of the contact pair the MJCF
  lists twice). C MuJoCo steps the changed model bit for bit as the original; with the
  pair's second listing making no contact (what Warp does without the copy) it does not.
* **One control step from the same state** (envs 2 and 3 start every step from the C env's
  state). Warp computes in float32, C in float64, and sums contacts and solver rows in
  another order. Measured over these 200 env steps, 95% of the steps differ by less than:
  robot qpos 1.1e-6 rad, robot qvel 5e-5 rad/s, object qvel 8e-5, achieved goal 1.5e-6,
  touch 5e-4 N, reward 1.7e-6. The largest differences come from the one step in which a
  contact starts or ends a substep earlier on one than on the other: robot qpos 2e-4, robot
  qvel 1.1e-2, object qvel 0.39, achieved goal 1.2e-3, touch 0.3 N, reward 1.8e-4; one of
  the 200 x 92 boolean touch readings flips. Success was equal (and 0: random actions).
* **Free running** (envs 0 and 1 step their own state). The first 10 steps stay within
  float32 (robot qpos 2e-6 rad, touch 8e-4 N, reward 2e-6); the differences then grow with
  each contact event, to robot qpos 9e-3 rad by step 25 and 5e-2 by step 100, object qvel
  3.6, touch 9 N, reward 0.12; 0.7% of the boolean touch readings differ over the episode.

The tolerances sit about 10x above these (another machine may order floats otherwise) and
far below what a wrong index, a lost substep or a wrong control mapping gives. Warp's first
CPU compile of the kernels took 43 s on a busy 2-core machine (then cached in
``~/.cache/warp``); the episode took about 30 s there.
"""

from __future__ import annotations

import copy
import sys

import mujoco
import numpy as np
import pytest

from tactopt import configs as C
from tactopt.conditioning import ConditionedConfig, MaskDistribution
from tactopt.envs import make_env
from tactopt.envs.batched import BatchedHandEnv, Stepper
from tactopt.envs.warp import WARP_DISABLE, WarpHandEnv, warp_model
from tactopt.errors import InputError
from tactopt.training.collect import EnvPool

TASK = "block-rotate-z"
N_ENVS, T = 4, 100
FREE, SYNCED = [0, 1], [2, 3]  # envs that run free; envs restarted from C's state each step
WHY = "the warp extra is not installed (pip install 'tactopt[warp]', or make warp)"


def _parts(obs):
    o = obs["observation"]
    return {
        "robot qpos": o[:, :24],
        "robot qvel": o[:, 24:48],
        "object qvel": o[:, 48:54],
        "achieved goal": obs["achieved_goal"],
        "touch": o[:, 61:],
    }


@pytest.fixture(scope="module")
def episode():
    """Both steppers over one episode and the next reset; per step, per env, |C - Warp|."""
    pytest.importorskip("mujoco_warp", reason=WHY)
    c = BatchedHandEnv(TASK, "A92", n_envs=N_ENVS, touch="continuous", dense=True)
    w = WarpHandEnv(TASK, "A92", n_envs=N_ENVS, touch="continuous", dense=True, device="cpu")
    rng = np.random.default_rng(0)
    out = {"resets": [], "diff": {}, "touch on": [], "reward": [], "success": []}
    try:
        seeds = rng.integers(0, 2**31 - 1, size=N_ENVS)
        out["resets"].append((c.reset(seeds), w.reset(seeds)))
        for _ in range(T):
            w.copy_state_from(c, SYNCED)
            u = rng.uniform(-1.0, 1.0, size=(N_ENVS, 20))
            (oc, rc, sc), (ow, rw, sw) = c.step(u), w.step(u)
            for key, a in _parts(oc).items():
                out["diff"].setdefault(key, []).append(np.abs(a - _parts(ow)[key]))
            out["touch on"].append((_parts(oc)["touch"] > 0, _parts(ow)["touch"] > 0))
            out["reward"].append((rc, rw))
            out["success"].append((sc, sw))
        seeds = rng.integers(0, 2**31 - 1, size=N_ENVS)
        out["resets"].append((c.reset(seeds), w.reset(seeds)))
    finally:
        c.close()
        w.close()
    out["diff"] = {k: np.stack(v) for k, v in out["diff"].items()}  # (T, envs, columns)
    out["touch on"] = np.stack(out["touch on"], axis=1)  # (2, T, envs, 92)
    out["reward"] = np.stack(out["reward"], axis=1)  # (2, T, envs)
    out["success"] = np.stack(out["success"], axis=1)
    return out


def test_without_the_extra_the_stepper_is_an_input_error_naming_the_fix(monkeypatch):
    for name in ("warp", "mujoco_warp"):
        monkeypatch.setitem(sys.modules, name, None)  # `import mujoco_warp` now fails
    with pytest.raises(InputError, match=r"stepper 'warp'.*pip install 'tactopt\[warp\]'.*make warp"):
        WarpHandEnv(TASK, "A92", n_envs=2)
    with pytest.raises(InputError, match=r"stepper 'warp'.*pip install"):
        EnvPool(TASK, "A92", n_envs=2, stepper="warp")
    assert Stepper("warp") is Stepper.WARP


def test_the_warp_stepper_refuses_other_hands():
    with pytest.raises(InputError, match="Shadow Hand's tasks only"):
        EnvPool("allegro-cube", "A0", n_envs=2, stepper="warp")


def _c_episode(model, env, ctrl: np.ndarray) -> np.ndarray:
    """qpos, qvel and sensordata after each control step from the env's initial state."""
    d = mujoco.MjData(model)
    d.time, d.qpos[:], d.qvel[:] = env.initial_time, env.initial_qpos, env.initial_qvel
    out = []
    for u in ctrl:
        d.ctrl[:] = u
        mujoco.mj_step(model, d, nstep=env.n_substeps)
        out.append(np.concatenate([d.qpos, d.qvel, d.sensordata]))
    return np.stack(out)


def test_the_warp_model_steps_as_the_original_in_c():
    ref = make_env(TASK, "A92")
    try:
        env, original = ref.unwrapped, ref.unwrapped.model
        changed = warp_model(original, env.fullpath)
        assert changed.ngeom == original.ngeom + 1
        assert changed.opt.disableflags & WARP_DISABLE == WARP_DISABLE
        lo, hi = original.actuator_ctrlrange.T
        ctrl = np.random.default_rng(1).uniform(lo, hi, size=(2 * T, original.nu))
        want = _c_episode(original, env, ctrl)
        np.testing.assert_array_equal(_c_episode(changed, env, ctrl), want)
        # what the copy is for: with the pair's second listing making no contact (Warp's one
        # pair per geom pair), C gives another episode
        pairs = [frozenset(p) for p in zip(original.pair_geom1, original.pair_geom2)]
        once = copy.deepcopy(original)
        once.pair_margin[[i for i, p in enumerate(pairs) if p in pairs[:i]]] = -1.0  # never in contact
        assert np.abs(_c_episode(once, env, ctrl) - want).max() > 1e-3
    finally:
        ref.close()


def test_resets_are_the_c_steppers_bit_for_bit(episode):
    for got_c, got_w in episode["resets"]:  # the second after Warp has stepped every env
        for key in got_c:
            np.testing.assert_array_equal(got_w[key], got_c[key], err_msg=key)


def test_one_step_from_the_same_state_agrees_to_float32(episode):
    # (all of the steps, most of the steps): see the module docstring for what was measured
    tolerance = {
        "robot qpos": (1e-3, 1e-5),
        "robot qvel": (5e-2, 1e-3),
        "object qvel": (1.0, 1e-3),
        "achieved goal": (5e-3, 1e-5),
        "touch": (1.0, 1e-2),
    }
    for key, (every, most) in tolerance.items():
        d = episode["diff"][key][:, SYNCED].max(axis=2)  # (T, envs)
        assert d.max() <= every, (key, d.max())
        assert np.quantile(d, 0.95) <= most, (key, np.quantile(d, 0.95))
    on_c, on_w = episode["touch on"][:, :, SYNCED]
    assert (on_c != on_w).mean() <= 1e-3
    c, w = episode["reward"][:, :, SYNCED]
    assert np.abs(c - w).max() <= 5e-3 and np.quantile(np.abs(c - w), 0.95) <= 1e-5
    c, w = episode["success"][:, :, SYNCED]
    np.testing.assert_array_equal(w, c)


def test_a_free_running_episode_stays_close(episode):
    first, rest = slice(0, 10), slice(None)
    for key, (early, late) in {
        "robot qpos": (2e-5, 0.2),
        "robot qvel": (1e-3, 10.0),
        "object qvel": (1e-3, 20.0),
        "achieved goal": (1e-5, 0.5),
        "touch": (1e-2, 50.0),
    }.items():
        d = episode["diff"][key][:, FREE]
        assert d[first].max() <= early, (key, d[first].max())
        assert d[rest].max() <= late, (key, d[rest].max())
    on_c, on_w = episode["touch on"][:, :, FREE]
    assert (on_c[first] == on_w[first]).all()
    assert (on_c != on_w).mean() <= 0.02  # boolean touch: the observation the policy sees
    c, w = episode["reward"][:, :, FREE]
    assert np.abs(c - w)[first].max() <= 1e-4 and np.abs(c - w).max() <= 1.0
    c, w = episode["success"][:, :, FREE]
    assert (c != w).mean() <= 0.05


def test_a_conditioned_config_draws_the_c_steppers_masks():
    pytest.importorskip("mujoco_warp", reason=WHY)
    cc = ConditionedConfig(C.resolve("A21"), MaskDistribution("keep-p"))
    c = BatchedHandEnv(TASK, cc, n_envs=2)
    w = WarpHandEnv(TASK, cc, n_envs=2, device="cpu")
    rng = np.random.default_rng(2)
    try:
        for _ in range(2):
            seeds = rng.integers(0, 2**31 - 1, size=2)
            got_c, got_w = c.reset(seeds), w.reset(seeds)
            np.testing.assert_array_equal(got_w["observation"], got_c["observation"])
            np.testing.assert_array_equal(w._present, c._present)
            for _ in range(3):
                u = rng.uniform(-1.0, 1.0, size=(2, 20))
                got_c, got_w = c.step(u)[0], w.step(u)[0]
                np.testing.assert_allclose(got_w["observation"], got_c["observation"], atol=1e-2)
    finally:
        c.close()
        w.close()


def test_several_runs_share_one_warp_stepper():
    """A92 and A0 collected as worlds of one Warp ``Data`` (issue 27): resets bit for bit those
    of each run's own Warp pool, the steps after them close (float32 sums of another batch
    size differ in their last bits: measured here up to 4.4e-5 in 5 steps), each run's
    observation of its own width."""
    pytest.importorskip("mujoco_warp", reason=WHY)
    from tactopt.training.collect import JointCollector

    pools = [EnvPool(TASK, c, n_envs=2, max_episode_steps=5, stepper="warp") for c in ("A92", "A0")]
    try:
        ws = [
            np.random.default_rng(i).normal(scale=0.3, size=(p.obs_dim + 7, 20)) for i, p in enumerate(pools)
        ]
        policies = [lambda o, g, w=w: np.tanh(np.concatenate([o, g], 1) @ w).astype(np.float32) for w in ws]
        seeds = [np.array([1, 2]), np.array([3, 4])]
        alone = [p.rollout(pi, s) for p, pi, s in zip(pools, policies, seeds)]
        with JointCollector(pools, 2) as joint:
            assert isinstance(joint.stepper, WarpHandEnv)
            together = joint.rollout(policies, seeds)
        for a, b in zip(alone, together):
            assert a.o.shape == b.o.shape
            np.testing.assert_array_equal(a.o[:, 0], b.o[:, 0])  # the host's C resets
            np.testing.assert_allclose(a.o[:, :, :61], b.o[:, :, :61], atol=1e-3)
            touch_a, touch_b = a.o[:, :, 61:], b.o[:, :, 61:]
            assert np.count_nonzero(touch_a != touch_b) <= 0.05 * touch_a.size  # at its threshold
    finally:
        for p in pools:
            p.close()


@pytest.mark.parametrize(
    "config, touch", [("A92", "boolean"), ("A21", "boolean"), ("A0", "boolean"), ("A21", "continuous")]
)
def test_the_device_path_gives_the_host_paths_observations_rewards_and_success(config, touch):
    """``step_device`` (torch on the Warp device, float32) against ``step`` (numpy, float64)
    from the same states over 20 random-action steps: the same observations to float32
    rounding, the same touch channels, rewards and success; all tensors on the device."""
    pytest.importorskip("mujoco_warp", reason=WHY)
    import torch

    c = BatchedHandEnv(TASK, config, n_envs=3, touch=touch)
    host = WarpHandEnv(TASK, config, n_envs=3, touch=touch, device="cpu")
    dev = WarpHandEnv(TASK, config, n_envs=3, touch=touch, device="cpu")
    rng = np.random.default_rng(1)
    try:
        seeds = [11, 12, 13]
        c.reset(seeds)
        for w in (host, dev):
            w.reset(seeds)
        for _ in range(20):
            host.copy_state_from(c)
            dev.copy_state_from(c)
            u = rng.uniform(-1.0, 1.0, size=(3, 20))
            (oh, rh, sh), (od, rd, sd) = host.step(u), dev.step_device(torch.as_tensor(u))
            c.step(u)
            assert all(
                isinstance(v, torch.Tensor) and v.dtype == torch.float32 for v in (*od.values(), rd, sd)
            )
            for key in ("observation", "achieved_goal", "desired_goal"):
                np.testing.assert_allclose(od[key].numpy(), oh[key], rtol=1e-6, atol=1e-6, err_msg=key)
            np.testing.assert_array_equal(
                od["observation"][:, 61:].numpy() > 0, oh["observation"][:, 61:] > 0
            )
            np.testing.assert_array_equal(sd.numpy(), sh)
            np.testing.assert_allclose(rd.numpy(), rh, atol=1e-6)
    finally:
        for e in (c, host, dev):
            e.close()


def test_the_device_path_refuses_what_it_does_not_compute():
    pytest.importorskip("mujoco_warp", reason=WHY)
    cond = ConditionedConfig(C.resolve("A21"), MaskDistribution.parse("keep-p"))
    w = WarpHandEnv(TASK, cond, n_envs=1, device="cpu")
    try:
        w.reset([0])
        with pytest.raises(NotImplementedError, match="conditioned"):
            w.step_device(np.zeros((1, 20)))
    finally:
        w.close()
