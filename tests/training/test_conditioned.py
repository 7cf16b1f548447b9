"""Configuration-conditioned training: run key, normaliser, HER keeps each transition's mask."""

import numpy as np
import pytest
import torch

from tactopt.conditioning import ConditionedConfig, MaskDistribution, MaskDistributionError
from tactopt.configs import resolve
from tactopt.runner import make_spec, train_one
from tactopt.store import open_store
from tactopt.training import DDPGHer, DDPGHerArgs, Normalizer, load_policy
from tactopt.training.ddpg_her import MaskedNormalizer
from tactopt.training.evaluate import make_vec_env

N = 21  # A21


def test_the_mask_distribution_is_in_the_key():
    plain = make_spec("block-rotate-z", "A21", 0, "smoke")
    a = make_spec("block-rotate-z", "A21", 0, "smoke", conditioning="keep-p")
    b = make_spec("block-rotate-z", "A21", 0, "smoke", conditioning="uniform")
    c = make_spec("block-rotate-z", "A21", 0, "smoke", conditioning=MaskDistribution("keep-p"))
    assert len({plain.key, a.key, b.key}) == 3 and a.key == c.key
    assert a.config == "A21" and a.params["conditioning"] == {"kind": "keep-p", "low": 0.0, "high": 1.0}
    assert "conditioning" not in plain.params  # ordinary runs keep their keys
    with pytest.raises(MaskDistributionError, match="not a subset"):
        make_spec("block-rotate-z", "A21", 0, "smoke", conditioning="list:A92")


def test_masked_normalizer_uses_present_entries_only():
    rng = np.random.default_rng(0)
    rows = 4000
    present = rng.uniform(size=(rows, N)) < 0.3
    signal = rng.normal(3.0, 2.0, size=(rows, N))
    other = rng.normal(-1.0, 0.5, size=(rows, 4))
    x = np.concatenate([other, np.where(present, signal, 0.0), present], axis=1)
    mn = MaskedNormalizer(4 + 2 * N, N)
    mn.update(x)
    np.testing.assert_allclose(mn.mean[4 : 4 + N], 3.0, atol=0.25)  # not 0.3 * 3
    np.testing.assert_allclose(mn.std[4 : 4 + N], 2.0, atol=0.2)
    assert (mn.mean[-N:] == 0).all() and (mn.std[-N:] == 1).all()
    ref = Normalizer(4)
    ref.update(other)
    np.testing.assert_allclose(mn.mean[:4], ref.mean, rtol=1e-6)
    y = mn(x)
    assert (y[:, 4 : 4 + N][~present] == 0).all()  # an absent channel carries nothing
    np.testing.assert_array_equal(y[:, -N:], present)
    np.testing.assert_allclose(
        y[:, 4 : 4 + N][present],
        np.clip((x[:, 4 : 4 + N] - mn.mean[4 : 4 + N]) / mn.std[4 : 4 + N], -5, 5)[present],
        rtol=1e-5,
    )
    clone = MaskedNormalizer(4 + 2 * N, N)
    clone.load_state_dict(mn.state_dict())
    np.testing.assert_array_equal(clone(x), y)


def test_her_relabelling_keeps_each_transitions_mask():
    cc = ConditionedConfig(resolve("A21"), MaskDistribution("keep-p"))
    with make_vec_env("block-rotate-z", cc, n_envs=6, max_episode_steps=10) as pool:
        assert pool.obs_dim == 61 + 2 * N
        agent = DDPGHer(
            pool.obs_dim,
            pool.goal_dim,
            pool.act_dim,
            10,
            DDPGHerArgs(),
            64,
            1000,
            pool.compute_reward,
            seed=0,
            max_u=pool.max_u,
            masked_channels=N,
        )
        eps = pool.rollout(lambda o, g: agent.act(o, g, explore=True), np.arange(6))
    masks = eps.o[:, 0, -N:]
    assert len({tuple(m) for m in masks}) == 6  # each episode its own subset
    assert (eps.o[:, :, -N:] == masks[:, None, :]).all()  # constant within an episode
    agent.store_episodes(eps.o, eps.ag, eps.g, eps.u)
    b = agent.buffer.sample(512, np.random.default_rng(1), 1.0, pool.compute_reward)  # all relabelled
    known = {tuple(m) for m in masks}
    for o, o2 in zip(b["o"], b["o2"]):
        assert tuple(o[-N:]) in known
        np.testing.assert_array_equal(o[-N:], o2[-N:])
        assert (o[61 : 61 + N][o[-N:] == 0] == 0).all()
    agent.train_batch()  # the learner runs on masked inputs


def test_conditioned_smoke_run_and_its_policy(tmp_path):
    st = open_store(tmp_path / "s.db")
    rec = train_one(
        "block-rotate-z",
        "A21",
        0,
        "smoke",
        st,
        env_procs=1,
        tensorboard=False,
        progress=False,
        conditioning="keep-p",
    )
    assert rec.state.value == "complete", rec.error
    assert rec.spec.params["conditioning"]["kind"] == "keep-p"
    ck = torch.load(rec.artifacts["checkpoint"], weights_only=False)
    assert ck["agent"]["o_norm"]["n_masked"] == N
    assert ck["agent"]["o_norm"]["mean"].shape == (61 + 2 * N,)
    act = load_policy(rec.artifacts["checkpoint"])
    o = np.zeros((3, 61 + 2 * N), np.float32)
    assert act(o, np.zeros((3, 7), np.float32)).shape == (3, 20)
