"""The comparison's tables: Markdown tables of rows and runs, and the CSV/Parquet frame.

A cell of a metric is ``mean ± sd`` over the row's usable runs with the metric's decimals
(:class:`~posedyn_cli.report.columns.MetricColumn`), ``mean`` alone for one run, ``—`` for
none, and ``completed/runs`` for the completion.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import pandas as pd

from posedyn_cli.io.run_dir import RunDir
from posedyn_cli.report.columns import METRICS, MetricColumn
from posedyn_cli.report.paper import PAPER_FIGURES
from posedyn_cli.report.statistics import (
    PLANNER_ORDER,
    SCENARIO_ORDER,
    Chain,
    Row,
    Stat,
    order_key,
    summarize,
    sweep_info,
    unusable_reason,
)

__all__ = [
    "SIDE_BY_SIDE_KEYS",
    "aborted_table",
    "incomplete_table",
    "left_out_table",
    "paper_table",
    "result_frame",
    "results_table",
    "side_by_side_table",
]

#: The figures of the side-by-side table (``compare --side-by-side``).
SIDE_BY_SIDE_KEYS = (
    "force_rmse_n",
    "force_rmse_process_n",
    "max_force_error_motion_start_n",
    "position_rmse_mm",
    "orientation_rmse_deg",
    "completion",
    "coverage_pct",
    "resume_distance_mm",
    "duration_s",
)


def _cell(s: Stat, m: MetricColumn) -> str:
    if s.n == 0:
        return "—"
    if m.key == "completion":
        return f"{round(s.mean * s.n)}/{s.n}"
    text = f"{s.mean:.{m.digits}f}"
    if math.isfinite(s.std):
        text += f" ± {s.std:.{m.digits}f}"
    return text


def results_table(rows: Sequence[Row]) -> str:
    """The Markdown table of the rows (mean ± std over the usable runs; a "left out"
    column when some run was left out, a "sweep point" column for a sweep's rows)."""
    points = any(r.point for r in rows)
    left = any(r.left_out for r in rows)
    head = [
        "planner",
        "scenario",
        *(["sweep point"] if points else []),
        "runs",
        "aborted",
        *(["left out"] if left else []),
        *(m.label for m in METRICS),
    ]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in rows:
        cells = [
            r.planner,
            r.scenario,
            *([r.point] if points else []),
            str(len(r.runs)),
            str(len(r.aborted)),
            *([str(len(r.left_out))] if left else []),
            *(_cell(r.stats[m.key], m) for m in METRICS),
        ]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def aborted_table(rows: Sequence[Row]) -> str:
    """The Markdown table of the aborted runs, or a sentence saying there were none."""
    aborted = [a for r in rows for a in r.aborted]
    if not aborted:
        return "No run was aborted."
    lines = [
        "| run directory | planner | scenario | seed | ended at (s) | reason |",
        "|---|---|---|---|---|---|",
    ]
    for a in aborted:
        dur = a.metrics.get("duration_s")
        lines.append(
            f"| `{a.path}` | {a.planner} | {a.scenario} | {a.metrics.get('seed', '—')} "
            f"| {dur if dur is None else f'{dur:.2f}'} | "
            f"{a.metrics.get('abort_reason') or '—'} |"
        )
    return "\n".join(lines)


def left_out_table(rows: Sequence[Row]) -> str:
    """The Markdown table of the runs left out of the means, or a sentence saying there
    were none."""
    left = [a for r in rows for a in r.left_out]
    if not left:
        return "No run was left out."
    lines = [
        "| run directory | planner | scenario | seed | outcome | why left out |",
        "|---|---|---|---|---|---|",
    ]
    for a in left:
        lines.append(
            f"| `{a.path}` | {a.planner} | {a.scenario} | {a.metrics.get('seed', '—')} "
            f"| {a.metrics.get('outcome', '—')} | {unusable_reason(a)} |"
        )
    return "\n".join(lines)


def incomplete_table(rows: Sequence[Row]) -> str:
    """The Markdown table of the usable runs that did not complete, with their reason."""
    runs = [a for r in rows for a in r.runs if a.metrics.get("outcome") == "incomplete"]
    if not runs:
        return "No usable run was incomplete."
    lines = ["| run directory | planner | scenario | seed | reason |", "|---|---|---|---|---|"]
    for a in runs:
        lines.append(
            f"| `{a.path}` | {a.planner} | {a.scenario} | {a.metrics.get('seed', '—')} "
            f"| {a.metrics.get('outcome_reason') or '—'} |"
        )
    return "\n".join(lines)


def _raw(run: RunDir, source: str) -> float:
    v = run.metrics.get(source)
    return float(v) if isinstance(v, int | float) and not isinstance(v, bool) else math.nan


def paper_table(rows: Sequence[Row] = ()) -> str:
    """The paper's figures (:data:`~posedyn_cli.report.paper.PAPER_FIGURES`), each beside
    ours (mean ± sd over a row's usable runs) and the windows of both."""
    by_key = {(r.planner, r.scenario): r for r in rows}
    lines = [
        "| planner | scenario | figure | paper | paper's window | ours | our window |",
        "|---|---|---|---|---|---|---|",
    ]
    for f in PAPER_FIGURES:
        row = by_key.get((f.planner, f.scenario))
        ours = "—"
        if row is not None and f.source:
            vals = [_raw(r, f.source) * f.scale for r in row.runs]
            st = summarize(vals)
            if st.n:
                ours = f"{st.mean:.{f.digits}f}"
                if math.isfinite(st.std):
                    ours += f" ± {st.std:.{f.digits}f}"
                if f.source == "coverage" and row.runs:
                    done = sum(bool(r.metrics.get("completed")) for r in row.runs)
                    ours += f" (completed {done}/{row.n_runs})"
        lines.append(
            "| "
            + " | ".join(
                [f.planner, f.scenario, f.figure, f.paper, f.paper_window, ours, f.our_window]
            )
            + " |"
        )
    return "\n".join(lines)


def side_by_side_table(chains: Sequence[Chain]) -> str:
    """One table: each planner × scenario row, each figure once per chain, side by side
    (the :data:`SIDE_BY_SIDE_KEYS`)."""
    cols = [m for m in METRICS if m.key in SIDE_BY_SIDE_KEYS]
    head = ["planner", "scenario"]
    head += [f"runs / aborted ({c.label})" for c in chains]
    for m in cols:
        head += [f"{m.label} ({c.label})" for c in chains]
    keys: list[tuple[str, str]] = []
    for c in chains:
        keys += [(r.planner, r.scenario) for r in c.rows if (r.planner, r.scenario) not in keys]
    keys.sort(key=lambda k: (order_key(k[0], PLANNER_ORDER), order_key(k[1], SCENARIO_ORDER)))
    index = [{(r.planner, r.scenario): r for r in c.rows} for c in chains]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for k in keys:
        cells = [k[0], k[1]]
        cells += [f"{len(ix[k].runs)} / {len(ix[k].aborted)}" if k in ix else "—" for ix in index]
        for m in cols:
            cells += [_cell(ix[k].stats[m.key], m) if k in ix else "—" for ix in index]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def result_frame(rows: Sequence[Row]) -> pd.DataFrame:
    """One line per row: planner, scenario, runs, aborted, then ``<key>_mean/_std/_n``.

    A sweep's rows also get the point (``point``) and one column per swept key, after the
    scenario; every row gets ``left_out`` after ``aborted``.
    """
    records = []
    for r in rows:
        rec: dict[str, object] = {"planner": r.planner, "scenario": r.scenario}
        if any(x.point for x in rows):
            sweep = sweep_info((r.runs or r.aborted or r.left_out)[0])
            rec["point"] = sweep.get("sweep_point", "")
            for k, v in (sweep.get("sweep_params") or {}).items():
                rec[k] = v
        rec.update(runs=len(r.runs), aborted=len(r.aborted), left_out=len(r.left_out))
        for m in METRICS:
            s = r.stats[m.key]
            rec[f"{m.key}_mean"] = s.mean
            rec[f"{m.key}_std"] = s.std
            rec[f"{m.key}_n"] = s.n
        records.append(rec)
    return pd.DataFrame.from_records(records)
