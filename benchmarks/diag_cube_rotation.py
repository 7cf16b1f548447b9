"""Why allegro-cube does not learn: how far each hand turns its cube about z, against the Shadow block.

Measures, for the Allegro and LEAP cube envs and Gymnasium-Robotics' Shadow
``HandManipulateBlockRotateZ-v1`` in the same run and the same way:

* under uniform random actions (DDPG+HER's random-action share) and under smoothed random
  actions (a low-pass walk, closer to a noisy policy): the distribution of ``|final - initial|``
  yaw per episode, of the largest yaw reached, of the per-episode spread of the achieved goals'
  yaw (what HER relabels with), the drop rate, and the success rate at reset and at the end;
* the cube (half size, friction, mass), fingertip-to-cube-centre distances over random
  postures (can the tips reach the cube's sides), actuator gains and force limits;
* whether the observation holds the cube's orientation and the hand's joint positions.

Writes ``benchmarks/results/cube_rotation.json`` (command, commit, load, via ``_meta``).

Usage: ``.venv/bin/python benchmarks/diag_cube_rotation.py [--episodes N]``
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
from pathlib import Path

import gymnasium as gym
import gymnasium_robotics
import mujoco
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import _meta  # noqa: E402

from tactopt.envs.cube import CubeEnv, rotation_distance  # noqa: E402

RESULTS = Path(__file__).resolve().parent / "results" / "cube_rotation.json"


def yaw(quat: np.ndarray) -> float:
    w, x, y, z = quat
    return float(np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z)))


def wrap(a: np.ndarray) -> np.ndarray:
    return (np.asarray(a) + np.pi) % (2 * np.pi) - np.pi


def tilt(quat: np.ndarray) -> float:
    """Angle between the cube's z axis and the world z axis (rad), modulo the cube's faces."""
    w, x, y, z = quat
    zz = 1 - 2 * (x * x + y * y)  # world-z component of the body z axis
    m = np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), zz],
        ]
    )
    return float(np.arccos(np.clip(np.max(np.abs(m[2])), -1, 1)))


def run_episodes(env, n: int, mode: str, seed: int) -> dict:
    rng = np.random.default_rng(seed)
    dim = env.action_space.shape[0]
    d_yaw, max_yaw, spread, drops, succ0, succ_end, succ_any, tilts, ag_dist = (
        [],
        [],
        [],
        [],
        [],
        [],
        [],
        [],
        [],
    )
    for ep in range(n):
        obs, info = env.reset(seed=seed + ep)
        ag0 = obs["achieved_goal"].copy()
        z0, y0 = ag0[2], yaw(ag0[3:])
        succ0.append(
            float(info.get("is_success", 0.0))
            if "is_success" in info
            else float(rotation_distance(obs["achieved_goal"], obs["desired_goal"]) < 0.1)
        )
        a = np.zeros(dim)
        yaws, dropped, any_s, ags = [y0], False, False, [ag0]
        for _ in range(100):
            if mode == "uniform":
                a = rng.uniform(-1, 1, dim)
            else:  # smoothed random walk
                a = np.clip(0.9 * a + 0.3 * rng.normal(size=dim), -1, 1)
            obs, _, term, trunc, info = env.step(a)
            ag = obs["achieved_goal"]
            ags.append(ag.copy())
            yaws.append(yaw(ag[3:]))
            any_s = any_s or bool(info.get("is_success", 0.0))
            if ag[2] < z0 - 0.05:
                dropped = True
        rel = wrap(np.array(yaws) - y0)
        d_yaw.append(abs(float(rel[-1])))
        max_yaw.append(float(np.max(np.abs(rel))))
        spread.append(float(np.std(np.unwrap(np.array(yaws)))))
        tilts.append(tilt(ags[-1][3:]))
        ags = np.array(ags)
        ag_dist.append(float(np.max(rotation_distance(ags, np.repeat(ags[:1], len(ags), 0)))))
        drops.append(dropped)
        succ_end.append(float(info.get("is_success", 0.0)))
        succ_any.append(any_s)

    def q(x):
        x = np.asarray(x, dtype=float)
        return {
            k: round(float(v), 4)
            for k, v in zip(("p10", "p50", "p90", "mean"), [*np.percentile(x, [10, 50, 90]), x.mean()])
        }

    return {
        "abs_final_minus_initial_yaw_rad": q(d_yaw),
        "max_abs_yaw_change_rad": q(max_yaw),
        "frac_episodes_yaw_change_gt_0.5rad": round(float(np.mean(np.array(max_yaw) > 0.5)), 3),
        "achieved_goal_yaw_std_within_episode_rad": q(spread),
        "achieved_goal_max_distance_from_start_rad": q(ag_dist),
        "final_tilt_rad": q(tilts),
        "drop_rate": round(float(np.mean(drops)), 3),
        # what turning the hand does while it still holds the cube (a dropped cube tumbles)
        "kept_episodes_max_abs_yaw_change_rad": q(np.array(max_yaw)[~np.array(drops)])
        if not all(drops)
        else None,
        "success_at_reset": round(float(np.mean(succ0)), 3),
        "success_at_end": round(float(np.mean(succ_end)), 3),
        "success_any_step": round(float(np.mean(succ_any)), 3),
    }


def hand_facts(env: CubeEnv, n_postures: int, seed: int) -> dict:
    m, d = env.model, env.data
    rng = np.random.default_rng(seed)
    env.reset(seed=seed)
    g = m.geom("object")
    tips = [m.site(i).name for i in range(m.nsite) if m.site(i).name.endswith("_tip")]
    cube = d.site_xpos[m.site("object:center").id].copy()
    dists = {t: [] for t in tips}
    lo, hi = m.jnt_range[env._hand_qpos].T  # postures over the joint ranges, cube pinned
    for _ in range(n_postures):
        d.qpos[env._hand_qpos] = rng.uniform(lo, hi)
        mujoco.mj_kinematics(m, d)
        for t in tips:
            dists[t].append(float(np.linalg.norm(d.site_xpos[m.site(t).id] - cube)))
    half = float(np.max(g.size))
    return {
        "cube_half_size_m": half,
        "cube_friction": [float(x) for x in g.friction],
        "cube_mass_kg": float(m.body("object").mass[0]),
        "cube_centre_m": [round(float(x), 4) for x in cube],
        "tip_to_cube_centre_min_m": {t: round(min(v), 4) for t, v in dists.items()},
        "tip_frac_postures_within_1.5_half_m": {
            t: round(float(np.mean(np.array(v) < 1.5 * half)), 3) for t, v in dists.items()
        },
        "actuator_kp": [float(x) for x in m.actuator_gainprm[:, 0]],
        "actuator_forcerange": [[float(a), float(b)] for a, b in m.actuator_forcerange],
        "actuator_forcelimited": [int(x) for x in m.actuator_forcelimited],
        "ctrl_halfrange_rad": [round(float(x), 3) for x in env._ctrl_half],
        "obs_size": int(env.observation_space["observation"].shape[0]),
        "obs_holds_hand_qpos_and_cube_pose": True,  # by construction: see CubeEnv._get_obs
    }


def tracking_error_after_1s(env: CubeEnv) -> list[float]:
    """Largest ``|q - target|`` (rad) after 25 steps (1 s) of a = +1, then of a = -1, cube contacts off."""
    m, d = env.model, env.data
    env.reset(seed=0)
    flags = m.opt.disableflags
    m.opt.disableflags = flags | int(mujoco.mjtDisableBit.mjDSBL_CONTACT)
    errs = []
    for value in (1.0, -1.0):
        a = np.full(m.nu, value)
        for _ in range(25):
            env.step(a)
        target = np.clip(env._ctrl_center + a * env._ctrl_half, *m.actuator_ctrlrange.T)
        errs.append(round(float(np.abs(d.qpos[env._hand_qpos] - target).max()), 4))
    m.opt.disableflags = flags
    return errs


def _allegro_variant(**changes) -> CubeEnv:
    """The Allegro cube env on its fact table with ``changes`` (the model rebuilt from them)."""
    import dataclasses
    import tempfile

    from tactopt.hands._mjcf import build_xml
    from tactopt.hands.allegro import ALLEGRO

    facts = dataclasses.replace(ALLEGRO, **changes)
    # outside the package (the MJCF has no file references), so no listing of models/ sees it
    with tempfile.NamedTemporaryFile("w", suffix=".xml", delete=False) as f:
        f.write(build_xml(facts))
    try:
        return CubeEnv(model_path=f.name)
    finally:
        Path(f.name).unlink()


def allegro_with_damping(damping: float) -> CubeEnv:
    """The Allegro cube env with another joint damping."""
    from tactopt.hands.allegro import ALLEGRO

    return _allegro_variant(damping=dataclasses.replace(ALLEGRO.damping, value=damping))


#: the home pose measured for Allegro (rad, FINGERS order), adopted as model v3's start pose
#: (``tactopt.hands.allegro.ALLEGRO.home``; docs/hands.md): thumb_j0 at 0.9 of its upper
#: limit, finger j1-j3 and thumb j2-j3 at 0.35 of their ranges, the rest mid-range, so the
#: fingers curl over the cube as the Shadow task's initial_qpos. On v3 this variant is the
#: packaged model; the ``allegro`` entry of the committed results file was measured on v2.
ALLEGRO_HOME = {
    "thumb": (1.256, 0.529, 0.453, 0.496),
    "index": (0.0, 0.436, 0.485, 0.419),
    "middle": (0.0, 0.436, 0.485, 0.419),
    "ring": (0.0, 0.436, 0.485, 0.419),
}


def allegro_with_home() -> CubeEnv:
    """The Allegro cube env reset to ALLEGRO_HOME, with actions centred on it (keyframe ctrl)."""
    from tactopt.hands._mjcf import Fact

    return _allegro_variant(home=Fact(ALLEGRO_HOME, "diag_cube_rotation.ALLEGRO_HOME"))


#: model v3's palm orientation (palm up, no tilt), the baseline of v4's palm tilt
V3_PALM_QUAT = (0.70710678, 0.0, -0.70710678, 0.0)


def _tilted_palm(tilt_x: float) -> tuple[float, ...]:
    """v3's palm orientation turned by ``tilt_x`` rad about world x (negative: ring side up)."""
    from scipy.spatial.transform import Rotation

    w, x, y, z = V3_PALM_QUAT
    q = (Rotation.from_euler("x", tilt_x) * Rotation.from_quat([x, y, z, w])).as_quat()
    return (float(q[3]), *(float(c) for c in q[:3]))


#: model v4's thumb home (j1-j3 curled to 0.7 rad over the cube's top edge; v3: ALLEGRO_HOME's)
V4_THUMB = (1.256, 0.7, 0.7, 0.7)


def allegro_candidate(tilt_x: float, cube_density: float, thumb: tuple[float, ...]) -> CubeEnv:
    """The Allegro cube env with its palm turned ``tilt_x`` rad about world x from v3's palm-up
    orientation (negative: ring side up), the cube's density and the thumb's home pose set; the
    fingers' home is v3's (ALLEGRO_HOME). ``(0, 567, ALLEGRO_HOME["thumb"])`` is model v3."""
    from tactopt.hands._mjcf import Fact

    return _allegro_variant(
        palm_quat=Fact(_tilted_palm(tilt_x), f"diag_cube_rotation: v3 palm, {tilt_x} rad about x"),
        cube_density=cube_density,
        home=Fact(dict(ALLEGRO_HOME, thumb=thumb), "diag_cube_rotation candidate"),
    )


#: the entries that measured model v4 (``--only`` runs these into the existing file): v3
#: rebuilt (the baseline, in the same run), v3 with one change at a time, v4 less one change,
#: v4, and the packaged model (v5: v4 with another home pose)
V4_ENTRIES = {
    "allegro_v3": lambda: allegro_candidate(0.0, 567.0, ALLEGRO_HOME["thumb"]),
    "allegro_v3_tilt_0.15": lambda: allegro_candidate(-0.15, 567.0, ALLEGRO_HOME["thumb"]),
    "allegro_v3_tilt_0.3": lambda: allegro_candidate(-0.3, 567.0, ALLEGRO_HOME["thumb"]),
    "allegro_v3_density_2200": lambda: allegro_candidate(0.0, 2200.0, ALLEGRO_HOME["thumb"]),
    "allegro_v3_thumb_v4": lambda: allegro_candidate(0.0, 567.0, V4_THUMB),
    "allegro_v4_thumb_v3": lambda: allegro_candidate(-0.15, 2200.0, ALLEGRO_HOME["thumb"]),
    "allegro_v4_density_1180": lambda: allegro_candidate(-0.15, 1180.0, V4_THUMB),
    # model v4 rebuilt from its facts (v5 changed only the home pose; the entry was measured
    # on the packaged v4)
    "allegro_v4": lambda: allegro_candidate(-0.15, 2200.0, V4_THUMB),
    "allegro_v5": lambda: CubeEnv(hand="allegro"),
}


def shadow_facts(env) -> dict:
    u = env.unwrapped
    m = u.model
    gid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "object")
    return {
        "cube_half_size_m": float(np.max(m.geom_size[gid])),
        "cube_friction": [float(x) for x in m.geom_friction[gid]],
        "cube_mass_kg": float(m.body("object").mass[0]),
        "actuator_kp": sorted({round(float(x), 3) for x in m.actuator_gainprm[:, 0]}),
        "actuator_forcerange": sorted({(float(a), float(b)) for a, b in m.actuator_forcerange}),
        "obs_size": int(env.observation_space["observation"].shape[0]),
    }


def measure_cube_env(env: CubeEnv, episodes: int) -> dict:
    """Random-action episodes (uniform and smoothed) and the hand's facts of one cube env."""
    res = {m: run_episodes(env, episodes, m, seed=0) for m in ("uniform", "smooth")}
    res["facts"] = hand_facts(env, 2000, 0)
    m = env.model
    res["facts"]["joint_damping"] = [float(x) for x in m.dof_damping[env._hand_qvel]]
    res["facts"]["speed_cap_forcerange_over_damping_rad_s"] = round(
        float(np.min(m.actuator_forcerange[:, 1] / m.dof_damping[env._hand_qvel])), 3
    )
    res["facts"]["max_tracking_error_after_1s_full_command_rad"] = tracking_error_after_1s(env)
    return res


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--episodes", type=int, default=30)
    p.add_argument("--out", type=Path, default=RESULTS)
    p.add_argument(
        "--only",
        help=f"comma-separated entries of {', '.join(V4_ENTRIES)}: measure only these and merge them "
        "into --out (each with its own command, commit, load and episodes), keeping its other entries",
    )
    args = p.parse_args()
    load0 = _meta.loadavg()
    gym.register_envs(gymnasium_robotics)
    if args.only is not None:
        names = [n for n in args.only.split(",") if n]
        bad = [n for n in names if n not in V4_ENTRIES]
        if bad or not names:
            p.exit(
                2,
                f"error: --only: unknown entry {bad[0] if bad else args.only!r}; choose from {', '.join(V4_ENTRIES)}\n",
            )
        out = json.loads(args.out.read_text()) if args.out.exists() else {}
        for name in names:
            load_before = _meta.loadavg()
            out[name] = measure_cube_env(V4_ENTRIES[name](), args.episodes)
            out[name]["_run"] = {
                "command": _meta.command(),
                "commit": _meta.commit(),
                "episodes": args.episodes,
                "load_before": load_before,
                "load_after": _meta.loadavg(),
            }
            print(name, json.dumps(out[name])[:600], flush=True)
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps(out, indent=1) + "\n")
        print(f"wrote {args.out}")
        return
    out = {
        "command": _meta.command(),
        "commit": _meta.commit(),
        "load_before": load0,
        "episodes": args.episodes,
    }
    envs = {
        "allegro": CubeEnv(hand="allegro"),
        "leap": CubeEnv(hand="leap"),
        # the speed cap forcerange / damping at the description's velocity limit, 1.0 / 7 rad/s
        "allegro_damping_0.143": allegro_with_damping(0.143),
        # fingers curled over the cube at reset, random actions around that pose
        "allegro_home": allegro_with_home(),
        "shadow_block_rotate_z": gym.make("HandManipulateBlockRotateZ-v1"),
    }
    for name, env in envs.items():
        if isinstance(env, CubeEnv):
            res = measure_cube_env(env, args.episodes)
        else:
            res = {m: run_episodes(env, args.episodes, m, seed=0) for m in ("uniform", "smooth")}
            res["facts"] = shadow_facts(env)
        out[name] = res
        print(name, json.dumps({k: v for k, v in res.items()}, indent=None)[:2000], flush=True)
    out["load_after"] = _meta.loadavg()
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(out, indent=1) + "\n")
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
