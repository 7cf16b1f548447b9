"""docs/results.md from benchmarks/results/*.json: every figure on the page is read from a file.

Run from the repository root::

    .venv/bin/python benchmarks/render_results.py          # writes docs/results.md
    .venv/bin/python benchmarks/render_results.py --check  # exit 1 if the page is out of date

One section per results file, sorted by name: what the file's script measures (the first
line of its module docstring), the file's provenance as the file records it (command, commit,
date, load average, CPU; what it does not record is said), its status in
``benchmarks/results/README.md`` (legacy files are labelled, with what they lack), and its
headline numbers as a table, each labelled measured or extrapolated as the file says.

The page holds nothing but what the files (and the README and scripts they name) hold: no
date of rendering, no path of this machine, so that regenerating it on an unchanged results
folder gives the same bytes. A file this script has never seen (any name, any keys) gets the
generic section; a file that is not JSON is named as such.
"""

from __future__ import annotations

import argparse
import ast
import difflib
import json
import math
import os
import re
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
RESULTS_DIR = ROOT / "benchmarks" / "results"
SCRIPTS_DIR = ROOT / "benchmarks"
PAGE = ROOT / "docs" / "results.md"

MAX_ROWS = 40  # rows of a file's table
MAX_LIST = 8  # a list of at most this many numbers is one row
MAX_ITEMS = 12  # a list of at most this many objects is flattened, item by item
MAX_PACK = 12  # a dict of at most this many numbers is one row
MAX_PARTS = 6  # provenance lines of a file whose parts record their own
MAX_TEXT = 160  # characters of a recorded setting or note

COMMAND_KEYS = ("command",)
COMMIT_KEYS = ("git_commit", "commit")
DATE_KEYS = ("started", "date", "timestamp", "time", "finished", "written")
START_LOAD_KEYS = ("loadavg_before", "loadavg_start", "load_avg_before", "load_avg_start", "load_before")
END_LOAD_KEYS = ("loadavg_after", "loadavg_end", "load_avg_after", "load_avg_end", "load_after")
CPU_KEYS = ("cpu", "processor")
CORE_KEYS = ("cores", "cpus", "cpu_count")
# provenance, shown on the provenance line and never in a table
PROVENANCE_KEYS = frozenset(
    (*COMMAND_KEYS, *COMMIT_KEYS, *DATE_KEYS, *START_LOAD_KEYS, *END_LOAD_KEYS, *CPU_KEYS, *CORE_KEYS)
    + ("machine", "loadavg", "written_by", "git_dirty", "tree_dirty_in_measured_paths", "python", "platform")
)
SETTING_WORDS = ("budget", "protocol", "settings", "params", "parameters", "config")
# keys that name a run's parameter, not something it measured
SETTING_KEYS = frozenset(
    ("seed", "seeds", "seeds_per_config", "n_train", "n_bootstrap", "ci", "interval_level", "timeout_s",
     "repeats", "episode_steps", "horizon", "n_envs", "workers", "env_procs", "torch_threads",
     "torch_default_threads", "episodes", "episodes_per_config", "n_evals", "n_grid", "landscapes")
)  # fmt: skip
SUMMARY_WORDS = ("summary", "summaries", "headline", "result", "results", "targets", "comparison")
EXTRAPOLATED_WORDS = ("extrapolat", "projection", "projected")
PROVENANCE_FIELDS = ("command", "commit", "date", "load", "CPU")


# ----------------------------------------------------------------------------- formatting


def fmt_number(x) -> str:
    """A number as the page shows it: ints exactly, floats to 4 significant digits."""
    if isinstance(x, bool):
        return "true" if x else "false"
    if isinstance(x, int):
        return str(x)
    if math.isnan(x) or math.isinf(x):
        return str(x)
    if x == 0:
        return "0"
    if abs(x) >= 1000 and abs(x) < 1e15:
        return f"{x:.0f}"
    return f"{x:.4g}"


def fmt_load(triple) -> str:
    if isinstance(triple, (list, tuple)) and triple and all(_is_number(v) for v in triple):
        return "/".join(f"{float(v):.2f}" for v in triple)
    return _text(json.dumps(triple))


def _text(s: str, limit: int = MAX_TEXT) -> str:
    """One line of recorded text, cut at ``limit`` characters."""
    s = " ".join(str(s).split())
    if len(s) > limit:
        s = s[: limit - 1].rstrip() + "…"
    return s


def _cell(s: str) -> str:
    """Text safe inside a Markdown table cell."""
    return s.replace("|", "\\|")


def _code(s: str) -> str:
    s = " ".join(str(s).split())
    return f"``{s}``" if "`" in s else f"`{s}`"


def _is_number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


# ----------------------------------------------------------------------------- sources


def docstring_line(script: Path) -> str | None:
    """The first paragraph of a script's module docstring, as one line (None if it has none)."""
    try:
        doc = ast.get_docstring(ast.parse(script.read_text()))
    except (OSError, SyntaxError, ValueError):
        return None
    if not doc:
        return None
    para = doc.strip().split("\n\n", 1)[0]
    return " ".join(para.split())


def readme_table(results_dir: Path) -> dict[str, dict]:
    """``{file: {"script", "command", "status"}}`` from the table of the results README."""
    try:
        text = (results_dir / "README.md").read_text()
    except OSError:
        return {}
    rows = {}
    for line in text.splitlines():
        if not line.startswith("|"):
            continue
        cells = [c.strip() for c in re.split(r"(?<!\\)\|", line.strip())[1:-1]]
        if len(cells) < 4:
            continue
        name = cells[0].strip("`")
        if not name.endswith(".json"):
            continue
        rows[name] = {"script": cells[1].strip("`"), "command": cells[2], "status": " | ".join(cells[3:])}
    return rows


def find_script(name: str, data, readme: dict, scripts_dir: Path) -> Path | None:
    """The script that writes results file ``name``: the README's, the one its command runs,
    else ``bench_<stem>.py`` / ``diag_<stem>.py`` with the stem cut back at ``_`` or ``-``."""
    candidates = []
    if name in readme and readme[name]["script"].endswith(".py"):
        candidates.append(readme[name]["script"])
    for _, part, _ in _parts(data):
        cmd = part.get("command")
        cmd = " ".join(map(str, cmd)) if isinstance(cmd, list) else str(cmd or "")
        candidates += re.findall(r"benchmarks/([\w.-]+\.py)", cmd)
    stem = Path(name).stem
    while stem:
        candidates += [f"bench_{stem}.py", f"diag_{stem}.py"]
        cut = max(stem.rfind("_"), stem.rfind("-"))
        stem = stem[:cut] if cut > 0 else ""
    for c in candidates:
        path = scripts_dir / c
        if path.is_file():
            return path
    return None


# ----------------------------------------------------------------------------- provenance


def _lookup(d: dict, keys) -> object:
    """The first of ``keys`` in ``d`` or in ``d["machine"]``."""
    for where in (d, d.get("machine") if isinstance(d.get("machine"), dict) else {}):
        for k in keys:
            if k in where and where[k] not in (None, ""):
                return where[k]
    return None


def provenance(d: dict) -> dict:
    """What a result (or one part of it) records of where it came from, by field."""
    out = {}
    cmd = _lookup(d, COMMAND_KEYS) if "command" in d else None
    if cmd is not None:
        out["command"] = " ".join(map(str, cmd)) if isinstance(cmd, list) else str(cmd)
    commit = _lookup(d, COMMIT_KEYS)
    if commit is not None:
        commit = str(commit)
        out["commit"] = commit
        if d.get("git_dirty") is True and not commit.endswith("dirty"):
            out["dirty"] = True
    date = _lookup(d, DATE_KEYS)
    if date is not None:
        out["date"] = str(date)
    loads = []
    start, end = _lookup(d, START_LOAD_KEYS), _lookup(d, END_LOAD_KEYS)
    if start is not None:
        loads.append(f"{fmt_load(start)} at start")
    if isinstance(d.get("loadavg"), dict):
        loads += [
            f"{fmt_load(v)} {_text(k)}"
            for k, v in d["loadavg"].items()
            if not (k == "end" and end is not None and fmt_load(v) == fmt_load(end))
        ]
    if end is not None:
        loads.append(f"{fmt_load(end)} at end")
    if loads:
        out["load"] = "load average (1/5/15 min) " + ", ".join(loads)
    cpu, cores = _lookup(d, CPU_KEYS), _lookup(d, CORE_KEYS)
    if cpu is not None or cores is not None:
        out["CPU"] = ", ".join(
            x
            for x in (
                _text(cpu) if cpu is not None else None,
                f"{cores} cores" if cores is not None else None,
            )
            if x
        )
    return out


def _parts(data, path: str = "", depth: int = 0, above: tuple = ()):
    """``(path, dict, dicts above it)`` of each part that records its own command or commit:
    the file itself if it does, else the dicts inside it that do (the multi-part scripts')."""
    if not isinstance(data, dict):
        return []
    if depth == 0 and any(k in data for k in (*COMMAND_KEYS, *COMMIT_KEYS)):
        return [("", data, ())]
    found = []
    for k, v in data.items():
        if not isinstance(v, dict):
            continue
        p = f"{path}.{k}" if path else str(k)
        if any(c in v for c in (*COMMAND_KEYS, *COMMIT_KEYS)):
            found.append((p, v, (*above, data)))
        elif depth < 4:
            found += _parts(v, p, depth + 1, (*above, data))
    return found


def part_provenance(d: dict, above: tuple) -> dict:
    """A part's provenance, its date and CPU filled in from the dicts above it."""
    prov = provenance(d)
    for outer in reversed(above):
        for field, value in provenance(outer).items():
            if field in ("date", "CPU"):
                prov.setdefault(field, value)
    return prov


def provenance_lines(data) -> tuple[list[str], set[str]]:
    """The page's provenance bullets of a file, and the fields it records anywhere."""
    parts = _parts(data)
    if not parts:
        prov = provenance(data) if isinstance(data, dict) else {}
        return ([_prov_line(prov)] if prov else []), set(prov)
    recorded: set[str] = set()
    groups: dict[str, list[str]] = {}
    for path, d, above in parts:
        prov = part_provenance(d, above)
        recorded |= set(prov)
        groups.setdefault(_prov_line(prov), []).append(path)
    if list(groups.values()) == [[""]]:
        return list(groups), recorded
    lines = []
    for i, (line, paths) in enumerate(groups.items()):
        if i == MAX_PARTS:
            lines.append(f"and {len(groups) - MAX_PARTS} more parts with their own provenance (in the file)")
            break
        lines.append(", ".join(_code(p) for p in paths) + ": " + line)
    return lines, recorded


def _prov_line(prov: dict) -> str:
    bits = []
    if "command" in prov:
        bits.append("command " + _code(prov["command"]))
    if "commit" in prov:
        bits.append("commit " + _code(prov["commit"]) + (" (tree dirty)" if prov.get("dirty") else ""))
    if "date" in prov:
        bits.append("date " + _text(prov["date"]))
    if "load" in prov:
        bits.append(prov["load"])
    if "CPU" in prov:
        bits.append("CPU " + prov["CPU"])
    missing = [f for f in PROVENANCE_FIELDS if f not in prov]
    if missing:
        bits.append("not recorded: " + ", ".join(missing))
    return "; ".join(bits)


# ----------------------------------------------------------------------------- numbers


def _label(flags: tuple, default: str) -> str:
    """``flags``: the enclosing dicts' ``measured`` / ``extrapolated`` words, innermost last."""
    for flag in reversed(flags):
        if flag:
            return flag
    return default


def _dict_flag(d: dict) -> str | None:
    """What a dict says of the numbers it holds: its ``extrapolated`` / ``projection`` /
    ``measured`` flags, with its ``extrapolated_from`` if it has one."""
    source = d.get("extrapolated_from")
    how = f" (from {_text(source, 80)})" if isinstance(source, str) else ""
    for k in ("extrapolated", "projection", "projected"):
        if d.get(k) is True:
            return "extrapolated" + how
    if d.get("measured") is True:
        return "measured (`measured: true`)"
    if d.get("measured") is False:
        return "not measured (the file says `measured: false`)"
    return None


def _key_flag(k, obj: dict) -> str | None:
    """What a key's name says of the numbers under it: extrapolated, estimated, or a setting
    (a key of SETTING_KEYS only where it holds a number or a list of numbers)."""
    low = str(k).lower()
    if any(w in low for w in EXTRAPOLATED_WORDS):
        source = obj.get("extrapolated_from")
        return "extrapolated" + (f" (from {_text(source, 80)})" if isinstance(source, str) else "")
    if "estimate" in low:
        return "estimated"
    value = obj.get(k)
    numbers = _is_leaf(value) or (isinstance(value, list) and all(_is_number(v) for v in value))
    if low in SETTING_WORDS or (low in SETTING_KEYS and numbers) or low.endswith(("_settings", "_params")):
        return "setting"
    return None


def _skipped(k, v, depth: int) -> bool:
    """Provenance and flags: on the provenance line or in the label, not in the table."""
    if depth == 0 and (k in PROVENANCE_KEYS or isinstance(v, bool)) or k in ("written_by", "machine"):
        return True
    if k in ("measured", "extrapolated", "projection", "projected") and isinstance(v, bool):
        return True
    return str(k).startswith(("loadavg", "load_avg"))


def _is_leaf(v) -> bool:
    return _is_number(v) or isinstance(v, bool)


def rows(data, default: str) -> tuple[list, int]:
    """The candidate rows of a file's table, and how many numbers the file holds.

    A row is ``(path, value, rank, label, n)``: ``value`` a number, a short list of numbers,
    or a small dict of numbers shown on one line; ``n`` the numbers it shows; ``rank`` orders
    the rows (the last item of a long list last, settings before it; else top-level numbers,
    those under a summary-like key, the shallow ones, the deep ones; the file's order within
    each), None for a row inside a long list (counted, never shown); ``label`` is
    measured / extrapolated / estimated / setting as the file says.
    """
    out = []
    total = 0

    def emit(path, value, tier, label, n):
        nonlocal total
        total += n
        rank = None if tier is None else (tier == 4, label == "setting", tier, len(out))
        out.append((path, value, rank, label, n))

    def tier_of(path_depth, summary, where):
        if where == "long":
            return None
        if where == "tail":
            return 4
        if path_depth <= 1:
            return 0
        if summary:
            return 1
        return 2 if path_depth <= 3 else 3

    def walk(obj, path, depth, summary, where, flags):
        if isinstance(obj, dict):
            flags = (*flags, _dict_flag(obj))
            items = [(k, v) for k, v in obj.items() if not _skipped(k, v, depth)]
            leaf = [(k, v) for k, v in items if _is_leaf(v)]
            labels = {_label((*flags, _key_flag(k, obj)), default) for k, _ in leaf}
            if depth > 0 and 2 <= len(leaf) == len(items) <= MAX_PACK and len(labels) == 1:
                emit(path, dict(leaf), tier_of(depth, summary, where), labels.pop(), len(leaf))
                return
            for k, v in items:
                p = f"{path}.{k}" if path else str(k)
                in_summary = summary or (depth == 0 and str(k).lower() in SUMMARY_WORDS)
                walk(v, p, depth + 1, in_summary, where, (*flags, _key_flag(k, obj)))
        elif isinstance(obj, list):
            if obj and all(_is_number(v) for v in obj):
                if len(obj) <= MAX_LIST:
                    emit(path, obj, tier_of(depth, summary, where), _label(flags, default), len(obj))
                else:
                    emit(path, None, None, "", len(obj) - 1)
                    last = f"{path}[{len(obj) - 1}]"
                    emit(last, obj[-1], None if where == "long" else 4, _label(flags, default), 1)
                return
            names = [_item_name(v) for v in obj]
            unique = None not in names and len(set(names)) == len(names)
            long = len(obj) > MAX_ITEMS
            for i, v in enumerate(obj):
                item_where = (
                    where if where == "long" or not long else ("tail" if i == len(obj) - 1 else "long")
                )
                walk(v, f"{path}[{names[i] if unique else i}]", depth + 1, summary, item_where, flags)
        elif _is_leaf(obj):
            emit(path, obj, tier_of(depth, summary, where), _label(flags, default), 1)

    walk(data, "", 0, False, None, ())
    return out, total


def _item_name(item) -> str | None:
    """The first short string field of a list item: its name in a dotted path."""
    if isinstance(item, dict):
        for v in item.values():
            if isinstance(v, str) and 0 < len(v) <= 40:
                return v
    return None


def settings(data) -> list[str]:
    """The top-level strings of a file that are not provenance: its setup and notes."""
    if not isinstance(data, dict):
        return []
    return [
        f"`{_text(k, 60)}`: {_text(v if isinstance(v, str) else json.dumps(v), 400)}"
        for k, v in data.items()
        if isinstance(v, (str, bool)) and k not in PROVENANCE_KEYS and k not in ("benchmark", "version")
    ]


def _key(path: str, limit: int = 100) -> str:
    """A dotted path for a table cell: a long one keeps its start and its end."""
    path = " ".join(path.split()).replace("`", "'")
    if len(path) > limit:
        path = path[: limit - 41] + "…" + path[-40:]
    return path


def _value(v) -> str:
    if isinstance(v, dict):
        return ", ".join(f"{_text(k, 40)}={fmt_number(x)}" for k, x in v.items())
    if isinstance(v, list):
        return "[" + ", ".join(fmt_number(x) for x in v) + "]"
    return fmt_number(v)


# ----------------------------------------------------------------------------- page


def render_file(path: Path, readme: dict, scripts_dir: Path) -> tuple[list[str], dict]:
    """A results file's section, and its line in the page's index (status, commit, date)."""
    name = path.name
    out = [f"## `{name}`", ""]
    try:
        data = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, ValueError) as e:
        first = str(e).splitlines()[0] if str(e) else type(e).__name__
        out += [f"Not readable as JSON ({_text(first)}): nothing from it is shown.", ""]
        return out, {"status": "not JSON", "commit": "", "date": ""}

    script = find_script(name, data, readme, scripts_dir)
    what = docstring_line(script) if script else None
    if what is None and isinstance(data, dict) and isinstance(data.get("benchmark"), str):
        what = data["benchmark"] + " (the file's `benchmark` field)"
    script_text = f"[`{script.name}`](../benchmarks/{script.name})" if script else "no script found"
    out.append(f"**What it measures:** {_text(what, 300) if what else 'not stated'} (script: {script_text})")
    out.append("")

    lines, recorded = provenance_lines(data)
    row = readme.get(name)
    status = row["status"] if row else None
    missing = [f for f in PROVENANCE_FIELDS if f not in recorded]
    readme_legacy = bool(status) and status.lstrip("*").lower().startswith("legacy")
    legacy = readme_legacy or not ({"command", "commit"} & recorded)
    if legacy:
        why = (
            "listed as legacy in benchmarks/results/README.md"
            if readme_legacy
            else "records neither command nor commit"
        )
        lacks = (
            f"The file lacks: {', '.join(missing)}."
            if missing
            else "It records all of " + ", ".join(PROVENANCE_FIELDS) + "."
        )
        out.append(f"**Status: legacy** ({why}). {lacks}")
    if status:
        out.append(f"README status: {status}")
    else:
        out.append("README status: not listed in benchmarks/results/README.md.")
    out.append("")
    if lines:
        out.append("**Provenance** (as recorded in the file):")
        out.append("")
        out += [f"- {line}" for line in lines]
    else:
        out.append("**Provenance:** the file records none.")
    if legacy and row and row["command"]:
        out.append(
            f"- command given by the README (the current script's equivalent; not in the file): {row['command']}"
        )
    out.append("")

    notes = settings(data)
    if notes:
        out.append("Recorded settings and notes: " + "; ".join(notes) + ".")
        out.append("")

    default = "measured" if script else "not stated"
    index = {"status": "legacy" if legacy else "current", **_index_fields(data)}
    found, total = rows(data, default)
    shown = sorted((x for x in found if x[2] is not None), key=lambda x: x[2])[:MAX_ROWS]
    if not shown:
        out.append("No numbers in the file." if total == 0 else f"{total} numbers in the file, none shown.")
        out.append("")
        return out, index
    counts = {}
    for x in shown:
        word = " ".join(x[3].split()[:2]) if x[3].startswith("not ") else x[3].split()[0]
        counts[word] = counts.get(word, 0) + 1
    kinds = ", ".join(f"{n} {w}" for w, n in sorted(counts.items()))
    if not script:
        kinds += "; no script found, so the file does not say whether they were measured"
    out.append(f"Headline numbers ({len(shown)} rows: {kinds}):")
    out.append("")
    out.append("| field | value | kind |")
    out.append("| --- | --- | --- |")
    for p, v, _, label, _ in shown:
        out.append(f"| `{_cell(_key(p))}` | {_cell(_value(v))} | {_cell(label)} |")
    more = total - sum(x[4] for x in shown)
    if more:
        out.append("")
        out.append(f"{more} more numbers in the file.")
    out.append("")
    return out, index


def render(results_dir, scripts_dir) -> str:
    """The page for the results files ``results_dir/*.json``, their scripts in ``scripts_dir``."""
    results_dir, scripts_dir = Path(results_dir), Path(scripts_dir)
    readme = readme_table(results_dir)
    files = sorted(results_dir.glob("*.json"), key=lambda p: p.name)
    out = [
        "# Benchmark results",
        "",
        "<!-- generated by benchmarks/render_results.py from benchmarks/results/*.json; do not edit:"
        " run `make docs` -->",
        "",
        "Every figure on this page is read from a file in"
        " [`benchmarks/results/`](../benchmarks/results/), the output of one script under"
        " [`benchmarks/`](../benchmarks/) (which file each script writes, and with which command:"
        " [its README](../benchmarks/results/README.md)). Each section gives the file's provenance"
        " as the file records it, and says what it does not record; a **legacy** file was written"
        " before its script recorded command and commit. Each number is labelled as the file says:"
        " *extrapolated* where its key or a flag beside it names an extrapolation or projection,"
        " *estimated* where its key names an estimate, *measured* where a flag says so or where"
        " nothing says otherwise in a benchmark script's output (for the benchmarks on synthetic"
        " landscapes: computed on them in the run), *setting* where its key names a parameter of"
        " the run (budget, protocol, seed, episodes, ...). Floats are shown to 4 significant digits;"
        " each table shows at most 40 rows of the file's top-level and summary numbers. `make docs`"
        " regenerates the page; `benchmarks/render_results.py --check` says whether it is current.",
        "",
        f"{len(files)} files:",
        "",
        "| file | status | commit | date |",
        "| --- | --- | --- | --- |",
    ]
    sections = []
    for path in files:
        section, index = render_file(path, readme, scripts_dir)
        sections += section
        out.append(
            f"| [`{path.name}`](#{_anchor(path.name)}) | {index['status']} | {index['commit']} | {index['date']} |"
        )
    absent = sorted(set(readme) - {p.name for p in files})
    out.append("")
    if absent:
        out.append("Listed in the README but not in the folder:")
        out.append("")
        out += [f"- `{n}`: {readme[n]['status']}" for n in absent]
        out.append("")
    out += sections
    while out and out[-1] == "":
        out.pop()
    return "\n".join(out) + "\n"


def _index_fields(data) -> dict:
    """The short commit(s) and the date(s) a file records, for the page's index."""
    commits, dates = [], []
    for _, d, above in _parts(data) or [("", data if isinstance(data, dict) else {}, ())]:
        prov = part_provenance(d, above)
        if "commit" in prov and prov["commit"][:10] not in commits:
            commits.append(prov["commit"][:10])
        if "date" in prov and prov["date"][:10] not in dates:
            dates.append(prov["date"][:10])
    if isinstance(data, dict) and not dates:
        prov = provenance(data)
        if "date" in prov:
            dates.append(prov["date"][:10])
    short = ", ".join(f"`{c}`" for c in commits[:2]) + (f" (+{len(commits) - 2})" if len(commits) > 2 else "")
    return {"commit": short or "not recorded", "date": ", ".join(dates[:2]) or "not recorded"}


def _anchor(name: str) -> str:
    """GitHub's anchor of the heading ``## `name` ``."""
    return re.sub(r"[^\w\- ]", "", name.lower()).replace(" ", "-")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument(
        "--check", action="store_true", help="exit 1 if the page differs from what it would write"
    )
    ap.add_argument("--results-dir", default=str(RESULTS_DIR))
    ap.add_argument("--scripts-dir", default=str(SCRIPTS_DIR))
    ap.add_argument("--out", default=str(PAGE))
    args = ap.parse_args(argv)
    page = render(args.results_dir, args.scripts_dir)
    out = Path(args.out)
    if args.check:
        old = out.read_text() if out.is_file() else ""
        if old == page:
            return 0
        shown = os.path.relpath(out) if out.resolve().is_relative_to(Path.cwd().resolve()) else str(out)
        diff = list(
            difflib.unified_diff(old.splitlines(), page.splitlines(), shown, "regenerated", lineterm="")
        )
        print(f"{shown} is out of date with its results files: run `make docs` to regenerate it")
        print("\n".join(diff[:30] + ([f"... {len(diff) - 30} more diff lines"] if len(diff) > 30 else [])))
        return 1
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(page)
    return 0


if __name__ == "__main__":
    sys.exit(main())
