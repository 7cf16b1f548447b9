"""Runs on the four-fingered hands: specs resolve the hand's configs, the gym stepper steps them."""

from __future__ import annotations

import numpy as np
import pytest

from tactopt.configs import ConfigError, resolve
from tactopt.envs.batched import Stepper
from tactopt.runner import make_spec
from tactopt.store import RunState, open_store
from tactopt.training import get_budget, train_spec
from tactopt.training.collect import EnvPool
from tactopt.training.spec import bool_entries, spec_config

ALLEGRO_OBS = 16 + 16 + 6 + 7  # 16 hinge joints: qpos, qvel; object qvel; achieved goal


def test_spec_of_an_allegro_run_resolves_a17_on_the_allegro_hand():
    spec = make_spec("allegro-cube", "A17[Thumb4,Palm]", 0, "smoke")
    assert spec.config == "A17[Thumb4,Palm]" and "config" not in spec.params  # named: the name rebuilds it
    assert spec.params["hand"] == "allegro" and "hand" not in make_spec("block", "A21", 0, "smoke").params
    cfg = spec_config(spec)
    assert cfg == resolve("A17[Thumb4,Palm]", hand="allegro") and cfg.hand == "allegro"
    assert cfg.sensor_names == ["touch_thumb_tip", "touch_palm"]
    # the same name on the other hand is another configuration, so another run
    assert spec_config(make_spec("leap-cube", "A17[Thumb4,Palm]", 0, "smoke")).hand == "leap"
    # every touch channel is a bit in the replay buffer: 2 here, not obs_dim - 61
    assert bool_entries(spec.params, ALLEGRO_OBS + 2) == 2
    with pytest.raises(ConfigError, match="'A21' is a configuration of hand\\(s\\) shadow"):
        make_spec("allegro-cube", "A21", 0, "smoke")


def test_pool_on_a_four_fingered_hand_uses_the_gym_stepper():
    with EnvPool("leap-cube", "A17", n_envs=2, max_episode_steps=3) as pool:
        assert pool.stepper is Stepper.GYM  # asked for batched (the default): Shadow-only
        assert pool.obs_dim == ALLEGRO_OBS + 17
        ep = pool.rollout(lambda o, g: np.zeros((len(o), pool.act_dim), np.float32), np.array([1, 2]))
        assert ep.o.shape == (2, 4, ALLEGRO_OBS + 17)
        assert set(np.unique(ep.o[..., ALLEGRO_OBS:])) <= {0.0, 1.0}


def test_a_tiny_allegro_run_completes(tmp_path):
    b = get_budget("smoke").with_(epochs=1, cycles=1)
    spec = make_spec("allegro-cube", "A17", 0, b)
    store = open_store(tmp_path / "r.db")
    rec = train_spec(spec, store, tmp_path / "art", tensorboard=False)
    assert rec.state is RunState.COMPLETE
    assert 0.0 <= rec.result["final_success"] <= 1.0
    # its policy runs on its own hand's task, and is refused on another hand's
    from tactopt.errors import InputError
    from tactopt.training.policy import evaluate, load_policy

    policy = load_policy(rec, store)
    res = evaluate(policy, episodes=2)
    assert res.task == "allegro-cube" and 0.0 <= res.success_rate <= 1.0
    with pytest.raises(
        InputError, match="trained on 'allegro-cube' \\(hand 'allegro'\\) cannot run on task 'block'"
    ):
        evaluate(policy, "block", episodes=2)
