"""`--help` stays short at 80 columns; the long explanations live in docs/cli.md.

Every command (found from the parser, groups included) is rendered as a user sees it,
``tactopt ... --help`` with COLUMNS=80 (click's plain layout), and checked: no line over 80
characters; a one-line summary, then at most ``MAX_DESCRIPTION`` lines of description; each
option's (and argument's) help at most ``MAX_OPTION_LINES`` lines; a group's commands one
line each, uncut; and a last line pointing to the command's section of docs/cli.md, whose
heading exists.

A name too wide for click's first column (at most 30 characters, e.g.
``--tensorboard / --no-tensorboard`` or ``--state <pending|running|complete|failed>``) stands
on a line of its own with its help below; that line holds no help and is not counted, so
such an entry may take three lines, two of them help.
"""

from __future__ import annotations

import re
from pathlib import Path

import click
import pytest
import typer

from tactopt.cli import app, main

DOCS = Path(__file__).resolve().parents[2] / "docs" / "cli.md"
WIDTH = 80
MAX_OPTION_LINES = 2
#: Non-blank lines between `Usage:` and the first section: the summary and a short paragraph.
MAX_DESCRIPTION = 8
POINTER = re.compile(r"docs/cli\.md(?:#([\w-]+))?")


def _commands(group: click.Group, path: tuple[str, ...] = ()):
    yield path
    for name, cmd in group.commands.items():
        if isinstance(cmd, click.Group):
            yield from _commands(cmd, (*path, name))
        else:
            yield (*path, name)


COMMANDS = list(_commands(typer.main.get_command(app)))


def render(path, capsys, monkeypatch) -> str:
    monkeypatch.setenv("COLUMNS", str(WIDTH))
    assert main([*path, "--help"]) == 0
    return capsys.readouterr().out


def _blocks(text: str) -> list[list[str]]:
    blocks, cur = [], []
    for line in text.splitlines():
        if line.strip():
            cur.append(line)
        elif cur:
            blocks.append(cur)
            cur = []
    return blocks + ([cur] if cur else [])


def parse(text: str) -> dict:
    """A plain click help: usage, description paragraphs, sections (name -> lines), epilog."""
    blocks = _blocks(text)
    assert blocks and blocks[0][0].startswith("Usage:"), text
    heading = [i for i, b in enumerate(blocks) if re.fullmatch(r"[A-Z]\w*:", b[0])]
    assert heading, text
    first, last = heading[0], heading[-1]
    return {
        "description": blocks[1:first],
        "sections": {blocks[i][0][:-1]: blocks[i][1:] for i in heading},
        "epilog": [ln for b in blocks[last + 1 :] for ln in b],
    }


def entries(lines: list[str]) -> list[tuple[str, list[str]]]:
    """A section's entries: (name, its help lines). A name on its own line holds no help."""
    out = []
    for line in lines:
        if re.match(r"  \S", line):
            name, _, help_ = re.sub(r"\s{2,}", "\0", line.strip(), count=1).partition("\0")
            out.append((name, [help_] if help_ else []))
        else:
            assert out and line.startswith("   "), line
            out[-1][1].append(line.strip())
    return out


def problems(text: str, path: tuple[str, ...]) -> list[str]:
    """What breaks the concise-help rules in one rendered `--help`."""
    found = [f"line of {len(ln)} > {WIDTH} chars: {ln!r}" for ln in text.splitlines() if len(ln) > WIDTH]
    help_ = parse(text)
    description = help_["description"]
    if not description or len(description[0]) != 1:
        found.append(f"the summary is not one line: {description[:1]}")
    n = sum(len(b) for b in description)
    if n > MAX_DESCRIPTION:
        found.append(f"description of {n} lines > {MAX_DESCRIPTION}")
    for section in ("Arguments", "Options"):
        for name, lines in entries(help_["sections"].get(section, [])):
            if len(lines) > MAX_OPTION_LINES:
                found.append(f"{name}: help of {len(lines)} lines > {MAX_OPTION_LINES}")
    for name, lines in entries(help_["sections"].get("Commands", [])):
        if len(lines) != 1 or lines[0].endswith("..."):
            found.append(f"command {name}: its summary is not one uncut line: {lines}")
    epilog = help_["epilog"]
    want = "#" + slug(" ".join(path)) if path else ""
    if len(epilog) != 1 or not epilog[0].strip().endswith("docs/cli.md" + want):
        found.append(f"the help does not end with one line pointing to docs/cli.md{want}: {epilog}")
    return found


def slug(heading: str) -> str:
    """GitHub's anchor of a Markdown heading."""
    return re.sub(r"[^\w\- ]", "", heading.strip().lower()).replace(" ", "-")


def doc_anchors() -> set[str]:
    text = re.sub(r"```.*?```", "", DOCS.read_text(), flags=re.S)  # no headings in code blocks
    return {slug(m) for m in re.findall(r"^#{1,6} (.+)$", text, flags=re.M)}


@pytest.mark.parametrize("path", COMMANDS, ids=[" ".join(p) or "tactopt" for p in COMMANDS])
def test_help_is_concise(path, capsys, monkeypatch):
    text = render(path, capsys, monkeypatch)
    assert problems(text, path) == [], text


def test_every_help_pointer_names_a_heading_of_docs_cli(capsys, monkeypatch):
    anchors = doc_anchors()
    seen = set()
    for path in COMMANDS:
        for anchor in POINTER.findall(render(path, capsys, monkeypatch)):
            if anchor:
                assert anchor in anchors, (path, anchor, sorted(anchors))
                seen.add(anchor)
    # every command but the root points to its own section
    assert seen == {slug(" ".join(p)) for p in COMMANDS if p}


def test_the_root_help_lists_every_command_on_one_line(capsys, monkeypatch):
    commands = entries(parse(render((), capsys, monkeypatch))["sections"]["Commands"])
    assert [name for name, _ in commands] == list(typer.main.get_command(app).commands)
    assert all(len(lines) == 1 for _, lines in commands)


def test_the_checks_catch_a_long_option_help(capsys, monkeypatch):
    """The rules fail a help that breaks them: a 5-line option, a long description."""
    bad = typer.Typer(rich_markup_mode=None, add_completion=False)

    @bad.command(
        help="A summary.\n\n" + "A paragraph that goes on and on. " * 30, epilog="details: docs/cli.md#bad"
    )
    def bad_cmd(x: int = typer.Option(0, metavar="N", help="An option that explains far too much. " * 8)):
        pass

    monkeypatch.setenv("COLUMNS", str(WIDTH))
    typer.main.get_command(bad).main(["--help"], prog_name="bad", standalone_mode=False)
    text = capsys.readouterr().out
    found = problems(text, ("bad",))
    assert "--x N: help of 5 lines > 2" in found, (found, text)
    assert any(p.startswith("description of") for p in found), (found, text)


@pytest.mark.parametrize(
    "path", [p for p in COMMANDS if not p or p == ("configs",)], ids=["tactopt", "configs"]
)
def test_a_bare_group_prints_its_help_and_exits_2(path, capsys, monkeypatch):
    """`tactopt` alone: its help on stdout, one `error:` hint on stderr, status 2 (as with rich)."""
    help_text = render(path, capsys, monkeypatch)
    assert main(list(path)) == 2
    out, err = capsys.readouterr()
    assert out.strip() == help_text.strip()
    assert err.strip() == f"error: (see `{' '.join(('tactopt', *path))} --help`)"
