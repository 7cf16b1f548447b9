"""The hand itself in the report: its model rendered with sensor sites coloured, and a rollout.

Two kinds of picture, both rendered offscreen by MuJoCo (issue 28 item 4):

* :func:`hand_request` — the hand's MuJoCo model at its home pose, seen from the palm side,
  every touch sensor site coloured by its channel's value (importance, or presence in a
  configuration) and the sites of channels without a value light grey. The object and the
  goal are hidden, so the palm's sensors show. Works for every hand of
  :func:`tactopt.hands.get_hand` (Shadow, Allegro, LEAP, a hand spec).
* :func:`rollout_request` — one deterministic episode of a trained policy under a
  configuration, from a given reset seed (the evaluation protocol's episode, so two
  configurations on the same seed meet the same goal and start), as an animated WebP.

Why a child process: MuJoCo chooses its OpenGL platform (``MUJOCO_GL``: EGL, OSMesa, GLFW)
once, when ``mujoco`` is first imported, and the report's process imported it long before
(envs, sensors). :func:`render` therefore runs ``python -m tactopt.report.media`` with
``MUJOCO_GL`` set, trying EGL and then OSMesa (Mesa's software renderers, from Debian's
``libegl1 libegl-mesa0 libgl1-mesa-dri`` or ``libosmesa6``; ``make test`` installs the EGL
ones). A machine where neither works gets :class:`Rendered` entries with ``path=None`` and a
``reason``, and the report says so in one line instead of drawing an empty figure. A user's
own ``MUJOCO_GL`` is the only one tried.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from PIL import Image

from tactopt.conditioning import ConditionedConfig
from tactopt.configs import resolve
from tactopt.envs import make_env
from tactopt.envs.tasks import task_hand
from tactopt.hands import get_hand
from tactopt.hands.spec import load_hand_spec
from tactopt.sensors import Face
from tactopt.training.policy import Policy
from tactopt.training.spec import env_config, spec_config

#: OpenGL platforms tried in order when ``MUJOCO_GL`` is not set.
BACKENDS = ("egl", "osmesa")
#: Light grey for sites whose channel has no value (as Fig. 6c's "no value").
NO_VALUE_RGBA = (0.85, 0.85, 0.85, 1.0)
#: Image side in pixels (the rollout's frames are rendered at this size too).
SIZE = 320
#: One rollout frame every this many env steps (the Shadow Hand's step is 40 ms).
EVERY = 2
#: Why the child failed to make an OpenGL context starts with this (the next backend is tried).
GL_FAILURE = "opengl:"


@dataclass(frozen=True)
class Rendered:
    """A rendered file, or why there is none.

    Attributes
    ----------
    path : the written PNG / WebP, or None.
    reason : why nothing was written (None when ``path`` is set).
    info : what the child measured: ``frames`` and ``distinct_frames`` of a rollout, its
        ``success`` (final step), ``steps``; ``pixel_std`` of an image; ``backend``.
    """

    path: Path | None
    reason: str | None = None
    info: Mapping[str, Any] = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        return self.path is not None


def hand_request(
    hand: str,
    colors: Mapping[str, Sequence[float]],
    out: str | Path,
    size: int = SIZE,
    spec: str | Path | None = None,
) -> dict:
    """A request for the hand image: ``colors`` maps MuJoCo sensor names to RGBA (0..1).

    ``spec``: the hand spec file of a spec hand (:attr:`Hand.source`), read again in the child.
    """
    return {
        "kind": "hand",
        "hand": hand,
        "spec": None if spec is None else str(spec),
        "colors": {k: [float(x) for x in v] for k, v in colors.items()},
        "out": str(out),
        "size": int(size),
    }


def rollout_request(
    policy: str | Path,
    config: str,
    seed: int,
    out: str | Path,
    *,
    task: str | None = None,
    size: int = SIZE,
    every: int = EVERY,
    spec: str | Path | None = None,
) -> dict:
    """A request for one episode of the policy file ``policy`` under ``config``.

    ``config`` is a configuration name; a configuration-conditioned policy runs with exactly
    that subset of its base present (:meth:`ConditionedConfig.fixed`), an ordinary one must
    be its own configuration. ``task`` defaults to the policy's own; ``spec`` as for
    :func:`hand_request`.
    """
    return {
        "kind": "rollout",
        "spec": None if spec is None else str(spec),
        "policy": str(policy),
        "config": str(config),
        "seed": int(seed),
        "task": task,
        "out": str(out),
        "size": int(size),
        "every": int(every),
    }


def render(requests: Sequence[Mapping[str, Any]], timeout: float = 600.0) -> list[Rendered]:
    """Render ``requests`` in one child process; one :class:`Rendered` per request, in order.

    Never raises for a machine that cannot render: every entry then carries the reason.
    """
    if not requests:
        return []
    backends = (os.environ["MUJOCO_GL"],) if os.environ.get("MUJOCO_GL") else BACKENDS
    reason = "no OpenGL platform tried"
    for backend in backends:
        env = {**os.environ, "MUJOCO_GL": backend, "PYOPENGL_PLATFORM": backend}
        try:
            proc = subprocess.run(
                [sys.executable, "-m", "tactopt.report.media"],
                input=json.dumps(list(requests)),
                capture_output=True,
                text=True,
                timeout=timeout,
                env=env,
            )
        except subprocess.TimeoutExpired:
            reason = f"rendering with MUJOCO_GL={backend} took over {timeout:.0f} s"
            continue
        lines = [ln for ln in proc.stdout.splitlines() if ln.startswith("{")]
        if proc.returncode != 0 or not lines:
            tail = (proc.stderr.strip().splitlines() or ["no output"])[-1]
            reason = f"MUJOCO_GL={backend}: the renderer exited {proc.returncode} ({tail[:200]})"
            continue
        answer = json.loads(lines[-1])
        if answer.get("error", "").startswith(GL_FAILURE):
            reason = f"MUJOCO_GL={backend}: {answer['error'][len(GL_FAILURE) :].strip()[:200]}"
            continue
        out = []
        for r in answer["results"]:
            path = Path(r["path"]) if r.get("path") else None
            out.append(Rendered(path, r.get("reason"), {**r.get("info", {}), "backend": backend}))
        return out
    why = (
        f"MuJoCo cannot render offscreen here ({reason}); install Mesa's EGL "
        "(Debian: apt-get install libegl1 libegl-mesa0 libgl1-mesa-dri) or set MUJOCO_GL"
    )
    return [Rendered(None, why) for _ in requests]


# -- the child process: everything below runs with MUJOCO_GL set --------------------------


def _camera_facing(renderer, centre, normal, up, distance) -> None:
    """Point the scene's cameras at ``centre`` from ``centre + distance * normal``, ``up`` up."""
    n = normal / np.linalg.norm(normal)
    u = up - (up @ n) * n
    u = u / np.linalg.norm(u)
    for cam in renderer.scene.camera:  # both eyes of the (mono) stereo pair
        cam.pos[:] = centre + distance * n
        cam.forward[:] = -n
        cam.up[:] = u


def _hidden_bodies(model, names=("object", "target")) -> set[int]:
    """Bodies of the object and the goal (and their children): hidden in the hand image."""
    ids = {i for i in range(model.nbody) if model.body(i).name in names}
    return {b for b in range(model.nbody) if any(_under(model, b, i) for i in ids)}


def _under(model, body: int, root: int) -> bool:
    while body > 0:
        if body == root:
            return True
        body = int(model.body_parentid[body])
    return body == root


def _hand_image(req: Mapping[str, Any]) -> dict:
    import mujoco

    hand = get_hand(req["hand"])
    model = hand.load_model()
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, 0) if model.nkey else mujoco.mj_resetData(model, data)
    mujoco.mj_forward(model, data)
    sensors = hand.sensors
    site_of = {s.name: int(model.sensor(s.name).objid[0]) for s in sensors}
    # hand geoms a neutral grey (materials off), the object and goal hidden, only touch sites shown
    hidden = _hidden_bodies(model)
    for g in range(model.ngeom):
        model.geom_matid[g] = -1
        model.geom_rgba[g] = (0.38, 0.38, 0.42, 1.0) if model.geom_bodyid[g] not in hidden else (0, 0, 0, 0)
    model.site_rgba[:, 3] = 0.0
    colors = req["colors"]
    for name, site in site_of.items():
        model.site_rgba[site] = colors.get(name, NO_VALUE_RGBA)
        # sites overlap their pads and each other (the Shadow's left/right pairs): a coloured
        # site a little larger, a grey one a little smaller, so no colour is lost to z-fighting
        model.site_size[site] *= 1.08 if name in colors else 0.96
    # a headlight bright enough for a model that brings no light of its own (a spec hand)
    model.vis.headlight.active = 1
    model.vis.headlight.ambient[:] = np.maximum(model.vis.headlight.ambient, 0.35)
    model.vis.headlight.diffuse[:] = np.maximum(model.vis.headlight.diffuse, 0.55)
    opt = mujoco.MjvOption()
    opt.sitegroup[:] = 1
    pos = np.array([data.site_xpos[site] for site in site_of.values()])
    centre = pos.mean(axis=0)
    # the palm's normal: the sites' least spread axis, pointing to where the object rests
    # (else to the front pads' side); up: from the palm towards the fingertips
    _, _, vt = np.linalg.svd(pos - centre)
    normal = vt[2]
    obj = [i for i in range(model.nbody) if model.body(i).name == "object"]
    toward = data.xpos[obj[0]] - centre if obj else _front_side(sensors, site_of, data) - centre
    if normal @ toward < 0:
        normal = -normal
    tips = [site_of[s.name] for s in sensors if s.is_fingertip]
    up = (data.site_xpos[tips].mean(axis=0) - centre) if tips else vt[0]
    size = int(req["size"])
    with mujoco.Renderer(model, size, size) as r:
        r.update_scene(data, scene_option=opt)
        extent = float(np.max(np.linalg.norm(pos - centre, axis=1)))
        _camera_facing(r, centre, normal, up, distance=3.2 * extent)
        img = r.render()
    out = Path(req["out"])
    out.parent.mkdir(parents=True, exist_ok=True)
    Image.fromarray(img).save(out)
    return {"path": str(out), "info": {"pixel_std": float(img.std()), "sensors": len(site_of)}}


def _front_side(sensors, site_of, data):

    front = [site_of[s.name] for s in sensors if s.face is not Face.BACK]
    return np.asarray(data.site_xpos[front]).mean(axis=0)


def _rollout(req: Mapping[str, Any]) -> dict:

    policy = Policy.from_file(req["policy"])
    task = req.get("task") or policy.task
    hand = task_hand(task)
    want = resolve(req["config"], hand=hand)
    if isinstance(env_config(policy.spec), ConditionedConfig):
        config = ConditionedConfig.fixed(spec_config(policy.spec), want)
    else:
        config = spec_config(policy.spec)
        if config.channel_names != want.channel_names:
            return {"reason": f"run {policy.key} was trained with {config.name}, not {want.name}"}
    env = make_env(
        task,
        config,
        touch=policy.touch,
        max_episode_steps=policy.max_episode_steps,
        render_mode="rgb_array",
    )
    size, every = int(req["size"]), max(1, int(req["every"]))
    frames, success, steps = [], 0.0, 0
    try:
        obs, _ = env.reset(seed=int(req["seed"]))
        frames.append(env.render())
        done = False
        while not done:
            action, _ = policy.predict(obs, deterministic=True)
            obs, _, terminated, truncated, info = env.step(action)
            steps += 1
            success = float(info.get("is_success", 0.0))
            done = terminated or truncated
            if steps % every == 0 or done:
                frames.append(env.render())
    finally:
        env.close()
    images = [Image.fromarray(f).resize((size, size), Image.Resampling.LANCZOS) for f in frames]
    distinct = len({np.asarray(im).tobytes() for im in images})
    out = Path(req["out"])
    out.parent.mkdir(parents=True, exist_ok=True)
    step_ms = 1000.0 * float(env.unwrapped.dt) * every
    images[0].save(
        out, save_all=True, append_images=images[1:], duration=int(round(step_ms)), loop=0, quality=70
    )
    return {
        "path": str(out),
        "info": {
            "frames": len(images),
            "distinct_frames": distinct,
            "success": success,
            "steps": steps,
            "task": task,
            "config": want.name,
            "seed": int(req["seed"]),
            "frame_ms": step_ms,
        },
    }


def _child(stdin: str) -> dict:
    import mujoco

    requests = json.loads(stdin)
    try:  # the OpenGL platform works here, or the parent tries the next one
        with mujoco.Renderer(mujoco.MjModel.from_xml_string("<mujoco/>"), 8, 8) as r:
            r.render()
    except Exception as e:  # noqa: BLE001 - whatever MuJoCo's GL layer raises, it is reported
        return {"error": f"{GL_FAILURE} {type(e).__name__}: {e}"}
    results = []
    for req in requests:
        try:
            if req.get("spec"):  # a spec hand: registered in this process too
                load_hand_spec(req["spec"])
            results.append(_hand_image(req) if req["kind"] == "hand" else _rollout(req))
        except Exception as e:  # noqa: BLE001 - one picture's failure is its own line
            results.append({"reason": f"{type(e).__name__}: {e}"})
    return {"results": results}


if __name__ == "__main__":
    print(json.dumps(_child(sys.stdin.read())))
