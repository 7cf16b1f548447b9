"""EnvPool: batched stepping over processes gives the same episodes as stepping in one."""

import numpy as np
import pytest

from tactopt.training import EnvPool


def _policy(o, g):
    # deterministic in the observation, so differences in the envs would show
    return np.tanh(o[:, :20] - 0.5).astype(np.float32)


@pytest.mark.parametrize("stepper", ["batched", "gym"])
def test_episodes_do_not_depend_on_the_number_of_processes(stepper):
    seeds = np.array([3, 1, 4])
    with EnvPool("block-rotate-z", "A21", n_envs=3, procs=1, max_episode_steps=5, stepper=stepper) as one:
        a = one.rollout(_policy, seeds)
        assert one.horizon == 5 and one.obs_dim == 61 + 21
    with EnvPool("block-rotate-z", "A21", n_envs=3, procs=2, max_episode_steps=5, stepper=stepper) as two:
        b = two.rollout(_policy, seeds)
        # fewer episodes than envs: only the first ones step
        c = two.rollout(_policy, seeds[:1])
    for name in ("o", "ag", "g", "u", "success"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
    np.testing.assert_array_equal(c.o, a.o[:1])
    assert a.o.shape == (3, 6, 82) and a.u.shape == (3, 5, 20) and a.o.dtype == np.float32
    assert not np.array_equal(a.o[0], a.o[1])  # different seeds, different episodes


def test_rollout_rejects_more_episodes_than_envs():
    with EnvPool("block-rotate-z", "A0", n_envs=1, max_episode_steps=2) as pool:
        with pytest.raises(ValueError, match="pool of 1"):
            pool.rollout(_policy, np.arange(2))
        assert pool.episodes(_policy, np.arange(3)).shape == (3,)


def test_batched_stepper_gives_the_gym_episodes():
    """Closed loop through a policy, two rounds (the second on fewer envs): the same episodes."""
    out = {}
    for stepper in ("batched", "gym"):
        with EnvPool(
            "egg", "A21[Thumb2,Ring2]", n_envs=3, procs=2, max_episode_steps=20, stepper=stepper
        ) as pool:
            out[stepper] = [
                pool.rollout(_policy, np.array([5, 6, 7])),
                pool.rollout(_policy, np.array([8, 9])),
            ]
    for a, b in zip(out["batched"], out["gym"]):
        for name in ("o", "ag", "g", "u", "success"):
            np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
