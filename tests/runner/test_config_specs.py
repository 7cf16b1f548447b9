"""Run specs carry a configuration that its name cannot rebuild (issue 9): file configs train,
and two different configurations never share a run key; built-in keys stay as they were."""

import pytest

from tactopt import __version__
from tactopt.cli import main
from tactopt.configs import Channel, Config, builtin, is_named, resolve
from tactopt.runner import make_spec, run_specs
from tactopt.store import RunSpec, RunState, open_store
from tactopt.training import get_budget
from tactopt.training.spec import env_config, spec_config

TIPS = """name = "tips"
[[channels]]
name = "Tip"
sensors = ["{}_tip"]
"""


def _write(path, tip="thtip"):
    path.write_text(TIPS.format(tip))
    return path


# Keys computed with the code before specs carried channels (commit f220396). Every key
# also hashes the tactopt version and the learner/budget defaults, so a release that bumps
# those changes them all on purpose; this pins that storing channels did not.
KNOWN_KEYS = {
    "A21": "2d4aa2c8a76d3ef91177",
    "A0": "06fbc56a1bef87dd31c7",
    "A92": "7f09ad3f2224ba5c73ab",
    "A21[Thumb2,Ring2]": "1d0ffed27bde611f2e9c",
    "110000000000000000001": "5aae677f23458104ae2b",  # mask of A21[Thumb1,Thumb2,Palm]
}


@pytest.mark.skipif(__version__ != "0.1.0", reason="keys hash the version; recompute on a release")
@pytest.mark.parametrize("config, key", KNOWN_KEYS.items())
def test_keys_of_builtins_and_subsets_unchanged(config, key):
    spec = make_spec("block", config, 0, "smoke")
    assert "config" not in spec.params
    assert spec.key == key


def test_conditioned_key_unchanged():
    if __version__ != "0.1.0":
        pytest.skip("keys hash the version; recompute on a release")
    assert make_spec("block", "A21", 1, "quick", conditioning="keep-p").key == "1aa02689e3aef5c1d0ac"


def test_is_named():
    assert is_named(builtin("A21")) and is_named(resolve("A21[Ring2,Thumb2]")) and is_named(builtin("A0"))
    a21_tips = resolve("A21[Thumb4]")
    # same channels, another name; and a name that is a built-in's with other channels
    assert not is_named(Config("tips", a21_tips.channels))
    assert not is_named(Config("A21", a21_tips.channels))
    assert not is_named(Config("x.toml", a21_tips.channels))


def test_same_name_same_size_files_get_different_keys(tmp_path):
    (tmp_path / "a").mkdir()
    (tmp_path / "b").mkdir()
    a = _write(tmp_path / "a" / "tips.toml", "thtip")
    b = _write(tmp_path / "b" / "tips.toml", "fftip")
    assert a.stat().st_size == b.stat().st_size
    sa, sb = make_spec("block", str(a), 0, "smoke"), make_spec("block", str(b), 0, "smoke")
    assert sa.config == sb.config == "tips"
    assert sa.key != sb.key
    # the same file twice: the same key (submitting is idempotent)
    assert make_spec("block", str(a), 0, "smoke").key == sa.key
    # the Config comes back from the spec alone, through its JSON form, with the file gone
    a.unlink()
    back = spec_config(RunSpec.from_dict(sa.to_dict()))
    assert back == Config("tips", (Channel("Tip", ("robot0:TS_thtip_tip",)),))
    assert spec_config(sb).sensor_names == ["robot0:TS_fftip_tip"]


def test_file_named_like_a_builtin_does_not_share_its_key(tmp_path):
    p = tmp_path / "fake.toml"
    p.write_text(TIPS.format("thtip").replace('name = "tips"', 'name = "A21"'))
    spec = make_spec("block", str(p), 0, "smoke")
    assert spec.config == "A21" and spec.key != KNOWN_KEYS["A21"]
    assert spec.key != make_spec("block", "A21", 0, "smoke").key
    assert env_config(spec).n_channels == 1


def test_cli_train_with_a_config_file(tmp_path, capsys):
    cfg = _write(tmp_path / "tips.toml")
    store_path = tmp_path / "runs.db"
    rc = main(
        [
            "train",
            "--task",
            "block-rotate-z",
            "--config",
            str(cfg),
            "--seed",
            "0",
            "--budget",
            "smoke",
            "--store",
            str(store_path),
            "--env-procs",
            "1",
            "--no-tensorboard",
        ]
    )
    out = capsys.readouterr().out
    assert rc == 0, out
    (rec,) = open_store(store_path).runs()
    assert rec.state is RunState.COMPLETE and "complete" in out
    assert rec.spec.config == "tips"
    assert rec.spec.params["config"]["channels"] == [{"name": "Tip", "sensors": ["robot0:TS_thtip_tip"]}]


def test_worker_rebuilds_config_without_the_file(tmp_path):
    cfg = _write(tmp_path / "tips.toml", "mftip")
    spec = make_spec("block-rotate-z", str(cfg), 1, get_budget("smoke").with_(epochs=1))
    cfg.unlink()  # the worker must not read it again
    store = open_store(tmp_path / "r.db")
    (rec,) = run_specs([spec], store, executor="inline", progress=False, tensorboard=False, env_procs=1)
    assert rec.state is RunState.COMPLETE, rec.error
    assert spec_config(rec.spec).sensor_names == ["robot0:TS_mftip_tip"]
