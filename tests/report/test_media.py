"""The report's rendered hand and rollouts (tactopt.report.media), on MuJoCo's offscreen renderer.

Every test here renders for real (EGL or OSMesa in a child process). Where this machine
cannot render, the tests skip with the renderer's own reason, and one test checks that the
reason is what the report would print instead of a picture.
"""

from __future__ import annotations

import os

import numpy as np
import pytest
from PIL import Image

from tactopt.hands import get_hand
from tactopt.report import media as M

RED = (1.0, 0.0, 0.0, 1.0)


def _tiny_hand_module():
    """tests/hands/conftest.py: the tiny two-fingered hand's MJCF and spec, written there."""
    import importlib.util
    from pathlib import Path

    path = Path(__file__).resolve().parents[1] / "hands" / "conftest.py"
    spec = importlib.util.spec_from_file_location("tiny_hand_conftest", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.fixture
def tiny_spec(tmp_path):
    mod = _tiny_hand_module()
    (tmp_path / "tiny.xml").write_text(mod.tiny_hand_xml())
    (tmp_path / "tiny.toml").write_text(mod.SPEC)
    return tmp_path / "tiny.toml"


@pytest.fixture
def conditioned_policy(smoke_conditioned_policy):
    return smoke_conditioned_policy


def _render_or_skip(reqs):
    out = M.render(reqs)
    if not out[0].ok and "cannot render offscreen" in (out[0].reason or ""):
        if os.environ.get("TACTOPT_REQUIRE_RENDER"):  # CI: .ci/run installs Mesa's EGL via make
            pytest.fail(f"no offscreen rendering: {out[0].reason}")
        pytest.skip(f"no offscreen rendering here: {out[0].reason}")
    return out


def _red_pixels(path) -> int:
    a = np.asarray(Image.open(path).convert("RGB")).astype(int)
    return int(((a[..., 0] > 150) & (a[..., 1] < 60) & (a[..., 2] < 60)).sum())


@pytest.mark.parametrize("hand", ["shadow", "allegro", "leap"])
def test_hand_image_shows_the_coloured_sites(hand, tmp_path):
    names = [s.name for s in get_hand(hand).sensors]
    red, grey = _render_or_skip(
        [
            M.hand_request(hand, {n: RED for n in names}, tmp_path / "red.png"),
            M.hand_request(hand, {}, tmp_path / "grey.png"),
        ]
    )
    assert red.ok and grey.ok, (red.reason, grey.reason)
    assert red.info["sensors"] == len(names)
    # not blank, and the sites' colour is what the request said (none red without a colour)
    assert red.info["pixel_std"] > 10 and grey.info["pixel_std"] > 10
    assert _red_pixels(red.path) > 500, "the red sites are not visible from the palm side"
    assert _red_pixels(grey.path) == 0


def test_spec_hand_image(tiny_spec, tmp_path):
    from tactopt.hands.spec import load_hand_spec

    hand = load_hand_spec(tiny_spec)
    names = [s.name for s in hand.sensors]
    (r,) = _render_or_skip(
        [M.hand_request(hand.name, {n: RED for n in names}, tmp_path / "t.png", spec=tiny_spec)]
    )
    assert r.ok, r.reason
    assert r.info["sensors"] == len(names) and _red_pixels(r.path) > 50


def test_rollout_is_an_animation_whose_frames_differ(conditioned_policy, tmp_path):
    reqs = [M.rollout_request(conditioned_policy, cfg, 0, tmp_path / f"{cfg}.webp") for cfg in ("A21", "A0")]
    a21, a0 = _render_or_skip(reqs)
    assert a21.ok and a0.ok, (a21.reason, a0.reason)
    for r in (a21, a0):
        with Image.open(r.path) as im:
            assert getattr(im, "n_frames", 1) == r.info["frames"] >= 2
            im.seek(0)
            first = np.asarray(im.convert("RGB")).copy()
            im.seek(im.n_frames - 1)
            last = np.asarray(im.convert("RGB"))
        assert not np.array_equal(first, last), "the episode's frames do not change"
        assert r.info["distinct_frames"] >= 2 and r.info["steps"] >= 1
    assert (a21.info["config"], a0.info["config"]) == ("A21", "A0")


def test_rollout_of_a_configuration_the_run_was_not_trained_with(conditioned_policy, tmp_path):
    (r,) = _render_or_skip([M.rollout_request(conditioned_policy, "A92", 0, tmp_path / "x.webp")])
    assert not r.ok and "A92" in r.reason and not (tmp_path / "x.webp").exists()


def test_no_renderer_gives_a_reason_not_a_crash(monkeypatch, tmp_path):
    monkeypatch.setenv("MUJOCO_GL", "no-such-platform")
    (r,) = M.render([M.hand_request("allegro", {}, tmp_path / "a.png")])
    assert not r.ok and not (tmp_path / "a.png").exists()
    assert "cannot render offscreen" in r.reason and "MUJOCO_GL=no-such-platform" in r.reason
