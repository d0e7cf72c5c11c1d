"""The metrics a comparison reports: their ``metrics.json`` keys, report units and keys.

Every table, frame and golden file of ``compare`` has one column per :data:`METRICS`
entry, plus the aborted share and the abort time (:data:`ABORTED_KEY`,
:data:`ABORT_TIME_KEY`), in this order.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

__all__ = [
    "ABORTED_KEY",
    "ABORT_TIME_KEY",
    "DURATION_KEYS",
    "GOLDEN_KEYS",
    "METRICS",
    "MetricColumn",
]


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
# period as their resolution and get it as their floor (see report.golden.golden_rows).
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
#: Share of a row's runs that were aborted (safety stops), over all its runs.
ABORTED_KEY = "aborted_share"
#: Time at which the aborted runs of a row stopped (s): checked so that a stop that moves
#: (a different cause, earlier or later in the task) fails the golden check.
ABORT_TIME_KEY = "abort_time_s"
#: The keys a golden file may hold, in the order they are written.
GOLDEN_KEYS = (*(m.key for m in METRICS if m.golden), ABORTED_KEY, ABORT_TIME_KEY)
#: Keys whose resolution is the control period (their golden floor).
DURATION_KEYS = ("duration_s", ABORT_TIME_KEY)
