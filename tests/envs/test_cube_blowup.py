"""The cube env when MuJoCo blows up: resets retry from a new state a bounded number of times
(then a clear error), a step that blows up ends the episode with a finite observation.

The blow-ups are forced: a velocity of 1e30 or a NaN position, which MuJoCo meets with a
warning and a silent reset of the state (tests/envs/test_cube_stability.py has the details).
"""

from __future__ import annotations

import logging

import gymnasium as gym
import numpy as np
import pytest

import tactopt.envs  # noqa: F401  (registers the ids)
from tactopt.envs.cube import RESET_TRIES, CubeEnv, UnstableSimulationError
from tactopt.envs.tasks import env_id


@pytest.fixture
def env(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # MuJoCo writes MUJOCO_LOG.TXT on each forced blow-up
    e = CubeEnv(hand="allegro")
    yield e
    e.close()


def _flaky(env, bad_tries: int, monkeypatch, how="qvel"):
    """Make the first ``bad_tries`` reset tries start from a state that blows up."""
    tries = []
    randomize = env._randomize_state

    def randomize_then_break():
        randomize()
        tries.append(env.np_random.bit_generator.state["state"]["state"])
        if len(tries) <= bad_tries:
            if how == "qvel":
                env.data.qvel[:] = 1e30
            else:
                env.data.qpos[0] = np.nan

    monkeypatch.setattr(env, "_randomize_state", randomize_then_break)
    return tries


@pytest.mark.parametrize("how", ["qvel", "qpos"])
def test_a_reset_that_blows_up_is_retried_from_a_new_state(env, monkeypatch, caplog, how):
    tries = _flaky(env, 2, monkeypatch, how)
    with caplog.at_level(logging.WARNING, logger="tactopt.envs.cube"):
        obs, info = env.reset(seed=0)
    assert len(tries) == 3 and len(set(tries)) == 3  # each try drew a new random state
    blown = [r for r in caplog.records if "blew up during reset" in r.getMessage()]
    assert [f"try {k} of {RESET_TRIES}" in r.getMessage() for k, r in enumerate(blown, 1)] == [True, True]
    assert all(np.isfinite(v).all() for v in obs.values())
    # the settled state is a real one: the clock ran the 10 settling steps of the last try
    np.testing.assert_allclose(env.data.time, 10 * env.n_substeps * env.model.opt.timestep)
    assert not env.step(np.zeros(env.action_space.shape))[3]  # a normal episode follows


def test_a_reset_that_always_blows_up_is_a_clear_error(env, monkeypatch):
    tries = _flaky(env, 10**6, monkeypatch)
    with pytest.raises(UnstableSimulationError, match=rf"'allegro'.*{RESET_TRIES} reset tries.*BADQVEL"):
        env.reset(seed=0)
    assert len(tries) == RESET_TRIES


def test_tries_where_the_cube_fell_off_are_not_counted_as_blow_ups(env, monkeypatch, caplog):
    # blow-up, fell off, blow-up, fell off, ...: only the blow-ups count towards RESET_TRIES
    outcomes = iter(["BADQVEL", False] * RESET_TRIES)
    monkeypatch.setattr(env, "_reset_sim", lambda: next(outcomes))
    with caplog.at_level(logging.WARNING, logger="tactopt.envs.cube"):
        with pytest.raises(UnstableSimulationError, match=rf"{RESET_TRIES} reset tries.*fell off are not"):
            env.reset(seed=0)
    blown = [r.getMessage() for r in caplog.records if "blew up during reset" in r.getMessage()]
    assert [f"try {k} of {RESET_TRIES}" in m for k, m in enumerate(blown, 1)] == [True] * RESET_TRIES
    assert next(outcomes) is False  # 2 * RESET_TRIES - 1 tries were made: the last one fell off


def test_the_ids_env_truncates_on_a_blow_up_with_finite_observations(tmp_path, monkeypatch, caplog):
    monkeypatch.chdir(tmp_path)
    env = gym.make(env_id("leap-cube"))
    obs0, _ = env.reset(seed=1)
    obs1, _, terminated, truncated, info = env.step(np.zeros(env.action_space.shape))
    assert not truncated and "unstable" not in info
    raw = env.unwrapped
    raw.data.qvel[:] = 1e30
    with caplog.at_level(logging.WARNING, logger="tactopt.envs.cube"):
        obs2, reward, terminated, truncated, info = env.step(np.zeros(env.action_space.shape))
    assert truncated and not terminated and info["unstable"] is True
    assert any("episode ends here" in r.getMessage() for r in caplog.records)
    # the last finite observation, not MuJoCo's silently reset state
    for k in obs1:
        np.testing.assert_array_equal(obs2[k], obs1[k])
    assert reward in (-1.0, 0.0)
    # further steps (a fixed-length collector goes on) repeat it, finite, until the reset
    raw.data.qpos[:] = np.nan
    obs3, *_, truncated, info = env.step(env.action_space.sample())
    assert truncated and info["unstable"] and all(np.isfinite(v).all() for v in obs3.values())
    np.testing.assert_array_equal(obs3["observation"], obs1["observation"])
    obs4, _ = env.reset(seed=2)
    assert all(np.isfinite(v).all() for v in obs4.values())
    assert not env.step(np.zeros(env.action_space.shape))[3]
    env.close()


def test_a_nan_reaching_the_observation_ends_the_episode(env, monkeypatch):
    env.reset(seed=0)
    first = env.step(np.zeros(env.action_space.shape))[0]
    # a NaN that MuJoCo's own checks miss (here: in the touch readings) never reaches the caller
    n = len(env.touch_sensor_names)
    monkeypatch.setattr(env, "touch_values", lambda: np.full(n, np.nan))
    obs, _, _, truncated, info = env.step(np.zeros(env.action_space.shape))
    assert truncated and info["unstable"]
    np.testing.assert_array_equal(obs["observation"], first["observation"])
