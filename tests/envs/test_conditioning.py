"""Configuration-conditioned envs: base layout, absent channels zeroed (never leak), mask appended."""

import pickle

import numpy as np
import pytest

from tactopt import configs as C
from tactopt.conditioning import ConditionedConfig, MaskDistribution, MaskDistributionError, presence
from tactopt.envs import make_env

PRESENT = "A21[Thumb4,Fore4,Mid4,Ring4,Little4]"  # fingertips; the rest (Palm, phalanges) absent


def _expected_channels(env, cfg):
    u = env.unwrapped
    return np.array(
        [any(u.data.sensordata[int(u.model.sensor(n).adr[0])] > 0 for n in c.sensors) for c in cfg.channels],
        dtype=float,
    )


def test_absent_channels_never_leak_on_real_contacts():
    """Compare with MuJoCo's sensordata read by sensor name, over episodes with random subsets."""
    base = C.resolve("A21")
    n = base.n_channels
    cases = [ConditionedConfig.fixed("A21", PRESENT), ConditionedConfig(base, MaskDistribution("keep-p"))]
    leak_chances = 0
    for cc in cases:
        env = make_env("block", cc)
        assert env.observation_space["observation"].shape == (61 + 2 * n,)
        rng = np.random.default_rng(0)
        for ep in range(3):
            obs, _ = env.reset(seed=10 + ep)
            present = env.present.copy()
            for _ in range(120):
                obs, *_ = env.step(rng.uniform(-1, 1, size=env.action_space.shape))
                raw = _expected_channels(env, base)
                o = obs["observation"]
                np.testing.assert_array_equal(o[61 : 61 + n], np.where(present, raw, 0.0))
                np.testing.assert_array_equal(o[61 + n :], present.astype(float))
                leak_chances += int((raw[~present] > 0).sum())
        env.close()
    # meaningful only if absent channels were touched many times
    assert leak_chances >= 20


def test_fixed_subset_and_same_episodes_as_the_unconditioned_env():
    cc = ConditionedConfig.fixed("A21", PRESENT)
    env, plain = make_env("block", cc), make_env("block", "A21")
    o, _ = env.reset(seed=5)
    p, _ = plain.reset(seed=5)
    np.testing.assert_array_equal(env.present, presence(C.resolve("A21"), PRESENT))
    assert env.present.sum() == 5
    np.testing.assert_array_equal(o["observation"][:61], p["observation"][:61])
    np.testing.assert_array_equal(o["desired_goal"], p["desired_goal"])
    clone = pickle.loads(pickle.dumps(env))
    c, _ = clone.reset(seed=5)
    np.testing.assert_array_equal(c["observation"], o["observation"])


def test_masks_come_from_the_reset_seed():
    cc = ConditionedConfig(C.resolve("A21"), MaskDistribution("keep-p"))
    env = make_env("block-rotate-z", cc, max_episode_steps=5)
    masks = []
    for s in range(40):
        env.reset(seed=s)
        masks.append(env.present.copy())
    env.reset(seed=3)
    np.testing.assert_array_equal(env.present, masks[3])  # same seed, same subset
    sizes = np.array([m.sum() for m in masks])
    assert len({tuple(m) for m in masks}) > 30  # varied subsets
    assert sizes.min() <= 5 and sizes.max() >= 16  # keep-p: small and large subsets both occur
    uni = ConditionedConfig(C.resolve("A21"), MaskDistribution("uniform"))
    draws = np.array([uni.sample(uni.episode_rng(s)) for s in range(400)])
    assert abs(draws.mean() - 0.5) < 0.03
    lst = ConditionedConfig(C.resolve("A21"), MaskDistribution.parse("list:A0;A21[Thumb2,Ring2]"))
    got = {tuple(lst.sample(lst.episode_rng(s))) for s in range(50)}
    assert got == {tuple([False] * 21), tuple(presence(C.resolve("A21"), "A21[Thumb2,Ring2]"))}


@pytest.mark.parametrize(
    "text, match",
    [
        ("gaussian", "choose one of"),
        ("list:", "at least one configuration"),
        ("list:A21[Thumb2];A92", "not a subset of the conditioned base 'A21'"),
        ("keep-p:0.5:0.2", "0 <= low <= high <= 1"),
        ("keep-p:x", "keep-p:LOW:HIGH"),
        ("uniform:3", "only keep-p and list"),
    ],
)
def test_unsamplable_distributions(text, match):
    with pytest.raises(MaskDistributionError, match=match):
        ConditionedConfig(C.resolve("A21"), MaskDistribution.parse(text))


def test_parse_round_trip_and_empty_base():
    for t in ("keep-p", "keep-p:0.2:1", "uniform", "list:A0;A21[Thumb2,Ring2]"):
        d = MaskDistribution.parse(t)
        assert MaskDistribution.from_dict(d.to_dict()) == d and str(d) == t
    with pytest.raises(MaskDistributionError, match="no channels"):
        ConditionedConfig(C.resolve("A0"))
