"""Splice committed results (docs/results/NAME.md) into README.md between their markers.

The slow tables (chain runs: ``scripts/single_sensor.py``, ``scripts/refixture_table.py``,
``scripts/planner_input_table.py``, ``scripts/ensemble_claims.py``) write their output into
docs/results/NAME.md; the
README block between ``<!-- NAME:begin ... -->`` and ``<!-- NAME:end -->`` is that file
without its first line (the comment that names the command). ``--check`` exits 1 when a
block differs (tests/test_results_docs.py runs it).

Run: ``.venv/bin/python scripts/splice_results.py [--check] [README]``
"""

from __future__ import annotations

import argparse
import re
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
NAMES = ("refixture", "planner-input", "single-sensor", "ensemble")


def block(name: str) -> str:
    """The README block of ``name``: its results file less the first (comment) line."""
    lines = (REPO / "docs" / "results" / f"{name}.md").read_text().splitlines()
    return "\n".join(lines[1:]).strip("\n")


def splice(text: str, name: str) -> str:
    """``text`` with the block of ``name`` between its markers replaced."""
    key = re.escape(name)
    pat = re.compile(rf"(<!-- {key}:begin[^\n]*-->\n)(.*?)(<!-- {key}:end -->)", re.S)
    if not pat.search(text):
        raise SystemExit(f"README: no <!-- {name}:begin/end --> markers")
    return pat.sub(lambda m: m.group(1) + block(name) + "\n" + m.group(3), text, count=1)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("readme", nargs="?", type=Path, default=REPO / "README.md")
    ap.add_argument("--check", action="store_true")
    args = ap.parse_args(argv)
    text = args.readme.read_text()
    new = text
    for name in NAMES:
        new = splice(new, name)
    if args.check:
        if new != text:
            print(
                f"{args.readme}: results blocks differ from docs/results (run "
                "scripts/splice_results.py)",
                file=sys.stderr,
            )
            return 1
        print("results blocks up to date")
        return 0
    args.readme.write_text(new)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
