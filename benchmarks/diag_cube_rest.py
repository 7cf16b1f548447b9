"""Allegro model v5's diagnosis: does the resting cube keep its pose, and which fingertips reach it?

Run from the repository root::

    .venv/bin/python benchmarks/diag_cube_rest.py [--episodes 20]
    # writes benchmarks/results/cube_rest.json

For each of the Allegro model v4 (rebuilt from its facts, as ``diag_cube_rotation.py``'s
``allegro_v4`` entry), the packaged Allegro model (v5) and LEAP, measured in the same call:

* **creep**: with zero actions (the home pose held) for a whole episode, the cube's rotation
  away from its pose right after reset, less its turn about the palm normal (the part a goal,
  which is that pose turned about the normal, cannot absorb): median, 90th percentile and the
  number of episodes past the 0.1 rad success threshold;
* **fingertip distance at home**: each finger's distal link to the cube's surface after a reset
  (``mujoco.mj_geomDistance``), median over the episodes' resets.

The command line, commit and load average are recorded (:mod:`benchmarks._meta`).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import mujoco
import numpy as np
from gymnasium_robotics.utils import rotations

sys.path.insert(0, str(Path(__file__).resolve().parent))
import _meta  # noqa: E402  (benchmarks/ is not a package)
from diag_cube_rotation import V4_THUMB, allegro_candidate  # noqa: E402

from tactopt.envs.cube import EPISODE_STEPS, ROTATION_THRESHOLD, CubeEnv  # noqa: E402

OUT = Path("benchmarks/results/cube_rest.json")
FINGERS = ("thumb", "index", "middle", "ring")
MODELS = {
    "allegro_v4": lambda: allegro_candidate(-0.15, 2200.0, V4_THUMB),
    "allegro_v5": lambda: CubeEnv(hand="allegro"),
    "leap": lambda: CubeEnv(hand="leap"),
}


def _tip_distances(env: CubeEnv) -> dict[str, float]:
    m, d = env.model, env.data
    cube = m.geom("object").id
    return {
        f: float(mujoco.mj_geomDistance(m, d, m.geom(f"{f}_g3").id, cube, 0.5, np.zeros(6))) for f in FINGERS
    }


def measure(env: CubeEnv, episodes: int) -> dict:
    normal = env._palm_normal if env._palm_normal is not None else np.array([0.0, 0.0, 1.0])
    creep, tips = [], []
    for episode in range(episodes):
        obs, _ = env.reset(seed=episode)
        tips.append(_tip_distances(env))
        q0 = obs["achieved_goal"][3:].copy()
        for _ in range(EPISODE_STEPS):
            obs, *_ = env.step(np.zeros(env.action_space.shape))
        turn = rotations.quat_mul(obs["achieved_goal"][3:], rotations.quat_conjugate(q0))
        # the angle the palm normal, carried by the cube's rotation, moved: the non-yaw part
        creep.append(float(np.arccos(np.clip(normal @ rotations.quat2mat(turn) @ normal, -1.0, 1.0))))
    c = np.asarray(creep)
    return {
        "creep_rad": {"p50": float(np.median(c)), "p90": float(np.quantile(c, 0.9)), "max": float(c.max())},
        "episodes_past_threshold": int((c > ROTATION_THRESHOLD).sum()),
        "episodes": episodes,
        "fingertip_distance_at_home_m_p50": {f: float(np.median([t[f] for t in tips])) for f in FINGERS},
    }


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--episodes", type=int, default=20)
    p.add_argument("--out", type=Path, default=OUT)
    a = p.parse_args()
    if a.episodes < 1:
        p.exit(2, f"error: --episodes must be at least 1, got {a.episodes}\n")
    res = {"benchmark": __doc__.splitlines()[0], **_meta.header(), "loadavg_before": _meta.loadavg()}
    for name, make in MODELS.items():
        env = make()
        res[name] = measure(env, a.episodes)
        env.close()
        r = res[name]
        print(
            f"{name}: creep median {r['creep_rad']['p50']:.3f} rad, {r['episodes_past_threshold']} of "
            f"{a.episodes} past {ROTATION_THRESHOLD}; fingertips at home (m): "
            + ", ".join(f"{f} {v:.3f}" for f, v in r["fingertip_distance_at_home_m_p50"].items())
        )
    res["loadavg_after"] = _meta.loadavg()
    _meta.write_json(a.out, res)
    print(f"wrote {a.out}")


if __name__ == "__main__":
    main()
