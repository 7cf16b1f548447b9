"""docs/results.md: generated from benchmarks/results/*.json by benchmarks/render_results.py.

The committed page must be what the renderer writes now (the drift check), and the renderer
must carry a file's numbers, its legacy status and its extrapolation flags onto the page; the
last three are checked on a tiny results folder of known content.
"""

import json
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def renderer(load_benchmark):
    return load_benchmark("render_results")


def _section(page: str, name: str) -> str:
    """The part of the page from ``## `name` `` to the next file's heading."""
    start = page.index(f"## `{name}`")
    end = page.find("\n## ", start + 1)
    return page[start : end if end >= 0 else len(page)]


@pytest.fixture
def folder(tmp_path):
    """A results folder (and a scripts folder) of three files: current, legacy, extrapolated."""
    results, scripts = tmp_path / "results", tmp_path / "scripts"
    results.mkdir()
    scripts.mkdir()
    (scripts / "bench_speed.py").write_text('"""Speed of the widget, in widgets per second."""\n')
    (results / "speed.json").write_text(
        json.dumps(
            {
                "command": "python benchmarks/bench_speed.py --n 3",
                "git_commit": "0123456789abcdef0123456789abcdef01234567",
                "started": "2026-01-02T03:04:05Z",
                "machine": {"cpu": "Test CPU", "cores": 2},
                "loadavg_before": [0.5, 0.25, 0.125],
                "loadavg_after": [1.5, 1.25, 1.125],
                "summary": {"widgets_per_s": 1234.5678, "ratio": 0.123456789},
            }
        )
    )
    (results / "old.json").write_text(json.dumps({"wall_s": 98.7654, "task": "block"}))
    (results / "projected.json").write_text(
        json.dumps(
            {
                "command": "python benchmarks/bench_projected.py",
                "commit": "fedcba9876543210fedcba9876543210fedcba98",
                "measured_part": {"cycle_s": 4.25},
                "epoch": {"epoch_s": 5181.25, "extrapolated": True},
                "total_s_extrapolated": 77.5,
            }
        )
    )
    return results, scripts


def test_committed_page_is_what_the_renderer_writes(renderer):
    page = ROOT / "docs" / "results.md"
    expected = renderer.render(ROOT / "benchmarks" / "results", ROOT / "benchmarks")
    assert page.is_file(), "docs/results.md is missing: run `make docs` and commit it"
    assert page.read_text() == expected, (
        "docs/results.md differs from what benchmarks/render_results.py writes from "
        "benchmarks/results/*.json: run `make docs` and commit docs/results.md"
    )


def test_page_lists_every_results_file(renderer):
    page = (ROOT / "docs" / "results.md").read_text()
    for path in sorted((ROOT / "benchmarks" / "results").glob("*.json")):
        assert f"## `{path.name}`" in page


def test_numbers_and_provenance_of_a_file_are_on_the_page(renderer, folder):
    page = renderer.render(*folder)
    speed = _section(page, "speed.json")
    assert "| `summary` | widgets_per_s=1235, ratio=0.1235 | measured |" in speed
    assert "Speed of the widget, in widgets per second." in speed
    assert "`python benchmarks/bench_speed.py --n 3`" in speed
    assert "0123456789abcdef0123456789abcdef01234567" in speed
    assert "2026-01-02T03:04:05Z" in speed
    assert "0.50/0.25/0.12 at start, 1.50/1.25/1.12 at end" in speed
    assert "Test CPU, 2 cores" in speed
    assert "legacy" not in speed


def test_a_file_without_command_or_commit_is_legacy(renderer, folder):
    old = _section(renderer.render(*folder), "old.json")
    assert "**Status: legacy**" in old
    assert "lacks: command, commit, date, load, CPU" in old
    assert "98.77" in old
    page = renderer.render(*folder)
    assert "| [`old.json`](#oldjson) | legacy |" in page
    assert "| [`speed.json`](#speedjson) | current |" in page


def test_an_extrapolated_flag_or_key_labels_its_numbers(renderer, folder):
    section = _section(renderer.render(*folder), "projected.json")
    assert "| `epoch.epoch_s` | 5181 | extrapolated |" in section
    assert "| `total_s_extrapolated` | 77.5 | extrapolated |" in section
    assert "| `measured_part.cycle_s` | 4.25 | " in section
    assert "| `measured_part.cycle_s` | 4.25 | extrapolated |" not in section


def test_the_readme_marks_legacy_files_and_gives_their_command(renderer, folder):
    results, scripts = folder
    (results / "README.md").write_text(
        "| file | script | command that writes it | status |\n| --- | --- | --- | --- |\n"
        "| `speed.json` | `bench_speed.py` | `python benchmarks/bench_speed.py` | **legacy**: before provenance |\n"
        "| `gone.json` | `bench_gone.py` | `python benchmarks/bench_gone.py` | **not written yet** |\n"
    )
    page = renderer.render(results, scripts)
    assert "**Status: legacy** (listed as legacy" in _section(page, "speed.json")
    assert "- `gone.json`: **not written yet**" in page


def test_unknown_and_odd_files_do_not_break_the_page(renderer, folder):
    results, scripts = folder
    (results / "broken.json").write_text("{not json")
    (results / "list.json").write_text(json.dumps([1, 2.5, {"a": None, "b": [True, "x"]}]))
    (results / "scalar.json").write_text("3.25")
    deep = {"k": 1.0}
    for i in range(30):
        deep = {f"level{i}": deep, "n": i}
    (results / "zz_new.json").write_text(json.dumps({"command": ["python", "x.py"], "data": deep}))
    many = {f"m{i:03d}": i / 7 for i in range(100)}
    (results / "many.json").write_text(json.dumps({"command": "c", "commit": "d", **many}))
    page = renderer.render(results, scripts)
    assert "Not readable as JSON" in _section(page, "broken.json")
    assert "no script found" in _section(page, "zz_new.json")
    assert "`python x.py`" in _section(page, "zz_new.json")
    section = _section(page, "many.json")
    assert section.count("\n| `m") == 40 and "60 more numbers in the file." in section
    assert renderer.render(results, scripts) == page


def test_check_exits_1_on_a_stale_page_and_0_on_a_current_one(renderer, folder, tmp_path, capsys):
    results, scripts = folder
    out = tmp_path / "results.md"
    args = ["--results-dir", str(results), "--scripts-dir", str(scripts), "--out", str(out)]
    assert renderer.main([*args, "--check"]) == 1
    assert renderer.main(args) == 0
    assert renderer.main([*args, "--check"]) == 0
    out.write_text(out.read_text().replace("1235", "9999"))
    capsys.readouterr()
    assert renderer.main([*args, "--check"]) == 1
    printed = capsys.readouterr().out
    assert "make docs" in printed.splitlines()[0] and "+| `summary` | widgets_per_s=1235," in printed
