"""Policy artifacts: written by training, loadable weights-only, the same actions as the agent."""

import os
from pathlib import Path

import numpy as np
import pytest
import torch

import tactopt
from tactopt.configs import resolve
from tactopt.envs import make_env
from tactopt.errors import InputError
from tactopt.store import RunSpec, RunState, open_store
from tactopt.training import DDPGHerArgs, get_budget, run_params, train_spec
from tactopt.training.policy import (
    POLICY_FILE,
    Policy,
    evaluate,
    export_policies,
    export_policy,
    load_policy,
    policy_path,
)


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("policy")
    b = get_budget("smoke").with_(epochs=1)
    c = resolve("A21[Thumb2,Ring2]")
    spec = RunSpec("block", c.name, 0, b.name, params=run_params(b, DDPGHerArgs(), c.n_channels))
    store = open_store(tmp / "r.db")
    rec = train_spec(spec, store, tmp / "art", tensorboard=False)
    assert rec.state is RunState.COMPLETE
    return store, rec, tmp


def _agent_from_checkpoint(path):
    """The in-memory agent as training left it (rebuilt from the full checkpoint)."""
    from tactopt.training.ddpg_her import DDPGHer

    ck = torch.load(path, weights_only=False)
    spec = RunSpec.from_dict(ck["spec"])
    args = DDPGHerArgs(**spec.params["args"])
    a = ck["agent"]
    agent = DDPGHer(
        a["o_norm"]["mean"].shape[0],
        7,
        20,
        10,
        args,
        256,
        1000,
        lambda *x: None,
        seed=0,
        max_u=1.0,
        n_bool=a["buffer"]["n_bool"],
    )
    agent.load_state_dict(a)
    return agent


def _observations(policy, n=16):
    env = make_env("block", policy.config, max_episode_steps=10)
    obs, _ = env.reset(seed=3)
    rows = [obs]
    rng = np.random.default_rng(0)
    for _ in range(n - 1):
        obs, *_ = env.step(rng.uniform(-1, 1, 20))
        rows.append(obs)
    return {k: np.stack([r[k] for r in rows]) for k in ("observation", "achieved_goal", "desired_goal")}


def test_training_writes_a_small_weights_only_policy(trained):
    store, rec, _ = trained
    path = rec.artifacts["policy"]
    assert policy_path(rec) == path and os.path.basename(path) == POLICY_FILE
    state = torch.load(path, weights_only=True)  # no pickled code: tensors and plain values
    assert state["key"] == rec.key and state["format"] == "tactopt-policy"
    assert {"actor", "o_norm", "g_norm"} <= set(state) and "critic" not in state
    assert os.path.getsize(path) < os.path.getsize(rec.artifacts["checkpoint"]) / 5
    assert os.path.getsize(path) < 2_000_000


def test_policy_round_trip_acts_exactly_like_the_agent(trained):
    store, rec, _ = trained
    agent = _agent_from_checkpoint(rec.artifacts["checkpoint"])
    policy = tactopt.load_policy(rec.key, store=store)
    assert isinstance(policy, Policy) and policy.path == rec.artifacts["policy"]
    obs = _observations(policy)
    expected = agent.act(obs["observation"].astype(np.float32), obs["desired_goal"].astype(np.float32), False)
    batch, state = policy.predict(obs, deterministic=True)
    assert state is None and batch.shape == (16, 20)
    np.testing.assert_array_equal(batch, expected)
    one, _ = policy.predict({k: v[5] for k, v in obs.items()})
    assert one.shape == (20,)
    # against the agent on the same one row (BLAS kernels differ in the last bit by batch size)
    o5, g5 = obs["observation"][5:6].astype(np.float32), obs["desired_goal"][5:6].astype(np.float32)
    np.testing.assert_array_equal(one, agent.act(o5, g5, False)[0])
    # the artifact is not the only way in: the checkpoint and the run's folder give the same
    for source in (rec.artifacts["checkpoint"], os.path.dirname(rec.artifacts["policy"]), rec.key[:8]):
        np.testing.assert_array_equal(load_policy(source, store=store).predict(obs)[0], expected)
    np.testing.assert_array_equal(load_policy(rec.key, store=str(store.path)).predict(obs)[0], expected)
    # exploration differs from the actor's action, inside the action bounds
    noisy, _ = policy.predict(obs, deterministic=False)
    assert not np.array_equal(noisy, expected) and np.all(np.abs(noisy) <= 1.0)


def test_export_from_an_existing_checkpoint(trained, tmp_path):
    store, rec, _ = trained
    out = export_policy(rec.artifacts["checkpoint"], tmp_path / "p.pt")
    a = torch.load(out, weights_only=True)
    b = torch.load(rec.artifacts["policy"], weights_only=True)
    assert a.keys() == b.keys() and a["spec"] == b["spec"]
    for k in a["actor"]:
        assert torch.equal(a["actor"][k], b["actor"][k])
    obs = _observations(Policy.from_file(out))
    np.testing.assert_array_equal(
        Policy.from_file(out).predict(obs)[0], load_policy(rec.key, store).predict(obs)[0]
    )


def test_export_policies_fills_in_a_store_trained_before(trained):
    store, rec, _ = trained
    path = rec.artifacts["policy"]
    before = torch.load(path, weights_only=True)
    os.remove(path)  # as a run trained before training wrote policies
    assert policy_path(rec) is None
    assert export_policies(store) == [Path(path)]
    assert policy_path(rec) == path and export_policies(store) == []
    after = torch.load(path, weights_only=True)
    assert after["spec"] == before["spec"]
    assert all(torch.equal(after["actor"][k], v) for k, v in before["actor"].items())


def test_evaluate_on_the_task_and_zero_shot(trained):
    store, rec, _ = trained
    policy = load_policy(rec.key, store)
    r = evaluate(policy, episodes=4, seed=0, procs=1)
    assert r.task == "block" and r.successes.shape == (4,)
    assert r.success_rate == r.successes.mean()
    assert r.standard_error == pytest.approx(r.successes.std(ddof=1) / 2)
    # the same seeds give the same episodes; another task is the zero-shot path
    assert np.array_equal(evaluate(policy, episodes=4, seed=0, procs=1).successes, r.successes)
    z = evaluate(policy, task="pentagonal-prism", episodes=2, procs=1)
    assert z.task == "pentagonal-prism" and z.successes.shape == (2,)


def test_bad_sources_name_the_offender(trained, tmp_path):
    store, rec, _ = trained
    with pytest.raises(InputError, match="no run 'ffffffff'"):
        load_policy("ffffffff", store)
    with pytest.raises(InputError, match="does not exist"):
        load_policy(tmp_path / "missing.pt")
    junk = tmp_path / "junk.pt"
    junk.write_text("not a policy")
    with pytest.raises(InputError, match="junk.pt"):
        load_policy(junk)
    with pytest.raises(InputError, match="has no policy.pt or checkpoint.pt"):
        load_policy(tmp_path)
