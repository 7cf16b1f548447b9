"""K learners batched equal the same K trained alone (issue 27 part 1), to float tolerance."""

from __future__ import annotations

import copy

import numpy as np
import pytest
import torch

from tactopt.training import DDPGHer, DDPGHerArgs
from tactopt.training.batched import BatchedLearner


def _reward(ag, g, info):
    return -(np.linalg.norm(ag - g, axis=-1) > 0.3).astype(np.float32)


def _agent(obs_dim: int, seed: int, **kw) -> DDPGHer:
    a = DDPGHer(
        obs_dim,
        2,
        3,
        horizon=6,
        args=DDPGHerArgs(hidden=32, **kw),
        batch_size=64,
        buffer_size=600,
        reward_fn=_reward,
        seed=seed,
    )
    rng = np.random.default_rng(seed)
    for _ in range(3):
        a.store_episodes(
            rng.normal(size=(4, 7, obs_dim)).astype(np.float32),
            rng.normal(size=(4, 7, 2)).astype(np.float32),
            rng.normal(size=(4, 6, 2)).astype(np.float32),
            rng.uniform(-1, 1, size=(4, 6, 3)).astype(np.float32),
        )
    return a


def _close(a: DDPGHer, b: DDPGHer, tol=2e-5):
    for name in ("actor", "critic", "actor_target", "critic_target"):
        for (n, p), q in zip(getattr(a, name).named_parameters(), getattr(b, name).parameters()):
            torch.testing.assert_close(p, q, rtol=tol, atol=tol, msg=f"{name}.{n}")


# three runs of different observation widths (as A92, A21 and A0 differ in touch channels)
DIMS = (9, 5, 7)


@pytest.mark.parametrize("steps", [1, 12])
def test_batched_steps_equal_the_runs_alone(steps):
    alone = [_agent(d, seed=i) for i, d in enumerate(DIMS)]
    together = [copy.deepcopy(a) for a in alone]
    learner = BatchedLearner(together)
    for s in range(steps):
        want = [a.train_batch() for a in alone]
        got = learner.train_batch()
        for w, g in zip(want, got):
            for k in w:
                assert g[k] == pytest.approx(w[k], rel=1e-4, abs=1e-5), (s, k)
        if s % 4 == 3:  # a cycle's end
            for a in alone:
                a.update_targets()
            learner.update_targets()
    learner.sync()
    for a, b in zip(alone, together):
        _close(a, b)
        # the same stream was used for sampling: the next batch is the same one
        assert a.rng.bit_generator.state == b.rng.bit_generator.state
    # the padded columns never moved: they stay zero in the stacked weights
    w = learner.actor_p["net.0.weight"]
    assert torch.count_nonzero(w[1, :, 7:11]) == 0  # run 1: o (5) and g (2), then 4 pad columns
    assert torch.count_nonzero(w[1, :, :7]) > 0


def test_a_resumed_run_carries_its_adam_state_into_the_batch():
    alone = [_agent(d, seed=i) for i, d in enumerate(DIMS)]
    for a in alone:
        for _ in range(3):
            a.train_batch()
    together = [copy.deepcopy(a) for a in alone]
    learner = BatchedLearner(together)
    for _ in range(3):
        for a in alone:
            a.train_batch()
        learner.train_batch()
    learner.sync()
    for a, b in zip(alone, together):
        _close(a, b)
        for p, q in zip(a.critic.parameters(), b.critic.parameters()):
            torch.testing.assert_close(
                a.critic_opt.state[p]["exp_avg_sq"], b.critic_opt.state[q]["exp_avg_sq"]
            )


def test_runs_of_different_hyperparameters_are_refused():
    with pytest.raises(ValueError, match="same hyperparameters"):
        BatchedLearner([_agent(5, 0), _agent(5, 1, polyak=0.9)])


def _same_run(alone, together, key, ra, rb) -> None:
    """A run trained alone and batched: the same epochs, results, and losses to float tolerance."""
    ea, eb = alone.epochs(key), together.epochs(key)
    assert [e["test_success"] for e in ea] == [e["test_success"] for e in eb]
    assert [e["env_steps"] for e in ea] == [e["env_steps"] for e in eb]
    for k in ("critic_loss", "actor_loss", "q"):
        assert [e[k] for e in eb] == pytest.approx([e[k] for e in ea], rel=1e-4, abs=1e-5)
    assert rb.result["eval_successes"] == ra.result["eval_successes"]


def test_a_batched_study_equals_its_runs_trained_alone(tmp_path):
    """Three smoke runs of block-rotate-z (A92, A21, A0: 92, 21 and no touch channels) on the
    real envs, trained alone and as one batched job: the same epochs, results and policies."""
    from tactopt.runner import make_spec
    from tactopt.store import open_store
    from tactopt.training import train_spec
    from tactopt.training.batched import train_specs_batched

    specs = [make_spec("block-rotate-z", c, 0, "smoke") for c in ("A92", "A21", "A0")]
    alone, together = open_store(tmp_path / "a.db"), open_store(tmp_path / "b.db")
    recs_a = [
        train_spec(s, alone, tmp_path / "a" / s.key, env_procs=1, torch_threads=1, tensorboard=False)
        for s in specs
    ]
    import tactopt.training.collect as C

    joint, real = [], C.JointCollector.rollout

    def spy(self, *a, **kw):
        joint.append(len(self.pools))
        return real(self, *a, **kw)

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(C.JointCollector, "rollout", spy)
        recs_b = train_specs_batched(
            specs, together, tmp_path / "b", env_procs=1, torch_threads=1, tensorboard=False
        )
    assert joint and set(joint) == {3}  # the three runs' exploring episodes in one stepper
    for s, ra, rb in zip(specs, recs_a, recs_b):
        assert rb.state.value == "complete" and rb.key == ra.key
        _same_run(alone, together, s.key, ra, rb)
        pa = torch.load(ra.artifacts["policy"], weights_only=True)["actor"]
        pb = torch.load(rb.artifacts["policy"], weights_only=True)["actor"]
        for name in pa:
            # float32's last bits, which Adam turns into up to a step of ~lr (1e-3) where a
            # gradient is near zero: a handful of weights move apart that much, the rest agree
            d = pa[name] - pb[name]
            assert float(d.square().mean().sqrt()) < 1e-5, name  # root mean square
            assert float(d.abs().max()) < 2e-3, name
    # a complete run is read back, not trained again
    again = train_specs_batched(
        specs, together, tmp_path / "b", env_procs=1, torch_threads=1, tensorboard=False
    )
    assert [r.result for r in again] == [r.result for r in recs_b]


def _linear_policy(obs_dim: int, seed: int):
    """A deterministic stand-in policy of a run's own observation width."""
    w = np.random.default_rng(seed).normal(scale=0.3, size=(obs_dim + 7, 20))
    return lambda o, g: np.tanh(np.concatenate([o, g], axis=1) @ w).astype(np.float32)


def test_one_stepper_for_several_runs_steps_each_run_as_its_own_pool():
    """A92, A21 and A0 collected in one joint stepper (3 x 3 envs): each run's episodes bit for
    bit those of its own pool, with the run's own policy and seeds, in any subset of runs."""
    from tactopt.training.collect import EnvPool, JointCollector

    configs = ("A92", "A21", "A0")
    pools = [EnvPool("block-rotate-z", c, n_envs=3, max_episode_steps=8) for c in configs]
    try:
        policies = [_linear_policy(p.obs_dim, i) for i, p in enumerate(pools)]
        seeds = [np.array([11, 12, 13]) + 10 * i for i in range(3)]
        alone = [p.rollout(pi, s) for p, pi, s in zip(pools, policies, seeds)]
        with JointCollector(pools, 3) as joint:
            together = joint.rollout(policies, seeds)
            # runs 2 and 0 only (a run resumed later is not yet in the batch)
            subset = joint.rollout([policies[2], policies[0]], [seeds[2], seeds[0]], runs=[2, 0])
        for a, b in list(zip(alone, together)) + list(zip([alone[2], alone[0]], subset)):
            for f in ("o", "ag", "g", "u", "success"):
                np.testing.assert_array_equal(getattr(a, f), getattr(b, f), err_msg=f)
        assert [e.o.shape[-1] for e in together] == [p.obs_dim for p in pools]
        assert len({e.o.shape[-1] for e in together}) == 3  # three widths: the configure is each run's
    finally:
        for p in pools:
            p.close()


def test_runs_that_cannot_share_a_stepper_say_why():
    from tactopt.conditioning import ConditionedConfig
    from tactopt.training.collect import EnvPool, JointCollector

    a = EnvPool("block-rotate-z", "A0", n_envs=2, max_episode_steps=4)
    b = EnvPool("block-rotate-z", "A0", n_envs=2, max_episode_steps=4, stepper="gym")
    c = EnvPool("block-rotate-z", ConditionedConfig.fixed("A21", "A0"), n_envs=2, max_episode_steps=4)
    d = EnvPool("block-rotate-z", "A0", n_envs=2, max_episode_steps=5)
    try:
        assert JointCollector.refusal([a, a]) is None
        assert "'gym' stepper" in JointCollector.refusal([a, b])
        assert "conditioned" in JointCollector.refusal([a, c])
        assert "horizon" in JointCollector.refusal([a, d])
        with pytest.raises(ValueError, match="cannot share a stepper"):
            JointCollector([a, b], 2)
    finally:
        for p in (a, b, c, d):
            p.close()


def test_a_run_resumed_from_a_later_epoch_joins_the_batch_there(tmp_path):
    """A21 stopped after epoch 0 and A0 not started, trained as one batched job: A0 trains
    epoch 0 alone in the batch, A21 joins at epoch 1 with its weights and Adam state; both
    end as they do trained alone (the same epochs and results, losses to float tolerance)."""
    from tactopt.runner import make_spec
    from tactopt.store import open_store
    from tactopt.training import StopAfterEpoch, train_spec
    from tactopt.training.batched import train_specs_batched

    specs = [make_spec("block-rotate-z", c, 0, "smoke") for c in ("A21", "A0")]
    alone, together = open_store(tmp_path / "a.db"), open_store(tmp_path / "b.db")
    kw = dict(env_procs=1, torch_threads=1, tensorboard=False)
    recs_a = [train_spec(s, alone, tmp_path / "a" / s.key, **kw) for s in specs]
    with pytest.raises(Exception, match="stopped after epoch 0"):
        train_spec(specs[0], together, tmp_path / "b" / specs[0].key, callbacks=[StopAfterEpoch(0)], **kw)
    assert len(together.epochs(specs[0].key)) == 1
    recs_b = train_specs_batched(specs, together, tmp_path / "b", **kw)
    for s, ra, rb in zip(specs, recs_a, recs_b):
        assert rb.state.value == "complete"
        _same_run(alone, together, s.key, ra, rb)


def test_a_batched_study_refuses_runs_of_another_task_or_budget(tmp_path):
    from tactopt.errors import InputError
    from tactopt.runner import make_spec
    from tactopt.store import open_store
    from tactopt.training.batched import train_specs_batched

    st = open_store(tmp_path / "s.db")
    for other in (make_spec("block", "A0", 0, "smoke"), make_spec("block-rotate-z", "A0", 0, "demo")):
        with pytest.raises(InputError, match="one batched job trains runs of one"):
            train_specs_batched([make_spec("block-rotate-z", "A21", 0, "smoke"), other], st, tmp_path / "x")
    assert st.runs() == []  # refused before anything was written


def test_the_batched_executor_trains_a_plan_as_one_job(tmp_path, monkeypatch, capsys):
    import tactopt.runner.executors as X
    from tactopt.cli import main
    from tactopt.store import open_store

    groups, real = [], X.train_specs_batched

    def spy(specs, *a, **kw):
        groups.append(sorted((s.config, s.seed) for s in specs))
        return real(specs, *a, **kw)

    monkeypatch.setattr(X, "train_specs_batched", spy)
    monkeypatch.chdir(tmp_path)
    (tmp_path / "plan.toml").write_text(
        'tasks = ["block-rotate-z"]\nconfigs = ["A21", "A0"]\nseeds = [0, 1]\nbudget = "smoke"\n'
    )
    assert main(["run", "plan.toml", "--executor", "batched", "--store", "s.db"]) == 0
    st = open_store(tmp_path / "s.db")
    recs = st.runs()
    assert len(recs) == 4 and {r.state.value for r in recs} == {"complete"}
    assert groups == [[("A0", 0), ("A0", 1), ("A21", 0), ("A21", 1)]]  # one batched job


def test_the_batched_executor_refuses_the_gym_stepper():
    from tactopt.runner import RunOptions, RunOptionsError

    with pytest.raises(RunOptionsError, match="batched stepper"):
        RunOptions(executor="batched", stepper="gym")
