import json

import numpy as np
import pytest

from tactopt import configs as C
from tactopt.sensors import Face, shadow_hand_sensors


def test_builtin_channel_counts():
    assert {n: C.builtin(n).n_channels for n in C.BUILTIN_NAMES} == {
        "A92": 92,
        "A62": 62,
        "A39": 39,
        "A29": 29,
        "A21": 21,
        "A0": 0,
    }


def test_a62_drops_exactly_the_dorsal_sensors():
    s = shadow_hand_sensors()
    a62 = set(C.builtin("A62").sensor_names)
    back = {x.name for x in s if x.face is Face.BACK}
    assert a62 == set(s.names) - back


def test_a39_merges_front_per_phalanx():
    a39 = C.builtin("A39")
    assert a39.channel("Thumb1").sensors == (
        "robot0:TS_thproximal_front_left",
        "robot0:TS_thproximal_front_right",
    )
    assert set(a39.channel("Fore1").sensors) == {
        f"robot0:TS_ffproximal_front_{a}_{b}" for a in ("left", "right") for b in ("bottom", "top")
    }
    assert len(a39.sensor_names) == 62  # a partition of A62's sensors
    assert set(a39.sensor_names) == set(C.builtin("A62").sensor_names)


def test_a29_keeps_only_fingertip_spheres():
    a29 = set(C.builtin("A29").sensor_names)
    joints = {x.name for x in shadow_hand_sensors() if x.face is Face.JOINT}
    assert a29 & joints == {f"robot0:TS_{c}tip_tip" for c in ("th", "ff", "mf", "rf", "lf")}
    assert len(a29) == 52


def test_a21_channels_and_partition():
    a21 = C.builtin("A21")
    assert tuple(a21.channel_names) == C.A21_CHANNELS
    assert a21.channel_names[:4] == ["Thumb1", "Thumb2", "Thumb3", "Thumb4"]
    assert a21.channel("Mid3").sensors == ("robot0:TS_mftip_front_left", "robot0:TS_mftip_front_right")
    assert a21.channel("Little4").sensors == ("robot0:TS_lftip_tip",)
    palm = a21.channel("Palm").sensors
    assert len(palm) == 9 and "robot0:TS_lfmetacarpal_front" in palm
    # A21 is a partition of A29's sensors (palm merged)
    assert sorted(a21.sensor_names) == sorted(C.builtin("A29").sensor_names)
    # each channel's raw sensors are disjoint
    assert len(set(a21.sensor_names)) == len(a21.sensor_names)


@pytest.mark.parametrize("seed", range(5))
def test_mask_round_trips(seed):
    rng = np.random.default_rng(seed)
    m = rng.random(21) < 0.5
    cfg = C.mask_to_config(m)
    assert np.array_equal(C.config_to_mask(cfg), m)
    s = C.mask_to_string(m)
    assert C.resolve(s).name == cfg.name
    assert C.resolve(cfg.name).name == cfg.name
    assert np.array_equal(C.parse_mask(C.mask_to_int(m)), m)


def test_subset_canonical_form():
    a = C.resolve("A21[Ring2, Thumb2]")
    b = C.resolve("A21[Thumb2,Ring2]")
    assert a.name == b.name == "A21[Thumb2,Ring2]"
    assert C.mask_to_string(C.config_to_mask(a)) == "010000000000010000000"
    assert C.resolve("A21[]").name == "A0"
    assert C.resolve("1" * 21).name == "A21"
    assert C.resolve("A39[Thumb1,ThumbJ1]").n_channels == 2


def test_touch_matrix_rows_match_channels():
    a21 = C.builtin("A21")
    m = a21.touch_matrix()
    assert m.shape == (21, 92)
    assert m.sum() == 52
    assert m.sum(axis=0).max() == 1  # no sensor in two channels


@pytest.mark.parametrize(
    "spec, message",
    [
        ("A21[Thumb9]", "unknown channel 'Thumb9'"),
        ("A21[Thumb1,Thumb1]", "listed twice"),
        ("A77", "cannot read configuration"),
        ("A77[Thumb1]", "unknown base configuration 'A77'"),
        ("0101", "mask '0101' has 4 characters, a mask has 21"),
        ("0" * 20 + "2", "has '2' at position 21"),
        ("A21[Thumb2,,Ring2]", "empty channel name"),
        ("missing.toml", "does not exist"),
    ],
)
def test_bad_specs_name_the_problem(spec, message):
    with pytest.raises(C.ConfigError, match=message.replace("[", r"\[")):
        C.resolve(spec)


def test_bad_masks():
    with pytest.raises(C.ConfigError, match="has 'x' at position 3"):
        C.parse_mask("01x" + "0" * 18)
    with pytest.raises(C.ConfigError, match="has 22 characters"):
        C.parse_mask("0" * 22)
    with pytest.raises(C.ConfigError, match="out of range"):
        C.parse_mask(2**21)


def test_toml_and_json_files(tmp_path):
    p = tmp_path / "tips.toml"
    p.write_text('name = "tips"\n[[channels]]\nname = "T"\nsensors = ["thtip_tip", "robot0:TS_fftip_tip"]\n')
    c = C.resolve(str(p))
    assert c.name == "tips" and c.channel("T").sensors == ("robot0:TS_thtip_tip", "robot0:TS_fftip_tip")
    q = tmp_path / "sub.json"
    q.write_text(json.dumps({"name": "sub", "base": "A21", "channels": ["Ring2", "Thumb2"]}))
    assert C.resolve(str(q)).channel_names == ["Thumb2", "Ring2"]


@pytest.mark.parametrize(
    "body, message",
    [
        ('name="x"\n[[channels]]\nname="A"\nsensors=["nope"]\n', "unknown sensor 'nope'"),
        ('name="x"\n[[channels]]\nname="A"\nsensors=[]\n', "channel 'A' has no sensors"),
        (
            'name="x"\n[[channels]]\nname="A"\nsensors=["thtip_tip"]\n[[channels]]\nname="A"\nsensors=["fftip_tip"]\n',
            "duplicated channel 'A'",
        ),
        (
            'name="x"\n[[channels]]\nname="A"\nsensors=["thtip_tip"]\n[[channels]]\nname="B"\nsensors=["thtip_tip"]\n',
            "is in two channels, 'A' and 'B'",
        ),
        ("name = \n", "malformed"),
        ('name="x"\nchannels="Thumb1"\n', "'channels' must be a list"),
        ('name="x"\ncolour="red"\nchannels=[]\n', "unknown key"),
    ],
)
def test_bad_files_name_the_offending_entry(tmp_path, body, message):
    p = tmp_path / "bad.toml"
    p.write_text(body)
    with pytest.raises(C.ConfigError, match=message):
        C.resolve(str(p))
