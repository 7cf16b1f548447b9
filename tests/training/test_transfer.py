import pytest

from tactopt.runner import train_one
from tactopt.store import SQLiteStore, StoreError
from tactopt.training.transfer import N_BLOCKS, run_zero_shot, transfer_spec, zero_shot


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    d = tmp_path_factory.mktemp("transfer")
    st = SQLiteStore(d / "s.db")
    rec = train_one(
        "block", "A21[Thumb2,Ring2]", 0, "smoke", st, env_procs=1, tensorboard=False, progress=False
    )
    assert rec.state.value == "complete"
    return st, rec


def test_zero_shot_run_is_stored_once_with_50_blocks(trained):
    st, src = trained
    rec = run_zero_shot(st, src.key, "pentagonal-prism", episodes=100, procs=1)
    assert rec.state.value == "complete", rec.error
    assert rec.spec.evaluator == "zero-shot" and rec.spec.task == "pentagonal-prism"
    assert rec.spec.config == src.spec.config and rec.spec.params["source_key"] == src.key
    res = rec.result
    assert res["episodes"] == 100 and len(res["eval_successes"]) == N_BLOCKS
    assert res["final_success"] == pytest.approx(sum(res["eval_successes"]) / N_BLOCKS)
    again = run_zero_shot(st, src.key, "pentagonal-prism", episodes=100, procs=1)
    assert again.key == rec.key and again.finished_at == rec.finished_at  # read back, not redone
    assert transfer_spec(src, "capsule", 100).key != rec.key


def test_zero_shot_is_deterministic_given_the_seed(trained):
    _, src = trained
    ck = src.artifacts["checkpoint"]
    a = zero_shot(ck, "capsule", src.spec.config, episodes=50, seed=3, max_episode_steps=10, procs=1)
    b = zero_shot(ck, "capsule", src.spec.config, episodes=50, seed=3, max_episode_steps=10, procs=1)
    assert a == b


def test_bad_transfer_requests(trained, tmp_path):
    st, src = trained
    with pytest.raises(ValueError, match="multiple of 50"):
        zero_shot(src.artifacts["checkpoint"], "capsule", src.spec.config, episodes=70)
    with pytest.raises(StoreError, match="not complete"):
        run_zero_shot(st, "nope", "capsule")
