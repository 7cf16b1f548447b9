"""Unit tests of the algorithm's pieces: normaliser, HER sampling, the learner's update rules."""

import numpy as np
import pytest
import torch

from tactopt.training import BudgetError, DDPGHer, DDPGHerArgs, EpisodeReplay, Normalizer, get_budget


def test_normalizer_matches_numpy_and_floors_std():
    rng = np.random.default_rng(0)
    x = rng.normal(3.0, 2.0, size=(1000, 4))
    x[:, 3] = 1.0  # constant column -> std floored at eps
    n = Normalizer(4, eps=0.01, clip=5.0)
    n.update(x[:500])
    n.update(x[500:])
    np.testing.assert_allclose(n.mean, x.mean(0), rtol=1e-5)
    np.testing.assert_allclose(n.std[:3], x.std(0)[:3], rtol=1e-4)
    assert n.std[3] == pytest.approx(0.01)
    assert np.abs(n(x * 100)).max() <= 5.0


def _reward(ag, g, info):
    return -(np.linalg.norm(ag - g, axis=-1) > 0.05).astype(np.float32)


def test_her_future_goals_come_from_later_in_the_same_episode():
    T, n_eps = 5, 3
    buf = EpisodeReplay(capacity=T * n_eps, horizon=T, obs_dim=2, goal_dim=1, act_dim=1)
    # achieved goal encodes (episode, time): 100*e + t; desired goals are -1 (never achieved)
    ag = np.array([[[100 * e + t] for t in range(T + 1)] for e in range(n_eps)], np.float32)
    o = np.repeat(ag, 2, axis=-1)
    g = -np.ones((n_eps, T, 1), np.float32)
    buf.store(o, ag, g, np.zeros((n_eps, T, 1), np.float32))
    b = buf.sample(20000, np.random.default_rng(1), future_p=0.8, reward_fn=_reward)
    relabelled = b["g"][:, 0] >= 0
    assert relabelled.mean() == pytest.approx(0.8, abs=0.02)
    e, t = (b["o"][:, 0] // 100), (b["o"][:, 0] % 100)
    ge, gt = b["g"][relabelled, 0] // 100, b["g"][relabelled, 0] % 100
    assert np.all(ge == e[relabelled])  # same episode
    assert np.all(gt >= t[relabelled] + 1) and np.all(gt <= T)  # strictly later achieved goal
    # reward recomputed through reward_fn: success exactly when the relabelled goal is t+1
    np.testing.assert_array_equal(b["r"][relabelled] == 0, gt == t[relabelled] + 1)
    assert np.all(b["r"][~relabelled] == -1)


def test_ring_buffer_overwrites_oldest():
    buf = EpisodeReplay(capacity=4, horizon=2, obs_dim=1, goal_dim=1, act_dim=1)  # 2 episodes
    for k in range(3):
        buf.store(np.full((1, 3, 1), k), np.zeros((1, 3, 1)), np.zeros((1, 2, 1)), np.zeros((1, 2, 1)))
    assert buf.n_stored == 2 and sorted(buf.o[:, 0, 0]) == [1, 2]


def _agent(bf16=False, **kw):
    args = DDPGHerArgs(bf16=bf16, **kw)
    return DDPGHer(3, 1, 2, horizon=4, args=args, batch_size=8, buffer_size=40, reward_fn=_reward, seed=0)


def test_target_clipping_and_polyak():
    a = _agent()
    assert a.gamma == pytest.approx(0.75)  # 1 - 1/T
    assert a.clip_return == pytest.approx(4.0)
    before = [p.clone() for p in a.critic_target.parameters()]
    with torch.no_grad():
        for p in a.critic.parameters():
            p.add_(1.0)
    a.update_targets()
    for b0, p, pt in zip(before, a.critic.parameters(), a.critic_target.parameters()):
        torch.testing.assert_close(pt, 0.95 * b0 + 0.05 * p)


def test_seeded_init_leaves_global_torch_rng_alone():
    state = torch.random.get_rng_state()
    a, b = _agent(), _agent()
    assert torch.equal(state, torch.random.get_rng_state())
    for p, q in zip(a.actor.parameters(), b.actor.parameters()):
        assert torch.equal(p, q)


@pytest.mark.parametrize("bf16", [False, True])
def test_train_batch_runs_and_state_round_trips(bf16):
    a = _agent(bf16=bf16)
    rng = np.random.default_rng(0)
    o = rng.normal(size=(3, 5, 3)).astype(np.float32)
    ag = rng.normal(size=(3, 5, 1)).astype(np.float32)
    a.store_episodes(
        o,
        ag,
        rng.normal(size=(3, 4, 1)).astype(np.float32),
        rng.uniform(-1, 1, size=(3, 4, 2)).astype(np.float32),
    )
    losses = a.train_batch()
    assert set(losses) == {"critic_loss", "actor_loss", "q"} and all(np.isfinite(list(losses.values())))
    b = _agent(bf16=bf16)
    b.load_state_dict(a.state_dict())
    assert a.train_batch() == b.train_batch()  # same weights, optimiser, buffer and RNG
    u = a.act(o[:, 0], ag[:, 0], explore=True)
    assert u.shape == (3, 2) and np.abs(u).max() <= 1.0


def test_budget_registry():
    assert get_budget("paper").episodes_per_cycle == 24
    assert get_budget("paper").epochs == 200 and get_budget("paper").cycles == 100
    with pytest.raises(BudgetError, match="paper"):
        get_budget("huge")
    with pytest.raises(BudgetError, match="epochs"):
        get_budget("smoke").with_(epochs=0)
