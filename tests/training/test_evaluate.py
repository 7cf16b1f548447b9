"""evaluate_policy: seeded resets (episode i <- seed + i), per-episode successes, pools."""

import numpy as np
import pytest

from tactopt.envs import make_env
from tactopt.training.evaluate import episode_seeds, evaluate_policy, make_vec_env, standard_error

TASK, CONFIG, T = "block-rotate-z", "A21[Thumb2,Ring2]", 10


class Recorder:
    """A deterministic policy that remembers the first observation of every episode batch."""

    def __init__(self):
        self.first = []
        self.t = 0

    def __call__(self, o, g):
        if self.t % T == 0:
            self.first.append(o.copy())
        self.t += 1
        return np.tanh(3.0 * o[:, :20] - g[:, :1]).astype(np.float32)


def _manual(seed: int) -> tuple[np.ndarray, float]:
    env = make_env(TASK, CONFIG, max_episode_steps=T)
    obs, _ = env.reset(seed=int(seed))
    first = obs["observation"].astype(np.float32)
    pol = Recorder()
    for _ in range(T):
        u = pol(obs["observation"][None].astype(np.float32), obs["desired_goal"][None].astype(np.float32))
        obs, _, _, _, info = env.step(u[0])
    env.close()
    return first, float(info["is_success"])


def test_episode_seeds():
    np.testing.assert_array_equal(episode_seeds(4, 7), [7, 8, 9, 10])
    with pytest.raises(ValueError):
        episode_seeds(0)


def test_episode_i_is_reset_with_seed_base_plus_i_and_matches_a_manual_loop():
    pol = Recorder()
    succ = evaluate_policy(pol, TASK, CONFIG, episodes=3, seed=40, max_episode_steps=T, procs=1, n_envs=3)
    assert succ.shape == (3,) and set(np.unique(succ)) <= {0.0, 1.0}
    first = pol.first[0]
    for i in range(3):
        f, s = _manual(40 + i)
        np.testing.assert_allclose(first[i], f, rtol=0, atol=1e-6)
        assert succ[i] == s
    # a different base gives different episodes (the goals differ)
    pol2 = Recorder()
    evaluate_policy(pol2, TASK, CONFIG, episodes=3, seed=41, max_episode_steps=T, procs=1, n_envs=3)
    np.testing.assert_allclose(pol2.first[0][0], first[1], atol=1e-6)
    assert not np.allclose(pol2.first[0][0], first[0])


def test_same_results_with_a_reused_pool_and_any_process_count():
    a = evaluate_policy(Recorder(), TASK, CONFIG, episodes=5, seed=3, max_episode_steps=T, procs=1, n_envs=2)
    b = evaluate_policy(Recorder(), TASK, CONFIG, episodes=5, seed=3, max_episode_steps=T, procs=2, n_envs=5)
    with make_vec_env(TASK, CONFIG, n_envs=4, max_episode_steps=T) as pool:
        c = evaluate_policy(Recorder(), seeds=episode_seeds(5, 3), pool=pool)
    np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(a, c)


def test_standard_error():
    assert standard_error([1.0, 0.0, 1.0, 0.0]) == pytest.approx(np.std([1, 0, 1, 0], ddof=1) / 2)
    assert standard_error([1.0]) == 0.0


def test_the_policy_runs_on_the_threads_asked_and_torch_is_restored():
    # one torch thread by default: the actions then do not depend on the machine's core count
    # (float32 sums split over threads round differently; benchmarks/bench_eval_threads.py)
    import torch

    from tactopt.training.evaluate import torch_threads

    seen = []

    def policy(o, g):
        seen.append(torch.get_num_threads())
        return np.zeros((len(o), 20), np.float32)

    before = torch.get_num_threads()
    other = 2 if before == 1 else 1
    with make_vec_env(TASK, CONFIG, n_envs=2, max_episode_steps=T) as pool:
        evaluate_policy(policy, episodes=2, pool=pool)
        assert set(seen) == {1} and torch.get_num_threads() == before
        seen.clear()
        evaluate_policy(policy, episodes=2, pool=pool, threads=None)
        assert set(seen) == {before}
        seen.clear()
        evaluate_policy(policy, task=TASK, config=CONFIG, episodes=2, max_episode_steps=T, threads=other)
        assert set(seen) == {other} and torch.get_num_threads() == before
    with pytest.raises(RuntimeError), torch_threads(other):
        raise RuntimeError("restored on errors too")
    assert torch.get_num_threads() == before
