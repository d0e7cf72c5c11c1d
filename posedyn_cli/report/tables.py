"""The comparison's tables: Markdown tables of rows and runs, and the CSV/Parquet frame.

A cell of a metric is ``mean ± sd`` over the row's usable runs with the metric's decimals
(:class:`~posedyn_cli.report.columns.MetricColumn`), ``mean`` alone for one run, ``—`` for
none, and ``completed/runs`` for the completion.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

import pandas as pd

from posedyn_cli.io.run_dir import RunDir
from posedyn_cli.report.columns import METRICS, MetricColumn
from posedyn_cli.report.paper import PAPER_FIGURES, PaperFigure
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
    "paper_apart_table",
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


def _number(v: object) -> float:
    return float(v) if isinstance(v, int | float) and not isinstance(v, bool) else math.nan


def _raw(run: RunDir, source: str) -> float:
    return _number(run.metrics.get(source))


def _mean_sd(values: Sequence[float], digits: int) -> str:
    st = summarize(values)
    if not st.n:
        return "—"
    text = f"{st.mean:.{digits}f}"
    if math.isfinite(st.std):
        text += f" ± {st.std:.{digits}f}"
    return text


def _line(cells: Sequence[str]) -> str:
    """A Markdown table line, a ``|`` inside a cell escaped."""
    return "| " + " | ".join(c.replace("|", "\\|") for c in cells) + " |"


def _nearer(row: Row, other: Row | None, source: str) -> str:
    """How many seeds give ``row`` a smaller ``source`` than ``other`` (NaN: farthest)."""
    if other is None:
        return "—"
    theirs = {r.metrics.get("seed"): _raw(r, source) for r in other.runs}
    pairs = [
        (_raw(r, source), theirs[r.metrics.get("seed")])
        for r in row.runs
        if r.metrics.get("seed") in theirs
    ]
    if not pairs:
        return "—"
    won = sum(math.isfinite(a) and (not math.isfinite(b) or a < b) for a, b in pairs)
    return f"{won}/{len(pairs)} (paired by seed)"


def _ours(f: PaperFigure, by_key: Mapping[tuple[str, str], Row]) -> str:
    """Our value of figure ``f``: mean ± sd over the row's usable runs (of each entry,
    for a key that lists one value per interaction), a count of repeats for a yes/no key
    or a ``versus`` figure, ``—`` when there is none."""
    row = by_key.get((f.planner, f.scenario))
    if row is None or not f.source:
        return "—"
    if f.versus:
        return _nearer(row, by_key.get((f.versus, f.scenario)), f.source)
    flags = [r.metrics.get(f.source) for r in row.runs]
    if flags and all(isinstance(v, bool) for v in flags):
        return f"{sum(bool(v) for v in flags)}/{len(flags)}"
    if flags and all(isinstance(v, list) for v in flags):
        # one value per interaction: each interaction's mean ± sd over the runs
        lists = [[_number(x) * f.scale for x in v] for v in flags if isinstance(v, list)]
        width = max(map(len, lists))
        each = [_mean_sd([v[k] for v in lists if len(v) > k], f.digits) for k in range(width)]
        return " and ".join(each) if each else "—"
    ours = _mean_sd([_raw(r, f.source) * f.scale for r in row.runs], f.digits)
    if f.where and ours != "—":
        at = summarize([100.0 * _raw(r, f.where) for r in row.runs])
        if at.n:
            ours += f", at {at.mean:.0f} % of the path"
            if math.isfinite(at.std):
                ours += f" (sd {at.std:.0f} %)"
    return ours


def paper_table(rows: Sequence[Row] = ()) -> str:
    """The paper's figures that compare with ours
    (:data:`~posedyn_cli.report.paper.PAPER_FIGURES` not listed apart), each beside ours
    taken over the paper's window: the window in the paper's words, the samples of ours
    that make it, ours (mean ± sd over a row's usable runs) and its ``metrics.json`` key."""
    by_key = {(r.planner, r.scenario): r for r in rows}
    lines = [
        "| planner | scenario | figure | paper | paper's window | ours over | ours | key |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for f in PAPER_FIGURES:
        if f.apart:
            continue
        cells = [f.planner, f.scenario, f.figure, f.paper, f.paper_window, f.samples]
        cells += [_ours(f, by_key), f"`{f.source}`"]
        lines.append(_line(cells))
    return "\n".join(lines)


def paper_apart_table(rows: Sequence[Row] = ()) -> str:
    """The paper's figures that cannot be compared with ours, each with why, and ours
    (when there is a metric of ours) for information."""
    by_key = {(r.planner, r.scenario): r for r in rows}
    lines = [
        "| planner | scenario | figure | paper | paper's window | why not compared "
        "| ours, for information |",
        "|---|---|---|---|---|---|---|",
    ]
    for f in PAPER_FIGURES:
        if not f.apart:
            continue
        ours = _ours(f, by_key)
        if f.source and ours != "—":
            ours += f" (`{f.source}`: {f.samples})"
        cells = [f.planner, f.scenario, f.figure, f.paper, f.paper_window, f.apart, ours]
        lines.append(_line(cells))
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
