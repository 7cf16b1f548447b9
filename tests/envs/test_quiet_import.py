"""Importing tactopt prints nothing: Gymnasium-Robotics' Adroit notice is dropped (issue 28 item 5).

gymnasium-robotics 1.4.2 prints a notice about its Adroit envs' rewards on import, which
concerns no env tactopt uses; every import of it goes through
:func:`tactopt._compat.import_gymnasium_robotics`, which drops that one notice first. A module
that imports gymnasium_robotics directly, before the shim ran, makes this test fail.
"""

import subprocess
import sys

IMPORT_ALL = """
import importlib, pkgutil, tactopt
for m in sorted(m.name for m in pkgutil.walk_packages(tactopt.__path__, "tactopt.")):
    importlib.import_module(m)
    print(m)
"""


def test_no_module_prints_the_adroit_notice():
    # each module first in a fresh process: the one that imports gymnasium_robotics first wins
    r = subprocess.run([sys.executable, "-c", IMPORT_ALL], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr[-3000:]
    modules = r.stdout.split()
    assert "tactopt.envs.cube" in modules and "tactopt.cli" in modules
    assert "Adroit" not in r.stderr, r.stderr
    for first in (
        "tactopt.envs.cube",
        "tactopt.envs.objects",
        "tactopt.envs.reward",
        "tactopt.sensors.shadow",
    ):
        r = subprocess.run([sys.executable, "-c", f"import {first}"], capture_output=True, text=True)
        assert r.returncode == 0 and "Adroit" not in r.stderr, (first, r.stderr[-2000:])


def test_the_cli_prints_no_notice_before_its_error(tmp_path):
    plan = tmp_path / "p.toml"
    plan.write_text('tasks = ["block"]\nconfigs = [["A0"]]\nseeds = [0]\nbudget = "smoke"\n')
    cmd = [sys.executable, "-c", "import sys; from tactopt.cli import main; sys.exit(main(sys.argv[1:]))"]
    r = subprocess.run([*cmd, "run", str(plan)], capture_output=True, text=True, cwd=tmp_path)
    assert r.returncode == 2
    assert r.stderr.startswith("error: plan"), r.stderr  # the first line the user sees is the error
