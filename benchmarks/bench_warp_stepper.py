"""Env steps/s of the C batched stepper against the MuJoCo Warp stepper, on the CPU (issue 27, item 2).

Run from the repository root (needs the ``warp`` extra: ``make warp``)::

    .venv/bin/python benchmarks/bench_warp_stepper.py      # writes benchmarks/results/warp_stepper.json

For each ``--n-envs`` (default 24 and 256) of ``block-rotate-z`` (A92), the same reset seeds
and uniform random actions: ``--steps`` control steps of

* ``c_1thread`` / ``c_2threads``: :class:`tactopt.envs.batched.BatchedHandEnv`, ``mj_step``
  on 1 or 2 threads (the default stepper);
* ``warp_cpu``: :class:`tactopt.envs.warp.WarpHandEnv` on Warp's ``cpu`` device, all envs as
  worlds of one ``mujoco_warp`` Data (Warp's CPU backend runs each kernel on one thread);
* with ``--device-path``, ``warp_<gpu>_device_path``: the same through ``step_device``
  (observations, rewards and success computed by torch on the device, not copied to the host).

Interleaved round by round (``--rounds``, medians), since other work may share the cores;
each stepper's first step (Warp's kernel compile when ``~/.cache/warp`` is cold) is timed
apart and not counted. Every figure is a CPU figure: no GPU was measured (on a GPU the Warp
stepper replays one CUDA graph per control step; ``--devices cpu cuda`` times it where Warp
sees a GPU, as ``benchmarks/device_check.sh`` does, and labels those rows GPU). The file
records the command line, commit, CPU model and load average (:mod:`benchmarks._meta`).
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import mujoco
import mujoco_warp
import numpy as np
import warp

sys.path.insert(0, str(Path(__file__).resolve().parent))
import _meta  # noqa: E402  (benchmarks/ is not a package)

from tactopt.envs.batched import BatchedHandEnv  # noqa: E402
from tactopt.envs.warp import WarpHandEnv  # noqa: E402

TASK = "block-rotate-z"


class DevicePath:
    """A Warp stepper driven through ``step_device``: observations, rewards and success stay
    on the device as torch tensors (the actions are handed over as arrays, copied in)."""

    def __init__(self, env: WarpHandEnv):
        self.env, self.device = env, env.device

    def reset(self, seeds):
        return self.env.reset(seeds)

    def step(self, u):
        return self.env.step_device(u)

    def close(self):
        self.env.close()


def steppers(n: int, devices, device_path: bool = False) -> dict:
    out = {
        "c_1thread": BatchedHandEnv(TASK, "A92", n_envs=n, threads=1),
        "c_2threads": BatchedHandEnv(TASK, "A92", n_envs=n, threads=2),
    }
    for d in devices:  # "cpu", "cuda", "cuda:N": a Warp device
        out[f"warp_{d.replace(':', '')}"] = WarpHandEnv(TASK, "A92", n_envs=n, device=d)
        if device_path and d != "cpu":  # on the CPU the tests compare the two paths
            out[f"warp_{d.replace(':', '')}_device_path"] = DevicePath(
                WarpHandEnv(TASK, "A92", n_envs=n, device=d)
            )
    return out


def device_label(name: str, env) -> str:
    dev = getattr(env, "device", None)
    return f"GPU ({dev.name})" if dev is not None and dev.is_cuda else "CPU"


def measure(n: int, steps: int, rounds: int, log, devices=("cpu",), device_path: bool = False) -> dict:
    envs = steppers(n, devices, device_path)
    rng = np.random.default_rng(0)
    seeds = rng.integers(0, 2**31 - 1, size=n)
    actions = rng.uniform(-1.0, 1.0, size=(rounds, steps, n, 20))
    first, times = {}, {name: [] for name in envs}
    try:
        for name, env in envs.items():
            env.reset(seeds)
            t0 = time.perf_counter()
            env.step(actions[0, 0])
            first[name] = time.perf_counter() - t0
        for r in range(rounds):
            for name, env in envs.items():
                t0 = time.perf_counter()
                for u in actions[r]:
                    env.step(u)
                times[name].append(time.perf_counter() - t0)
                log(f"n_envs={n} round {r} {name}: {n * steps / times[name][-1]:.1f} env steps/s")
    finally:
        for env in envs.values():
            env.close()
    out = {}
    for name, ts in times.items():
        s = statistics.median(ts)
        out[name] = {
            "device": device_label(name, envs[name]),
            "env_steps_per_s": round(n * steps / s, 2),
            "s_per_control_step": round(s / steps, 5),
            "round_s": [round(t, 4) for t in ts],
            "first_step_s": round(first[name], 3),
        }
    for name in [k for k in out if k.startswith("warp_")]:
        out[f"{name}_over_c_2threads"] = round(
            out[name]["env_steps_per_s"] / out["c_2threads"]["env_steps_per_s"], 4
        )
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--n-envs", type=int, nargs="+", default=[24, 256])
    ap.add_argument("--steps", type=int, default=5, help="control steps timed per round")
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--devices", nargs="+", default=["cpu"], help="Warp devices to time (cpu, cuda, cuda:N)")
    ap.add_argument(
        "--device-path",
        action="store_true",
        help="also time step_device on the GPU devices (results stay there)",
    )
    ap.add_argument("--out", default="benchmarks/results/warp_stepper.json")
    a = ap.parse_args(argv)

    def log(msg: str) -> None:
        print(msg, file=sys.stderr, flush=True)

    res = {"benchmark": __doc__.splitlines()[0], **_meta.header()}
    res["versions"] = {
        "mujoco": mujoco.__version__,
        "mujoco_warp": mujoco_warp.__version__,
        "warp": warp.__version__,
    }
    gpus = [d for d in a.devices if d.startswith("cuda")]
    if gpus and not warp.is_cuda_available():
        ap.exit(2, f"error: --devices {' '.join(gpus)}: Warp sees no CUDA device here\n")
    res["settings"] = {
        "task": TASK,
        "config": "A92",
        "steps": a.steps,
        "rounds": a.rounds,
        "devices": a.devices,
    }
    res["gpu"] = f"measured on {', '.join(gpus)}" if gpus else "not measured (no GPU on this machine)"
    if gpus:  # what tactopt estimate looks for (analysis.estimate.gpu_measurement)
        res["measured_on_gpu"] = ", ".join(str(warp.get_device(d).name) for d in gpus)
    res["results"] = {
        f"n_envs_{n}": measure(n, a.steps, a.rounds, log, a.devices, a.device_path) for n in a.n_envs
    }
    res["loadavg_end"] = _meta.loadavg()
    _meta.write_json(a.out, res)
    log(f"wrote {a.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
