"""`--stepper` on `train` and `run` (issue 27): an unknown stepper, and the Warp stepper where
MuJoCo Warp is not installed, are one error line naming the option and the fix; nothing is
written (the check is in ``RunOptions``, before a run is claimed)."""

from __future__ import annotations

import importlib.util

import pytest

import tactopt.runner.options as run_options

PLAN = 'tasks = ["block-rotate-z"]\nconfigs = ["A0"]\nseeds = [0]\nbudget = "smoke"\n'


@pytest.mark.parametrize(
    "argv, offender",
    [
        (["train", "--budget", "smoke", "--stepper", "physx"], "'physx'"),
        (["run", "plan.toml", "--stepper", "physx"], "'physx'"),
        (["run", "plan.toml", "--executor", "batched", "--stepper", "gym"], "stepper='batched' or 'warp'"),
    ],
)
def test_a_stepper_that_does_not_exist_or_fit_is_one_error_line(argv, offender, bad_input):
    bad_input(argv, {"plan.toml": PLAN}, offender)


@pytest.mark.parametrize("argv", [["train", "--budget", "smoke"], ["run", "plan.toml"]])
def test_warp_without_mujoco_warp_names_the_fix(argv, bad_input, monkeypatch):
    real = importlib.util.find_spec
    monkeypatch.setattr(
        run_options.importlib.util,
        "find_spec",
        lambda name, *a: None if name == "mujoco_warp" else real(name, *a),
    )
    bad_input([*argv, "--stepper", "warp"], {"plan.toml": PLAN}, "pip install 'tactopt[warp]'")
