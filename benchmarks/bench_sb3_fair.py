"""tactopt's paper-protocol cycle against SB3 DDPG + HerReplayBuffer on the same cores, same run.

Run from the repository root::

    .venv/bin/python benchmarks/bench_sb3_fair.py --cycles 3     # writes benchmarks/results/sb3_fair.json

Both systems do one *cycle of the paper's protocol* (Baselines HER, 12 workers): collect 24
episodes of 100 steps, then 40 optimisation steps on batches of 3072 (12 workers x 256, the
gradient Baselines averages over its MPI workers), then the target update; an epoch is 100
cycles and 240 deterministic test episodes (20 per worker). After one warm-up cycle each,
``--cycles`` cycles of each are timed *alternating* (ours, SB3, ours, SB3, ...), then
``--test-episodes`` test episodes of each. The epoch time is **extrapolated**:
``100 x median cycle + 240/test_episodes x test time``.

Cores and processes. tactopt steps its 24 envs with the batched stepper on ``--env-procs``
(2) threads of one process; the learner runs in the same process on ``--threads`` (1) torch
threads. SB3's ``HerReplayBuffer`` takes several envs; SB3 steps each env of a
``SubprocVecEnv`` in its own process, so it gets ``--env-procs`` (2) env processes, i.e. the
same 2 cores for stepping, 24 episodes as 12 rounds of 2, and its learner in the main
process on the same torch threads. (24 SB3 processes on 2 cores would not use more cores.)

SB3 settings, each against tactopt's paper preset (``DDPGHerArgs()``, Baselines' HER):

=====================  ==========================================  ===============================
setting                tactopt / Baselines                         SB3 here
=====================  ==========================================  ===============================
batch                  256 per worker x 12 = 3072, 40 per cycle    ``batch_size=3072``,
                                                                   ``gradient_steps=40``,
                                                                   ``train_freq=(1200, "step")``
                                                                   (x 2 envs: 24 episodes)
target update          polyak 0.95 once per cycle                  every gradient step with
                                                                   ``tau = 1 - 0.95**(1/40)``
                                                                   (the same decay per cycle)
discount               ``1 - 1/T`` = 0.99 at T = 100               ``gamma`` = the same value
learning rate          Adam 1e-3, actor and critic                 ``learning_rate=1e-3`` (both)
networks               3 x 256 ReLU, actor and critic              ``net_arch=[256, 256, 256]``
action noise           Gaussian 0.2 x max_u                        ``NormalActionNoise(0, 0.2)``
HER                    'future', k = 4                             ``n_sampled_goal=4, "future"``
replay capacity        12e6 (paper preset)                         ``--buffer-size`` for both
                                                                   (1e6 default: a few cycles
                                                                   store 7,200 transitions, the
                                                                   capacity does not enter a
                                                                   cycle's cost)
obs normalisation      running mean/std of o, g; std floor 0.01;   ``VecNormalize(clip_obs=5)``:
                       clip 5                                      every key, eps 1e-8
learning starts        first cycle                                 ``learning_starts=0``
=====================  ==========================================  ===============================

What SB3 cannot match: Baselines' random actions with probability 0.3 (``random_eps``), the
actor's action L2 penalty (``action_l2 = 1``), the target clip to ``[-1/(1-gamma), 0]``,
clipping raw observations to +-200, normaliser statistics from HER-relabelled goals, Xavier
initialisation (SB3 keeps PyTorch's), both gradients from the pre-update networks (SB3 steps
the critic, then the actor through the new critic), inputs ``o, g`` only (SB3's
``MultiInputPolicy`` also feeds ``achieved_goal``), compact Boolean storage, and tactopt's
batched stepper (SB3 steps Gymnasium envs). These change what is learnt, and some the cost
of a step; the timing compares the two programs as a user would run them at these settings.

The machine may be shared: ``loadavg`` is recorded before and after every part.
"""

from __future__ import annotations

import argparse
import copy
import functools
import json
import sys
import time
from pathlib import Path

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parent))
import _meta  # noqa: E402  (benchmarks/ is not a package)
from _systems import TimedLearn, pool_agent, sb3_ddpg_her  # noqa: E402

from tactopt.sensors.shadow import NON_TOUCH_OBS_DIM  # noqa: E402
from tactopt.training import DDPGHerArgs, get_budget  # noqa: E402
from tactopt.training.evaluate import evaluate_policy, make_vec_env  # noqa: E402

WORKERS, EPISODES_PER_WORKER, BATCHES, PER_WORKER_BATCH = 12, 2, 40, 256
CYCLES_PER_EPOCH, TEST_EPISODES_PER_EPOCH = 100, 240


class Ours:
    """tactopt's paper-protocol cycle, as ``tactopt.training.loop.TrainingLoop.epoch`` runs it."""

    def __init__(self, task, config, env_procs, buffer_size, seed=0):
        self.pool = make_vec_env(task, config, n_envs=WORKERS * EPISODES_PER_WORKER, procs=env_procs)
        self.agent = pool_agent(
            self.pool,
            DDPGHerArgs(),
            batch_size=PER_WORKER_BATCH * WORKERS,
            buffer_size=buffer_size,
            seed=seed,
            n_bool=self.pool.obs_dim - NON_TOUCH_OBS_DIM,  # Boolean touch, as a paper run stores it
        )
        self.rng = np.random.default_rng(seed)
        self.gamma = self.agent.gamma

    def cycle(self) -> tuple[float, float]:
        t0 = time.perf_counter()
        eps = self.pool.rollout(
            lambda o, g: self.agent.act(o, g, explore=True),
            self.rng.integers(2**31, size=self.pool.n_envs),
        )
        self.agent.store_episodes(eps.o, eps.ag, eps.g, eps.u)
        t1 = time.perf_counter()
        for _ in range(BATCHES):
            self.agent.train_batch()
        self.agent.update_targets()
        return t1 - t0, time.perf_counter() - t1

    def test(self, n: int) -> tuple[float, float]:
        t0 = time.perf_counter()
        s = evaluate_policy(
            lambda o, g: self.agent.act(o, g, explore=False),
            seeds=self.rng.integers(2**31, size=n),
            pool=self.pool,
        )
        return time.perf_counter() - t0, float(np.mean(s))

    def close(self):
        self.pool.close()


class SB3:
    """SB3 DDPG + HerReplayBuffer on ``env_procs`` SubprocVecEnv processes."""

    def __init__(self, task, config, env_procs, gamma, buffer_size, seed=0):
        from stable_baselines3.common.vec_env import SubprocVecEnv, VecNormalize

        from tactopt.envs import make_env

        if (WORKERS * EPISODES_PER_WORKER) % env_procs:
            raise ValueError(
                f"{WORKERS * EPISODES_PER_WORKER} episodes a cycle do not split over {env_procs} envs"
            )
        fns = [functools.partial(make_env, task, config) for _ in range(env_procs)]
        self.venv = VecNormalize(SubprocVecEnv(fns), norm_obs=True, norm_reward=False, clip_obs=5.0)
        self.test_venv = VecNormalize(
            SubprocVecEnv(fns), training=False, norm_obs=True, norm_reward=False, clip_obs=5.0
        )
        self.tau = 1.0 - 0.95 ** (1.0 / BATCHES)
        self.model = sb3_ddpg_her(
            self.venv,
            seed=seed,
            buffer_size=buffer_size,
            batch_size=PER_WORKER_BATCH * WORKERS,
            tau=self.tau,
            gamma=gamma,
            # SB3 trains per episode count only with one env; with n envs a step is n transitions
            train_freq=(WORKERS * EPISODES_PER_WORKER * 100 // env_procs, "step"),
            gradient_steps=BATCHES,
        )
        self.steps_per_cycle = WORKERS * EPISODES_PER_WORKER * 100
        self.timed = TimedLearn(self.model)
        self.seed = seed
        self.n_envs = env_procs

    def cycle(self) -> tuple[float, float]:
        return self.timed.learn(self.steps_per_cycle)

    def test(self, n: int) -> tuple[float, float]:
        t0 = time.perf_counter()
        self.test_venv.obs_rms = copy.deepcopy(self.venv.obs_rms)
        wins = []
        for r in range(-(-n // self.n_envs)):
            self.test_venv.seed(10_000 + 100 * r)
            obs = self.test_venv.reset()
            for _ in range(100):
                a, _ = self.model.predict(obs, deterministic=True)
                obs, _, dones, infos = self.test_venv.step(a)
            assert dones.all()  # 100-step episodes end together
            wins += [float(i["is_success"]) for i in infos]
        return time.perf_counter() - t0, float(np.mean(wins[:n]))

    def close(self):
        self.venv.close()
        self.test_venv.close()


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--task", default="block-rotate-z")
    ap.add_argument("--config", default="A92")
    ap.add_argument("--cycles", type=int, default=3, help="timed cycles of each system")
    ap.add_argument("--test-episodes", type=int, default=24, help="timed test episodes of each")
    ap.add_argument("--env-procs", type=int, default=2, help="cores stepping the envs, both systems")
    ap.add_argument("--threads", type=int, default=1, help="torch threads, both systems")
    ap.add_argument("--buffer-size", type=int, default=1_000_000, help="replay capacity, both")
    ap.add_argument("--out", default="benchmarks/results/sb3_fair.json")
    a = ap.parse_args(argv)
    for name in ("cycles", "test_episodes", "env_procs", "threads", "buffer_size"):
        if getattr(a, name) < 1:
            ap.exit(2, f"error: --{name.replace('_', '-')} must be >= 1, got {getattr(a, name)}\n")
    if (WORKERS * EPISODES_PER_WORKER) % a.env_procs:
        ap.exit(
            2,
            f"error: --env-procs {a.env_procs} does not divide the {WORKERS * EPISODES_PER_WORKER} episodes of a cycle\n",
        )
    torch.set_num_threads(a.threads)
    log = lambda msg: print(msg, flush=True)  # noqa: E731  (a script: printing is its job)
    res = {
        "benchmark": "paper-protocol cycle: tactopt vs SB3 DDPG + HerReplayBuffer, alternating",
        **_meta.header(a.threads),
        "task": a.task,
        "config": a.config,
        "protocol": {
            "episodes_per_cycle": WORKERS * EPISODES_PER_WORKER,
            "env_steps_per_cycle": WORKERS * EPISODES_PER_WORKER * 100,
            "batches_per_cycle": BATCHES,
            "batch": PER_WORKER_BATCH * WORKERS,
            "cycles_per_epoch": CYCLES_PER_EPOCH,
            "test_episodes_per_epoch": TEST_EPISODES_PER_EPOCH,
            "env_procs": a.env_procs,
            "buffer_size": a.buffer_size,
        },
        "loadavg": {},
    }
    assert get_budget("paper").test_episodes == TEST_EPISODES_PER_EPOCH  # the preset it stands for
    ours = Ours(a.task, a.config, a.env_procs, a.buffer_size)
    sb3 = SB3(a.task, a.config, a.env_procs, ours.gamma, a.buffer_size)
    res["sb3_settings"] = {
        "batch_size": sb3.model.batch_size,
        "gradient_steps": sb3.model.gradient_steps,
        "train_freq": [sb3.model.train_freq.frequency, sb3.model.train_freq.unit.value],
        "tau": sb3.tau,
        "gamma": sb3.model.gamma,
        "learning_rate": 1e-3,
        "net_arch": [256, 256, 256],
        "action_noise_sigma": 0.2,
        "her": {"n_sampled_goal": 4, "goal_selection_strategy": "future"},
        "vec_env": f"SubprocVecEnv x {a.env_procs} + VecNormalize(clip_obs=5)",
        "n_envs": sb3.model.n_envs,
    }
    res["ours_settings"] = {**DDPGHerArgs().to_dict(), "gamma": ours.gamma, "stepper": "batched"}
    res["loadavg"]["after_setup"] = _meta.loadavg()
    ours.cycle(), sb3.cycle()  # warm-up: allocator, first batches, SB3's first learn()
    res["loadavg"]["after_warmup"] = _meta.loadavg()
    rows = {"ours": [], "sb3": []}
    for i in range(a.cycles):
        for name, sys_ in (("ours", ours), ("sb3", sb3)):
            c, t = sys_.cycle()
            rows[name].append({"collect_s": c, "train_s": t, "loadavg": _meta.loadavg()})
            log(f"cycle {i} {name}: collect {c:.2f} s, train {t:.2f} s")
            # a run stopped early (the machine is shared) keeps the cycles it timed
            Path(a.out).parent.mkdir(parents=True, exist_ok=True)
            Path(a.out).write_text(json.dumps({**res, "partial": True, "cycles_so_far": rows}, indent=1))
    tests = {}
    for name, sys_ in (("ours", ours), ("sb3", sb3)):
        s, success = sys_.test(a.test_episodes)
        tests[name] = {"seconds": s, "episodes": a.test_episodes, "success": success}
        log(f"test {name}: {a.test_episodes} episodes in {s:.2f} s")
    ours.close(), sb3.close()
    res["loadavg"]["end"] = _meta.loadavg()

    def summary(name):
        c = float(np.median([r["collect_s"] for r in rows[name]]))
        t = float(np.median([r["train_s"] for r in rows[name]]))
        test_s = tests[name]["seconds"] * TEST_EPISODES_PER_EPOCH / a.test_episodes
        return {
            "collect_s_per_cycle": c,
            "train_s_per_cycle": t,
            "cycle_s": c + t,
            "env_steps_per_s": res["protocol"]["env_steps_per_cycle"] / c,
            "grad_steps_per_s": BATCHES / t,
            "test_s_per_epoch_extrapolated": test_s,
            "epoch_s_extrapolated": CYCLES_PER_EPOCH * (c + t) + test_s,
            "extrapolated_from": f"{a.cycles} cycles and {a.test_episodes} test episodes",
            "cycles": rows[name],
            "test": tests[name],
        }

    res["ours"], res["sb3"] = summary("ours"), summary("sb3")
    res["sb3_over_ours"] = {
        k: res["sb3"][k] / res["ours"][k]
        for k in ("collect_s_per_cycle", "train_s_per_cycle", "cycle_s", "epoch_s_extrapolated")
    }
    res["machine"]["loadavg_after"] = res["loadavg"]["end"]
    Path(a.out).parent.mkdir(parents=True, exist_ok=True)
    Path(a.out).write_text(json.dumps(res, indent=1))
    print(f"\n{'':5s} {'collect s':>10s} {'train s':>8s} {'cycle s':>8s} {'epoch s (extrap.)':>18s}")
    for k in ("ours", "sb3"):
        r = res[k]
        print(
            f"{k:5s} {r['collect_s_per_cycle']:10.2f} {r['train_s_per_cycle']:8.2f} {r['cycle_s']:8.2f}"
            f" {r['epoch_s_extrapolated']:18.0f}"
        )
    print(f"SB3 / tactopt: {res['sb3_over_ours']}\nwrote {a.out}")


if __name__ == "__main__":
    main()
