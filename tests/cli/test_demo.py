"""`tactopt demo` end to end, shrunk to the smoke budget: a conditioned run, then the
pipeline on amortized estimates only (stage 1 over A21 and A0), the report, and `runs`
showing the amortized fidelity. The real demo differs only in its budget and episodes."""

from __future__ import annotations

import tactopt.cli as cli
from tactopt.store import open_store


def test_demo_runs_on_amortized_estimates(tmp_path, monkeypatch, capsys):
    small = {**cli.DEMO, "budget": "smoke", "amortized": {**cli.DEMO["amortized"], "episodes": 50}}
    monkeypatch.setattr(cli, "DEMO", small)
    monkeypatch.chdir(tmp_path)
    rc = cli.main(["demo", "--store", "d.db", "--out", "rep", "--seed", "3", "-j", "1"])
    out = capsys.readouterr().out
    assert rc == 0, out
    _check_one_screen(out)
    assert (tmp_path / "rep" / "index.html").exists()
    st = open_store("d.db")
    recs = list(st.runs())
    sources = [r for r in recs if r.spec.evaluator != "amortized"]
    amort = [r for r in recs if r.spec.evaluator == "amortized"]
    # exactly one training run (the conditioned source, seed 3); everything else amortized
    assert len(sources) == 1 and sources[0].spec.seed == 3
    assert "conditioning" in sources[0].spec.params
    assert len(amort) >= 26 and all(r.result["fidelity"] == "amortized" for r in amort)
    assert {r.result["source_key"] for r in amort} == {sources[0].key}
    assert not any(r.spec.config in ("A92", "A62", "A39", "A29") for r in recs)
    (pid,) = st.meta_keys("pipeline")
    d = st.get_meta("pipeline", pid)
    assert [c["config"] for c in d["stage1"]["configs"]] == ["A21", "A0"]
    assert d["evaluator"] == "amortized" and "A92" not in d["verification"]["block-rotate-z"]
    assert cli.main(["runs", "--store", "d.db"]) == 0
    assert "amortized" in capsys.readouterr().out
    _check_report_shows_the_policy(tmp_path / "rep", sources[0].key)
    _check_the_estimate_beside_the_verdict(tmp_path / "rep", monkeypatch, tmp_path)
    _check_the_guide_robustness_column(monkeypatch, capsys)
    _check_robustness_is_kept_and_reported(sources[0].key, capsys)


def _check_robustness_is_kept_and_reported(key, capsys):
    """`tactopt robustness KEY --store` keeps its result; the report's section shows it."""
    import re

    argv = ["robustness", key[:8], "--store", "d.db", "--config", "A21[Thumb2,Palm]"]
    assert cli.main([*argv, "--episodes", "4", "--patterns", "2", "--modes", "absent,stuck"]) == 0
    st = open_store("d.db")
    (k,) = st.meta_keys("robustness")
    assert k.startswith(f"{key}|A21[Thumb2,Palm]|p=0.05") and st.get_meta("robustness", k)["episodes"] == 4
    st.close()
    assert cli.main(["report", "--store", "d.db", "--out", "rep2"]) == 0
    sec = re.search(r'<section id="robustness">(.*?)</section>', open("rep2/index.html").read(), re.S).group(
        1
    )
    assert "A21[Thumb2,Palm]" in sec and "absent cost" in sec and "stuck cost" in sec and "Thumb2" in sec
    capsys.readouterr()


def _check_the_guide_robustness_column(monkeypatch, capsys):
    """`guide --failure-p`: every budget's expected success, on the demo's conditioned run."""
    import json

    from tactopt.analysis import robustness as R

    full = R.guide_robustness
    monkeypatch.setattr(R, "guide_robustness", lambda *a, **k: full(*a, patterns=2, episodes=2))
    capsys.readouterr()
    assert cli.main(["guide", "--store", "d.db", "--failure-p", "0.1", "--format", "json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert sorted(int(k) for k in d["robustness"]) == d["cost_gap"]["budgets"]
    assert all(e["p"] == 0.1 and e["patterns"] == 2 for e in d["robustness"].values())


def _check_the_estimate_beside_the_verdict(rep, monkeypatch, tmp_path):
    """The measured gap and a `tactopt estimate` command that runs as printed."""
    import html
    import re
    import shlex

    page = (rep / "index.html").read_text()
    note = re.search(r'<p class="note" id="measured-gap">(.*?)</p>', page, re.S).group(1)
    assert "A21 − A0 = " in note and "smoke" in note
    cmd = html.unescape(re.search(r"<code>(tactopt estimate [^<]*)</code>", note).group(1))
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))  # its calibration, not the user's
    assert cli.main(shlex.split(cmd)[1:]) == 0, cmd


def _check_one_screen(out):
    """Issue 24 item 3: under NO SIGNAL the demo prints one screen, no table that reads as a finding."""
    tail = out[out.index("pipeline stage: cost_gap") :] if "pipeline stage: cost_gap" in out else out
    if "NO SIGNAL at budget smoke (80 env steps a run)" not in tail:
        assert "sensor importance" in tail  # a signal: the full summary
        return
    assert "measured: A21" in tail and "vs A0" in tail and "tactopt estimate --task block" in tail
    assert "sensor importance" not in tail and "beneficial" not in tail and "cost-gap optimum" not in tail
    body = tail[tail.index("NO SIGNAL at budget") : tail.index("wall time:")]
    assert len(body.splitlines()) <= 25, body


def _check_report_shows_the_policy(rep, source_key):
    """Fig. 6a is the conditioned run's curve; the hand section plays two rollouts of it."""
    import re
    import shutil

    page = (rep / "index.html").read_text()
    assert "Fig. 6a. Test success per epoch of the configuration-conditioned run" in page
    assert 'id="fig6a-skipped"' not in page and "no per-epoch metrics" not in page
    sec = re.search(r'<section id="hand">(.*?)</section>', page, re.S).group(1)
    if "cannot render offscreen" in sec:
        return  # the rendering tests (tests/report/test_media.py) skip with the reason
    assert 'id="rollout-highest"' in sec and 'id="rollout-lowest"' in sec, sec[:400]
    assert source_key[:8] in sec
    assert len(list((rep / "figures").glob("rollout_*.webp"))) == 2
    from tactopt.report.browser import check_images, find_chromium

    if find_chromium() is None and not shutil.which("apt-get"):
        return  # the browser tests of tests/report say how to install Chromium
    if find_chromium() is not None:
        res = check_images(rep / "index.html")
        assert res.ok, res.failed
        assert res.rollouts == ("playing", "playing"), res.rollouts
        assert res.render_std and min(res.render_std) > 3  # blank: 0
