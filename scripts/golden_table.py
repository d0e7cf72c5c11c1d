"""Print the golden tolerances (metric, mean, sd, tolerance) as a Markdown table.

The table in docs/checks.md ("The golden tolerances") between the ``golden-table`` markers
is this script's output: ``--update [PAGE]`` rewrites it, ``--check [PAGE]`` exits 1 when it
differs (tests/test_readme_tables.py runs that, so the page cannot drift from
``datasets/golden/metrics.toml``). PAGE defaults to docs/checks.md; ``--update-readme`` and
``--check-readme`` are the older names of the same options (the table left README.md for
docs/checks.md).

Run: ``.venv/bin/python scripts/golden_table.py [--golden FILE] [--repeats M] [--update]``
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from posedyn_cli.io.golden import GoldenFile, read_golden
from posedyn_cli.stages.compare import GOLDEN_KEYS

REPO = Path(__file__).resolve().parents[1]
GOLDEN = REPO / "datasets" / "golden" / "metrics.toml"
#: The page that shows the table.
PAGE = REPO / "docs" / "checks.md"
BEGIN = "<!-- golden-table:begin (scripts/golden_table.py --update) -->"
END = "<!-- golden-table:end -->"


def _num(v: float) -> str:
    return f"{v:.4g}"


def table(golden: GoldenFile, repeats: int) -> str:
    """The Markdown table: one line per row × metric, tolerances for ``repeats`` and ``n``."""
    shown = golden.path.relative_to(REPO) if golden.path.is_relative_to(REPO) else golden.path
    lines = [
        f"Golden file `{shown}`"
        f" (k = {golden.k:g}, pipeline sha256 `{str(golden.meta.get('pipeline_sha256'))[:12]}`)."
        f" Tolerance = max(k · sd · √(1/m + 1/n), floor) for a mean over m runs.",
        "",
        f"| planner | scenario | metric | mean | sd | n | floor | tolerance, m = {repeats} "
        "(CI) | tolerance, m = n |",
        "|---|---|---|---:|---:|---:|---:|---:|---:|",
    ]
    for row in golden.rows:
        for name, e in row.metrics.items():
            lines.append(
                f"| {row.planner} | {row.scenario} | `{name}` | {_num(e.mean)} | "
                f"{_num(e.sd)} | {e.n} | {_num(e.floor)} | "
                f"{_num(e.tolerance(repeats, golden.k))} | "
                f"{_num(e.tolerance(e.n, golden.k))} |"
            )
        if row.abort_reasons:
            reasons = "; ".join(f"`{r}`" for r in row.abort_reasons)
            lines.append(
                f"| {row.planner} | {row.scenario} | abort reasons | {reasons} | | | | | |"
            )
    return "\n".join(lines)


def _splice(text: str, block: str, page: Path) -> str:
    if BEGIN not in text or END not in text:
        raise SystemExit(
            f"{page} has no {BEGIN!r} ... {END!r} block (the table is in {PAGE.relative_to(REPO)})"
        )
    head, rest = text.split(BEGIN, 1)
    _, tail = rest.split(END, 1)
    return f"{head}{BEGIN}\n{block}\n{END}{tail}"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--golden", type=Path, default=GOLDEN)
    ap.add_argument("--repeats", type=int, default=2, help="runs per row in CI (default 2)")
    mode = ap.add_mutually_exclusive_group()
    for flag, dest in (("--update", "update"), ("--check", "check")):
        mode.add_argument(
            flag,
            f"{flag}-readme",
            dest=dest,
            type=Path,
            nargs="?",
            const=PAGE,
            metavar="PAGE",
            help=f"{dest} the table in PAGE (default {PAGE.relative_to(REPO)})",
        )
    args = ap.parse_args(argv)
    block = table(read_golden(args.golden, GOLDEN_KEYS), args.repeats)
    if args.update:
        text = args.update.read_text()
        args.update.write_text(_splice(text, block, args.update))
        print(f"updated {args.update}")
    elif args.check:
        text = args.check.read_text()
        if _splice(text, block, args.check) != text:
            print(
                f"{args.check}: the golden table differs from {args.golden}; run "
                "scripts/golden_table.py --update",
                file=sys.stderr,
            )
            return 1
        print(f"{args.check}: golden table up to date")
    else:
        print(block)
    return 0


if __name__ == "__main__":
    sys.exit(main())
