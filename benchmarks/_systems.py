"""The learners the speed benchmarks compare, built one way for every script.

Used by ``bench_training.py``, ``bench_sb3_fair.py`` and ``bench_stepper.py``:
tactopt's :class:`~tactopt.training.DDPGHer` sized from an env pool, SB3's DDPG +
``HerReplayBuffer`` at the settings both SB3 comparisons share, and the split of an SB3
``learn`` call into collection and training seconds.
"""

from __future__ import annotations

import time

import numpy as np

from tactopt.training import DDPGHer, DDPGHerArgs


def pool_agent(pool, args: DDPGHerArgs, *, batch_size: int, buffer_size: int, seed: int, **kwargs) -> DDPGHer:
    """A :class:`DDPGHer` with ``pool``'s dimensions, horizon, reward and action bound."""
    return DDPGHer(
        pool.obs_dim,
        pool.goal_dim,
        pool.act_dim,
        pool.horizon,
        args,
        batch_size=batch_size,
        buffer_size=buffer_size,
        reward_fn=pool.compute_reward,
        seed=seed,
        max_u=pool.max_u,
        **kwargs,
    )


def paper_agent(pool, seed: int = 0, **kwargs) -> DDPGHer:
    """:func:`pool_agent` at the paper protocol's learner: Baselines' arguments, batch 12 x
    256, a 1M replay, Boolean touch entries stored as bits (as a paper run stores them)."""
    from tactopt.sensors.shadow import NON_TOUCH_OBS_DIM

    return pool_agent(
        pool,
        DDPGHerArgs(),
        batch_size=DDPGHerArgs().batch_size * 12,
        buffer_size=1_000_000,
        seed=seed,
        n_bool=pool.obs_dim - NON_TOUCH_OBS_DIM,
        **kwargs,
    )


def sb3_ddpg_her(venv, *, seed: int, **kwargs):
    """SB3 DDPG + HER on ``venv`` at tactopt's settings where SB3 has them.

    Adam 1e-3, learning from the first step, Gaussian action noise 0.2, HER 'future' with
    k = 4, 3 x 256 networks, on the CPU; ``kwargs`` give the batch, replay, target and
    training-frequency settings each comparison chooses.
    """
    from stable_baselines3 import DDPG, HerReplayBuffer
    from stable_baselines3.common.noise import NormalActionNoise

    n_act = venv.action_space.shape[0]
    return DDPG(
        "MultiInputPolicy",
        venv,
        learning_rate=1e-3,
        learning_starts=0,
        action_noise=NormalActionNoise(np.zeros(n_act), 0.2 * np.ones(n_act)),
        replay_buffer_class=HerReplayBuffer,
        replay_buffer_kwargs=dict(n_sampled_goal=4, goal_selection_strategy="future"),
        policy_kwargs=dict(net_arch=[256, 256, 256]),
        seed=seed,
        device="cpu",
        **kwargs,
    )


def rollout_steps_per_s(pool, policy, n_episodes: int, rng: np.random.Generator, horizon: int) -> float:
    """Env steps/s of collecting ``n_episodes`` episodes of ``horizon`` steps with ``policy``.

    ``pool`` rolls out all its envs at once, so a count under ``pool.n_envs`` is one rollout.
    """
    t0 = time.perf_counter()
    for _ in range(0, n_episodes, pool.n_envs):
        pool.rollout(policy, rng.integers(2**31, size=pool.n_envs))
    return n_episodes * horizon / (time.perf_counter() - t0)


class TimedLearn:
    """An SB3 model whose ``learn`` is split into collection and training seconds.

    SB3 interleaves the two inside ``learn``; wrapping the model's ``train`` adds up the
    seconds spent learning, and the rest of the wall time is collection.
    """

    def __init__(self, model):
        self.model = model
        self.train_time = 0.0
        orig = model.train

        def timed(gradient_steps, batch_size=100):
            t = time.perf_counter()
            orig(gradient_steps=gradient_steps, batch_size=batch_size)
            self.train_time += time.perf_counter() - t

        model.train = timed

    def learn(self, steps: int) -> tuple[float, float]:
        """(collection seconds, training seconds) of ``steps`` more env steps."""
        tr0, t0 = self.train_time, time.perf_counter()
        self.model.learn(total_timesteps=steps, reset_num_timesteps=False)
        wall, tr = time.perf_counter() - t0, self.train_time - tr0
        return wall - tr, tr
