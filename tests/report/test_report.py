"""The loader, the drawers' SYNTHETIC stamp, and the HTML page (files, sections, browser)."""

from __future__ import annotations

import os
import re
import shutil
import subprocess
from html.parser import HTMLParser
from pathlib import Path

import numpy as np
import pytest

from tactopt.report import (
    ReportError,
    build_report,
    load_report_data,
    pipeline_ids,
)
from tactopt.report import builders as B
from tactopt.report import plots as P
from tactopt.report.html import SECTIONS
from tactopt.store import RunSpec, SQLiteStore

from .conftest import PIPELINE_ID, SEEDS, build_fixture_store

# -- loader ----------------------------------------------------------------------------------


def test_load_report_data_reads_the_typed_result(fixture_store):
    d = load_report_data(fixture_store)
    assert d.pipeline_id == PIPELINE_ID and pipeline_ids(fixture_store) == [PIPELINE_ID]
    assert d.synthetic and d.evaluator == "synthetic" and d.seeds == SEEDS and d.task == "block"
    assert d.tasks == ("block", "egg", "pen")
    assert list(d.stage1["config"]) == ["A92", "A62", "A39", "A29", "A21", "A0"]
    # P is stored as a fraction and shown in percent; mean = mean of the per-seed values
    for r in d.stage1.itertuples():
        assert r.mean == pytest.approx(np.mean(r.per_seed))
    assert d.stage1["normalized"].max() == pytest.approx(100.0)
    assert list(d.designs["label"]) == ["B1", "B2", "B3", "B4", "B5", "C1", "C2", "C3"]
    assert list(d.groups["label"]) == ["D1", "D2", "D3", "D4", "D5", "D6"]
    assert len(d.importance) == 21 and d.importance["ci_low"].notna().all()
    assert set(d.verification["task"]) == {"block", "egg", "pen"}
    assert len(d.stats) == 9
    # the learning curves: 60 epochs x 3 seeds of each of the 6 stage-1 configurations
    assert len(d.epochs) == 6 * 3 * 60 and set(d.epochs["config"]) == set(d.stage1["config"])
    assert d.label_to_config()["D1"] == d.groups.set_index("label").loc["D1", "config"]
    assert d.cross_robot.empty


def test_report_errors_name_what_to_run(tmp_path):
    empty = SQLiteStore(tmp_path / "empty.db")
    with pytest.raises(ValueError, match="no complete runs.*pipeline"):
        build_report(empty, tmp_path / "out")
    st = SQLiteStore(tmp_path / "runs-only.db")
    rec = st.submit(RunSpec("block", "A21", 0, "smoke", evaluator="synthetic"))
    st.claim(rec.key, "t")
    st.complete(rec.key, {"final_success": 0.5, "eval_successes": [0.5] * 50})
    with pytest.raises(ReportError, match="no pipeline result.*run the selection pipeline"):
        build_report(st, tmp_path / "out")
    with pytest.raises(ValueError, match="no pipeline result 'nope'"):
        load_report_data(st, "nope")
    assert not (tmp_path / "out" / "index.html").exists()


# -- SYNTHETIC stamp -------------------------------------------------------------------------


def _all_figures(synthetic: bool):
    lc = B.learning_curve_data(
        __import__("pandas").DataFrame(
            [
                {"config": "A21", "seed": s, "epoch": e, "test_success": 0.1 * e}
                for s in (0, 1)
                for e in range(3)
            ]
        ),
        synthetic=synthetic,
    )
    imp = B.importance_data(
        [{"name": "Ring2", "coef": 0.02}, {"name": "Mid1", "coef": -0.01}], synthetic=synthetic
    )
    return {
        "curves": P.plot_learning_curves(lc),
        "importance": P.plot_importance(imp),
        "hand": P.plot_hand(B.hand_layout_data("A21", imp.as_mapping(), synthetic=synthetic)),
        "matrix": P.plot_config_matrix(
            B.config_matrix_data([{"label": "B1", "config": "A21"}], synthetic=synthetic)
        ),
        "performance": P.plot_performance(
            B.performance_data([{"task": "block", "config": "A92", "mean": 0.5}], synthetic=synthetic)
        ),
        "cross": P.plot_cross_robot(
            B.cross_robot_data(
                [{"robot": "leap", "config": "A21", "successes": [0.5, 0.6]}], synthetic=synthetic
            )
        ),
        "cost": P.plot_cost_gap(B.cost_gap_data([0, 1, 2], [0.0, 0.8, 1.0], synthetic=synthetic)),
    }


@pytest.mark.parametrize("synthetic", [True, False])
def test_every_figure_is_stamped_synthetic_exactly_when_synthetic(synthetic, tmp_path):
    for name, fig in _all_figures(synthetic).items():
        texts = P.figure_texts(fig)
        assert (P.SYNTHETIC_LABEL in texts) is synthetic, name
        png, svg = P.save_figure(fig, tmp_path, name)
        assert png.stat().st_size > 1000
        assert (P.SYNTHETIC_LABEL in svg.read_text()) is synthetic, name


# -- the page --------------------------------------------------------------------------------


class _Imgs(HTMLParser):
    def __init__(self):
        super().__init__()
        self.imgs, self.links, self.ids, self.external = [], [], set(), []

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        if "id" in a:
            self.ids.add(a["id"])
        if tag == "img":
            self.imgs.append(a["src"])
        if tag == "a" and a.get("href", "").startswith("figures/"):
            self.links.append(a["href"])
        if tag in ("link", "script", "img", "iframe") and re.match(
            r"^(https?:)?//", a.get("src", a.get("href", ""))
        ):
            self.external.append(a)


def test_report_contents(report_dir):
    index = report_dir / "index.html"
    page = index.read_text()
    p = _Imgs()
    p.feed(page)
    assert set(SECTIONS) <= p.ids
    assert 'id="synthetic-banner"' in page and "SYNTHETIC EVALUATOR" in page
    # every figure: a PNG that exists, relative, with its SVG next to it
    assert len(p.imgs) >= 7
    # the rendered hand (and any rollout) is embedded in the page itself, its file a link
    embedded = [s for s in p.imgs if s.startswith("data:image/")]
    assert len(embedded) == page.count('<img class="render"') + page.count('<img class="rollout"')
    figures = [s for s in p.imgs if s not in embedded]
    for src in figures + p.links:
        assert not src.startswith(("/", "http")) and (report_dir / src).is_file(), src
    for src in figures:
        assert (report_dir / src).with_suffix(".svg").is_file()
        assert "SYNTHETIC" in (report_dir / src).with_suffix(".svg").read_text()
    assert not p.external and "<link" not in page and "@import" not in page and "url(" not in page
    # the content: Table I, the guide with its recommendation, provenance, the skipped Fig. 7
    from tactopt import __version__

    assert "sig-table" in page and ("p*** &lt; 0.001" in page or "n.s." in page)
    assert 'class="rec"' in page and "recommended" in page
    assert __version__ in page and "wall time" in page and "12.5 s" in page and "smoke" in page
    assert "Skipped: no cross-robot runs" in page
    assert page.count("[SYNTHETIC]") >= 6  # every figure caption


def test_report_of_real_runs_has_no_synthetic_marks(tmp_path):
    st = build_fixture_store(tmp_path / "rl.db", synthetic=False)
    # the fixture's runs are synthetic-evaluator runs; a result labelled "rl" is what we test here
    index = build_report(st, tmp_path / "out")
    page = index.read_text()
    assert 'id="synthetic-banner"' not in page and "[SYNTHETIC]" not in page
    for svg in (tmp_path / "out" / "figures").glob("*.svg"):
        assert "SYNTHETIC" not in svg.read_text(), svg.name


def test_report_is_rebuilt_in_place_without_stale_figures(report_dir, fixture_store):
    figs = report_dir / "figures"
    before = sorted(p.name for p in figs.iterdir())
    (figs / "fig7_cross_robot.png").write_bytes(b"from an earlier build")
    (figs / "notes.txt").write_text("not ours")
    build_report(fixture_store, report_dir, pipeline_id=PIPELINE_ID)
    assert not (figs / "fig7_cross_robot.png").exists()
    (figs / "notes.txt").unlink()
    assert sorted(p.name for p in figs.iterdir()) == before
    assert not (report_dir / ".index.html.tmp").exists()


# -- a real browser --------------------------------------------------------------------------

CHROMIUM_INSTALL = "apt-get update && apt-get install -y chromium"


@pytest.fixture(scope="session")
def chromium():
    from tactopt.report.browser import find_chromium

    path = find_chromium()
    if path is None and os.geteuid() == 0 and shutil.which("apt-get"):
        subprocess.run(
            CHROMIUM_INSTALL,
            shell=True,
            check=False,
            capture_output=True,
            timeout=900,
            env={**os.environ, "DEBIAN_FRONTEND": "noninteractive"},
        )
        path = find_chromium()
    if path is None:
        if os.environ.get("TACTOPT_REQUIRE_BROWSER"):
            pytest.fail(f"no Chromium; install it with: {CHROMIUM_INSTALL}")
        pytest.skip(f"no Chromium; install it with: {CHROMIUM_INSTALL}")
    return path


def test_every_image_loads_in_headless_chromium(report_dir, chromium):
    from tactopt.report.browser import check_images

    res = check_images(report_dir / "index.html", chromium=chromium)
    assert res.total == len(list((report_dir / "figures").glob("*.png")))
    assert res.ok, f"images that did not load: {res.failed}"
    assert "SYNTHETIC" in res.title


def test_browser_check_sees_a_broken_image(report_dir, chromium, tmp_path):
    from tactopt.report.browser import check_images

    broken = tmp_path / "broken"
    shutil.copytree(report_dir, broken)
    victim = sorted((broken / "figures").glob("*.png"))[0]
    victim.unlink()
    res = check_images(broken / "index.html", chromium=chromium)
    assert not res.ok and res.loaded == res.total - 1
    assert res.failed == (f"figures/{victim.name}",)


def test_screenshot(report_dir, chromium, tmp_path):
    from tactopt.report.browser import screenshot

    png = screenshot(
        report_dir / "index.html", tmp_path / "page.png", width=900, height=1400, chromium=chromium
    )
    from matplotlib.image import imread

    img = imread(png)
    assert img.shape[:2] == (1400, 900)
    assert img[..., :3].std() > 0.05  # not a blank page
    Path(png).unlink()


def test_cross_robot_runs_are_drawn(tmp_path):
    st = build_fixture_store(tmp_path / "cross.db")
    groups = st.get_meta("pipeline", PIPELINE_ID)["importance"]["groups"]
    successes = {
        "A21": [0.5, 0.6],
        "A0": [0.4, 0.45],
        groups["D1"]["config"]: [0.55, 0.5],
        groups["D6"]["config"]: [0.3, 0.35],
    }
    for hand in ("allegro", "leap"):
        for cfg, vals in successes.items():
            for seed, v in enumerate(vals):
                rec = st.submit(
                    RunSpec("cube-rotate", cfg, seed, "smoke", evaluator="synthetic", params={"hand": hand})
                )
                st.claim(rec.key, "t")
                st.complete(rec.key, {"final_success": v, "eval_successes": [v] * 50})
    d = load_report_data(st)
    assert set(d.cross_robot["fidelity"]) == {"synthetic"}  # the runs' own evaluator
    cr = B.cross_robot_data(d.cross_robot, synthetic=d.synthetic)
    assert cr.robots == ("allegro", "leap") and cr.configs == ("A21", "A0", "D1", "D6")
    np.testing.assert_allclose(cr.mean[0], 100 * np.array([0.55, 0.425, 0.525, 0.325]) / 0.55)
    page = build_report(st, tmp_path / "out").read_text()
    assert "fig7_cross_robot.png" in page and "Skipped" not in page
    assert (tmp_path / "out" / "figures" / "fig7_cross_robot.png").is_file()


def test_latest_finished_pipeline_result_is_reported(tmp_path):
    st = build_fixture_store(tmp_path / "two.db")
    base = st.get_meta("pipeline", PIPELINE_ID)
    newer = {**base, "task": "block", "provenance": {**base["provenance"], "finished_at": 2e9}}
    st.put_meta("pipeline", "zz-newer", newer)
    # a value this version cannot read (a future schema) is skipped, not guessed at
    st.put_meta("pipeline", "aa-future", {**newer, "schema": "tactopt.pipeline/99"})
    assert pipeline_ids(st) == sorted([PIPELINE_ID, "zz-newer", "aa-future"])
    assert load_report_data(st).pipeline_id == "zz-newer"
    assert load_report_data(st, PIPELINE_ID).pipeline_id == PIPELINE_ID


# -- the hand section (tactopt.report.media) ---------------------------------------------------


def test_hand_section_renders_the_hand_and_says_why_no_rollout(report_dir):
    page = (report_dir / "index.html").read_text()
    sec = re.search(r'<section id="hand">(.*?)</section>', page, re.S).group(1)
    if "hand-render-skipped" in sec:
        pytest.skip("no offscreen rendering here: " + re.sub("<[^>]+>", "", sec)[:200])
    # the rendered model is embedded in the page (and its PNG kept beside the figures)
    assert re.search(r'<img class="render" src="data:image/png;base64,', sec)
    assert (report_dir / "figures" / "hand_shadow.png").exists()
    # a synthetic result has no trained policy: one line says so, no empty video
    assert 'id="rollout-skipped"' in sec and "synthetic evaluator trains no policy" in sec
    assert 'img class="rollout"' not in sec


def test_rendered_hand_is_not_blank_in_the_browser(report_dir, chromium):
    from tactopt.report.browser import check_images

    if "hand-render-skipped" in (report_dir / "index.html").read_text():
        pytest.skip("no offscreen rendering here")
    res = check_images(report_dir / "index.html", chromium=chromium)
    assert len(res.render_std) == 1 and res.render_std[0] > 3, res.render_std  # blank: 0
    assert res.rollouts == ()


def test_report_without_media_says_so(fixture_store, tmp_path):
    page = build_report(fixture_store, tmp_path / "r", media=False).read_text()
    assert 'id="hand-skipped"' in page and "data:image/png" not in page


def test_robustness_section_says_how_to_measure_it(report_dir):
    sec = re.search(
        r'<section id="robustness">(.*?)</section>', (report_dir / "index.html").read_text(), re.S
    )
    assert 'id="robustness-none"' in sec.group(1) and "tactopt robustness" in sec.group(1)
