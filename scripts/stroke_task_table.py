"""The three planners on tasks of many strokes, per stroke and per interaction.

Usage::

    python scripts/stroke_task_table.py [--chain zigzag=build/zigzag]
        [--chain wiping=build/wiping] [--out docs/results/stroke-tasks.md]

Reads ``BUILD/runs/{ds,dmp,offline}-{nominal,interaction}/rep-XX/metrics.json`` (``make
zigzag`` / ``make wiping``) and prints, per chain:

- per planner and scenario: runs completed, coverage (mean and the lowest), the lowest
  per-stroke coverage, position RMSE;
- per planner, under interaction: how many of the operator's interactions recontacted on
  the stroke the hand interrupted (``stroke_recontact == stroke_grab``), and the resume
  distances (arc along the demo from the hand's let-go to the recontact, mm; a run that
  never recontacted counts as not resumed);
- the DS against the DMP repeat by repeat: the repeats in which the DS's largest resume
  distance is smaller than the DMP's, and interaction by interaction.
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path
from typing import Any

PLANNERS = ("ds", "dmp", "offline")


def _runs(build: Path, name: str) -> list[dict[str, Any]]:
    root = build / "runs" / name
    dirs = sorted(p for p in root.glob("rep-*") if (p / "metrics.json").is_file())
    return [json.loads((d / "metrics.json").read_text()) for d in dirs]


def _num(v: Any) -> float:
    """A JSON number, NaN for null (metrics.json writes NaN as null)."""
    return float(v) if isinstance(v, int | float) and not isinstance(v, bool) else math.nan


def _resumes(m: dict[str, Any]) -> list[float]:
    return [abs(_num(o["resume_distance_m"])) for o in m.get("operator_interactions", [])]


def _largest(m: dict[str, Any]) -> float:
    r = _resumes(m)
    return math.inf if not r or any(not math.isfinite(v) for v in r) else max(r)


def chain_table(name: str, build: Path) -> list[str]:
    """The Markdown lines of one chain."""
    lines = [f"## {name} ({build})", ""]
    lines += [
        "| planner | scenario | completed | coverage, mean (lowest) | lowest stroke coverage "
        "| position RMSE (mm) |",
        "|---|---|---|---|---|---|",
    ]
    for planner in PLANNERS:
        for scenario in ("nominal", "interaction"):
            runs = _runs(build, f"{planner}-{scenario}")
            if not runs:
                continue
            done = sum(m.get("outcome") == "completed" for m in runs)
            cov = [_num(m["coverage"]) for m in runs]
            strokes = [_num(s["coverage"]) for m in runs for s in m.get("strokes", [])]
            pos = [_num(m["position_rmse_m"]) * 1e3 for m in runs]
            lowest = f"{100 * min(strokes):.1f} %" if strokes else "—"
            mean = 100 * sum(cov) / len(cov)
            lines.append(
                f"| {planner} | {scenario} | {done}/{len(runs)} | {mean:.1f} % "
                f"({100 * min(cov):.1f} %) | {lowest} | {sum(pos) / len(pos):.2f} |"
            )
    lines += [
        "",
        "| planner | interactions | recontact on the interrupted stroke "
        "| resume distance, median (largest) (mm) |",
        "|---|---|---|---|",
    ]
    inter = {p: _runs(build, f"{p}-interaction") for p in PLANNERS}
    for planner, runs in inter.items():
        ops = [o for m in runs for o in m.get("operator_interactions", [])]
        if not ops:
            continue
        same = sum(o.get("stroke_recontact") == o.get("stroke_grab") for o in ops)
        dist = sorted(abs(_num(o["resume_distance_m"])) * 1e3 for o in ops)
        finite = [d for d in dist if math.isfinite(d)]
        med = f"{finite[len(finite) // 2]:.1f}" if finite else "—"
        big = f"{max(finite):.1f}" if finite else "—"
        never = len(dist) - len(finite)
        lines.append(
            f"| {planner} | {len(ops)} | {same}/{len(ops)} | {med} ({big})"
            + (f"; {never} never recontacted" if never else "")
            + " |"
        )
    ds, dmp = inter["ds"], inter["dmp"]
    pairs = list(zip(ds, dmp, strict=False))
    if pairs:
        by_repeat = sum(_largest(a) < _largest(b) for a, b in pairs)
        each = [(x, y) for a, b in pairs for x, y in zip(_resumes(a), _resumes(b), strict=False)]
        nearer = sum(x < y or (math.isfinite(x) and not math.isfinite(y)) for x, y in each)
        lines += [
            "",
            f"The DS resumed nearer the release than the DMP in {by_repeat} of {len(pairs)} "
            f"repeats (its largest resume distance against the DMP's) and in {nearer} of "
            f"{len(each)} interactions taken one by one.",
        ]
    return [*lines, ""]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--chain", action="append", metavar="NAME=BUILD", default=[])
    ap.add_argument("--out", type=Path, default=None, help="also write the table here")
    args = ap.parse_args()
    chains = args.chain or ["zigzag=build/zigzag", "wiping=build/wiping"]
    lines = ["# Tasks of many strokes: DS, DMP and offline", ""]
    for spec in chains:
        name, _, build = spec.partition("=")
        lines += chain_table(name, Path(build or name))
    text = "\n".join(lines)
    print(text)
    if args.out is not None:
        args.out.write_text(text + "\n")


if __name__ == "__main__":
    main()
