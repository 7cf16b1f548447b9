"""`tactopt predict`: JSON round trip against the library, and one error line, exit 2, on bad input."""

import json

import pytest

from tactopt.analysis.designs import plackett_burman
from tactopt.analysis.landscape import SyntheticLandscape
from tactopt.analysis.predict import predict_configs
from tactopt.cli import main
from tactopt.configs import mask_to_config


@pytest.fixture(scope="module")
def runs_csv(tmp_path_factory):
    land = SyntheticLandscape(seed=3)
    f = tmp_path_factory.mktemp("predict") / "runs.csv"
    lines = ["config,seed,success"]
    for m in plackett_burman(24):
        name = mask_to_config(m).name
        for s in (0, 1):
            y = land.simulate(name, m, int(m.sum()), "block", s, n_epochs=100)["final_success"]
            lines.append(f'"{name}",{s},{y!r}')
    f.write_text("\n".join(lines) + "\n")
    return f


def run(capsys, *args):
    rc = main(list(args))
    cap = capsys.readouterr()
    return rc, cap.out, cap.err


CONFIGS = ["A21[Thumb2,Ring2]", "A0", "1" * 21]


def test_json_round_trip(capsys, runs_csv):
    rc, out, _ = run(capsys, "predict", "--runs", str(runs_csv), *CONFIGS, "--format", "json")
    assert rc == 0
    data = json.loads(out)
    assert [d["config"] for d in data] == ["A21[Thumb2,Ring2]", "A0", "A21"]
    assert data == [p.to_dict() for p in predict_configs(runs_csv, CONFIGS)]
    assert all(d["lo"] <= d["mean"] <= d["hi"] and d["model"] == "lasso" for d in data)


def test_table_and_gp(capsys, runs_csv):
    rc, out, _ = run(capsys, "predict", "--runs", str(runs_csv), "A21", "--model", "gp")
    assert rc == 0 and "A21" in out and "gp" in out


@pytest.mark.parametrize(
    "args, offender",
    [
        (["A21[Nope9]"], "Nope9"),
        (["A92"], "A92"),
        (["0101"], "0101"),
    ],
)
def test_bad_config(capsys, runs_csv, args, offender):
    rc, out, err = run(capsys, "predict", "--runs", str(runs_csv), *args)
    lines = err.strip().splitlines()
    assert rc == 2 and out == "" and len(lines) == 1
    assert lines[0].startswith("error:") and offender in lines[0]


@pytest.mark.parametrize("text", ["", "config,success\n"])
def test_empty_or_missing_csv(capsys, tmp_path, text):
    f = tmp_path / "runs.csv"
    f.write_text(text)
    for path in (f, tmp_path / "missing.csv"):
        rc, out, err = run(capsys, "predict", "--runs", str(path), "A21")
        lines = err.strip().splitlines()
        assert rc == 2 and out == "" and len(lines) == 1 and lines[0].startswith("error:")
        assert str(path.name) in lines[0]
