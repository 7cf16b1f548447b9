"""Batched episode collection: several envs stepped together, on threads or over processes.

:class:`EnvPool` holds ``n_envs`` envs of one configured task. The policy acts once for all
envs per step. Three steppers do the stepping (:class:`tactopt.envs.batched.Stepper`):

* ``batched`` (default): one :class:`tactopt.envs.batched.BatchedHandEnv`, ``n_envs``
  ``MjData`` of one model, ``mj_step`` on ``procs`` threads and the rest vectorised in numpy;
  the same episodes as ``gym`` (``tests/envs/test_batched.py``), 1.87x its speed on 2
  processes in ``benchmarks/results/stepper.json`` (measured while other jobs shared the
  cores). Threads, not processes: with upstream's Python gone a step is almost all
  ``mj_step`` (96%, profiled), which releases the GIL.
* ``gym``: the Gymnasium-Robotics envs themselves, the reference. Each process steps its slice
  of envs and sends back one message for the whole slice; the calling process steps a slice
  itself while the others step theirs, so ``procs=2`` uses one helper process and 2 cores.
* ``warp``: :class:`tactopt.envs.warp.WarpHandEnv`, the batched stepper with its physics on
  MuJoCo Warp (all envs as worlds of one GPU simulation; the optional ``warp`` extra).
  Close to ``batched`` but not equal (float32; ``tests/envs/test_warp_stepper.py``).

Why not ``SubprocVecEnv`` (for ``gym``): one message per env per step costs ~0.9 ms of IPC
against ~1.4 ms of simulation, so two subprocess envs were no faster than one in-process env. A slice of
several envs per message amortises that cost. Why not threads for ``gym``: only ~60% of a
Gymnasium-Robotics step is ``mj_step`` (the rest is Python in its observation code), which
caps two threads at ~1.4x.

Every episode starts with ``reset(seed=...)`` from seeds the caller draws, so the pool holds
no random state of its own and results do not depend on how many processes step it.
"""

from __future__ import annotations

import multiprocessing as mp
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from tactopt.envs import make_env
from tactopt.envs.batched import BatchedHandEnv, Stepper
from tactopt.envs.tasks import task_hand
from tactopt.envs.warp import WarpHandEnv
from tactopt.errors import InputError

Policy = Callable[[np.ndarray, np.ndarray], np.ndarray]


def _make_envs(task: str, config: str, touch: str, max_episode_steps: int | None, n: int) -> list:
    return [make_env(task, config, touch=touch, max_episode_steps=max_episode_steps) for _ in range(n)]


def _stack(obs: list[dict]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    return (
        np.stack([d["observation"] for d in obs]).astype(np.float32),
        np.stack([d["achieved_goal"] for d in obs]).astype(np.float32),
        np.stack([d["desired_goal"] for d in obs]).astype(np.float32),
    )


def _stack_batch(obs: dict) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    return tuple(np.asarray(obs[k], np.float32) for k in ("observation", "achieved_goal", "desired_goal"))


def _reset(envs, seeds):
    return _stack([env.reset(seed=int(s))[0] for env, s in zip(envs, seeds)])


def _step(envs, actions):
    obs, success = [], []
    for env, a in zip(envs, actions):
        o, _, _, _, info = env.step(a)
        obs.append(o)
        success.append(float(info.get("is_success", 0.0)))
    return (*_stack(obs), np.asarray(success, np.float64))


def _worker(conn, task, config, touch, max_episode_steps, n):
    envs = _make_envs(task, config, touch, max_episode_steps, n)
    conn.send("ready")
    try:
        while True:
            cmd, arg = conn.recv()
            if cmd == "reset":
                conn.send(_reset(envs[: len(arg)], arg))
            elif cmd == "step":
                conn.send(_step(envs[: len(arg)], arg))
            elif cmd == "close":
                break
    except (EOFError, KeyboardInterrupt):
        pass
    finally:
        for env in envs:
            env.close()


@dataclass(frozen=True)
class Episodes:
    """A batch of episodes: ``o, ag`` (n, T+1, .), ``g, u`` (n, T, .), final-step ``success`` (n,)."""

    o: np.ndarray
    ag: np.ndarray
    g: np.ndarray
    u: np.ndarray
    success: np.ndarray


class EnvPool:
    """``n_envs`` envs of one task and configuration, stepped in ``procs`` processes.

    Parameters
    ----------
    task, config, touch, max_episode_steps : as for :func:`tactopt.envs.make_env`.
    n_envs : envs stepped together (one episode each per rollout).
    procs : cores that step them (capped at ``n_envs``): threads of the ``batched`` stepper,
        processes (the calling one included) of the ``gym`` one.
    start_method : multiprocessing start method of the ``gym`` helpers (default ``fork``
        where available).
    stepper : ``batched`` (default) or ``gym`` (the Gymnasium-Robotics envs); the episodes
        are the same. ``warp``: MuJoCo Warp (Shadow Hand tasks, the ``warp`` extra; the
        episodes are close, not equal).
    """

    def __init__(
        self,
        task: str,
        config: str,
        n_envs: int,
        procs: int = 1,
        touch: str = "boolean",
        max_episode_steps: int | None = None,
        start_method: str | None = None,
        stepper: Stepper | str = Stepper.BATCHED,
    ):
        if n_envs < 1 or procs < 1:
            raise ValueError(f"n_envs and procs must be >= 1; got {n_envs}, {procs}")
        self.n_envs, self.procs = n_envs, min(procs, n_envs)
        self.task, self.touch, self.max_episode_steps = task, touch, max_episode_steps
        self.stepper = Stepper(stepper)
        if task_hand(task).name != "shadow":  # BatchedHandEnv steps the Shadow Hand's envs only
            if self.stepper is Stepper.WARP:
                raise InputError(f"stepper 'warp' steps the Shadow Hand's tasks only, not {task!r}")
            self.stepper = Stepper.GYM
        self._remotes, self._procs = [], []
        self._batched = None
        if self.stepper in (Stepper.BATCHED, Stepper.WARP):
            cls = BatchedHandEnv if self.stepper is Stepper.BATCHED else WarpHandEnv
            self._batched = cls(
                task, config, n_envs, threads=self.procs, touch=touch, max_episode_steps=max_episode_steps
            )
            self._local = [self._batched.reference]  # never stepped: dimensions and reward
        else:
            self._start_gym(task, config, touch, max_episode_steps, start_method)
        env = self._local[0]
        self.horizon = int(env.spec.max_episode_steps)
        self.obs_dim = env.observation_space["observation"].shape[0]
        self.goal_dim = env.observation_space["desired_goal"].shape[0]
        self.act_dim = env.action_space.shape[0]
        self.max_u = float(env.action_space.high[0])
        # the wrapper's reward, not env.unwrapped's: Gymnasium-Robotics 1.4.2 batches the pen
        # tasks' reward wrongly (tactopt.envs.reward)
        self.compute_reward = env.get_wrapper_attr("compute_reward")

    def _start_gym(self, task, config, touch, max_episode_steps, start_method) -> None:
        n_envs = self.n_envs
        bounds = np.linspace(0, n_envs, self.procs + 1).round().astype(int)
        self._slices = [(int(a), int(b)) for a, b in zip(bounds[:-1], bounds[1:])]
        self._local = _make_envs(task, config, touch, max_episode_steps, self._slices[0][1])
        # fork: spawn would re-import the caller's __main__ (scripts without a main guard,
        # Ray's worker script). The child touches only MuJoCo and numpy, never torch/OpenMP.
        ctx = mp.get_context(start_method or ("fork" if "fork" in mp.get_all_start_methods() else "spawn"))
        for lo, hi in self._slices[1:]:
            parent, child = ctx.Pipe()
            p = ctx.Process(
                target=_worker, args=(child, task, config, touch, max_episode_steps, hi - lo), daemon=True
            )
            p.start()
            child.close()
            self._remotes.append(parent)
            self._procs.append(p)
        for r in self._remotes:
            r.recv()

    def _call(self, cmd: str, args: np.ndarray):
        """Run ``cmd`` on the first ``len(args)`` envs: remotes first, then the local slice."""
        if self._batched is not None:
            if cmd == "reset":
                return _stack_batch(self._batched.reset(args))
            obs, _, success = self._batched.step(args)
            return (*_stack_batch(obs), success.astype(np.float64))
        k = len(args)
        busy = []
        for (lo, hi), r in zip(self._slices[1:], self._remotes):
            if lo < k:
                r.send((cmd, args[lo : min(hi, k)]))
                busy.append(r)
        lo, hi = self._slices[0]
        fn = _reset if cmd == "reset" else _step
        parts = [fn(self._local[: min(hi, k)], args[: min(hi, k)])]
        parts += [r.recv() for r in busy]
        return [np.concatenate(x) for x in zip(*parts)]

    def rollout(self, policy: Policy, seeds: np.ndarray) -> Episodes:
        """One episode of T steps in each of the first ``len(seeds)`` envs."""
        n = len(seeds)
        if not 1 <= n <= self.n_envs:
            raise ValueError(f"rollout of {n} episodes on a pool of {self.n_envs} envs")
        T = self.horizon
        o = np.empty((n, T + 1, self.obs_dim), np.float32)
        ag = np.empty((n, T + 1, self.goal_dim), np.float32)
        g = np.empty((n, T, self.goal_dim), np.float32)
        u = np.empty((n, T, self.act_dim), np.float32)
        o[:, 0], ag[:, 0], g0 = self._call("reset", np.asarray(seeds))
        success = np.zeros(n, np.float64)
        for t in range(T):
            u[:, t] = policy(o[:, t], g0)
            o[:, t + 1], ag[:, t + 1], g[:, t], success = self._call("step", u[:, t])
        return Episodes(o, ag, g, u, success)

    def episodes(self, policy: Policy, seeds: np.ndarray) -> np.ndarray:
        """Final-step success of ``len(seeds)`` episodes, in rounds of at most ``n_envs``."""
        out = [
            self.rollout(policy, seeds[i : i + self.n_envs]).success
            for i in range(0, len(seeds), self.n_envs)
        ]
        return np.concatenate(out)

    def close(self) -> None:
        if self._batched is not None:
            self._batched.close()  # closes the reference env in self._local too
            self._batched, self._local = None, []
        for r in self._remotes:
            try:
                r.send(("close", None))
            except (BrokenPipeError, OSError):
                pass
        for p in self._procs:
            p.join(timeout=5)
            if p.is_alive():
                p.terminate()
        for env in self._local:
            env.close()
        self._remotes, self._procs, self._local = [], [], []

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


class JointCollector:
    """The collection of several runs of one task in one stepper (issue 27): ``n`` envs a run,
    ``len(pools) * n`` envs stepped together, each run acting with its own policy on its rows.

    Touch sensors do not act on the physics, so runs that differ only in their configuration
    simulate the same envs: the joint stepper (the runs' own kind, ``batched`` or ``warp``)
    returns the raw observations (``BatchedHandEnv.raw``) and each run's rows go through its
    own pool's ``configure``, the function its own stepper would have applied. Every episode
    starts from ``reset(seed)`` with the run's own seeds and each ``MjData`` steps alone, so
    with the C stepper a run's episodes are bit for bit those of its own pool
    (``tests/training/test_batched.py``); on Warp, worlds are independent but not promised
    bit-equal across batch sizes.

    :meth:`refusal` says why a set of pools cannot share a stepper (``None`` when they can):
    the ``gym`` stepper, configuration-conditioned runs (each env draws its own presence
    mask from its run's stream, which the joint stepper does not hold), or pools of another
    task, touch mode, horizon, stepper or device.
    """

    def __init__(self, pools: list[EnvPool], n: int):
        why = self.refusal(pools)
        if why is not None:
            raise ValueError(f"these runs cannot share a stepper: {why}")
        first = pools[0]
        self.pools, self.n = list(pools), int(n)
        if not 1 <= self.n <= min(p.n_envs for p in pools):
            raise ValueError(f"{n} envs a run on pools of {min(p.n_envs for p in pools)}")
        kind = type(first._batched)
        kw = {"device": str(first._batched.device)} if kind is WarpHandEnv else {}
        ref = first._batched.reference
        self.stepper = kind(
            first.task,
            ref.get_wrapper_attr("config"),
            n_envs=len(pools) * self.n,
            threads=first.procs,
            touch=first.touch,
            max_episode_steps=first.max_episode_steps,
            **kw,
        )
        self.stepper.raw = True
        self.horizon = first.horizon

    @staticmethod
    def refusal(pools: list[EnvPool]) -> str | None:
        if not pools:
            return "no runs"
        for p in pools:
            if p._batched is None:
                return f"the {p.stepper.value!r} stepper steps each run's envs itself"
            if p._batched._cond is not None:
                return "a configuration-conditioned run draws each env's channels from its own stream"

        def shared(p: EnvPool) -> tuple:  # what one stepper's envs have in common
            device = str(getattr(p._batched, "device", ""))  # a Warp device is not hashable
            return (p.task, p.touch, p.max_episode_steps, p.horizon, type(p._batched), device)

        if len({shared(p) for p in pools}) > 1:
            return "the runs differ in task, touch mode, horizon, stepper or Warp device"
        return None

    def _split(self, obs: dict, pools: list[EnvPool]) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
        """Each run's ``(o, ag, g)`` rows (run ``j``: rows ``j n .. (j+1) n``), its
        observations configured by its own pool."""
        o, ag, g = obs["observation"], obs["achieved_goal"], obs["desired_goal"]
        out = []
        for j, p in enumerate(pools):
            rows = slice(j * self.n, (j + 1) * self.n)
            mine = {"observation": p._batched.reference.configure(o[rows]), "achieved_goal": ag[rows]}
            out.append(_stack_batch({**mine, "desired_goal": g[rows]}))
        return out

    def rollout(
        self, policies: list[Policy], seeds: list[np.ndarray], runs: list[int] | None = None
    ) -> list[Episodes]:
        """One episode in each of ``n`` envs of the runs ``runs`` (indices of the pools;
        default the first ``len(policies)``): run ``runs[j]`` acts with ``policies[j]`` from
        ``seeds[j]`` (``n`` seeds) and gets what its own pool's :meth:`EnvPool.rollout` would
        return."""
        runs = list(range(len(policies))) if runs is None else list(runs)
        n, T = self.n, self.horizon
        if not 1 <= len(runs) == len(policies) == len(seeds) or any(len(s) != n for s in seeds):
            raise ValueError(
                f"{len(policies)} policies and seeds of {[len(s) for s in seeds]} for {n} envs a run"
            )
        pools = [self.pools[i] for i in runs]  # an index out of range: IndexError
        o = [np.empty((n, T + 1, p.obs_dim), np.float32) for p in pools]
        ag = [np.empty((n, T + 1, p.goal_dim), np.float32) for p in pools]
        g = [np.empty((n, T, p.goal_dim), np.float32) for p in pools]
        u = [np.empty((n, T, p.act_dim), np.float32) for p in pools]
        parts = self._split(self.stepper.reset(np.concatenate(seeds)), pools)
        for j, (oj, agj, _) in enumerate(parts):
            o[j][:, 0], ag[j][:, 0] = oj, agj
        g0 = [gj for _, _, gj in parts]
        success = np.zeros(len(pools) * n, np.float32)
        for t in range(T):
            for j in range(len(pools)):
                u[j][:, t] = policies[j](o[j][:, t], g0[j])
            obs, _, success = self.stepper.step(np.concatenate([uj[:, t] for uj in u]))
            for j, (oj, agj, gj) in enumerate(self._split(obs, pools)):
                o[j][:, t + 1], ag[j][:, t + 1], g[j][:, t] = oj, agj, gj
        success = success.astype(np.float64)
        return [Episodes(o[j], ag[j], g[j], u[j], success[j * n : (j + 1) * n]) for j in range(len(pools))]

    def close(self) -> None:
        self.stepper.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
