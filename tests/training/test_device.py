"""The learner's device (issue 26): spelling, refusal, GPU slots, per-phase threads; CUDA tests
run only where torch sees a CUDA device (they skip with the reason elsewhere)."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from tactopt.runner import RunOptions, RunOptionsError
from tactopt.runner.executors import ray_gpus_per_run
from tactopt.training import DDPGHer, DDPGHerArgs
from tactopt.training.device import DeviceError, GpuSlots, check_device, parse_device, resolve_device
from tactopt.training.loop import PhaseThreads, TrainingLoop

HAS_CUDA = torch.cuda.is_available()
needs_cuda = pytest.mark.skipif(not HAS_CUDA, reason="torch sees no CUDA device here (CPU wheel or no GPU)")
no_cuda = pytest.mark.skipif(HAS_CUDA, reason="this machine has a CUDA device")


@pytest.mark.parametrize(
    "v, want", [("auto", "auto"), ("CPU", "cpu"), (" cuda ", "cuda"), ("cuda:3", "cuda:3")]
)
def test_spellings_are_normalised(v, want):
    assert parse_device(v) == want


@pytest.mark.parametrize("v", ["gpu", "cuda:", "cuda:-1", "cuda:x", "mps", ""])
def test_a_misspelt_device_names_itself_and_the_choices(v):
    with pytest.raises(DeviceError, match="auto, cpu, cuda, cuda:N"):
        parse_device(v)


@no_cuda
@pytest.mark.parametrize("v", ["cuda", "cuda:0", "cuda:7"])
def test_cuda_without_cuda_is_refused_with_the_fix(v):
    with pytest.raises(DeviceError, match="--device cpu or --device auto"):
        check_device(v)
    with pytest.raises(RunOptionsError, match="device"):
        RunOptions(device=v)
    assert resolve_device("auto") == torch.device("cpu")


@needs_cuda
def test_an_out_of_range_cuda_index_is_refused():
    n = torch.cuda.device_count()
    with pytest.raises(DeviceError, match=f"cuda:0 to cuda:{n - 1}"):
        check_device(f"cuda:{n}")
    assert resolve_device("auto").type == "cuda"


def test_gpu_slots_spread_runs_round_robin_and_cap_them():
    s = GpuSlots("cuda", runs_per_gpu=2, n_gpus=2)
    assert s.capacity == 4
    got = [s.acquire() for _ in range(4)]
    assert got == ["cuda:0", "cuda:1", "cuda:0", "cuda:1"]
    with pytest.raises(RuntimeError):
        s.acquire()
    s.release("cuda:1")
    assert s.acquire() == "cuda:1"  # the freed slot, not an overfull GPU
    one = GpuSlots("cuda:1", runs_per_gpu=3, n_gpus=2)
    assert [one.acquire() for _ in range(3)] == ["cuda:1"] * 3 and one.capacity == 3
    for dev, n in (("cpu", 4), ("auto", 0)):
        cpu = GpuSlots(dev, n_gpus=n)
        assert cpu.capacity is None and {cpu.acquire() for _ in range(10)} == {"cpu"}
    assert GpuSlots("auto", n_gpus=3).capacity == 3
    with pytest.raises(DeviceError, match="runs per GPU"):
        GpuSlots("cuda", runs_per_gpu=0, n_gpus=1)


def test_ray_asks_a_gpu_share_only_for_cuda_runs():
    o = RunOptions(executor="ray", device="auto", runs_per_gpu=4)
    assert ray_gpus_per_run(o, 0.0) == 0.0 and ray_gpus_per_run(o, 2.0) == 0.25
    assert ray_gpus_per_run(RunOptions(executor="ray", device="cpu"), 8.0) == 0.0
    with pytest.raises(RunOptionsError, match="no GPU"):
        ray_gpus_per_run(RunOptions(executor="ray", device="cuda"), 0.0)
    with pytest.raises(RunOptionsError, match="Ray places"):
        RunOptions(executor="ray", device="cuda:1")


def _reward(ag, g, info):
    return -(np.linalg.norm(ag - g, axis=-1) > 0.05).astype(np.float32)


def _filled_agent(device="cpu", seed=0):
    a = DDPGHer(
        3,
        1,
        2,
        horizon=4,
        args=DDPGHerArgs(),
        batch_size=16,
        buffer_size=40,
        reward_fn=_reward,
        seed=seed,
        device=device,
    )
    rng = np.random.default_rng(0)
    a.store_episodes(
        rng.normal(size=(3, 5, 3)).astype(np.float32),
        rng.normal(size=(3, 5, 1)).astype(np.float32),
        rng.normal(size=(3, 4, 1)).astype(np.float32),
        rng.uniform(-1, 1, size=(3, 4, 2)).astype(np.float32),
    )
    return a


def test_an_explicit_cpu_device_is_the_default_learner():
    a, b = _filled_agent(), _filled_agent("cpu")
    assert [a.train_batch() for _ in range(3)] == [b.train_batch() for _ in range(3)]


class _ThreadSpy:
    """A stand-in agent and pool that record torch's thread count in each phase."""

    def __init__(self):
        self.seen = {"act": set(), "train": set()}
        self.batch_size, self.horizon, self.n_envs = 4, 2, 2

    def act(self, o, g, explore):
        self.seen["act"].add(torch.get_num_threads())
        return np.zeros((len(o), 1), np.float32)

    def train_batch(self):
        self.seen["train"].add(torch.get_num_threads())
        return {"critic_loss": 0.0}

    def update_targets(self):
        self.seen["train"].add(torch.get_num_threads())

    def store_episodes(self, *a):
        pass

    def rollout(self, policy, seeds):
        policy(np.zeros((len(seeds), 1)), np.zeros((len(seeds), 1)))

        class E:
            o = ag = g = u = None
            success = np.zeros(len(seeds))

        return E

    def episodes(self, policy, seeds):
        policy(np.zeros((len(seeds), 1)), np.zeros((len(seeds), 1)))
        return np.zeros(len(seeds))


def test_each_phase_runs_on_its_own_thread_count():
    from tactopt.training import get_budget

    spy = _ThreadSpy()
    before = torch.get_num_threads()
    loop = TrainingLoop(
        spec=None,
        budget=get_budget("smoke"),
        pool=spy,
        agent=spy,
        streams=_streams(),
        threads=PhaseThreads(collect=1, learn=3),
    )
    loop.epoch()
    loop.final_evaluation()
    assert spy.seen == {"act": {1}, "train": {3}}
    assert torch.get_num_threads() == before  # restored after each phase
    assert PhaseThreads.for_cores(4) == PhaseThreads(collect=1, learn=4)


def _streams():
    from tactopt.training.loop import Streams

    return Streams.from_seed(0)


@needs_cuda
def test_a_cuda_learner_matches_the_cpu_one_to_float_tolerance():
    a, b = _filled_agent("cpu"), _filled_agent("cuda")
    for _ in range(3):
        la, lb = a.train_batch(), b.train_batch()
        for k in la:
            assert la[k] == pytest.approx(lb[k], rel=1e-4, abs=1e-5)
    for p, q in zip(a.actor.parameters(), b.actor.parameters()):
        torch.testing.assert_close(p, q.cpu(), rtol=1e-4, atol=1e-5)


@needs_cuda
def test_a_cuda_checkpoint_resumes_on_the_cpu(tmp_path):
    a = _filled_agent("cuda")
    a.train_batch()
    torch.save(a.state_dict(), tmp_path / "ck.pt")
    b = _filled_agent("cpu", seed=1)
    b.load_state_dict(torch.load(tmp_path / "ck.pt", weights_only=False, map_location="cpu"))
    for p, q in zip(a.critic.parameters(), b.critic.parameters()):
        torch.testing.assert_close(p.cpu(), q)
    b.train_batch()  # the optimiser state moved with it
