"""The paper's §3.2 figures beside ours, each in the paper's own window, from a build dir.

Usage::

    python scripts/paper_table.py [--build build/paper] [-o docs/results/paper-table.md]
        [--made-by "make paper"]

Reads every run directory under ``BUILD/runs/`` (``make paper`` writes them; any chain
works, one pipeline per build), groups them into planner × scenario rows as ``posedyn
compare`` does (aborted and left-out runs are counted, not averaged in) and writes two
tables: the figures that compare with ours, each with the paper's window in its words, the
samples of ours that make that window, ours (mean ± sd over the row's usable runs) and
its ``metrics.json`` key; then the figures that cannot be compared, each with why. The
figures and windows are data (``posedyn_cli/report/paper_figures.py``); the windows are
defined in docs/paper-mode.md. The file names the command that wrote it and, with
``--made-by``, the one that made the runs.

Exit 2 for a ``--build`` without run directories or an unwritable ``-o``, 1 for a
malformed run directory or runs of different pipelines; nothing is written then.
"""

from __future__ import annotations

import argparse
import shlex
import sys
from pathlib import Path

from posedyn_cli.errors import PosedynError
from posedyn_cli.io.atomic import atomic_path
from posedyn_cli.io.run_dir import RunDir, read_run_dir
from posedyn_cli.report.statistics import Row, aggregate, check_pipelines, expand_run_dirs
from posedyn_cli.report.tables import paper_apart_table, paper_table

DEFAULT_BUILD = Path("build/paper")
DEFAULT_OUT = Path("docs/results/paper-table.md")


def runs_table(rows: list[Row]) -> str:
    """Per row: all runs, the usable ones (the means are theirs), aborted and left out."""
    lines = [
        "| planner | scenario | runs | usable | aborted | left out |",
        "|---|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(
            f"| {r.planner} | {r.scenario} | {r.n_runs} | {len(r.runs)} | {len(r.aborted)} "
            f"| {len(r.left_out)} |"
        )
    return "\n".join(lines)


def document(rows: list[Row], runs: list[RunDir], command: str, made_by: str = "") -> str:
    """The whole Markdown file: provenance, the runs, both tables."""
    first = runs[0]
    made = f" (made by `{made_by}`)" if made_by else ""
    return "\n".join(
        [
            f"<!-- {command} -->",
            "# The paper's figures beside ours, by window",
            "",
            f"Written by `{command}` from {len(runs)} run(s){made} of pipeline "
            f"`{first.metrics.get('pipeline')}` (sha256 `{first.pipeline_sha256[:16]}`), "
            f"code `{str(first.metrics.get('code_sha256', '?'))[:16]}`. Paper: Actuators "
            "2023, 12(4):179, §3.2 (one real UR5e run per figure unless it says ten "
            "repeats); ours: the simulated cell, mean ± sd over a row's usable runs. Every "
            "figure of ours is taken over the paper's window; the windows are defined in "
            "[Paper mode](../paper-mode.md#metrics-in-the-papers-windows-beside-ours).",
            "",
            "## Runs",
            "",
            runs_table(rows),
            "",
            "## Figures compared, each in the paper's window",
            "",
            paper_table(rows),
            "",
            "## Figures that cannot be compared, and why",
            "",
            paper_apart_table(rows),
            "",
        ]
    )


def main(argv: list[str] | None = None) -> int:
    """Write the table; print where (or a one-line error)."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--build", type=Path, default=DEFAULT_BUILD, help="build dir with runs/")
    ap.add_argument("-o", "--out", type=Path, default=DEFAULT_OUT, help="Markdown to write")
    ap.add_argument("--made-by", default="", help="the command that made the runs, recorded")
    args = ap.parse_args(argv)
    root = args.build / "runs"
    dirs = sorted(p for p in root.glob("[!.]*") if p.is_dir()) if root.is_dir() else []
    if not dirs:
        print(
            f"error: --build {args.build}: no run directories in {root} (expected the "
            "runs of make paper, e.g. build/paper/runs/ds-nominal/rep-00)",
            file=sys.stderr,
        )
        return 2
    if not args.out.parent.is_dir():
        print(f"error: -o {args.out}: directory {args.out.parent} does not exist", file=sys.stderr)
        return 2
    try:
        runs = [read_run_dir(p, load_tables=False) for p in expand_run_dirs(dirs)]
        check_pipelines(runs)
        rows = aggregate(runs)
    except PosedynError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return exc.exit_code
    command = "python scripts/paper_table.py"
    if args.build != DEFAULT_BUILD:
        command += f" --build {args.build}"
    if args.out != DEFAULT_OUT:
        command += f" -o {args.out}"
    if args.made_by:
        command += f" --made-by {shlex.quote(args.made_by)}"
    text = document(rows, runs, command, args.made_by)
    with atomic_path(args.out) as tmp:
        tmp.write_text(text)
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
