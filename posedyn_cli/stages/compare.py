"""``compare``: turn run directories into planner × scenario tables and check golden metrics.

Each row is one planner on one scenario. A metric is shown as mean ± sample standard
deviation over the row's usable runs (runs where the metric is undefined, e.g. the resume
distance of a run without interaction, are left out of that metric); aborted runs are
counted in their own column and listed in a table of their own, and so are the runs whose
figures mean nothing for the row (``unusable_reason`` in ``metrics.json``, decided by
:func:`posedyn_cli.outcome.decide_outcome`: a run shorter than ``completion_min_duration``,
a run whose scenario's perturbation never happened): counted in a "left out" column, listed,
not averaged in.

Runs made with different pipeline files (``pipeline_sha256`` differs) are refused: their
numbers are not comparable in one table. The runs of a sweep (``posedyn sweep``) are the
exception: each design point has its own pipeline, made from one base pipeline by setting
the swept keys; their rows are one per point (its keys and values in a column), and only
runs of one base pipeline share a table.
"""

from __future__ import annotations

import contextlib
import datetime as _dt
import json
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from posedyn_cli.errors import ConfigError, DataError
from posedyn_cli.io.atomic import atomic_path
from posedyn_cli.io.golden import (
    DEFAULT_K,
    Expectation,
    GoldenFile,
    GoldenRow,
    read_golden,
    reason_pattern,
    write_golden,
)
from posedyn_cli.io.outputs import check_output_file, claim_output
from posedyn_cli.io.provenance import environment_differences, package_sha256
from posedyn_cli.io.run_dir import METRICS_FILE, RUN_DIR_FILES, RunDir, read_run_dir


@dataclass(frozen=True)
class MetricColumn:
    """One reported metric.

    Attributes
    ----------
    key : str
        Name in CSV/Parquet and in the golden file (report units in the suffix).
    label : str
        Markdown column header.
    source : str
        Key in ``metrics.json`` (SI units).
    scale : float
        Factor from the SI value to the report unit.
    digits : int
        Decimals shown in Markdown.
    floor : float
        Smallest golden tolerance, report units (the metric's numerical resolution).
    golden : bool
        Whether ``--write-golden`` writes an expectation for it.
    """

    key: str
    label: str
    source: str
    scale: float
    digits: int
    floor: float
    golden: bool = True


# Floors are each metric's numerical resolution (1 µm, 0.001°, 1 mN, 0.01 %, 10 µm): a
# golden tolerance never goes below them, which matters only for a metric that does not
# vary with the seed (a deterministic planner's path error). Durations have the control
# period as their resolution and get it as their floor (see golden_rows).
METRICS: tuple[MetricColumn, ...] = (
    MetricColumn("position_rmse_mm", "position RMSE (mm)", "position_rmse_m", 1e3, 2, 1e-3),
    MetricColumn(
        "orientation_rmse_deg",
        "orientation RMSE (deg)",
        "orientation_rmse_rad",
        180.0 / math.pi,
        2,
        1e-3,
    ),
    MetricColumn("force_rmse_n", "force RMSE (N)", "force_rmse_n", 1.0, 2, 1e-3),
    MetricColumn(
        "max_force_error_n",
        "max abs force error after 0.5 s (N)",
        "max_force_error_n",
        1.0,
        2,
        1e-3,
    ),
    MetricColumn("completion", "completion", "completed", 1.0, 2, 0.0),
    MetricColumn("coverage_pct", "coverage (%)", "coverage", 100.0, 1, 0.01),
    MetricColumn(
        "resume_distance_mm", "resume distance (mm)", "resume_distance_max_m", 1e3, 1, 0.01
    ),
    MetricColumn("duration_s", "duration (s)", "duration_s", 1.0, 2, 0.0),
    # the paper's windows (§3.2): force over the whole process (outside the holds), the max
    # force error leaving out only the beginning of motion, pose errors over every sample
    MetricColumn(
        "force_rmse_process_n",
        "force RMSE, whole process (N)",
        "force_rmse_process_n",
        1.0,
        2,
        1e-3,
    ),
    MetricColumn(
        "max_force_error_motion_start_n",
        "max abs force error after motion start (N)",
        "max_force_error_motion_start_n",
        1.0,
        2,
        1e-3,
    ),
    MetricColumn(
        "position_rmse_all_mm",
        "position RMSE, all samples (mm)",
        "position_rmse_all_m",
        1e3,
        2,
        1e-3,
    ),
    # Machine-dependent: reported, never a golden expectation.
    MetricColumn(
        "real_time_factor", "real-time factor", "real_time_factor", 1.0, 1, 0.0, golden=False
    ),
)
ABORTED_KEY = "aborted_share"
#: Time at which the aborted runs of a row stopped (s): checked so that a stop that moves
#: (a different cause, earlier or later in the task) fails the golden check.
ABORT_TIME_KEY = "abort_time_s"
GOLDEN_KEYS = (*(m.key for m in METRICS if m.golden), ABORTED_KEY, ABORT_TIME_KEY)
_DURATION_KEYS = ("duration_s", ABORT_TIME_KEY)
#: Control period assumed for a run that does not record its own (s).
_DEFAULT_CONTROL_PERIOD = 0.02

_PLANNER_ORDER = ("ds", "dmp", "dmp-cartesian", "offline")
_SCENARIO_ORDER = ("nominal", "free-start", "interaction")


@dataclass(frozen=True)
class PaperFigure:
    """One figure the paper prints (§3.2, real UR5e) and the metric of ours beside it.

    Attributes
    ----------
    planner, scenario : str
        The row of ours it belongs to.
    figure : str
        What the paper measured, in words.
    paper : str
        The paper's value, as printed.
    paper_window : str
        Over which samples the paper took it.
    source : str
        Our ``metrics.json`` key beside it (empty: a qualitative statement, no number).
    scale : float
        From SI to the paper's unit.
    digits : int
        Decimals of ours.
    our_window : str
        Over which samples ours is taken.
    """

    planner: str
    scenario: str
    figure: str
    paper: str
    paper_window: str
    source: str
    scale: float
    digits: int
    our_window: str


_EXECUTE = "execute subtask (in contact)"
_WHOLE = "whole process outside the holds (reach + execute)"
_ALL = "every sample (holds included)"
_START = "execute, less the first 0.5 s of the run (motion start)"
_MM, _DEG = 1e3, 180.0 / math.pi
#: Every figure of the paper's reproduction experiments (§3.2), in its order.
PAPER_FIGURES: tuple[PaperFigure, ...] = (
    PaperFigure(
        "ds",
        "nominal",
        "position RMSE (mm)",
        "3",
        "whole run (Fig. 8b)",
        "position_rmse_all_m",
        _MM,
        2,
        _ALL,
    ),
    PaperFigure(
        "ds",
        "nominal",
        "orientation RMSE (deg)",
        "1.77",
        "whole run (Fig. 8b)",
        "orientation_rmse_all_rad",
        _DEG,
        2,
        _ALL,
    ),
    PaperFigure(
        "ds",
        "nominal",
        "max position error (mm)",
        "8",
        "whole run (Fig. 8b)",
        "position_max_all_m",
        _MM,
        2,
        _ALL,
    ),
    PaperFigure(
        "ds",
        "nominal",
        "max orientation error (deg)",
        "2.75",
        "whole run (Fig. 8b)",
        "orientation_max_all_rad",
        _DEG,
        2,
        _ALL,
    ),
    PaperFigure(
        "ds",
        "nominal",
        "force RMSE (N)",
        "1.04",
        "whole process (Fig. 9)",
        "force_rmse_process_n",
        1.0,
        2,
        _WHOLE,
    ),
    PaperFigure(
        "ds",
        "nominal",
        "max abs force error (N)",
        "4.18",
        "except the beginning of motion",
        "max_force_error_motion_start_n",
        1.0,
        2,
        _START,
    ),
    PaperFigure(
        "ds",
        "nominal",
        "ten repeats: position / orientation / force RMSE",
        "3 mm / 1.78° / 1.04 N",
        "whole run",
        "",
        1.0,
        2,
        "the three rows above",
    ),
    PaperFigure(
        "offline",
        "nominal",
        "force RMSE (N)",
        "1.06",
        "whole process (Fig. 10)",
        "force_rmse_process_n",
        1.0,
        2,
        _WHOLE,
    ),
    PaperFigure(
        "offline",
        "nominal",
        "max abs force error (N)",
        "3.44",
        "except the beginning of motion",
        "max_force_error_motion_start_n",
        1.0,
        2,
        _START,
    ),
    PaperFigure(
        "offline",
        "nominal",
        "ten repeats: force RMSE (N)",
        "1.07",
        "whole process",
        "force_rmse_process_n",
        1.0,
        2,
        _WHOLE,
    ),
    PaperFigure(
        "dmp",
        "nominal",
        "force RMSE (N)",
        "1.36",
        "whole process (Fig. 11)",
        "force_rmse_process_n",
        1.0,
        2,
        _WHOLE,
    ),
    PaperFigure(
        "dmp",
        "nominal",
        "max abs force error (N)",
        "3.57",
        "whole run (Fig. 11)",
        "max_force_error_motion_start_n",
        1.0,
        2,
        _START,
    ),
    PaperFigure(
        "dmp",
        "nominal",
        "ten repeats: force RMSE (N)",
        "1.11",
        "whole process",
        "force_rmse_process_n",
        1.0,
        2,
        _WHOLE,
    ),
    PaperFigure(
        "ds",
        "free-start",
        "time to reach contact (s)",
        "7",
        "from the start (Fig. 13)",
        "first_contact_time_s",
        1.0,
        2,
        "run start to the first entry into execute",
    ),
    PaperFigure(
        "ds",
        "free-start",
        "max abs force error (N)",
        "4.44",
        "while tracking the force (Fig. 13)",
        "max_force_error_motion_start_n",
        1.0,
        2,
        _START,
    ),
    PaperFigure(
        "ds",
        "interaction",
        "max position error (mm)",
        "20",
        "executing, after the first interaction (Fig. 14c)",
        "position_max_m",
        _MM,
        1,
        _EXECUTE,
    ),
    PaperFigure(
        "ds",
        "interaction",
        "max orientation error (deg)",
        "2.0",
        "executing (Fig. 14c)",
        "orientation_max_rad",
        _DEG,
        2,
        _EXECUTE,
    ),
    PaperFigure(
        "ds",
        "interaction",
        "max abs force error (N)",
        "4.50",
        "executing independently, near the end (Fig. 15)",
        "max_force_error_motion_start_n",
        1.0,
        2,
        _START,
    ),
    PaperFigure(
        "ds",
        "interaction",
        "recontact",
        "near the release point (Fig. 15b)",
        "qualitative",
        "operator_resume_distance_max_m",
        _MM,
        1,
        "max |arc| from the hand's let-go to the recontact (mm)",
    ),
    PaperFigure(
        "dmp",
        "interaction",
        "completes / returns to the pre-interaction pose",
        "completes; cannot return (Figs. 16–17)",
        "qualitative",
        "coverage",
        100.0,
        1,
        "coverage of the demo path in contact (%)",
    ),
)


@dataclass(frozen=True)
class Stat:
    """Mean, sample standard deviation (NaN for one value) and count of a metric."""

    mean: float
    std: float
    n: int


@dataclass
class Row:
    """One planner × scenario row of the comparison (× design point, for a sweep)."""

    planner: str
    scenario: str
    point: str = ""
    runs: list[RunDir] = field(default_factory=list)
    aborted: list[RunDir] = field(default_factory=list)
    left_out: list[RunDir] = field(default_factory=list)
    stats: dict[str, Stat] = field(default_factory=dict)

    @property
    def n_runs(self) -> int:
        """All runs of the row, aborted and left-out ones included."""
        return len(self.runs) + len(self.aborted) + len(self.left_out)


def unusable_reason(run: RunDir) -> str | None:
    """Why a run's figures mean nothing for its row (``metrics.json``'s
    ``unusable_reason``), or None for a usable run."""
    reason = run.metrics.get("unusable_reason")
    return str(reason) if reason else None


@dataclass(frozen=True)
class GoldenCheck:
    """One metric of one row checked against its expectation."""

    planner: str
    scenario: str
    metric: str
    measured: float
    expected: float
    tolerance: float
    n: int = 0

    @property
    def ok(self) -> bool:
        """Within tolerance (a missing measurement fails)."""
        return (
            math.isfinite(self.measured)
            and math.isfinite(self.tolerance)
            and abs(self.measured - self.expected)
            <= self.tolerance + 1e-12 * max(1.0, abs(self.expected))
        )


@dataclass
class GoldenReport:
    """The outcome of a golden check.

    Besides the metric checks it fails on: a golden row without runs, an aborted run whose
    reason is of a kind the golden row does not list, runs made by other code than the
    installed package (stale artefacts) and runs of another pipeline file than the one the
    golden file was made from, unless the caller allowed the last two.
    """

    path: Path
    checks: list[GoldenCheck] = field(default_factory=list)
    missing_rows: list[tuple[str, str]] = field(default_factory=list)
    unchecked_rows: list[tuple[str, str]] = field(default_factory=list)
    new_abort_reasons: list[tuple[str, str, str]] = field(default_factory=list)
    problems: list[str] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
    environment: list[str] = field(default_factory=list)

    @property
    def failures(self) -> list[GoldenCheck]:
        """The checks out of tolerance."""
        return [c for c in self.checks if not c.ok]

    @property
    def n_failed(self) -> int:
        """Failed checks, missing rows, unexpected abort reasons and provenance problems."""
        return (
            len(self.failures)
            + len(self.missing_rows)
            + len(self.new_abort_reasons)
            + len(self.problems)
        )

    @property
    def ok(self) -> bool:
        """Nothing failed."""
        return self.n_failed == 0

    def lines(self) -> list[str]:
        """A readable diff, one line per failure, then a summary."""
        label = {m.key: m.label for m in METRICS} | {
            ABORTED_KEY: "aborted share",
            ABORT_TIME_KEY: "abort time (s)",
        }
        out = [f"golden check against {self.path}:"]
        if self.environment:
            out.append(
                "  environment differs from the golden file's (figures may move with it; "
                "docs/environment.md): " + ", ".join(self.environment)
            )
        out += [f"  note: {n}" for n in self.notes]
        out += [f"  FAIL {p}" for p in self.problems]
        for c in self.failures:
            where = f"{c.planner}/{c.scenario}"
            if not math.isfinite(c.measured):
                out.append(
                    f"  FAIL {where} {c.metric} [{label[c.metric]}]: no value measured, "
                    f"expected {c.expected:.4g}"
                )
                continue
            off = c.measured - c.expected
            times = f", {abs(off) / c.tolerance:.1f}× the tolerance" if c.tolerance > 0 else ""
            out.append(
                f"  FAIL {where} {c.metric} [{label[c.metric]}]: measured "
                f"{c.measured:.4g} (mean of {c.n}), expected {c.expected:.4g} ± "
                f"{c.tolerance:.3g} (off by {off:+.3g}{times})"
            )
        for p, s, reason in self.new_abort_reasons:
            out.append(
                f"  FAIL {p}/{s}: a run stopped for a reason the golden row does not list: {reason}"
            )
        for p, s in self.missing_rows:
            out.append(f"  FAIL {p}/{s}: the golden file expects this row, no usable run has it")
        for p, s in self.unchecked_rows:
            out.append(f"  note: {p}/{s} has no row in the golden file (not checked)")
        n_ok = len(self.checks) - len(self.failures)
        out.append(f"  {n_ok} of {len(self.checks)} checks within tolerance")
        return out


@dataclass
class Comparison:
    """The result of :func:`compare_runs`."""

    rows: list[Row]
    markdown: str
    table_markdown: str
    frame: pd.DataFrame
    golden: GoldenReport | None = None
    golden_written: Path | None = None


def _order(value: str, order: Sequence[str]) -> tuple[int, str]:
    return (order.index(value) if value in order else len(order), value)


def _metric_value(run: RunDir, m: MetricColumn) -> float:
    v = run.metrics.get(m.source)
    if v is None:
        return math.nan
    if isinstance(v, bool):
        return float(v)
    if not isinstance(v, int | float):
        raise DataError(f"metrics.json key {m.source!r} is {v!r}, expected a number", run.path)
    return float(v) * m.scale


def _stat(values: list[float]) -> Stat:
    v = np.array([x for x in values if math.isfinite(x)], dtype=np.float64)
    if v.size == 0:
        return Stat(math.nan, math.nan, 0)
    return Stat(float(v.mean()), float(v.std(ddof=1)) if v.size > 1 else math.nan, int(v.size))


def _sweep(run: RunDir) -> dict:
    extra = run.metrics.get("extra")
    return extra if isinstance(extra, dict) and "sweep_point" in extra else {}


def point_label(run: RunDir) -> str:
    """``"p-003: cell.friction=0.05"`` for a run of a sweep, ``""`` otherwise."""
    sweep = _sweep(run)
    if not sweep:
        return ""
    params = sweep.get("sweep_params") or {}
    text = ", ".join(
        f"{k}={v:.6g}" if isinstance(v, float) else f"{k}={v}" for k, v in params.items()
    )
    return f"{sweep['sweep_point']}: {text}" if text else str(sweep["sweep_point"])


def aggregate(runs: Sequence[RunDir]) -> list[Row]:
    """Group runs into planner × scenario (× sweep point) rows and compute their statistics."""
    rows: dict[tuple[str, str, str], Row] = {}
    for r in runs:
        point = point_label(r)
        row = rows.setdefault((r.planner, r.scenario, point), Row(r.planner, r.scenario, point))
        if r.aborted:
            row.aborted.append(r)
        elif unusable_reason(r) is not None:
            row.left_out.append(r)
        else:
            row.runs.append(r)
    for row in rows.values():
        for m in METRICS:
            row.stats[m.key] = _stat([_metric_value(r, m) for r in row.runs])
        usable = len(row.runs) + len(row.left_out)
        row.stats[ABORTED_KEY] = _stat([0.0] * usable + [1.0] * len(row.aborted))
        row.stats[ABORT_TIME_KEY] = _stat([float(a.metrics["duration_s"]) for a in row.aborted])
    return sorted(
        rows.values(),
        key=lambda r: (
            _order(r.planner, _PLANNER_ORDER),
            _order(r.scenario, _SCENARIO_ORDER),
            r.point,
        ),
    )


def check_pipelines(runs: Sequence[RunDir]) -> None:
    """Refuse runs of different pipeline files in one table (DataError naming two of them)."""
    first = runs[0]
    for r in runs[1:]:
        a, b = _sweep(first), _sweep(r)
        # points of one sweep: their own pipelines, made from one base
        if (
            a
            and b
            and a.get("sweep_base_sha256") == b.get("sweep_base_sha256")
            and a["sweep_point"] != b["sweep_point"]
        ):
            continue
        if r.pipeline_sha256 != first.pipeline_sha256:
            raise DataError(
                f"runs of different pipelines cannot share one table: {first.path} used "
                f"{first.metrics['pipeline']} (sha256 {first.pipeline_sha256[:12]}) but {r.path} "
                f"used {r.metrics['pipeline']} (sha256 {r.pipeline_sha256[:12]}); "
                "compare the runs of each pipeline separately"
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
    column when some run was left out)."""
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


def paper_table(rows: Sequence[Row] = ()) -> str:
    """The paper's figures, each beside ours (mean ± sd over a row's usable runs) and the
    windows of both."""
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
            st = _stat(vals)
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


def _raw(run: RunDir, source: str) -> float:
    v = run.metrics.get(source)
    return float(v) if isinstance(v, int | float) and not isinstance(v, bool) else math.nan


def markdown_document(rows: Sequence[Row], runs: Sequence[RunDir]) -> str:
    """The whole ``comparison.md``."""
    first = runs[0]
    pipeline = first.metrics.get("pipeline")
    sweep = _sweep(first)
    origin = (
        f"{len(runs)} run(s) of a sweep: {len(rows)} row(s) of design points over the "
        f"base pipeline `{sweep.get('sweep_base_pipeline', '?')}` (sha256 "
        f"`{str(sweep.get('sweep_base_sha256'))[:16]}`)."
        if sweep
        else f"{len(runs)} run(s) of pipeline `{pipeline}` (sha256 `{first.pipeline_sha256[:16]}`)."
    )
    return "\n".join(
        [
            "# posedyn comparison",
            "",
            origin,
            "",
            "## Results",
            "",
            "Mean ± sample standard deviation over the usable runs: aborted runs, and "
            "runs whose figures mean nothing for their row (shorter than the completion "
            "floor, a scenario's perturbation that never happened), are counted, listed "
            "below and not averaged in.",
            "",
            results_table(rows),
            "",
            "## Aborted runs",
            "",
            aborted_table(rows),
            "",
            "## Runs left out",
            "",
            left_out_table(rows),
            "",
            "## Incomplete runs",
            "",
            incomplete_table(rows),
            "",
            "## The paper's figures",
            "",
            "Real UR5e, paper §3.2 (Actuators 2023, 12(4):179), each beside ours (simulated cell, "
            "mean ± sd over the row's runs that were not aborted) and the window each is taken "
            "over.",
            "",
            paper_table(rows),
            "",
            "## Definitions",
            "",
            "- Position error: distance from the tool tip to the demo polyline; orientation error: "
            "angle to the demo orientation slerped at the nearest point; force error: measured "
            "minus desired normal force. RMSEs over the execute subtask (in contact) unless "
            "the column names the paper's window: 'whole process' is every sample outside the "
            "operator's holds (the paper has no desired force while held), 'all samples' every "
            "sample.",
            "- Max abs force error 'after 0.5 s' leaves out the first 0.5 s after each contact "
            "onset (ours); 'after motion start' leaves out only the first 0.5 s of the run (the "
            "paper's 'except for the beginning of motion'); both over the execute subtask.",
            "- Completion: the run's outcome is `completed`: it ended within the completion "
            "tolerance (3 mm) of the demo's end point, traversed at least the completion "
            "coverage (90 %) of the demo path in contact and lasted at least the completion "
            "floor (1 s), by default (`[metrics]`; posedyn_cli/outcome.py). Coverage: share of "
            "the demo path length traversed in contact (projected arc parameter).",
            "- Resume distance: per run, the largest |arc length along the demo| between the point "
            "where the operator released the arm and the point where it touched the mold again.",
            "- Real-time factor: simulated time / wall time of the control loop "
            "(machine-dependent).",
            "",
        ]
    )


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


@dataclass
class Chain:
    """The runs of one pipeline file in a side-by-side comparison."""

    label: str
    pipeline: str
    sha256: str
    runs: list[RunDir]
    rows: list[Row]


def split_chains(runs: Sequence[RunDir]) -> list[Chain]:
    """Group runs by pipeline file (sha256), in the order their first run was given.

    Each chain is labelled by its pipeline's file stem (``paper``, ``layup``); two files of
    the same stem get the first 8 digits of their sha256 added.
    """
    groups: dict[str, list[RunDir]] = {}
    for r in runs:
        groups.setdefault(r.pipeline_sha256, []).append(r)
    stems = {
        sha: Path(str(g[0].metrics.get("pipeline", "pipeline"))).stem for sha, g in groups.items()
    }
    out = []
    for sha, g in groups.items():
        label = stems[sha]
        if list(stems.values()).count(label) > 1:
            label = f"{label}@{sha[:8]}"
        out.append(Chain(label, str(g[0].metrics.get("pipeline")), sha, g, aggregate(g)))
    return out


def side_by_side_table(chains: Sequence[Chain]) -> str:
    """One table: each planner × scenario row, each figure once per chain, side by side."""
    cols = [m for m in METRICS if m.key in SIDE_BY_SIDE_KEYS]
    head = ["planner", "scenario"]
    head += [f"runs / aborted ({c.label})" for c in chains]
    for m in cols:
        head += [f"{m.label} ({c.label})" for c in chains]
    keys: list[tuple[str, str]] = []
    for c in chains:
        keys += [(r.planner, r.scenario) for r in c.rows if (r.planner, r.scenario) not in keys]
    keys.sort(key=lambda k: (_order(k[0], _PLANNER_ORDER), _order(k[1], _SCENARIO_ORDER)))
    index = [{(r.planner, r.scenario): r for r in c.rows} for c in chains]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for k in keys:
        cells = [k[0], k[1]]
        cells += [f"{len(ix[k].runs)} / {len(ix[k].aborted)}" if k in ix else "—" for ix in index]
        for m in cols:
            cells += [_cell(ix[k].stats[m.key], m) if k in ix else "—" for ix in index]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def side_by_side_document(chains: Sequence[Chain]) -> str:
    """The ``comparison.md`` of ``compare --side-by-side``."""
    parts = [
        "# posedyn comparison, side by side",
        "",
        ", ".join(
            f"**{c.label}**: {len(c.runs)} run(s) of `{c.pipeline}` (sha256 `{c.sha256[:16]}`)"
            for c in chains
        )
        + ".",
        "",
        "Mean ± sample standard deviation over the runs that were not aborted; the "
        "columns of each figure are the chains in the order given.",
        "",
        side_by_side_table(chains),
        "",
    ]
    for c in chains:
        parts += [
            f"## {c.label}: all figures",
            "",
            results_table(c.rows),
            "",
            f"### {c.label}: aborted runs",
            "",
            aborted_table(c.rows),
            "",
            f"### {c.label}: the paper's figures beside ours",
            "",
            paper_table(c.rows),
            "",
        ]
    return "\n".join(parts)


def result_frame(rows: Sequence[Row]) -> pd.DataFrame:
    """One line per row: planner, scenario, runs, aborted, then ``<key>_mean/_std/_n``."""
    records = []
    for r in rows:
        rec: dict[str, object] = {"planner": r.planner, "scenario": r.scenario}
        if any(x.point for x in rows):
            sweep = _sweep((r.runs or r.aborted or r.left_out)[0])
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


def _control_period(runs: Sequence[RunDir]) -> float:
    periods = [
        float(r.metrics["control_period_s"])
        for r in runs
        if isinstance(r.metrics.get("control_period_s"), int | float)
    ]
    return max(periods) if periods else _DEFAULT_CONTROL_PERIOD


def golden_rows(rows: Sequence[Row]) -> list[GoldenRow]:
    """Expectations from measured rows: mean, single-run sd and count of every metric.

    The tolerance is computed when checking (:meth:`Expectation.tolerance`) from the number
    of runs checked. Durations get the control period as floor (their resolution), the other
    metrics their column's floor. The aborted share and the completion are per-run 0/1
    flags: their sd is zero when no run (or every run) aborted or completed, so that any
    change in that fails the check. Rows with aborted runs also record when
    (``abort_time_s``) and why (the reasons' patterns) they stopped.

    Raises
    ------
    DataError
        If a finished run's ``metrics.json`` has no finite value (null, NaN) for a golden
        metric (:func:`check_golden_metrics`): the file would lack that expectation, or
        hold a mean over fewer runs than the row's, without a word.
    """
    check_golden_metrics(rows)
    left = [(r, a) for r in rows for a in r.left_out]
    if left:
        row, run = left[0]
        raise DataError(
            f"{len(left)} run(s) left out of the means ({row.planner}/{row.scenario}: "
            f"{unusable_reason(run)}): golden metrics are made from usable runs only; "
            "rerun them or leave them out",
            run.path / METRICS_FILE,
        )
    out = []
    for r in rows:
        period = _control_period([*r.runs, *r.aborted, *r.left_out])
        floors = {m.key: m.floor for m in METRICS} | {ABORTED_KEY: 0.0}
        floors |= {k: period for k in _DURATION_KEYS}
        metrics: dict[str, Expectation] = {}
        keys = [m.key for m in METRICS if m.golden] + [ABORTED_KEY, ABORT_TIME_KEY]
        for key in keys:
            s = r.stats[key]
            if s.n == 0:
                continue
            sd = s.std if math.isfinite(s.std) else 0.0
            metrics[key] = Expectation(s.mean, sd, s.n, floors[key])
        reasons = tuple(
            sorted({reason_pattern(str(a.metrics.get("abort_reason") or "")) for a in r.aborted})
        )
        out.append(GoldenRow(r.planner, r.scenario, metrics, runs=r.n_runs, abort_reasons=reasons))
    return out


def _metric_expected(run: RunDir, m: MetricColumn) -> bool:
    """Whether a finished run must have a finite value of ``m`` (a resume distance only
    when the run had interactions)."""
    if m.source == "resume_distance_max_m":
        n = run.metrics.get("n_interactions")
        return isinstance(n, int) and n > 0
    return True


def check_golden_metrics(rows: Sequence[Row]) -> None:
    """Refuse runs whose ``metrics.json`` lacks a finite value of a golden metric.

    Raises
    ------
    DataError
        Naming the run's ``metrics.json`` and the key, e.g. ``position_rmse_m is null``.
    """
    for r in rows:
        for run in r.runs:
            for m in METRICS:
                if not (m.golden and _metric_expected(run, m)):
                    continue
                if math.isfinite(_metric_value(run, m)):
                    continue
                raise DataError(
                    f"key {m.source!r} is {run.metrics.get(m.source)!r} (expected a finite "
                    f"number): --write-golden would leave {m.key} of {r.planner}/{r.scenario} "
                    "out or average it over fewer runs; rerun it or leave this run out",
                    run.path / METRICS_FILE,
                )


def run_environment_differences(golden: GoldenFile, runs: Sequence[RunDir]) -> list[str]:
    """What differs between the golden file's environment and the runs' (one item each).

    Each item is ``"key value (golden value)"``; runs made in more than one environment
    are compared one environment at a time, each item naming the runs' share. A golden
    file, or runs, without a recorded environment give one item saying so.
    """
    recorded = golden.meta.get("environment")
    if not recorded:
        return ["the golden file records no environment"]
    groups: dict[tuple[tuple[str, str], ...], int] = {}
    for r in runs:
        env = r.metrics.get("environment") or {}
        key = tuple(sorted((str(k), str(v)) for k, v in env.items()))
        groups[key] = groups.get(key, 0) + 1
    out: list[str] = []
    for key, count in groups.items():
        if not key:
            out.append(f"{count} of {len(runs)} run(s) record no environment")
            continue
        share = "" if count == len(runs) else f" [{count} of {len(runs)} runs]"
        out += [d + share for d in environment_differences(recorded, dict(key), "golden")]
    return out


def check_golden(
    rows: Sequence[Row],
    golden: GoldenFile,
    runs: Sequence[RunDir],
    only_present: bool = False,
    allow_pipeline_change: bool = False,
    allow_code_change: bool = False,
) -> GoldenReport:
    """Check every expectation of the golden file against the measured rows.

    Parameters
    ----------
    rows : sequence of Row
        From :func:`aggregate`.
    golden : GoldenFile
        The expectations.
    runs : sequence of RunDir
        The runs behind ``rows`` (for their provenance).
    only_present : bool
        The golden rows that have no runs are noted, not failed (to check one planner ×
        scenario on its own).
    allow_pipeline_change : bool
        Runs of another pipeline file than the golden file's are a note, not a failure.
    allow_code_change : bool
        Runs made by other code than the installed package are a note, not a failure.
    """
    report = GoldenReport(path=golden.path)
    if golden.meta.get("environment"):
        report.environment = run_environment_differences(golden, runs)
    else:
        report.notes.append(
            "the golden file records no environment (make golden-update records it), so "
            "no check of the library versions it was made with"
        )
    gsha = golden.meta.get("pipeline_sha256")
    psha = runs[0].pipeline_sha256
    if gsha and gsha != psha:
        text = (
            f"the golden file was made from pipeline sha256 {str(gsha)[:12]}, these runs "
            f"used {psha[:12]} ({runs[0].metrics.get('pipeline')})"
        )
        if allow_pipeline_change:
            report.notes.append(text + " (allowed by --allow-pipeline-change)")
        else:
            report.problems.append(
                text + "; regenerate the golden file for the new pipeline "
                "or pass --allow-pipeline-change"
            )
    current = package_sha256()
    stale = [r for r in runs if r.metrics.get("code_sha256") != current]
    if stale:
        made_by = stale[0].metrics.get("code_sha256")
        text = (
            f"{len(stale)} of {len(runs)} run(s) were not made by the installed code "
            f"(package sha256 {current[:12]}; {stale[0].path} was made by "
            f"{str(made_by)[:12] if made_by else 'an unrecorded version'}): rerun the chain "
            "(make golden-check rebuilds it)"
        )
        if allow_code_change:
            report.notes.append(text + " (allowed by --allow-code-change)")
        else:
            report.problems.append(text)
    measured = {(r.planner, r.scenario): r for r in rows}
    for r in rows:
        for a in r.left_out:
            # the golden rows were made from usable runs only (golden_rows): a run that
            # stopped meaning anything (too short, its perturbation missed) is a change
            report.problems.append(
                f"{r.planner}/{r.scenario}: run left out of the means ({unusable_reason(a)}): "
                f"{a.path}"
            )
    for g in golden.rows:
        row = measured.get((g.planner, g.scenario))
        if row is None:
            if only_present:
                report.notes.append(f"no runs of {g.planner} / {g.scenario}: not checked")
            else:
                report.missing_rows.append((g.planner, g.scenario))
            continue
        unmeasured: list[str] = []
        for name, e in g.metrics.items():
            stat = row.stats[name]
            if name == ABORT_TIME_KEY and stat.n == 0:
                # no run of the row stopped: whether that is expected is the aborted share's
                # check; a rare stop (1 of 10) is then simply not drawn in a short CI run
                report.notes.append(
                    f"{g.planner}/{g.scenario}: no run stopped, abort time "
                    "not checked (the aborted share is)"
                )
                continue
            expected_share = g.metrics.get(ABORTED_KEY)
            if (
                name not in (ABORTED_KEY, ABORT_TIME_KEY)
                and stat.n == 0
                and expected_share is not None
                and expected_share.mean > 0.0
            ):
                # every run of the row stopped, as some of the golden runs did: the metrics
                # of the runs that went on cannot be drawn from this sample; whether so many
                # stops are expected is the aborted share's check
                unmeasured.append(name)
                continue
            # the aborted share is over every run of the row, the others over its usable runs
            report.checks.append(
                GoldenCheck(
                    g.planner,
                    g.scenario,
                    name,
                    stat.mean,
                    e.mean,
                    e.tolerance(stat.n, golden.k),
                    stat.n,
                )
            )
        if unmeasured:
            report.notes.append(
                f"{g.planner}/{g.scenario}: every run stopped, so {', '.join(unmeasured)} "
                "(of the runs that go on) not checked (the aborted share is)"
            )
        for a in row.aborted:
            pattern = reason_pattern(str(a.metrics.get("abort_reason") or ""))
            if pattern not in g.abort_reasons:
                report.new_abort_reasons.append(
                    (g.planner, g.scenario, f"{a.metrics.get('abort_reason')} ({a.path})")
                )
    report.unchecked_rows = [k for k in measured if golden.row(*k) is None]
    return report


def expand_run_dirs(paths: Sequence[str | Path]) -> list[Path]:
    """Expand directories of repeats into their run directories.

    A directory that holds none of the run files but has subdirectories with a
    ``metrics.json`` (``reproduce --repeats`` writes ``RUN_DIR/rep-XX``) stands for those
    subdirectories, sorted by name; a sweep directory (``sweep.json``) for the runs of all
    its points; every other path is kept as it is (and validated later).
    """
    out: list[Path] = []
    for p in map(Path, paths):
        if (p / "sweep.json").is_file() and not any((p / f).exists() for f in RUN_DIR_FILES):
            points = sorted(c for c in p.iterdir() if c.is_dir() and c.name.startswith("p-"))
            out += expand_run_dirs(points) if points else [p]
            continue
        if p.is_dir() and not any((p / f).exists() for f in RUN_DIR_FILES):
            # (not posedyn's temporaries: a run directory still being written, or one a
            # killed process left, is named .NAME.PID.XXXXXXXX.tmp)
            subs = sorted(
                c
                for c in p.iterdir()
                if c.is_dir() and not c.name.startswith(".") and (c / METRICS_FILE).is_file()
            )
            if subs:
                out += subs
                continue
        out.append(p)
    return out


def _check_outputs(
    outputs: dict[str, str | Path | None],
    inputs: Sequence[str | Path | None],
    owned: str | Path | None = None,
) -> None:
    """Refuse outputs that are inputs, directories, unwritable, or given twice."""
    _check_distinct(outputs)
    for option, path in outputs.items():
        if path is not None:
            check_output_file(path, inputs, option=option, owned=owned)


def _check_distinct(outputs: dict[str, str | Path | None]) -> None:
    given: list[tuple[str, Path]] = []
    for option, path in outputs.items():
        if path is None:
            continue
        for other_option, other in given:
            if Path(path).resolve() == other.resolve():
                raise ConfigError(
                    f"{option} {path}: the same file as {other_option}; give "
                    "each output its own path"
                )
        given.append((option, Path(path)))


def _golden_environment(runs: Sequence[RunDir]) -> dict[str, dict[str, str]]:
    """``{"environment": ...}`` of the runs for a golden file's meta, if all runs agree."""
    envs = {json.dumps(r.metrics.get("environment") or {}, sort_keys=True) for r in runs}
    if len(envs) != 1:
        raise DataError(
            'the runs were made in different environments (metrics.json "environment"): '
            "a golden file is made from runs of one environment"
        )
    env = json.loads(envs.pop())
    return {"environment": {str(k): str(v) for k, v in env.items()}} if env else {}


def compare_runs(
    run_dirs: Sequence[str | Path],
    output: str | Path,
    csv: str | Path | None = None,
    parquet: str | Path | None = None,
    golden: str | Path | None = None,
    write_golden_to: str | Path | None = None,
    k: float = DEFAULT_K,
    golden_only_present: bool = False,
    allow_pipeline_change: bool = False,
    allow_code_change: bool = False,
    side_by_side: bool = False,
    owned: str | Path | None = None,
) -> Comparison:
    """Read run directories, write the comparison files and check or write golden metrics.

    Parameters
    ----------
    run_dirs : sequence of path-like
        Run directories written by ``reproduce``, or directories of repeats
        (:func:`expand_run_dirs`).
    output : path-like
        The Markdown comparison.
    csv, parquet : path-like, optional
        The table for tools (columns of :func:`result_frame`).
    golden : path-like, optional
        A golden-metrics file to check; the result is in ``Comparison.golden`` (the caller
        decides the exit code).
    write_golden_to : path-like, optional
        Write a golden-metrics file from these runs instead.
    k : float
        With ``write_golden_to``: the tolerance factor recorded in the file
        (:meth:`Expectation.tolerance`).
    golden_only_present : bool
        Check only the golden rows that these runs cover (the others are noted).
    allow_pipeline_change, allow_code_change : bool
        See :func:`check_golden`.
    side_by_side : bool
        Runs of different pipeline files are allowed: each file's runs are a chain, and
        the Markdown puts the chains side by side in one table (:func:`side_by_side_table`);
        the CSV/Parquet frame gets a ``chain`` column. No golden check or write then.
    owned : path-like, optional
        A posedyn output directory the caller holds and writes into (a sweep's summary):
        the outputs may lie in it, and the caller's lock covers them.

    Raises
    ------
    DataError
        A run directory is missing files or is malformed, runs of different pipelines are
        mixed, or the golden file is malformed. Nothing is written then.
    """
    outputs = {"-o": output, "--csv": csv, "--parquet": parquet, "--write-golden": write_golden_to}
    _check_distinct(outputs)
    with contextlib.ExitStack() as claims:
        if owned is None:
            for option, path in outputs.items():
                if path is not None:
                    claims.enter_context(claim_output(Path(path), option))
        return _compare_runs(
            run_dirs,
            outputs,
            golden,
            k,
            golden_only_present,
            allow_pipeline_change,
            allow_code_change,
            side_by_side,
            owned,
        )


def _compare_runs(
    run_dirs: Sequence[str | Path],
    outputs: dict[str, str | Path | None],
    golden: str | Path | None,
    k: float,
    golden_only_present: bool,
    allow_pipeline_change: bool,
    allow_code_change: bool,
    side_by_side: bool,
    owned: str | Path | None,
) -> Comparison:
    output, csv, parquet = outputs["-o"], outputs["--csv"], outputs["--parquet"]
    write_golden_to = outputs["--write-golden"]
    assert output is not None
    if not run_dirs:
        raise DataError("no run directories given")
    if not (k > 0 and math.isfinite(k)):
        raise ValueError("k must be finite and > 0")
    given_dirs = list(run_dirs)
    run_dirs = expand_run_dirs(run_dirs)
    seen: dict[Path, str | Path] = {}
    for p in run_dirs:
        key = Path(p).resolve()
        if key in seen:
            raise DataError(
                f"run directory given twice ({seen[key]} and {p}): each run must count once"
            )
        seen[key] = p
    runs = [read_run_dir(p, load_tables=False) for p in run_dirs]
    if side_by_side and (golden is not None or write_golden_to is not None):
        raise ConfigError(
            "--side-by-side compares chains of different pipelines; check or "
            "write golden metrics one chain at a time"
        )
    if not side_by_side:
        check_pipelines(runs)
    gfile = read_golden(golden, GOLDEN_KEYS) if golden is not None else None
    _check_outputs(
        outputs,
        [golden, *given_dirs, *run_dirs, *[Path(p) / f for p in run_dirs for f in RUN_DIR_FILES]],
        owned,
    )
    if side_by_side:
        chains = split_chains(runs)
        rows = [r for c in chains for r in c.rows]
        doc = side_by_side_document(chains)
        frame = pd.concat(
            [result_frame(c.rows).assign(chain=c.label) for c in chains], ignore_index=True
        )
        table_md = side_by_side_table(chains)
    else:
        rows = aggregate(runs)
        doc = markdown_document(rows, runs)
        frame = result_frame(rows)
        table_md = results_table(rows) + "\n\n" + aborted_table(rows)
        if any(r.left_out for r in rows):
            table_md += "\n\n" + left_out_table(rows)
    expectations = golden_rows(rows) if write_golden_to is not None else []  # before any write
    # all outputs are written to temporary files first and renamed only when every one of
    # them was written: a failure leaves none of them, not a mixed set
    with contextlib.ExitStack() as stack:
        stack.enter_context(atomic_path(Path(output))).write_text(doc)
        if csv is not None:
            frame.to_csv(stack.enter_context(atomic_path(Path(csv))), index=False)
        if parquet is not None:
            frame.to_parquet(stack.enter_context(atomic_path(Path(parquet))), index=False)
    result = Comparison(rows=rows, markdown=doc, table_markdown=table_md, frame=frame)
    if gfile is not None:
        result.golden = check_golden(
            rows,
            gfile,
            runs,
            only_present=golden_only_present,
            allow_pipeline_change=allow_pipeline_change,
            allow_code_change=allow_code_change,
        )
    if write_golden_to is not None:
        stamp = _dt.datetime.now(_dt.UTC).strftime("%Y-%m-%dT%H:%M:%SZ")
        result.golden_written = write_golden(
            write_golden_to,
            expectations,
            meta={
                "pipeline": str(runs[0].metrics.get("pipeline")),
                "pipeline_sha256": runs[0].pipeline_sha256,
                "generated_utc": stamp,
                "k": float(k),
                **_golden_environment(runs),
            },
            header=(
                "Golden metrics checked by `posedyn compare RUN_DIR... --golden <this file>`.",
                "Values in report units (mm, deg, N, %, s). Per metric: the mean over n runs,",
                "the single-run sd and the floor (the metric's resolution). A row checked with",
                "m runs passes when |mean over m - mean| <= max(k sd sqrt(1/m + 1/n), floor).",
                "Regenerate after an intended change, from runs of the new code:",
                "  make golden-update",
            ),
        )
    return result
