"""Screenshots of a report for the docs: the page's first screen and its hand section.

Writes ``docs/img/report.png`` (the top of the page: verdict, summary, guide) and
``docs/img/report_hand.png`` (the section with the rendered hand and the two rollouts,
first frames) from the report of a store, built again here so the page is current::

    .venv/bin/python benchmarks/report_screenshots.py --store results/demo.db

The README's screenshot comes from the store of ``make demo`` (block-rotate-z, ``quick``);
the images say nothing a reader could not get by opening that report. Needs Chromium
(``make browser``) and MuJoCo's offscreen rendering (``make render``).
"""

from __future__ import annotations

import argparse
import re
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def section_page(index: Path, section: str) -> Path:
    """A copy of ``index`` holding only ``<section id=section>`` (its styles kept)."""
    page = index.read_text(encoding="utf-8")
    m = re.search(rf'<section id="{re.escape(section)}">.*?</section>', page, re.S)
    if m is None:
        raise SystemExit(f"error: the report {index} has no section {section!r}")
    head = page[: page.index("<main>") + len("<main>")]
    out = index.with_name(f"_{section}.html")
    out.write_text(head + m.group(0) + "</main></body></html>\n", encoding="utf-8")
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--store", required=True, help="store with a pipeline result (e.g. results/demo.db)")
    ap.add_argument("--out", type=Path, default=ROOT / "docs" / "img", help="folder of the PNGs")
    args = ap.parse_args(argv)

    from tactopt.report import build_report
    from tactopt.report.browser import screenshot
    from tactopt.store import open_store

    store_path = Path(args.store)
    if not store_path.is_file():
        print(f"error: store {str(store_path)!r} does not exist", file=sys.stderr)
        return 2
    with tempfile.TemporaryDirectory(prefix="tactopt-shots-") as tmp:
        index = build_report(open_store(store_path), Path(tmp) / "report")
        args.out.mkdir(parents=True, exist_ok=True)
        top = screenshot(index, args.out / "report.png", width=1100, height=1300)
        hand = screenshot(section_page(index, "hand"), args.out / "report_hand.png", width=1100, height=1050)
    print(f"wrote {top} and {hand}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
