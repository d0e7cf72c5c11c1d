"""Run directories into planner × scenario rows, each metric as mean ± sd over its runs.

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
runs of one base pipeline share a table. Runs of different pipelines are compared side by
side instead, one :class:`Chain` per pipeline file (:func:`split_chains`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from posedyn_cli.errors import DataError
from posedyn_cli.io.run_dir import METRICS_FILE, RUN_DIR_FILES, RunDir
from posedyn_cli.report.columns import ABORT_TIME_KEY, ABORTED_KEY, METRICS, MetricColumn

__all__ = [
    "PLANNER_ORDER",
    "SCENARIO_ORDER",
    "Chain",
    "Row",
    "Stat",
    "aggregate",
    "check_pipelines",
    "expand_run_dirs",
    "metric_value",
    "order_key",
    "point_label",
    "split_chains",
    "summarize",
    "sweep_info",
    "unusable_reason",
]

#: Row order: these planners and scenarios first, in this order, then any other by name.
PLANNER_ORDER = ("ds", "dmp", "dmp-cartesian", "offline")
SCENARIO_ORDER = ("nominal", "free-start", "interaction")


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


@dataclass
class Chain:
    """The runs of one pipeline file in a side-by-side comparison."""

    label: str
    pipeline: str
    sha256: str
    runs: list[RunDir]
    rows: list[Row]


def unusable_reason(run: RunDir) -> str | None:
    """Why a run's figures mean nothing for its row (``metrics.json``'s
    ``unusable_reason``), or None for a usable run."""
    reason = run.metrics.get("unusable_reason")
    return str(reason) if reason else None


def order_key(value: str, order: Sequence[str]) -> tuple[int, str]:
    """Sort key of ``value``: its place in ``order``, then (not in it) its name.

    Parameters
    ----------
    value : str
        A planner or scenario name.
    order : sequence of str
        :data:`PLANNER_ORDER` or :data:`SCENARIO_ORDER`.

    Returns
    -------
    tuple of (int, str)
    """
    return (order.index(value) if value in order else len(order), value)


def metric_value(run: RunDir, m: MetricColumn) -> float:
    """The run's value of ``m`` in report units (NaN when ``metrics.json`` has none).

    Raises
    ------
    DataError
        If the value is not a number (booleans count as 0/1).
    """
    v = run.metrics.get(m.source)
    if v is None:
        return math.nan
    if isinstance(v, bool):
        return float(v)
    if not isinstance(v, int | float):
        raise DataError(f"metrics.json key {m.source!r} is {v!r}, expected a number", run.path)
    return float(v) * m.scale


def summarize(values: Sequence[float]) -> Stat:
    """Mean, sample standard deviation and count of the finite ``values``.

    Parameters
    ----------
    values : sequence of float
        NaN and infinite values are left out.

    Returns
    -------
    Stat
        NaN mean and sd for no finite value; NaN sd for one.
    """
    v = np.array([x for x in values if math.isfinite(x)], dtype=np.float64)
    if v.size == 0:
        return Stat(math.nan, math.nan, 0)
    return Stat(float(v.mean()), float(v.std(ddof=1)) if v.size > 1 else math.nan, int(v.size))


def sweep_info(run: RunDir) -> dict[str, Any]:
    """The sweep entries of a run's ``metrics.json`` ``extra`` (``sweep_point``,
    ``sweep_params``, ``sweep_base_pipeline``, ``sweep_base_sha256``), ``{}`` for a run
    that is not a sweep's."""
    extra = run.metrics.get("extra")
    return extra if isinstance(extra, dict) and "sweep_point" in extra else {}


def point_label(run: RunDir) -> str:
    """``"p-003: cell.friction=0.05"`` for a run of a sweep, ``""`` otherwise."""
    sweep = sweep_info(run)
    if not sweep:
        return ""
    params = sweep.get("sweep_params") or {}
    text = ", ".join(
        f"{k}={v:.6g}" if isinstance(v, float) else f"{k}={v}" for k, v in params.items()
    )
    return f"{sweep['sweep_point']}: {text}" if text else str(sweep["sweep_point"])


def aggregate(runs: Sequence[RunDir]) -> list[Row]:
    """Group runs into planner × scenario (× sweep point) rows and compute their statistics.

    Parameters
    ----------
    runs : sequence of RunDir
        The runs, in any order.

    Returns
    -------
    list of Row
        In :data:`PLANNER_ORDER` × :data:`SCENARIO_ORDER` × sweep point order; each row's
        ``stats`` holds every :data:`~posedyn_cli.report.columns.METRICS` key over its usable
        runs, the aborted share over all its runs and the abort time over its aborted ones.
    """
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
            row.stats[m.key] = summarize([metric_value(r, m) for r in row.runs])
        usable = len(row.runs) + len(row.left_out)
        row.stats[ABORTED_KEY] = summarize([0.0] * usable + [1.0] * len(row.aborted))
        row.stats[ABORT_TIME_KEY] = summarize([float(a.metrics["duration_s"]) for a in row.aborted])
    return sorted(
        rows.values(),
        key=lambda r: (
            order_key(r.planner, PLANNER_ORDER),
            order_key(r.scenario, SCENARIO_ORDER),
            r.point,
        ),
    )


def check_pipelines(runs: Sequence[RunDir]) -> None:
    """Refuse runs of different pipeline files in one table.

    Runs of different points of one sweep (one base pipeline) are allowed.

    Raises
    ------
    DataError
        Naming two runs and their pipelines.
    """
    first = runs[0]
    for r in runs[1:]:
        a, b = sweep_info(first), sweep_info(r)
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


def expand_run_dirs(paths: Sequence[str | Path]) -> list[Path]:
    """Expand directories of repeats into their run directories.

    A directory that holds none of the run files but has subdirectories with a
    ``metrics.json`` (``reproduce --repeats`` writes ``RUN_DIR/rep-XX``) stands for those
    subdirectories, sorted by name; a sweep directory (``sweep.json``) for the runs of all
    its points; every other path is kept as it is (and validated later).

    Parameters
    ----------
    paths : sequence of path-like
        Run directories, directories of repeats and sweep directories, in any mix.

    Returns
    -------
    list of Path
        In the order given, each directory expanded in place.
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
