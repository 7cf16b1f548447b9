"""A user's MJCF hand through a TOML hand spec, end to end: sensors, configs, CLI, the cube env."""

from __future__ import annotations

import json

import mujoco
import numpy as np
import pytest

from tactopt.cli import main
from tactopt.configs import resolve
from tactopt.envs.cube import CubeEnv
from tactopt.envs.wrappers import ConfiguredTouchObservation
from tactopt.hands import get_hand
from tactopt.hands.spec import HandSpecError, load_hand_spec
from tactopt.sensors import Face, Finger

NON_TOUCH, N_TOUCH = 25, 10  # the tiny hand of conftest.py


def test_spec_gives_a_registered_hand(tiny_hand, tiny_dir):
    assert get_hand("tiny") is tiny_hand
    assert tiny_hand.source == str(tiny_dir / "tiny.toml") and tiny_hand.object == "cube"
    assert tiny_hand.fingers == (Finger.THUMB, Finger.INDEX)
    assert len(tiny_hand.sensors) == N_TOUCH and tiny_hand.obs_layout.non_touch == NON_TOUCH
    assert tiny_hand.config_names == ("A9", "A0")
    # positions are in the palm body's frame: the two palm sites sit at x = -/+ 0.02 m
    xs = sorted(x.position[0] for x in tiny_hand.sensors.select(face=Face.PALM))
    np.testing.assert_allclose(xs, [-0.02, 0.02], atol=1e-9)


def test_explicit_sensor_table_and_pattern(tiny_dir, make_tiny_xml):
    names = {"thumb_tip": "nail_t", "index_tip": "nail_i", "palm_0": "plate_a", "palm_1": "plate_b"}
    (tiny_dir / "odd.xml").write_text(make_tiny_xml(names))
    (tiny_dir / "odd.toml").write_text(
        'name = "odd"\nmodel = "odd.xml"\nobject = "cube"\ngoal = "orientation"\n'
        "pattern = '^touch_(?P<finger>thumb|index)_(?P<segment>proximal|middle|distal)$'\n"
        '[sensors]\nnail_t = { finger = "thumb", segment = "tip" }\n'
        'nail_i = { finger = "index", segment = "tip" }\nplate_a = "palm"\nplate_b = "palm"\n'
    )
    h = load_hand_spec(tiny_dir / "odd.toml")
    assert dict(h.base_channels)["Thumb4"] == ("nail_t",)
    assert dict(h.base_channels)["Palm"] == ("plate_a", "plate_b")
    assert h.n_channels == 9


def test_a_spec_that_misses_a_touch_sensor_is_refused_and_not_registered(tiny_dir, make_tiny_xml):
    (tiny_dir / "miss.xml").write_text(make_tiny_xml({"palm_1": "plate"}))
    (tiny_dir / "miss.toml").write_text(
        'name = "miss"\nmodel = "miss.xml"\nobject = "cube"\ngoal = "orientation"\n'
    )
    with pytest.raises(HandSpecError, match="'plate'"):
        load_hand_spec(tiny_dir / "miss.toml")
    with pytest.raises(Exception, match="unknown hand 'miss'"):
        get_hand("miss")  # a spec that fails is not registered


def test_cli_lists_and_shows_the_spec_hand(tiny_dir, monkeypatch, capsys):
    monkeypatch.chdir(tiny_dir)
    assert main(["hands", "--spec", "tiny.toml", "--format", "json"]) == 0
    rows = {r["name"]: r for r in json.loads(capsys.readouterr().out)}
    assert {"shadow", "allegro", "leap", "tiny"} <= set(rows)
    assert (rows["tiny"]["touch_sensors"], rows["tiny"]["channels"]) == (N_TOUCH, 9)
    assert (rows["allegro"]["touch_sensors"], rows["allegro"]["channels"]) == (17, 17)
    assert rows["shadow"]["configs"] == ["A92", "A62", "A39", "A29", "A21", "A0"]
    assert main(["sensors", "--hand", "tiny.toml", "--format", "json"]) == 0
    sensors = json.loads(capsys.readouterr().out)
    assert [s["obs_index"] for s in sensors] == list(range(NON_TOUCH, NON_TOUCH + N_TOUCH))
    assert main(["configs", "show", "A9[Thumb4,Palm]", "--hand", "tiny.toml", "--format", "json"]) == 0
    shown = json.loads(capsys.readouterr().out)
    assert shown["hand"] == "tiny" and [c["name"] for c in shown["channels"]] == ["Thumb4", "Palm"]
    assert main(["sensors", "--hand", "allegro"]) == 0 and "touch_palm" in capsys.readouterr().out
    assert main(["configs", "list", "--hand", "tiny.toml"]) == 0
    listed = capsys.readouterr().out
    assert "A9" in listed and "9-character" in listed and "A92" not in listed


def test_the_cube_env_runs_the_spec_hand_under_its_configs(tiny_hand, tiny_dir, monkeypatch):
    monkeypatch.chdir(tiny_dir)  # MuJoCo writes MUJOCO_LOG.TXT into the cwd if the sim blows up
    env = CubeEnv(model_path=tiny_dir / "tiny.xml")
    assert env.observation_space["observation"].shape == (NON_TOUCH + N_TOUCH,)
    w = ConfiguredTouchObservation(env, resolve("A9[Thumb4,Index4,Palm]", hand="tiny"))
    obs, _ = w.reset(seed=0)
    assert obs["observation"].shape == (NON_TOUCH + 3,)
    raw = env._get_obs()["observation"]
    np.testing.assert_array_equal(obs["observation"][:NON_TOUCH], raw[:NON_TOUCH])
    touch = raw[NON_TOUCH:]
    names = tiny_hand.sensors.names
    expect = [touch[names.index("touch_thumb_tip")], touch[names.index("touch_index_tip")]]
    expect.append(max(touch[names.index("touch_palm_0")], touch[names.index("touch_palm_1")]))
    np.testing.assert_array_equal(obs["observation"][NON_TOUCH:], expect)
    for _ in range(3):
        obs, reward, *_ = w.step(w.action_space.sample())
    assert obs["observation"].shape == (NON_TOUCH + 3,) and reward in (-1.0, 0.0)
    # stable physics: MuJoCo counts a blow-up (and silently resets the state) in data.warning
    assert env.data.warning[mujoco.mjtWarning.mjWARN_BADQACC].number == 0
    for seed in range(1, 6):
        w.reset(seed=seed)
        assert env.data.warning[mujoco.mjtWarning.mjWARN_BADQACC].number == 0, f"reset seed {seed}"
    # the wrapper's reward is the env's, batched
    g = np.stack([obs["achieved_goal"], obs["desired_goal"]])
    np.testing.assert_array_equal(w.compute_reward(g, g[::-1], None), env.compute_reward(g, g[::-1], None))


def test_train_on_the_spec_hands_cube_task_from_the_cli(tiny_dir, monkeypatch, capsys):
    """`tactopt train --task SPEC.toml`: the spec's hand, its configs, the cube task, a stored run."""
    from tactopt.envs import TASKS
    from tactopt.store import RunState, open_store

    monkeypatch.chdir(tiny_dir)
    argv = ["train", "--task", "tiny.toml", "--config", "A9[Thumb4,Palm]", "--budget", "smoke"]
    argv += ["--store", "s.db", "--env-procs", "1", "--no-tensorboard"]
    assert main(argv) == 0, capsys.readouterr().err
    assert TASKS["tiny-cube"].hand == "tiny"
    (rec,) = open_store(tiny_dir / "s.db").runs()
    assert (rec.spec.task, rec.spec.config, rec.spec.params["hand"]) == (
        "tiny-cube",
        "A9[Thumb4,Palm]",
        "tiny",
    )
    assert rec.state is RunState.COMPLETE and 0.0 <= rec.result["final_success"] <= 1.0
    assert rec.spec.params["n_channels"] == 2


def test_the_library_resolves_a_spec_hands_task_as_the_cli_does(tiny_dir, monkeypatch):
    """`tactopt.train("SPEC.toml", ...)` (issue 25 item 1): the library reads the hand spec, so
    its run is the one `tactopt train --task SPEC.toml` makes, key for key."""
    import tactopt
    from tactopt.runner import RunOptions, make_spec

    monkeypatch.chdir(tiny_dir)
    spec = make_spec("tiny.toml", "A9[Thumb4,Palm]", 0, "smoke")
    assert spec.task == "tiny-cube" and spec.params["hand"] == "tiny"
    rec = tactopt.train(
        "tiny.toml",
        "A9[Thumb4,Palm]",
        0,
        "smoke",
        store="s.db",
        options=RunOptions(env_procs=1, tensorboard=False),
    )
    assert rec.key == spec.key and rec.state.value == "complete"
