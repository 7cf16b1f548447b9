"""The amortized evaluator: stored results of their own, the same episodes for every configuration."""

import numpy as np
import pytest

from tactopt.analysis.evaluators import EvalRequest, make_evaluator
from tactopt.analysis.evaluators.amortized import (
    EPISODE_SEED,
    AmortizedEvaluator,
    SourceRunError,
    amortized_spec,
)
from tactopt.conditioning import MaskDistributionError, presence
from tactopt.configs import resolve
from tactopt.envs import make_env
from tactopt.errors import InputError
from tactopt.runner import make_spec, train_one
from tactopt.store import RunState, SQLiteStore

TASK = "block-rotate-z"
CONFIGS = ["A21", "A0", "A21[Thumb2,Ring2]"]
N = 21


@pytest.fixture(scope="module")
def source(tmp_path_factory):
    d = tmp_path_factory.mktemp("amortized")
    st = SQLiteStore(d / "s.db")
    rec = train_one(TASK, "A21", 0, "smoke", st, env_procs=1, tensorboard=False, conditioning="keep-p")
    assert rec.state is RunState.COMPLETE, rec.error
    return st, rec


class Recorder:
    """Wraps a policy and keeps every observation batch it is given."""

    def __init__(self, policy):
        self.policy, self.seen = policy, []

    def __call__(self, o, g):
        self.seen.append(o.copy())
        return self.policy(o, g)


def test_results_are_stored_with_their_fidelity_source_and_standard_error(source):
    st, src = source
    ev = make_evaluator("amortized", st, source=src.key, episodes=50, procs=1)
    res = ev.evaluate([EvalRequest(c, TASK, (0,), "smoke") for c in CONFIGS])
    assert [r.config for r in res] == ["A21", "A0", "A21[Thumb2,Ring2]"] and ev.n_computed == 3
    for r in res:
        (p,) = r.per_seed
        rec = st.get(p.key)
        assert rec.state is RunState.COMPLETE and rec.spec.evaluator == "amortized"
        assert rec.spec.params["source_key"] == src.key and rec.spec.params["fidelity"] == "amortized"
        out = rec.result
        s = np.array(out["successes"])
        assert out["fidelity"] == "amortized" and out["source_key"] == src.key and len(s) == 50
        assert out["final_success"] == pytest.approx(s.mean()) == pytest.approx(p.final_success)
        assert out["stderr"] == pytest.approx(s.std(ddof=1) / np.sqrt(50) if s.std() > 0 else 0.0)
        assert len(p.eval_successes) == 50  # 50 blocks of 1 episode: the t-tests pair episodes
    again = make_evaluator("amortized", st, source=src.key, episodes=50, procs=1)
    again.evaluate([EvalRequest("A0", TASK, (0,), "smoke")])
    assert again.n_computed == 0  # read back, not recomputed
    assert amortized_spec(src, "A0", 50, EPISODE_SEED).key != amortized_spec(src, "A0", 60, EPISODE_SEED).key


def test_every_configuration_sees_the_same_episodes_with_its_own_mask(source):
    st, src = source
    ev = AmortizedEvaluator(st, source=src.key, episodes=50, episode_seed=77, procs=1)
    firsts = {}
    for c in CONFIGS:
        rec_pol = Recorder(ev._policy(src))
        ev._policies[src.key] = rec_pol
        ev.evaluate_one(src, c)
        ev._policies[src.key] = rec_pol.policy
        obs = np.concatenate(rec_pol.seen)
        want = presence(resolve("A21"), c).astype(float)
        assert (obs[:, -N:] == want).all()  # the policy is told exactly c's channels
        assert (obs[:, 61 : 61 + N][:, want == 0] == 0).all()  # and sees nothing of the others
        firsts[c] = rec_pol.seen[0][:, :61]
    for c in CONFIGS[1:]:
        np.testing.assert_array_equal(firsts[c], firsts["A21"])  # common random numbers
    env = make_env(TASK, "A21", max_episode_steps=10)
    for i in range(4):
        o, _ = env.reset(seed=77 + i)
        np.testing.assert_allclose(firsts["A21"][i], o["observation"][:61].astype(np.float32))


def test_bad_input(source, tmp_path):
    st, src = source
    ev = AmortizedEvaluator(st, source=src.key, episodes=50, procs=1)
    n_runs = len(st.runs())
    with pytest.raises(InputError, match="'A92' is not a subset of the conditioned base 'A21'"):
        ev.evaluate([EvalRequest("A92", TASK, (0,), "smoke")])
    with pytest.raises(InputError, match="source run .* was trained on"):
        ev.evaluate([EvalRequest("A0", "egg", (0,), "smoke")])
    with pytest.raises(SourceRunError, match="not in store"):
        AmortizedEvaluator(st, source="0123456789abcdef0123")
    plain = make_spec(TASK, "A21", 5, "smoke")
    st.submit(plain)
    with pytest.raises(SourceRunError, match="is pending, not complete"):
        AmortizedEvaluator(st, source=plain.key)
    n_runs += 1
    fake = make_spec(TASK, "A21", 6, "smoke")
    st.submit(fake)
    st.claim(fake.key, "test")
    st.complete(fake.key, {"final_success": 0.0}, {"checkpoint": src.artifacts["checkpoint"]})
    with pytest.raises(SourceRunError, match="is not configuration-conditioned"):
        AmortizedEvaluator(st, source=fake.key)
    n_runs += 1
    with pytest.raises(MaskDistributionError, match="choose one of"):
        AmortizedEvaluator(st, mask_dist="gaussian")
    with pytest.raises(MaskDistributionError, match="not a subset"):
        AmortizedEvaluator(st, mask_dist="list:A21[Thumb2];A62")
    assert len(st.runs()) == n_runs  # nothing written


def test_the_pipeline_runs_on_amortized_estimates(source):
    """Subsets of A21 amortized on the (already trained) conditioned run; A92..A29 by the fallback."""
    from tactopt.analysis.evaluators import ConfigResult, SeedResult
    from tactopt.analysis.pipeline import run_pipeline

    class Retrained:
        """A stand-in for the retraining fallback (the rl evaluator), which it counts."""

        name, synthetic, asked = "rl", False, []

        def evaluate(self, requests):
            self.asked += [r.config.name for r in requests]  # a request carries its Config
            return [
                ConfigResult(
                    r.config.name, r.task, r.budget, (SeedResult(r.config.name, r.task, 0, 0.1, (0.1,) * 50),)
                )
                for r in requests
            ]

    st, src = source
    fallback = Retrained()
    ev = AmortizedEvaluator(st, episodes=50, fallback=fallback, executor="inline", procs=1)
    res = run_pipeline(
        st,
        task=TASK,
        budget="smoke",
        evaluator=ev,
        seeds=(0,),
        max_evals=12,
        verify_tasks=(TASK,),
        n_bootstrap=10,
    )
    assert res.data["evaluator"] == "amortized"
    by_config = {c["config"]: c for c in res.data["stage1"]["configs"]}
    for name in ("A21", "A0"):
        rec = st.get(by_config[name]["keys"][0])
        assert rec.spec.evaluator == "amortized" and rec.spec.params["source_key"] == src.key
    assert set(fallback.asked) == {"A92", "A62", "A39", "A29"}  # outside A21: retrained
    assert len(res.data["design"]) >= 10
    amortized = st.runs(evaluator="amortized")
    assert {r.spec.params["source_key"] for r in amortized} == {src.key}  # no second source trained
    assert {r.spec.config for r in amortized} >= {d["config"] for d in res.data["design"]}
    assert len(res.data["stats"]) > 0  # the t-tests pair 50 blocks of every configuration


def test_another_hands_configuration_is_never_amortized_even_by_a_shared_name(source):
    """The cross-robot stage's Allegro A0 is not the Shadow Hand's A0: it goes to the fallback
    (it went to the Shadow source and failed building a spec of A21 on allegro-cube)."""
    from tactopt.analysis.evaluators import ConfigResult, EvalRequest, SeedResult
    from tactopt.configs import resolve

    class Fallback:
        name, synthetic, asked = "rl", False, []

        def evaluate(self, requests):
            self.asked += [(r.config.hand, r.config.name, r.task) for r in requests]
            per = (SeedResult(r.config.name, r.task, 0, 0.2, (0.2,) * 50) for r in requests)
            return [ConfigResult(r.config.name, r.task, r.budget, (p,)) for r, p in zip(requests, per)]

    st, _ = source
    fallback = Fallback()
    ev = AmortizedEvaluator(st, episodes=50, fallback=fallback, executor="inline", procs=1)
    allegro_a0 = resolve("A0", hand="allegro")
    assert ev.amortizable(resolve("A0")) and ev.amortizable("A0")
    assert not ev.amortizable(allegro_a0)
    (r,) = ev.evaluate([EvalRequest(allegro_a0, "allegro-cube", (0,), "smoke")])
    assert fallback.asked == [("allegro", "A0", "allegro-cube")] and r.mean == 0.2
