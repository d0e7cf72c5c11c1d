"""Golden metrics from compared rows, and the check of rows against a golden file.

The file format (reading, writing, the tolerance of one expectation) is
:mod:`posedyn_cli.io.golden`'s; this module makes its rows from measured
:class:`~posedyn_cli.report.statistics.Row` s (:func:`golden_rows`, :func:`golden_meta`) and
checks measured rows against it (:func:`check_golden`), provenance included: the runs'
code, pipeline file and environment against the golden file's.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from posedyn_cli.errors import DataError
from posedyn_cli.io.golden import Expectation, GoldenFile, GoldenRow, reason_pattern
from posedyn_cli.io.provenance import environment_differences, package_sha256
from posedyn_cli.io.run_dir import METRICS_FILE, RunDir
from posedyn_cli.report.columns import (
    ABORT_TIME_KEY,
    ABORTED_KEY,
    DURATION_KEYS,
    METRICS,
    MetricColumn,
)
from posedyn_cli.report.statistics import Row, metric_value, unusable_reason

__all__ = [
    "GOLDEN_HEADER",
    "GoldenCheck",
    "GoldenReport",
    "check_golden",
    "check_golden_metrics",
    "golden_environment",
    "golden_meta",
    "golden_rows",
    "run_environment_differences",
]

#: Control period assumed for a run that does not record its own (s).
_DEFAULT_CONTROL_PERIOD = 0.02

#: The comment lines at the top of a golden file written by ``compare --write-golden``.
GOLDEN_HEADER = (
    "Golden metrics checked by `posedyn compare RUN_DIR... --golden <this file>`.",
    "Values in report units (mm, deg, N, %, s). Per metric: the mean over n runs,",
    "the single-run sd and the floor (the metric's resolution). A row checked with",
    "m runs passes when |mean over m - mean| <= max(k sd sqrt(1/m + 1/n), floor).",
    "Regenerate after an intended change, from runs of the new code:",
    "  make golden-update",
)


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

    Parameters
    ----------
    rows : sequence of Row
        From :func:`~posedyn_cli.report.statistics.aggregate`, with no run left out.

    Returns
    -------
    list of GoldenRow
        One per row, in the rows' order, for :func:`posedyn_cli.io.golden.write_golden`.

    Raises
    ------
    DataError
        If a finished run's ``metrics.json`` has no finite value (null, NaN) for a golden
        metric (:func:`check_golden_metrics`): the file would lack that expectation, or
        hold a mean over fewer runs than the row's, without a word; or if a run was left
        out of its row's means.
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
        floors |= {k: period for k in DURATION_KEYS}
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
    when the run had interactions and recontacted after one of them: a tool that never
    came back to the mold has none, and that is the run's result, not a gap)."""
    if m.source == "resume_distance_max_m":
        n = run.metrics.get("n_interactions")
        distances = run.metrics.get("resume_distances_m")
        recontacted = not isinstance(distances, list) or any(d is not None for d in distances)
        return isinstance(n, int) and n > 0 and recontacted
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
                if math.isfinite(metric_value(run, m)):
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
            share = expected_share.mean if expected_share is not None else 0.0
            usable = math.nan if g.runs is None else g.runs * (1.0 - share)
            if name not in (ABORTED_KEY, ABORT_TIME_KEY) and stat.n == 0 and e.n < usable - 0.5:
                # a metric the golden runs had only some of the time (a resume distance
                # needs an interaction and a recontact): a short CI sample may hold none
                report.notes.append(
                    f"{g.planner}/{g.scenario}: {name} not measured in these runs (the golden "
                    f"file has it from {e.n} of its {usable:.0f} usable runs): not checked"
                )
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


def golden_environment(runs: Sequence[RunDir]) -> dict[str, dict[str, str]]:
    """``{"environment": ...}`` of the runs for a golden file's meta (``{}`` when the runs
    record none).

    Raises
    ------
    DataError
        If the runs were made in more than one environment.
    """
    envs = {json.dumps(r.metrics.get("environment") or {}, sort_keys=True) for r in runs}
    if len(envs) != 1:
        raise DataError(
            'the runs were made in different environments (metrics.json "environment"): '
            "a golden file is made from runs of one environment"
        )
    env = json.loads(envs.pop())
    return {"environment": {str(k): str(v) for k, v in env.items()}} if env else {}


def golden_meta(runs: Sequence[RunDir], k: float, generated_utc: str) -> dict[str, Any]:
    """The ``[meta]`` entries of a golden file made from ``runs``.

    Parameters
    ----------
    runs : sequence of RunDir
        The runs the file is made from, of one pipeline (the first names it) and one
        environment.
    k : float
        The tolerance factor recorded in the file.
    generated_utc : str
        When the file is made (``YYYY-MM-DDTHH:MM:SSZ``).

    Returns
    -------
    dict
        ``pipeline``, ``pipeline_sha256``, ``generated_utc``, ``k`` and, when the runs
        record one, ``environment``, in this order (the order they are written).

    Raises
    ------
    DataError
        If the runs were made in more than one environment (:func:`golden_environment`).
    """
    return {
        "pipeline": str(runs[0].metrics.get("pipeline")),
        "pipeline_sha256": runs[0].pipeline_sha256,
        "generated_utc": generated_utc,
        "k": float(k),
        **golden_environment(runs),
    }
