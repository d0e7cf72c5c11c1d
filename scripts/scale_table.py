"""The short scenarios beside the paper-scale ones: the demos and every planner's runs.

Usage::

    make paper REPEATS=N && make demo REPEATS=N
    make paper-scale REPEATS=N && make layup-paper-scale REPEATS=N
    .venv/bin/python scripts/scale_table.py [--pair paper=build/paper:build/paper-scale]
        [--pair layup=build:build/layup-paper-scale] [--out docs/results/paper-scale.md]

Each ``--pair LABEL=SHORT:SCALE`` names the build directory of a short chain and of its
paper-scale chain (default: ``paper.toml`` beside ``paper-scale.toml`` and ``layup.toml``
beside ``layup-paper-scale.toml``). Reads each chain's ``BUILD/demo2.parquet`` and
``BUILD/runs/PLANNER-SCENARIO/rep-XX/metrics.json`` and prints the demos (duration, the
contact force's range over 1 s windows, the demo's 0.6 N jitter averaged out, and the
share of samples where 0.18 F_demo, the desired force while reaching, eq. 13 and §3.2,
clears the 3 N contact rule) and, for each pair, every planner and scenario of either
chain: how many runs completed, how many a safety stop ended, the force RMSE over the
whole process outside the operator's holds (the paper's window, §3.2; mean ± sd over the
runs that were not stopped), the time to the first contact of the free start (the paper's
7 s, Fig. 13) and, under interaction, the time from each let-go of the hand to the
recontact (the paper's t3 - t2, t6 - t5 of Figs. 14-15 and t3' - t2', t6' - t5' of Figs.
16-17; mean ± sd over the runs that got there).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

PLANNERS = ("ds", "dmp", "offline")
SCENARIOS = ("nominal", "free-start", "interaction", "interaction-ds")
#: The paper's times for the rows where it has them (§3.2), s: the first contact of the
#: free start (Fig. 13) and the time from each let-go to the recontact in the DS run
#: (Figs. 14-15: t3 - t2 = 27.3 - 22.1, t6 - t5 = 57.7 - 49.7) and the DMP run (Figs. 16-17:
#: t3' - t2' = 31.07 - 24.85, t6' - t5' = 59.01 - 52.65).
PAPER_TIMES = {
    ("ds", "free-start"): "7",
    ("ds", "interaction-ds"): "5.2, 8.0",
    ("dmp", "interaction"): "6.22, 6.36",
}
#: The contact rule (N) and the desired force's share while reaching (§3.2).
CONTACT_FORCE, REACH_ALPHA = 3.0, 0.18


def _runs(build: Path, planner: str, scenario: str) -> list[dict[str, Any]]:
    root = build / "runs" / f"{planner}-{scenario}"
    dirs = sorted(p for p in root.glob("rep-*") if (p / "metrics.json").is_file())
    if not dirs and (root / "metrics.json").is_file():
        dirs = [root]
    return [json.loads((d / "metrics.json").read_text()) for d in dirs]


def _num(v: Any) -> float:
    """A JSON number, NaN for null or anything else."""
    return float(v) if isinstance(v, int | float) and not isinstance(v, bool) else math.nan


def _mean_sd(values: list[float], fmt: str = "{:.2f}") -> str:
    v = [x for x in values if math.isfinite(x)]
    if not v:
        return "—"
    if len(v) == 1:
        return fmt.format(v[0])
    return f"{fmt.format(float(np.mean(v)))} ± {fmt.format(float(np.std(v, ddof=1)))}"


def demo_row(label: str, build: Path) -> str:
    """One chain's demo 2: duration, force range over 1 s windows, share above the rule."""
    path = build / "demo2.parquet"
    if not path.is_file():
        return f"| {label} | — | — | — |"
    df = pd.read_parquet(path, columns=["t", "fz"])
    t = df["t"].to_numpy()
    period = float(np.median(np.diff(t)))
    window = max(1, int(round(1.0 / period)))
    fz = df["fz"].rolling(window, center=True, min_periods=window // 2 or 1).mean()
    share = float(np.mean(REACH_ALPHA * df["fz"].to_numpy() >= CONTACT_FORCE))
    return f"| {label} | {t[-1] - t[0]:.2f} | {fz.min():.1f}–{fz.max():.1f} | {100 * share:.0f} % |"


def _times(runs: list[dict[str, Any]], scenario: str) -> str:
    """First contact (free start), or the time from each let-go to the recontact
    (interaction), s."""
    if scenario == "free-start":
        return _mean_sd([_num(m.get("first_contact_time_s")) for m in runs], "{:.1f}")
    if not scenario.startswith("interaction"):
        return ""
    n = max((len(m.get("operator_interactions") or []) for m in runs), default=0)
    cols = []
    for i in range(n):
        vals = []
        for m in runs:
            ops = m.get("operator_interactions") or []
            op = ops[i] if i < len(ops) else {}
            vals.append(_num(op.get("t_recontact_s")) - _num(op.get("t_release_s")))
        cols.append(_mean_sd(vals, "{:.1f}"))
    return ", ".join(cols) or "—"


def run_cells(runs: list[dict[str, Any]], scenario: str) -> list[str]:
    """completed, stopped, force RMSE and the times of one chain's row."""
    if not runs:
        return ["—", "—", "—", "—"]
    n = len(runs)
    done = sum(1 for m in runs if m.get("completed") is True)
    stops = [m for m in runs if m.get("aborted")]
    kept = [m for m in runs if not m.get("aborted")]
    rmse = _mean_sd([_num(m.get("force_rmse_process_n")) for m in kept])
    return [f"{done} / {n}", f"{len(stops)} / {n}", rmse, _times(runs, scenario) or ""]


def runs_table(short: Path, paper_scale: Path) -> list[str]:
    """The runs of one short chain beside its paper-scale chain, as Markdown lines."""
    lines = [
        "| planner | scenario | completed: short | paper scale | stopped: short | "
        "paper scale | force RMSE, whole process (N): short | paper scale | "
        "first contact / let-go to recontact (s): short | paper scale | paper (s) |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for planner in PLANNERS:
        for scenario in SCENARIOS:
            a, b = _runs(short, planner, scenario), _runs(paper_scale, planner, scenario)
            if not a and not b:
                continue
            ca, cb = run_cells(a, scenario), run_cells(b, scenario)
            cells = [ca[0], cb[0], ca[1], cb[1], ca[2], cb[2], ca[3], cb[3]]
            paper = PAPER_TIMES.get((planner, scenario), "")
            lines.append(f"| {planner} | {scenario} | " + " | ".join(cells) + f" | {paper} |")
    return lines


def scale_table(pairs: list[tuple[str, Path, Path]]) -> str:
    """The demos of every chain, then each pair's runs, as Markdown."""
    lines = [
        "# The short scenarios beside the paper-scale ones",
        "",
        "Each chain's demo 2, then each pair's runs (`scripts/scale_table.py`). Completed: "
        "the outcome `completed` (end reached, 90 % of the path in contact); stopped: a "
        "safety stop. Force RMSE over the whole process outside the operator's holds (the "
        "paper's window, §3.2), mean ± sd over the runs not stopped. Free start: time to "
        "the first contact; interaction: the time from each let-go of the hand to the "
        "tool's recontact, mean ± sd over the runs that got there (stopped ones "
        "included). The paper's column: Fig. 13 (7 s), Figs. 14-15 (t3 - t2, t6 - t5) "
        "and Figs. 16-17 (t3' - t2', t6' - t5').",
        "",
        "| chain | demo duration (s) | contact force, 1 s means (N) | "
        "samples with 0.18 F_demo ≥ 3 N |",
        "|---|---|---|---|",
    ]
    for label, short, scale in pairs:
        lines.append(demo_row(f"{label}, short (`{short}`)", short))
        lines.append(demo_row(f"{label}, paper scale (`{scale}`)", scale))
    for label, short, scale in pairs:
        lines += ["", f"**{label}**: `{short}` (short) beside `{scale}` (paper scale)", ""]
        lines += runs_table(short, scale)
    return "\n".join(lines) + "\n"


def _pair(text: str) -> tuple[str, Path, Path]:
    label, sep, dirs = text.partition("=")
    short, sep2, scale = dirs.partition(":")
    if not (sep and sep2 and label and short and scale):
        raise argparse.ArgumentTypeError(f"expected LABEL=SHORT:SCALE, got {text!r}")
    return label, Path(short), Path(scale)


DEFAULT_PAIRS = [
    ("paper.toml", Path("build/paper"), Path("build/paper-scale")),
    ("layup.toml", Path("build"), Path("build/layup-paper-scale")),
]


def main(argv: list[str] | None = None) -> int:
    """Print the tables (and write them with ``--out``)."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument(
        "--pair",
        type=_pair,
        action="append",
        default=None,
        metavar="LABEL=SHORT:SCALE",
        help="a short chain's build dir and its paper-scale one (repeatable)",
    )
    ap.add_argument("--out", type=Path, default=None, help="also write the tables here")
    args = ap.parse_args(argv)
    pairs = args.pair or DEFAULT_PAIRS
    for _, short, scale in pairs:
        for build in (short, scale):
            if not (build / "runs").is_dir():
                print(f"{build}/runs: no runs (run its make target first)", file=sys.stderr)
                return 1
    body = scale_table(pairs)
    command = " ".join(f"--pair {label}={short}:{scale}" for label, short, scale in pairs)
    text = f"<!-- made by: .venv/bin/python scripts/scale_table.py {command} -->\n" + body
    print(body, end="")
    if args.out is not None:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        tmp = args.out.with_suffix(args.out.suffix + ".tmp")
        tmp.write_text(text)
        tmp.replace(args.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
