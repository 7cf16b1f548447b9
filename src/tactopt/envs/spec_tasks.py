"""The cube task of a hand from a hand spec: ``<hand>-cube``, registered at run time.

A hand spec (:mod:`tactopt.hands.spec`) with ``object = "cube"`` and ``goal = "orientation"``
gets the Allegro and LEAP hands' task (:mod:`tactopt.envs.cube`: rotate the cube about z,
100 steps of 0.04 s, success within 0.1 rad) on its own model, once
:func:`register_cube_task` has added it to :data:`tactopt.envs.TASKS` and Gymnasium's
registry (``Tactopt<Hand>Cube_{Boolean,Continuous}TouchSensors-v1``). A task given as
``myhand.toml`` does that (:func:`task_name`, which :func:`tactopt.runner.make_spec` calls, so
``tactopt train --task myhand.toml`` and ``tactopt.train("myhand.toml", ...)`` both work). The
model must hold the cube the way the packaged models do: a free
body ``object`` with joint ``object:joint`` and a geom ``object``, and one actuator per joint.

The task is registered in the process that loaded the spec. A run of it carries the spec's
content hash in its key (``params["hand_spec"]``, :attr:`tactopt.hands.Hand.digest`); the
spec files travel to pool and Ray workers in :attr:`tactopt.runner.RunOptions.hand_specs`
(every spec hand of the submitting process by default), and a worker registers the one whose
hash matches before it builds the env (:func:`ensure_spec_task`); ``tactopt evaluate
--hand-spec FILE`` registers it from the file it names, checked the same way
(:func:`load_spec_task`).
"""

from __future__ import annotations

import logging
from collections.abc import Iterable, Mapping
from pathlib import Path

import gymnasium as gym

from tactopt.envs.cube import EPISODE_STEPS
from tactopt.envs.tasks import TASKS, Task
from tactopt.errors import InputError
from tactopt.hands import Hand, HandError, get_hand, register_hand, touch_sensor_names
from tactopt.hands.spec import load_hand_spec

log = logging.getLogger(__name__)


def _stem(name: str) -> str:
    """``my-gripper`` -> ``TactoptMyGripperSpecCube`` (never a packaged hand's stem)."""
    return "Tactopt" + "".join(p.capitalize() for p in name.replace("_", "-").split("-")) + "SpecCube"


def _check_cube_model(h: Hand) -> None:
    """The cube env's needs, each a :class:`HandError` naming the hand and the missing entry."""
    import mujoco

    m = h.load_model()
    where = f"hand {h.name!r} ({h.source or h.model_path})"
    for kind, name in ((mujoco.mjtObj.mjOBJ_BODY, "object"), (mujoco.mjtObj.mjOBJ_GEOM, "object")):
        if mujoco.mj_name2id(m, kind, name) < 0:
            raise HandError(
                f"{where}: the cube task needs a {kind.name[6:].lower()} named {name!r} in the model"
            )
    j = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, "object:joint")
    if j < 0 or m.jnt_type[j] != mujoco.mjtJoint.mjJNT_FREE:
        raise HandError(
            f"{where}: the cube task needs a free joint named 'object:joint' on the body 'object'"
        )
    hinges = sum(1 for k in range(m.njnt) if m.jnt_type[k] != mujoco.mjtJoint.mjJNT_FREE)
    if m.nu != hinges:
        raise HandError(
            f"{where}: the cube task needs one actuator per joint ({hinges} joints, {m.nu} actuators)"
        )
    if not touch_sensor_names(m):
        raise HandError(f"{where}: the model has no <touch> sensor")


def task_name(task: str) -> str:
    """A task's name, where ``task`` may also be a hand spec file ``NAME.toml``: its hand is
    loaded and its cube task registered (:func:`register_cube_task`), and that task's name
    returned. Any other text is returned as it is (:func:`tactopt.envs.resolve_task` checks it)."""
    if str(task).lower().endswith(".toml"):
        return register_cube_task(load_hand_spec(task)).name
    return task


def register_cube_task(hand: str | Hand) -> Task:
    """Register ``<hand>-cube`` for a hand spec's hand and return its :class:`Task`.

    Parameters
    ----------
    hand : a registered hand (:func:`tactopt.hands.spec.load_hand_spec` registers a spec's).

    Returns
    -------
    Task
        The task (also in :data:`tactopt.envs.TASKS`); the packaged hands' own task for
        ``allegro`` and ``leap``. Registering again replaces the earlier registration.

    Raises
    ------
    HandError
        The Shadow Hand, a hand whose object or goal is not the cube's, a model lacking what
        the cube env needs, or a task of that name that belongs to another hand.
    """
    h = get_hand(hand)
    if h.name == "shadow":
        raise HandError("the Shadow Hand's tasks are built in (see `tactopt tasks`)")
    if h.source is None:  # a packaged hand: its task is built in
        own = next((t for t in TASKS.values() if t.hand == h.name), None)
        if own is None:
            raise HandError(f"hand {h.name!r} has no task and no hand spec to build one from")
        return own
    if (h.object, h.goal) != ("cube", "orientation"):
        raise HandError(f"hand {h.name!r}: the cube task needs object = 'cube' and goal = 'orientation'")
    name = f"{h.name}-cube"
    if name in TASKS and TASKS[name].hand != h.name:
        raise HandError(f"task {name!r} already exists for hand {TASKS[name].hand!r}")
    _check_cube_model(h)
    stem = _stem(h.name)
    for touch, mode in (("Boolean", "boolean"), ("Continuous", "sensordata")):
        env_id = f"{stem}_{touch}TouchSensors-v1"
        gym.registry.pop(env_id, None)  # a spec loaded again replaces its earlier model
        gym.register(
            id=env_id,
            entry_point="tactopt.envs.cube:CubeEnv",
            kwargs={"model_path": str(h.model_path), "touch_get_obs": mode},
            max_episode_steps=EPISODE_STEPS,
        )
    task = Task(name, stem, f"{h.name}: rotate a cube about z (hand spec {h.source})", hand=h.name)
    TASKS[name] = task
    return task


def spec_task_loaded(task: str, params: Mapping) -> bool:
    """Whether a run's task can be built here: not a spec hand's, or its hand (with the run's
    hash, ``params["hand_spec"]``) and task are registered in this process."""
    digest = params.get("hand_spec")
    if digest is None:
        return True
    try:
        have = get_hand(params.get("hand"))
    except InputError:
        return False
    return have.digest == digest and task in TASKS


def _register(h: Hand) -> None:
    """A spec hand matched to a run: it and its cube task registered here."""
    register_hand(h, replace=True)
    register_cube_task(h)


def load_spec_task(task: str, params: Mapping, file: str | Path) -> None:
    """Register a run's spec hand and task from ``file``, the hand spec it was trained on.

    ``tactopt evaluate --hand-spec`` in a process that did not train the run.

    Parameters
    ----------
    task : the run's task (``<hand>-cube``).
    params : the run spec's params, with ``hand`` and ``hand_spec`` (its hash).
    file : the hand spec file.

    Raises
    ------
    HandError
        ``file`` does not load, or its content hash (spec and model) is not the run's: the
        message names the file and both hands and hashes.
    """
    h = load_hand_spec(file, register=False)
    digest, name = str(params.get("hand_spec")), params.get("hand")
    if h.digest != digest:
        raise HandError(
            f"hand spec {str(file)!r} (hand {h.name!r}, sha256 {h.digest[:12]}) does not match the"
            f" run's (task {task!r}, hand {name!r}, sha256 {digest[:12]}): another hand, or the spec"
            " or its model edited since the run was trained"
        )
    _register(h)


def ensure_spec_task(task: str, params: Mapping, files: Iterable[str] = ()) -> None:
    """Make a run's spec-hand task available here: register the spec file whose hash matches.

    Parameters
    ----------
    task : the run's task (``<hand>-cube``).
    params : the run spec's params; a spec hand's run has ``hand`` (its name) and
        ``hand_spec`` (its :attr:`~tactopt.hands.Hand.digest`). Other runs: nothing to do.
    files : hand spec files to look in (:attr:`tactopt.runner.RunOptions.hand_specs`).

    Raises
    ------
    HandError
        No file gives the hand with that hash (missing, changed since the run was
        submitted, or not passed): the message names the run's hand, the hash and the files.
    """
    digest = params.get("hand_spec")
    if spec_task_loaded(task, params):
        return
    name = params.get("hand")
    tried = []
    for f in dict.fromkeys(str(f) for f in files):
        try:
            h = load_hand_spec(f, register=False)
        except HandError as e:  # a spec that no longer loads cannot be the one; try the others
            log.warning("%s", e)
            tried.append(f"{f} (does not load)")
            continue
        if h.name == name and h.digest == digest:
            _register(h)
            return
        tried.append(f"{f} (hand {h.name!r}, sha256 {h.digest[:12]})")
    raise HandError(
        f"task {task!r}: hand spec {name!r} with sha256 {str(digest)[:12]} is not loaded in this"
        f" process and none of the hand spec files given matches ({'; '.join(tried) or 'none given'});"
        " pass the spec file the run was submitted with (RunOptions.hand_specs)"
    )
