"""The drift of every golden metric between the locked environment and another one.

Run: ``PYTHON scripts/drift_table.py [--lock requirements/lock.txt] [-o drift.md]
GOLDEN=CHAIN_DIR...`` with the interpreter of the environment under test (``make
test-latest`` runs it in ``build/latest/venv``). Each ``GOLDEN=CHAIN_DIR`` pairs a golden
file (made in the locked environment) with a chain built in this one (its ``runs/*``
directories of repeats, as ``make golden-check`` leaves them). Prints, and writes with
``-o``, Markdown: the packages whose versions differ from the lock, the environment the
golden file recorded against the runs', and per golden file one row per checked metric:
locked value, value here, Δ, the golden tolerance for this many runs and whether Δ is
within it; then how many of them are. Exit code 1 when any metric is out of tolerance.
"""

from __future__ import annotations

import argparse
import importlib.util
import math
import sys
from pathlib import Path

from posedyn_cli.io.golden import read_golden
from posedyn_cli.io.run_dir import read_run_dir
from posedyn_cli.stages.compare import (
    GOLDEN_KEYS,
    aggregate,
    check_golden,
    expand_run_dirs,
    run_environment_differences,
)

ROOT = Path(__file__).resolve().parents[1]


def _lock_differences(lock: Path) -> list[str]:
    spec = importlib.util.spec_from_file_location("check_env", ROOT / "scripts" / "check_env.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return list(module.differences(lock))


def drift_section(golden_path: Path, chain: Path) -> tuple[list[str], int, int]:
    """Markdown lines of one golden file against one chain; (lines, within, checked)."""
    golden = read_golden(golden_path, GOLDEN_KEYS)
    run_dirs = expand_run_dirs(sorted(p for p in (chain / "runs").iterdir() if p.is_dir()))
    runs = [read_run_dir(p, load_tables=False) for p in run_dirs]
    report = check_golden(aggregate(runs), golden, runs, allow_code_change=True)
    lines = [f"### {golden_path} against {chain} ({len(runs)} runs)", ""]
    env = run_environment_differences(golden, runs)
    lines.append(
        "Environment against the golden file's: " + ("; ".join(env) if env else "the same") + "."
    )
    lines += ["", "| row | metric | locked | here | Δ | tolerance | within |"]
    lines.append("|---|---|---:|---:|---:|---:|---|")
    for c in report.checks:
        here = f"{c.measured:.4g}" if math.isfinite(c.measured) else "—"
        delta = f"{c.measured - c.expected:+.3g}" if math.isfinite(c.measured) else "—"
        lines.append(
            f"| {c.planner}/{c.scenario} | {c.metric} | {c.expected:.4g} | {here} (n={c.n}) "
            f"| {delta} | {c.tolerance:.3g} | {'yes' if c.ok else '**no**'} |"
        )
    for p, s in report.missing_rows:
        lines.append(f"| {p}/{s} | (no usable run) | | | | | **no** |")
    for p, s, reason in report.new_abort_reasons:
        lines.append(f"| {p}/{s} | new stop reason: {reason} | | | | | **no** |")
    within = sum(c.ok for c in report.checks)
    checked = len(report.checks) + len(report.missing_rows) + len(report.new_abort_reasons)
    lines += ["", f"{within} of {checked} within the golden tolerance.", ""]
    lines += [f"- note: {n}" for n in report.notes]
    return lines, within, checked


def main(argv: list[str] | None = None) -> int:
    """Command-line entry."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("pairs", nargs="+", metavar="GOLDEN=CHAIN_DIR")
    parser.add_argument("--lock", type=Path, default=ROOT / "requirements" / "lock.txt")
    parser.add_argument("-o", "--output", type=Path)
    args = parser.parse_args(argv)
    out = ["## Drift from the locked environment", ""]
    moved = _lock_differences(args.lock)
    other = [
        m.replace(" installed, the lock has ", " (lock ") + ")"
        for m in moved
        if " installed, the lock has " in m and "not installed" not in m
    ]
    absent = [m.split(":")[0] for m in moved if "not installed" in m]
    out.append("Versions that differ from the lock: " + (", ".join(other) or "none") + ".")
    if absent:
        out.append(f"Locked but not installed here (not used by the checks): {', '.join(absent)}.")
    out.append("")
    status = 0
    for pair in args.pairs:
        golden, sep, chain = pair.partition("=")
        if not sep or not Path(golden).is_file() or not (Path(chain) / "runs").is_dir():
            print(f"drift_table: {pair}: expected GOLDEN=CHAIN_DIR with runs/", file=sys.stderr)
            return 2
        lines, within, checked = drift_section(Path(golden), Path(chain))
        out += lines
        status = status or int(within < checked)
    text = "\n".join(out) + "\n"
    if args.output is not None:
        args.output.parent.mkdir(parents=True, exist_ok=True)
        tmp = args.output.with_name(args.output.name + ".tmp")
        tmp.write_text(text)
        tmp.replace(args.output)
    print(text, end="")
    return status


if __name__ == "__main__":
    sys.exit(main())
