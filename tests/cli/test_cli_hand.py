"""``--hand`` on pipeline, suggest, importance and predict (issue 12 item 1): the Allegro's 17 channels.

The runs CSV is drawn from the hand's SYNTHETIC landscape; answers are checked against the
configuration rules (masks and names resolve to the same subset of A17), not against stored
numbers. Bad input: one ``error:`` line naming the offender, exit 2, nothing written.
"""

from __future__ import annotations

import json

import pytest

from tactopt.analysis.designs import plackett_burman
from tactopt.analysis.landscape import SyntheticLandscape
from tactopt.cli import main
from tactopt.configs import config_to_mask, mask_to_config, mask_to_string, resolve
from tactopt.hands import get_hand
from tactopt.store import open_store

CHANNELS = get_hand("allegro").channel_names


def run(capsys, *args):
    rc = main([str(a) for a in args])
    cap = capsys.readouterr()
    return rc, cap.out, cap.err


@pytest.fixture(scope="module")
def allegro_csv(tmp_path_factory):
    land = SyntheticLandscape.for_hand("allegro", 1, ["allegro-cube"])
    f = tmp_path_factory.mktemp("allegro") / "runs.csv"
    lines = ["config,seed,success,task"]
    for m in plackett_burman(24, n_channels=len(CHANNELS)):
        name = mask_to_config(m, "allegro").name
        for s in (0, 1):
            y = land.simulate(name, m.astype(float), int(m.sum()), "allegro-cube", s, 60)["final_success"]
            lines.append(f'"{name}",{s},{y!r},allegro-cube')
    f.write_text("\n".join(lines) + "\n")
    return f


def _same_subset(config: str, mask: str) -> None:
    cfg = resolve(config, "allegro")
    assert cfg.hand == "allegro" and len(mask) == len(CHANNELS)
    assert mask_to_string(config_to_mask(cfg), "allegro") == mask


def test_suggest_on_an_empty_csv_gives_17_channel_configurations(capsys, tmp_path):
    rc, out, err = run(capsys, "suggest", "--hand", "allegro", "--runs", tmp_path / "none.csv")
    assert rc == 0, err
    res = json.loads(out)
    assert len(res["suggestions"]) > 1  # the whole initial design
    for s in res["suggestions"]:
        _same_subset(s["config"], s["mask"])
    assert not (tmp_path / "none.csv").exists()


@pytest.mark.parametrize("extra", [["--strategy", "uncertainty"], ["--runs-budget", "30"]])
def test_suggest_continues_from_allegro_runs(capsys, allegro_csv, extra):
    rc, out, err = run(capsys, "suggest", "--hand", "allegro", "--runs", allegro_csv, *extra)
    assert rc == 0, err
    res = json.loads(out)
    told = {line.split('"')[1] for line in allegro_csv.read_text().splitlines()[1:]}
    for s in res["suggestions"]:
        _same_subset(s["config"], s["mask"])
        assert s["config"] not in told  # never proposed twice


def test_importance_names_allegro_channels(capsys, allegro_csv):
    rc, out, err = run(
        capsys, "importance", "--hand", "allegro", "--runs", allegro_csv, "--n-bootstrap", "20"
    )
    assert rc == 0, err
    res = json.loads(out)
    assert [c["name"] for c in res["channels"]] == list(CHANNELS)
    assert sorted(res["ranking"]) == sorted(CHANNELS)
    for label, cfg in res["group_configs"].items():
        assert resolve(cfg, "allegro").channel_names == res["groups"][label]
    rc, table, _ = run(capsys, "importance", "--hand", "allegro", "--runs", allegro_csv, "--n-bootstrap", "20",
                       "--format", "table")  # fmt: skip
    assert rc == 0 and "Index1" in table and "Palm" in table


def test_multi_task_importance_names_allegro_channels(capsys, allegro_csv):
    rc, out, err = run(capsys, "importance", "--hand", "allegro", "--runs", allegro_csv, "--multi-task", "shared",
                       "--n-bootstrap", "10")  # fmt: skip
    assert rc == 0, err
    res = json.loads(out)
    assert [c["name"] for c in res["channels"]] == list(CHANNELS) and res["tasks"] == ["allegro-cube"]


def test_predict_allegro_configurations(capsys, allegro_csv):
    rc, out, err = run(capsys, "predict", "--hand", "allegro", "--runs", allegro_csv, "--format", "json",
                       "A17[Thumb1,Palm]", "A17", "0" * 17)  # fmt: skip
    assert rc == 0, err
    preds = json.loads(out)
    assert [p["config"] for p in preds] == ["A17[Thumb1,Palm]", "A17", "A0"]
    for p in preds:
        _same_subset(p["config"], p["mask"])
        assert 0.0 <= p["lo"] <= p["mean"] <= p["hi"] <= 1.0


def test_pipeline_allegro_synthetic_end_to_end(capsys, tmp_path):
    store, rep = tmp_path / "x.db", tmp_path / "rep"
    rc, out, err = run(capsys, "pipeline", "--hand", "allegro", "--evaluator", "synthetic", "--task", "allegro-cube",
                       "--budget", "smoke", "--seeds", "0,1", "--store", store, "--report", rep)  # fmt: skip
    assert rc == 0, err
    html = (rep / "index.html").read_text()
    for name in ("Index1", "Palm", "A17", "SYNTHETIC"):
        assert name in html, name
    assert (rep / "figures" / "fig6c_hand_A17.png").exists()
    assert "in % of the reference (A17 where evaluated" in html  # Fig. 5b: the hand's base is 100 %
    st = open_store(store)
    (pid,) = st.meta_keys("pipeline")
    assert st.get_meta("pipeline", pid)["hand"] == "allegro"
    runs = st.runs(state="complete")
    assert runs and {r.spec.task for r in runs} == {"allegro-cube"}
    assert {(r.spec.params or {}).get("hand") for r in runs} == {"allegro"}
    assert all(r.spec.params.get("synthetic") for r in runs)
    for r in runs:
        assert resolve(r.spec.config, "allegro").hand == "allegro"
    st.close()
    # the guide reads the hand's masks; a cost file may name the hand's channels
    rc, out, err = run(capsys, "guide", "--store", store, "--sensors", "5", "--format", "json")
    assert rc == 0, err
    g = json.loads(out)
    assert len(g["cost_gap"]["budgets"]) == len(CHANNELS) + 1
    for cfg, mask in zip(g["cost_gap"]["configs"], g["cost_gap"]["masks"]):
        _same_subset(cfg, mask)
    costs = tmp_path / "costs.toml"
    costs.write_text("[costs]\nIndex1 = 5.0\nPalm = 3.0\n")
    rc, out, err = run(capsys, "guide", "--store", store, "--cost-file", costs, "--format", "json")
    assert rc == 0, err
    cost = json.loads(out)["cost_gap"]["cost"]
    assert cost != g["cost_gap"]["cost"] and cost[-1] == pytest.approx(1.0)
    # the report command rebuilds it from the store
    rc, out, err = run(capsys, "report", "--store", store, "--out", tmp_path / "rep2")
    assert rc == 0, err
    assert "Index1" in (tmp_path / "rep2" / "index.html").read_text()


MASK21 = "config,success\n" + "1" * 21 + ",0.3\n"
PIPE = ["pipeline", "--evaluator", "synthetic", "--budget", "smoke", "--store", "s.db"]


@pytest.mark.parametrize(
    "argv, files, offender",
    [
        (PIPE + ["--hand", "allegro", "--task", "block"], {}, "block"),
        (PIPE + ["--hand", "allegro", "--task", "allegro-cube", "--stage1", "A21,A0"], {}, "A21"),
        (PIPE + ["--hand", "allegro", "--task", "allegro-cube", "--verify-tasks", "egg"], {}, "egg"),
        # the Shadow's defaults typed out are refused on the Allegro, not swapped for A17, A0
        (
            PIPE + ["--hand", "allegro", "--task", "allegro-cube", "--stage1", "A92,A62,A39,A29,A21,A0"],
            {},
            "A92",
        ),
        (
            PIPE + ["--hand", "allegro", "--task", "allegro-cube", "--verify-tasks", "block,egg,pen"],
            {},
            "block",
        ),
        (PIPE + ["--hand", "nohand", "--task", "allegro-cube"], {}, "nohand"),
        (PIPE + ["--task", "allegro-cube"], {}, "allegro"),  # a Shadow study of an Allegro task
        (
            PIPE + ["--hand", "allegro", "--task", "allegro-cube", "--cost-file", "c.toml"],
            {"c.toml": "[costs]\nFore1 = 2.0\n"},
            "Fore1",
        ),  # a Shadow channel costed on the Allegro
        (["suggest", "--hand", "allegro", "--runs", "r.csv"], {"r.csv": MASK21}, "21 characters"),
        (["suggest", "--hand", "allegro", "--task", "block", "--runs", "r.csv"], {}, "block"),
        (["suggest", "--hand", "allegro", "--method", "paper", "--runs", "r.csv"], {}, "--method"),
        (["importance", "--hand", "allegro", "--runs", "r.csv"], {"r.csv": MASK21}, "21 characters"),
        (
            ["importance", "--hand", "allegro", "--four-finger", "--runs", "r.csv"],
            {"r.csv": MASK21},
            "--four-finger",
        ),
        (["predict", "--hand", "allegro", "--runs", "r.csv", "1" * 21], {"r.csv": MASK21}, "1" * 21),
        (["predict", "--hand", "allegro", "--runs", "r.csv", "A21[Thumb1]"], {"r.csv": MASK21}, "A21"),
    ],
)
def test_bad_hand_input(bad_input, argv, files, offender):
    bad_input(argv, files, offender)


def test_pipeline_reads_a_hand_spec_once(bad_input, monkeypatch):
    """``--hand NAME.toml`` is resolved once at the edge and travels as the Hand (the cost
    model and stage 1 used to resolve it again, reading the spec twice)."""
    import tactopt.hands.spec as spec

    read = []

    def load(path):
        read.append(str(path))
        return get_hand("allegro")  # what reading a spec of the Allegro's channels gives

    monkeypatch.setattr(spec, "load_hand_spec", load)
    argv = PIPE + ["--hand", "h.toml", "--task", "allegro-cube", "--stage1", "A17,A0", "--strategy", "x"]
    bad_input(argv, {}, "--strategy")  # refused by PipelineConfig: after every use of the hand
    assert read == ["h.toml"]
