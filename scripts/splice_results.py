"""Splice committed results (docs/results/NAME.md) into the docs pages between their markers.

The slow tables (chain runs: ``scripts/single_sensor.py``, ``scripts/refixture_table.py``,
``scripts/planner_input_table.py``, ``scripts/ensemble_claims.py``) write their output into
docs/results/NAME.md; the block of a page (``PAGES``: docs/robot-recordings.md for the
first three, docs/results.md for the ensemble) between ``<!-- NAME:begin ... -->`` and
``<!-- NAME:end -->`` is that file without its first line (the comment that names the
command). ``--check`` exits 1 when a block differs (tests/test_results_docs.py runs it).

Run: ``.venv/bin/python scripts/splice_results.py [--check] [PAGE ...]``; without a PAGE,
every page of ``PAGES`` with all its blocks; a PAGE given by path gets the blocks whose
markers it holds.
"""

from __future__ import annotations

import argparse
import re
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
#: The page (relative to the repository) that shows each results block.
PAGES = {
    "docs/robot-recordings.md": ("refixture", "planner-input", "single-sensor"),
    "docs/results.md": ("ensemble",),
}
NAMES = tuple(name for names in PAGES.values() for name in names)


def block(name: str) -> str:
    """The page block of ``name``: its results file less the first (comment) line."""
    lines = (REPO / "docs" / "results" / f"{name}.md").read_text().splitlines()
    return "\n".join(lines[1:]).strip("\n")


def _pattern(name: str) -> re.Pattern[str]:
    key = re.escape(name)
    return re.compile(rf"(<!-- {key}:begin[^\n]*-->\n)(.*?)(<!-- {key}:end -->)", re.S)


def splice(text: str, name: str, page: Path | str = "page") -> str:
    """``text`` with the block of ``name`` between its markers replaced."""
    pat = _pattern(name)
    if not pat.search(text):
        raise SystemExit(f"{page}: no <!-- {name}:begin/end --> markers")
    return pat.sub(lambda m: m.group(1) + block(name) + "\n" + m.group(3), text, count=1)


def _targets(pages: list[Path]) -> list[tuple[Path, tuple[str, ...]]]:
    if not pages:
        return [(REPO / rel, names) for rel, names in PAGES.items()]
    out = []
    for page in pages:
        text = page.read_text()
        names = tuple(n for n in NAMES if _pattern(n).search(text))
        if not names:
            raise SystemExit(f"{page}: no results block ({', '.join(NAMES)})")
        out.append((page, names))
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("pages", nargs="*", type=Path, metavar="PAGE")
    ap.add_argument("--check", action="store_true")
    args = ap.parse_args(argv)
    stale = []
    for page, names in _targets(args.pages):
        text = page.read_text()
        new = text
        for name in names:
            new = splice(new, name, page)
        if new == text:
            continue
        if args.check:
            stale.append(page)
        else:
            page.write_text(new)
    if args.check:
        if stale:
            for page in stale:
                print(
                    f"{page}: results blocks differ from docs/results (run "
                    "scripts/splice_results.py)",
                    file=sys.stderr,
                )
            return 1
        print("results blocks up to date")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
