import json
import subprocess
import sys

import pytest

from tactopt.cli import main


def run(capsys, *args):
    rc = main(list(args))
    cap = capsys.readouterr()
    return rc, cap.out, cap.err


def test_sensors_json(capsys):
    rc, out, _ = run(capsys, "sensors", "--format", "json")
    data = json.loads(out)
    assert rc == 0 and len(data) == 92
    first = data[0]
    assert set(first) >= {"name", "finger", "segment", "face", "category", "obs_index", "position"}
    assert sum(d["category"] == "Knuckles-Back" for d in data) == 30


def test_configs_show_a21_json(capsys):
    rc, out, _ = run(capsys, "configs", "show", "A21", "--format", "json")
    data = json.loads(out)
    assert rc == 0 and data["name"] == "A21"
    names = [c["name"] for c in data["channels"]]
    assert names == [f"{f}{k}" for f in ("Thumb", "Fore", "Mid", "Ring", "Little") for k in (1, 2, 3, 4)] + [
        "Palm"
    ]
    thumb1 = data["channels"][0]["sensors"]
    assert thumb1 == ["robot0:TS_thproximal_front_left", "robot0:TS_thproximal_front_right"]
    assert len(data["channels"][-1]["sensors"]) == 9


def test_configs_show_subset_and_list(capsys):
    rc, out, _ = run(capsys, "configs", "show", "A21[Ring2,Thumb2]", "--format", "json")
    assert rc == 0 and json.loads(out)["name"] == "A21[Thumb2,Ring2]"
    rc, out, _ = run(capsys, "configs", "list")
    assert rc == 0 and "A39" in out and "A0" in out


@pytest.mark.parametrize(
    "args, message",
    [
        (["configs", "show", "A21[Thumb9]"], "unknown channel 'Thumb9'"),
        (["configs", "show", "nope.toml"], "does not exist"),
    ],
)
def test_bad_input_exits_2_with_message(capsys, args, message):
    rc, out, err = run(capsys, *args)
    assert rc == 2 and out == ""
    assert "error:" in err and message in err


def test_console_script_exit_code_and_help():
    r = subprocess.run(
        [sys.executable, "-m", "tactopt.cli", "configs", "show", "A21[Bogus]"], capture_output=True, text=True
    )
    assert r.returncode == 2 and "unknown channel 'Bogus'" in r.stderr
    r = subprocess.run([sys.executable, "-m", "tactopt.cli", "--help"], capture_output=True, text=True)
    assert r.returncode == 0 and "configs" in r.stdout
