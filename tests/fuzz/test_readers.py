"""Fuzzing the readers of the files a user hands in: the bad-input contract, for any input.

Each reader (plan TOML, config TOML and JSON, runs CSV, cost file TOML and JSON, hand spec)
gets (a) arbitrary bytes and text in a file with its suffix and (b) structural mutations of
a valid file: a value replaced by a random TOML/JSON value of another type (nested tables,
lists of lists, huge ints, inf and NaN, empty and long strings, a nesting too deep for the
parser, an integer of more digits than Python reads), a key deleted or added, a line
duplicated, dropped or cut, the file truncated. The reader either returns (the value is
not inspected) or raises a :class:`~tactopt.errors.TactoptError` whose message is non-empty,
at most :data:`MAX_MESSAGE` characters, and, where a key's value was replaced by one of
another kind, names that key. Any other exception fails the test.

Hypothesis runs derandomized (the same examples on every run, so CI is deterministic), with
example counts that keep the file under a minute on two slow cores; a hand spec compiles its
MuJoCo model on every load, so it gets fewer.
"""

from __future__ import annotations

import copy
import csv
import io
import json
import time
from pathlib import Path

import pytest
import tomli_w
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from tactopt.analysis.costgap import CostModel
from tactopt.analysis.csvio import MAX_ROW_CHARS, MAX_ROW_FIELDS, RunsCSVError, read_runs_csv
from tactopt.configs import load_config_file
from tactopt.errors import TactoptError
from tactopt.hands.spec import load_hand_spec
from tactopt.runner.plan import load_plan

#: The longest error message accepted: a message quotes at most ~80 characters of a value.
MAX_MESSAGE = 500


def fuzz_settings(n: int):
    return settings(
        max_examples=n,
        deadline=None,
        derandomize=True,
        database=None,  # derandomized: nothing to replay, no .hypothesis/ folder
        suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
    )


# -- the valid files --------------------------------------------------------------------

#: A two-fingered hand (thumb, index: a distal pad and a tip each) and a palm pad, its touch
#: sensors named by the convention (``touch_<finger>_<segment>``), as tests/hands' tiny hand.
MJCF = """<mujoco model="fuzz-hand">
  <worldbody>
    <body name="palm" pos="0 0 0.1">
      <geom type="box" size="0.04 0.03 0.01" mass="0.1"/>
      <site name="s_palm" type="box" pos="0 0 0.011" size="0.02 0.03 0.002"/>
      <body name="thumb_distal" pos="-0.03 0 0.01">
        <joint name="thumb_j" type="hinge" axis="0 1 0" range="-1 1"/>
        <geom type="capsule" fromto="0 0 0 0 0 0.03" size="0.007" mass="0.01"/>
        <site name="s_thumb_distal" type="capsule" fromto="0 0 0 0 0 0.03" size="0.008"/>
        <site name="s_thumb_tip" type="sphere" pos="0 0 0.03" size="0.006"/>
      </body>
      <body name="index_distal" pos="0.03 0 0.01">
        <joint name="index_j" type="hinge" axis="0 1 0" range="-1 1"/>
        <geom type="capsule" fromto="0 0 0 0 0 0.03" size="0.007" mass="0.01"/>
        <site name="s_index_distal" type="capsule" fromto="0 0 0 0 0 0.03" size="0.008"/>
        <site name="s_index_tip" type="sphere" pos="0 0 0.03" size="0.006"/>
      </body>
    </body>
  </worldbody>
  <sensor>
    <touch name="touch_palm_0" site="s_palm"/>
    <touch name="touch_thumb_distal" site="s_thumb_distal"/>
    <touch name="thumb_nail" site="s_thumb_tip"/>
    <touch name="touch_index_distal" site="s_index_distal"/>
    <touch name="touch_index_tip" site="s_index_tip"/>
  </sensor>
</mujoco>
"""

PLAN = {
    "name": "fuzz",
    "tasks": ["block-rotate-z"],
    "configs": ["A21", "A0", "A21[Thumb2,Ring2]"],
    "seeds": [0, 1],
    "budget": "smoke",
}
CONFIG_SUBSET = {"name": "pads", "description": "two pads", "base": "A21", "channels": ["Thumb2", "Ring2"]}
CONFIG_CHANNELS = {
    "name": "tips",
    "hand": "shadow",
    "channels": [
        {"name": "ThumbTip", "sensors": ["thtip_tip"]},
        {"name": "ForeTip", "sensors": ["robot0:TS_fftip_tip"]},
    ],
}
COST = {"exponent": 1.5, "costs": {"Palm": 3.0, "Thumb4": 2, "default": 1.0}}
SPEC = {
    "name": "fuzz-hand",
    "description": "two fingers",
    "model": "fuzz.xml",
    "fingers": ["thumb", "index"],
    "object": "cube",
    "goal": "orientation",
    "palm_body": "palm",
    "pattern": "^touch_(?P<finger>thumb|index)_(?P<segment>distal|tip)$",
    "palm_pattern": "^touch_palm(_\\w+)?$",
    "sensors": {"thumb_nail": {"finger": "thumb", "segment": "tip"}},
}
CSV_ROWS = [
    ["config", "success", "seed", "task"],
    ["A21", "0.4", "0", "block"],
    ["A21[Thumb2,Ring2]", "0.3", "1", "block"],
    ["0" * 20 + "1", "0.25", "0", "block"],
    ["A0", "0.2", "", ""],
    ["A92", "0.5", "2", "block"],
]

# -- values and mutations ---------------------------------------------------------------

HUGE = "@@huge-int@@"  # replaced in the file's text by an integer of 5000 digits
DEEP = "@@deep@@"  # replaced by a list nested 2000 deep
_SENTINELS = {json.dumps(HUGE): "9" * 5000, json.dumps(DEEP): "[" * 2000 + "]" * 2000}

scalars = st.one_of(
    st.booleans(),
    # seeds = N makes a plan of N seeds (a list of N ints): values of 10**7..10**10 would
    # take gigabytes, so the ints are small or past any list (2**63) rather than in between
    st.integers(min_value=-(10**6), max_value=10**6),
    st.sampled_from([2**63, -(2**63), 10**30, 10**300]),
    st.floats(),  # inf, -inf and NaN included (TOML and Python's JSON write them)
    st.text(max_size=12),
    st.sampled_from(["", "x" * 3000, "A21[" + "Thumb2," * 500 + "]", "A21", "A0", "smoke", "thumb", "palm"]),
    st.sampled_from([HUGE, DEEP]),
)
values = st.recursive(
    scalars,
    lambda inner: st.lists(inner, max_size=3) | st.dictionaries(st.text(max_size=6), inner, max_size=3),
    max_leaves=8,
)


def _kind(v) -> str:
    if isinstance(v, bool):
        return "bool"
    if isinstance(v, (int, float)):
        return "number"
    return type(v).__name__


def _paths(doc, prefix=()):
    """Every path (keys and list indices) to a value inside ``doc``."""
    items = doc.items() if isinstance(doc, dict) else enumerate(doc) if isinstance(doc, list) else ()
    for k, v in items:
        yield (*prefix, k)
        yield from _paths(v, (*prefix, k))


def _dump(doc: dict, fmt: str) -> str:
    text = tomli_w.dumps(doc) if fmt == "toml" else json.dumps(doc, indent=1)
    for quoted, raw in _SENTINELS.items():
        text = text.replace(quoted, raw)
    return text


@st.composite
def text_mutation(draw, text: str) -> str:
    """A line duplicated, dropped or cut, random text inserted, or the file truncated."""
    lines = text.splitlines(keepends=True) or [""]
    i = draw(st.integers(0, len(lines) - 1))
    how = draw(st.sampled_from(["duplicate", "drop", "cut", "insert", "truncate"]))
    if how == "duplicate":
        lines.insert(i, lines[i])
    elif how == "drop":
        del lines[i]
    elif how == "cut":
        lines[i] = lines[i][: draw(st.integers(0, len(lines[i])))]
    elif how == "insert":
        at = draw(st.integers(0, len(lines[i])))
        lines[i] = lines[i][:at] + draw(st.text(max_size=20)) + lines[i][at:]
    else:
        return text[: draw(st.integers(0, len(text)))]
    return "".join(lines)


@st.composite
def doc_mutation(draw, doc: dict, fmt: str) -> tuple[str, str | None]:
    """``(text, key)``: the file after one mutation; ``key`` is the key whose value was
    replaced by one of another kind (an error must name it), else None."""
    doc = copy.deepcopy(doc)
    how = draw(st.sampled_from(["replace", "replace", "replace", "delete", "add", "text"]))
    if how == "text":
        return draw(text_mutation(_dump(doc, fmt))), None
    if how == "add":
        at = draw(st.sampled_from([(), *[p for p in _paths(doc) if isinstance(_get(doc, p), dict)]]))
        _get(doc, at)[draw(st.text(max_size=10))] = draw(values)
        return _dump(doc, fmt), None
    path = draw(st.sampled_from(list(_paths(doc))))
    parent, last = _get(doc, path[:-1]), path[-1]
    if how == "delete":
        del parent[last]
        return _dump(doc, fmt), None
    old, new = parent[last], draw(values)
    parent[last] = new
    # the parser itself refuses a sentinel (too deep, too many digits), before any key is read
    parsed = not any(x in json.dumps(new) for x in (HUGE, DEEP))
    key = last if isinstance(last, str) and _kind(new) != _kind(old) and parsed else None
    return _dump(doc, fmt), key


def _get(doc, path):
    for k in path:
        doc = doc[k]
    return doc


def _csv_text(rows, quote: bool) -> str:
    if not quote:  # as a hand-written file: an A21[a,b] config unquoted, split at its commas
        return "".join(",".join(r) + "\n" for r in rows)
    buf = io.StringIO()
    csv.writer(buf, lineterminator="\n").writerows(rows)
    return buf.getvalue()


cells = st.one_of(
    st.text(max_size=20),
    st.sampled_from(
        [
            "",
            " ",
            "nan",
            "inf",
            "-1",
            "1e999",
            "9" * 5000,
            "x" * 200_000,  # past csv's field limit (131072)
            "A21[" + "Thumb2," * 20_000 + "Thumb2]",
            'A21["Thumb2"]',
            "A21[Thumb2",
            "A17",
            "cfg.toml",
        ]
    ),
)


@st.composite
def csv_mutation(draw) -> tuple[str, int | None]:
    """``(text, row)``: the runs CSV after one mutation; ``row`` is the data row whose
    config, success or seed cell was replaced (an error must name it), else None."""
    rows = [list(r) for r in CSV_ROWS]
    how = draw(st.sampled_from(["cell", "cell", "cell", "drop_column", "add_column", "text"]))
    quote = draw(st.booleans())
    row = None
    if how == "cell":
        i = draw(st.integers(0, len(rows) - 1))
        j = draw(st.integers(0, len(rows[0]) - 1))
        rows[i][j] = value = draw(cells)
        plain = not any(c in value for c in ',"\r\n') and len(value) < 100_000
        row = i if i > 0 and j < 3 and plain else None
    elif how == "drop_column":
        j = draw(st.integers(0, len(rows[0]) - 1))
        for r in rows:
            del r[j]
    elif how == "add_column":
        for r in rows:
            r.append(draw(cells))
    text = _csv_text(rows, quote)
    if how == "text":
        text = draw(text_mutation(text))
    return text, row


# -- the readers ------------------------------------------------------------------------

READERS = {
    "plan": (".toml", load_plan),
    "config-toml": (".toml", load_config_file),
    "config-json": (".json", load_config_file),
    "runs-csv": (".csv", read_runs_csv),
    "cost-toml": (".toml", CostModel.from_file),
    "cost-json": (".json", CostModel.from_file),
    "hand-spec": (".toml", lambda p: load_hand_spec(p, register=False)),
}


def check(reader: str, path: Path, key=None) -> str | None:
    """The contract: a result, or a TactoptError of a short message (naming ``key``).

    Returns the message (None when the file was read).
    """
    try:
        READERS[reader][1](path)
    except TactoptError as e:
        msg = str(e)
        assert msg, f"{reader}: empty message"
        assert len(msg) <= MAX_MESSAGE, f"{reader}: a message of {len(msg)} characters: {msg[:600]}"
        if key is not None:
            assert str(key) in msg, f"{reader}: the message does not name {key!r}: {msg}"
        return msg
    return None


@pytest.fixture
def folder(tmp_path: Path) -> Path:
    (tmp_path / "fuzz.xml").write_text(MJCF)
    return tmp_path


def test_the_valid_files_are_valid(folder):
    """The starting points of the mutations load."""
    for reader, text in [
        ("plan", _dump(PLAN, "toml")),
        ("config-toml", _dump(CONFIG_SUBSET, "toml")),
        ("config-toml", _dump(CONFIG_CHANNELS, "toml")),
        ("config-json", _dump(CONFIG_CHANNELS, "json")),
        ("cost-toml", _dump(COST, "toml")),
        ("cost-json", _dump(COST, "json")),
        ("hand-spec", _dump(SPEC, "toml")),
        ("runs-csv", _csv_text(CSV_ROWS, quote=False)),
        ("runs-csv", _csv_text(CSV_ROWS, quote=True)),
    ]:
        p = folder / f"valid{READERS[reader][0]}"
        p.write_text(text)
        assert READERS[reader][1](p) is not None, reader
    assert len(read_runs_csv(p)) == 4


raw_inputs = st.one_of(st.binary(max_size=300), st.text(max_size=300).map(str.encode))


@pytest.mark.parametrize("reader", list(READERS))
@fuzz_settings(100)
@given(data=raw_inputs)
def test_arbitrary_bytes(folder, reader, data):
    p = folder / f"input{READERS[reader][0]}"
    p.write_bytes(data)
    check(reader, p)


_DOCS = {
    "plan": [(PLAN, "toml")],
    "config-toml": [(CONFIG_SUBSET, "toml"), (CONFIG_CHANNELS, "toml")],
    "config-json": [(CONFIG_SUBSET, "json"), (CONFIG_CHANNELS, "json")],
    "cost-toml": [(COST, "toml")],
    "cost-json": [(COST, "json")],
    "hand-spec": [(SPEC, "toml")],
}


def _mutate_and_check(folder: Path, reader: str, data) -> None:
    doc, fmt = data.draw(st.sampled_from(_DOCS[reader]), label="valid file")
    text, key = data.draw(doc_mutation(doc, fmt), label="mutation")
    p = folder / f"input{READERS[reader][0]}"
    p.write_text(text)
    check(reader, p, key)


@pytest.mark.parametrize(
    "reader",
    [r for r in _DOCS if r != "hand-spec"],
)
@fuzz_settings(200)
@given(data=st.data())
def test_mutated_files(folder, reader, data):
    _mutate_and_check(folder, reader, data)


@fuzz_settings(40)  # a hand spec compiles its MuJoCo model on every load
@given(data=st.data())
def test_mutated_hand_spec(folder, data):
    _mutate_and_check(folder, "hand-spec", data)


@fuzz_settings(300)
@given(mutation=csv_mutation())
def test_mutated_runs_csv(folder, mutation):
    text, row = mutation
    p = folder / "input.csv"
    p.write_text(text)
    msg = check("runs-csv", p)
    if msg is not None and row is not None:  # a bad cell: the message names its row or line
        assert f"row {row} " in msg or f"line {row + 1}" in msg, msg


# -- the cases measured before the readers were hardened (issue 23) ----------------------


def _csv_error(folder: Path, text: str) -> str:
    p = folder / "runs.csv"
    p.write_text(text)
    with pytest.raises(RunsCSVError) as e:
        read_runs_csv(p)
    return str(e.value)


def test_a_line_of_a_million_commas_is_refused_at_once(folder):
    """Was > 240 s (quadratic in the channels named) and a message quoting the whole field."""
    t0 = time.perf_counter()
    msg = _csv_error(folder, "config,success\nA21[" + "Thumb2," * 10**6 + "Thumb2],0.5\n")
    assert time.perf_counter() - t0 < 5
    assert "row 1 (line 2): 1000002 fields;" in msg and f"at most {MAX_ROW_FIELDS}" in msg


def test_a_config_naming_a_channel_thousands_of_times_is_linear_and_clipped(folder):
    t0 = time.perf_counter()
    msg = _csv_error(folder, "config,success\nA21[" + "Thumb2," * 5000 + "Thumb2],0.5\n")
    assert time.perf_counter() - t0 < 2  # was 0.4 s at 5000 and 4x per doubling
    assert "row 1 (line 2): bad 'config' 'A21[Thumb2,Thumb2," in msg and "(35011 characters)" in msg
    assert "listed twice" in msg and len(msg) < 300


def test_a_field_past_csvs_limit_is_an_error_naming_the_line(folder):
    """Was ``_csv.Error: field larger than field limit (131072)`` and a traceback."""
    msg = _csv_error(folder, 'config,success\nA21,0.5\n"' + "x" * 5_000_000 + '",0.5\n')
    assert "row 2 (line 3): a field is longer than 131072 characters" in msg


def test_a_row_past_the_character_cap_is_refused(folder):
    row = ",".join(["x" * 120_000] * 9)  # each field under csv's limit, the row over the cap
    msg = _csv_error(folder, "config,success," + ",".join(f"c{i}" for i in range(7)) + "\n" + row + "\n")
    assert f"row 1 (line 2): {9 * 120_000 + 8} characters;" in msg and str(MAX_ROW_CHARS) in msg


@pytest.mark.parametrize(
    "text,shown",
    [
        ("config,success\nA21," + "7" * 1000 + "x\n", "'success' '" + "7" * 80 + "'... (1001 characters)"),
        (
            "config,success,seed\nA21,0.5," + "s" * 1000 + "\n",
            "'seed' '" + "s" * 80 + "'... (1000 characters)",
        ),
        (
            "config,success,seed\nA21,0.5,-" + "9" * 1000 + "\n",
            "'seed' '-" + "9" * 79 + "'... (1001 characters)",
        ),
        (",".join(f"col{i}" for i in range(5000)) + "\n", "'col9', ... (5000 items)]"),
        ("config,success," + "dup," * 3000 + "\n", "(columns: ['config', 'success', 'dup',"),
    ],
    ids=["success", "seed", "negative-seed", "header", "duplicated-header"],
)
def test_csv_messages_quote_at_most_80_characters_of_a_value(folder, text, shown):
    msg = _csv_error(folder, text)
    assert shown in msg and len(msg) < 400, msg


@pytest.mark.parametrize(
    "reader,doc,key",
    [
        ("config-toml", {**CONFIG_SUBSET, "name": [1]}, "'name' must be a string, got [1]"),
        ("config-toml", {**CONFIG_SUBSET, "base": {"a": 1}}, "'base' must be a string, got {'a': 1}"),
        ("config-toml", {**CONFIG_SUBSET, "channels": [[1]]}, "'channels' is a list of channel names"),
        ("config-toml", {"name": "c", "channels": [[1]]}, "channel #1 needs 'name' and 'sensors'"),
        ("config-toml", {**CONFIG_SUBSET, "description": {}}, "'description' must be a string, got {}"),
        ("config-json", {**CONFIG_SUBSET, "hand": []}, "'hand' must be a string, got []"),
        (
            "config-json",
            {**CONFIG_CHANNELS, "channels": [{"name": [1], "sensors": []}]},
            "channel #1: 'name'",
        ),
        ("cost-toml", {"costs": {"Thumb2": {"x": 1}}}, "'Thumb2' must be a finite number, got {'x': 1}"),
        ("cost-toml", {"exponent": "2"}, "'exponent' must be a finite number, got '2'"),
        ("cost-json", {"exponent": 1e308}, "exponent must be > 0 and at most 100, got 1e+308"),
        ("cost-json", {"costs": {"Palm": 10**400}}, "'Palm' must be a finite number, got 1000000"),
        ("hand-spec", {**SPEC, "description": []}, "'description' must be a string, got []"),
        ("hand-spec", {**SPEC, "palm_body": 3}, "'palm_body' must be a string, got 3"),
        ("hand-spec", {**SPEC, "pattern": 5}, "'pattern' must be a string, got 5"),
        ("hand-spec", {**SPEC, "palm_pattern": []}, "'palm_pattern' must be a string, got []"),
        ("hand-spec", {**SPEC, "sensors": {"a": 5}}, "[sensors] 'a': the model has no touch sensor"),
        ("hand-spec", {**SPEC, "fingers": "thumb"}, "'fingers' must be a non-empty list"),
        ("hand-spec", {**SPEC, "pattern": "(" * 500 + ")" * 500}, "pattern: not a regular expression"),
        ("hand-spec", {**SPEC, "model": "m" * 5000 + ".xml"}, "... (5"),
    ],
)
def test_a_mistyped_value_is_one_error_naming_its_key(folder, reader, doc, key):
    suffix = READERS[reader][0]
    p = folder / f"input{suffix}"
    p.write_text(_dump(doc, "json" if suffix == ".json" else "toml"))
    msg = check(reader, p)
    assert msg is not None and key in msg, msg


@pytest.mark.parametrize("sentinel,said", [(HUGE, "a number on line"), (DEEP, "nested too deeply")])
@pytest.mark.parametrize("reader", ["config-toml", "config-json", "cost-toml", "cost-json", "hand-spec"])
def test_what_the_parsers_refuse_is_an_error(folder, reader, sentinel, said):
    """Was a ValueError (an int of 5000 digits) and a RecursionError (a list 2000 deep)."""
    suffix = READERS[reader][0]
    p = folder / f"input{suffix}"
    p.write_text(_dump({"name": sentinel}, "json" if suffix == ".json" else "toml"))
    msg = check(reader, p)
    assert msg is not None and said in msg, msg
