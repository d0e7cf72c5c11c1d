"""Errors against the demonstration and the per-run metrics of ``compare`` (docs/file-contracts.md).

The demo path is the polyline through the demo's tool-tip positions (in {B}); its
orientation between two samples is the slerp of theirs. A pose is projected onto the path
at the nearest point of the segments beside its nearest samples (a KD-tree finds those),
so the sample spacing sets no error floor. The projection also gives the *arc parameter*:
the demo path length, m, from the demo's first sample to the projected point; coverage and
resume distances are measured in it.

Units are SI throughout (m, rad, N, s); reports convert to mm and degrees.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Annotated, Any

import numpy as np
import pandas as pd
from numpy.typing import ArrayLike, NDArray
from scipy.spatial import cKDTree

from posedyn_cli.geometry.quaternion import (
    angular_distance,
    make_continuous,
    quat_slerp,
    rotation_matrix,
)
from posedyn_cli.interfaces.subtask import Subtask
from posedyn_cli.io.trajectory import POSITION_COLUMNS, QUATERNION_COLUMNS, Trajectory
from posedyn_cli.ranges import Range

#: Nearest demo samples whose adjacent segments are searched for the nearest point.
_CANDIDATE_SAMPLES = 4


@dataclass(frozen=True)
class PathProjection:
    """Nearest points on the demo polyline, one per query point.

    Attributes
    ----------
    distance : ndarray, shape (M,)
        Distance to the path, m.
    segment : ndarray of int, shape (M,)
        Index ``j`` of the segment from demo sample ``j`` to ``j + 1``.
    fraction : ndarray, shape (M,)
        Position along that segment, 0 … 1.
    arc : ndarray, shape (M,)
        Arc parameter of the nearest point: path length from the first demo sample, m.
    point : ndarray, shape (M, 3)
        The nearest points, {B}, m.
    """

    distance: NDArray[np.float64]
    segment: NDArray[np.int64]
    fraction: NDArray[np.float64]
    arc: NDArray[np.float64]
    point: NDArray[np.float64]

    @property
    def sample_index(self) -> NDArray[np.float64]:
        """Fractional demo sample index ``segment + fraction``."""
        return self.segment + self.fraction


class DemoPath:
    """The demonstration as a polyline with slerped orientations, for fast projections.

    Parameters
    ----------
    positions : array_like, shape (N, 3)
        Demo tool-tip positions in {B}, m; N ≥ 2.
    quaternions : array_like, shape (N, 4), optional
        Demo orientations in {B}, unit ``(w, x, y, z)``; made hemisphere-continuous.
    """

    def __init__(self, positions: ArrayLike, quaternions: ArrayLike | None = None) -> None:
        p = np.asarray(positions, dtype=np.float64)
        if p.ndim != 2 or p.shape[1] != 3 or len(p) < 2:
            raise ValueError(f"demo positions must have shape (N>=2, 3), got {p.shape}")
        self.positions = p
        self.quaternions = None
        if quaternions is not None:
            q = np.asarray(quaternions, dtype=np.float64)
            if q.shape != (len(p), 4):
                raise ValueError(f"demo quaternions must have shape ({len(p)}, 4), got {q.shape}")
            self.quaternions = make_continuous(q / np.linalg.norm(q, axis=1, keepdims=True))
        self._seg = np.diff(p, axis=0)
        self._seg_len2 = np.einsum("ij,ij->i", self._seg, self._seg)
        self.segment_lengths = np.sqrt(self._seg_len2)
        self.arc = np.concatenate([[0.0], np.cumsum(self.segment_lengths)])
        self._tree = cKDTree(p)

    @classmethod
    def from_trajectory(cls, demo: Trajectory) -> DemoPath:
        """Build from a demo trajectory (positions and orientations)."""
        return cls(demo.positions, demo.quaternions)

    @property
    def length(self) -> float:
        """Total path length, m."""
        return float(self.arc[-1])

    def project(self, points: ArrayLike) -> PathProjection:
        """Project points (shape (M, 3), {B}, m) onto the path (see the module docstring)."""
        x = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        n = len(self.positions)
        k = min(_CANDIDATE_SAMPLES, n)
        _, idx = self._tree.query(x, k=k)
        idx = np.asarray(idx).reshape(len(x), k)
        seg = np.clip(np.concatenate([idx - 1, idx], axis=1), 0, n - 2)  # (M, 2k)
        a = self.positions[seg]
        d = self._seg[seg]
        l2 = self._seg_len2[seg]
        rel = x[:, None, :] - a
        u = np.divide(np.einsum("mkj,mkj->mk", rel, d), l2, out=np.zeros_like(l2), where=l2 > 0)
        u = np.clip(u, 0.0, 1.0)
        foot = a + u[..., None] * d
        dist = np.linalg.norm(x[:, None, :] - foot, axis=2)
        best = np.argmin(dist, axis=1)
        rows = np.arange(len(x))
        s = seg[rows, best]
        f = u[rows, best]
        return PathProjection(
            distance=dist[rows, best],
            segment=s.astype(np.int64),
            fraction=f,
            arc=self.arc[s] + f * self.segment_lengths[s],
            point=foot[rows, best],
        )

    def orientation_at(self, segment: ArrayLike, fraction: ArrayLike) -> NDArray[np.float64]:
        """Demo orientation slerped at ``fraction`` along ``segment``, shape (M, 4)."""
        if self.quaternions is None:
            raise ValueError("this DemoPath has no orientations")
        s = np.asarray(segment, dtype=np.int64)
        return quat_slerp(self.quaternions[s], self.quaternions[s + 1], np.asarray(fraction))

    def errors(
        self, positions: ArrayLike, quaternions: ArrayLike
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        """Position error (m), orientation error (rad) and arc parameter (m) of poses."""
        proj = self.project(positions)
        q = np.asarray(quaternions, dtype=np.float64).reshape(-1, 4)
        ori = angular_distance(self.orientation_at(proj.segment, proj.fraction), q)
        return proj.distance, ori, proj.arc


class StrokedPath:
    """The demo path cut into strokes: each pose is projected on one stroke's part of it.

    A task of many strokes goes back and forth over the same surface, so the nearest point
    of the whole path may lie on another pass than the one being done (and a pose held
    away from the mold is nearest to whichever pass happens to be closest). Here each pose
    is projected on the part of the path of the stroke it belongs to; arcs and segment
    indices stay those of the whole path.

    Parameters
    ----------
    path : DemoPath
        The whole demonstration.
    bounds : array_like of int, shape (S + 1,)
        Demo sample indices of the stroke boundaries, 0 … N − 1 (stroke ``k`` holds samples
        ``bounds[k] … bounds[k + 1]``), as :func:`posedyn_cli.learning.strokes.split_strokes`
        gives them.
    """

    def __init__(self, path: DemoPath, bounds: ArrayLike) -> None:
        b = np.asarray(bounds, dtype=np.int64)
        n = len(path.positions)
        if b.ndim != 1 or len(b) < 2 or b[0] != 0 or b[-1] != n - 1 or np.any(np.diff(b) < 1):
            raise ValueError(
                f"stroke bounds must rise from 0 to {n - 1} (the demo's samples), got {b.tolist()}"
            )
        self.path = path
        self.bounds = b
        self._parts = [
            DemoPath(path.positions[b0 : b1 + 1]) for b0, b1 in zip(b[:-1], b[1:], strict=True)
        ]

    @property
    def n_strokes(self) -> int:
        """S, the number of strokes."""
        return len(self._parts)

    def stroke_of(self, demo_index: ArrayLike) -> NDArray[np.int64]:
        """The stroke (0 … S − 1) holding each fractional demo sample index (a planner's
        progress, ``PlannerStep.demo_index``); a shared boundary sample belongs to the
        stroke it starts."""
        i = np.asarray(demo_index, dtype=np.float64)
        k = np.searchsorted(self.bounds, i, side="right") - 1
        return np.clip(k, 0, self.n_strokes - 1).astype(np.int64)

    def project(self, points: ArrayLike, strokes: ArrayLike) -> PathProjection:
        """Project points (shape (M, 3), {B}, m) each on its stroke (shape (M,))."""
        x = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        k = np.asarray(strokes, dtype=np.int64).reshape(-1)
        if len(k) != len(x):
            raise ValueError(f"{len(x)} points but {len(k)} strokes")
        distance = np.empty(len(x))
        segment = np.empty(len(x), dtype=np.int64)
        fraction = np.empty(len(x))
        point = np.empty((len(x), 3))
        for s in np.unique(k):
            rows = np.flatnonzero(k == s)
            pr = self._parts[int(s)].project(x[rows])
            distance[rows] = pr.distance
            segment[rows] = pr.segment + self.bounds[int(s)]
            fraction[rows] = pr.fraction
            point[rows] = pr.point
        arc = self.path.arc[segment] + fraction * self.path.segment_lengths[segment]
        return PathProjection(distance, segment, fraction, arc, point)


def path_errors(
    positions: ArrayLike,
    quaternions: ArrayLike,
    demo_positions: ArrayLike,
    demo_quaternions: ArrayLike,
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """Errors of poses against the demo path.

    Parameters
    ----------
    positions : array_like, shape (M, 3)
        Tool-tip positions in {B}, m.
    quaternions : array_like, shape (M, 4)
        Tool orientations in {B}, unit ``(w, x, y, z)``.
    demo_positions, demo_quaternions : array_like, shapes (N, 3), (N, 4)
        The demonstration, N ≥ 2.

    Returns
    -------
    pos_err : ndarray, shape (M,)
        Distance to the nearest point of the demo polyline, m.
    ori_err : ndarray, shape (M,)
        Angle to the demo orientation slerped at that point, rad, in [0, π].
    arc_param : ndarray, shape (M,)
        Demo path length from its first sample to that point, m.
    """
    return DemoPath(demo_positions, demo_quaternions).errors(positions, quaternions)


@dataclass(frozen=True)
class MetricSettings:
    """Thresholds of the run metrics (the optional ``[metrics]`` pipeline table).

    Attributes
    ----------
    contact_force : float
        Normal force (N) at and above which a sample counts as in contact (paper: 3 N).
    settle_time : float
        Time (s) after each contact onset left out of the maximum force error (paper: 0.5 s).
    completion_tolerance : float
        Distance (m) of the final tool tip to the demo end point that counts as reached
        (``end_reached``; one of the conditions of the outcome ``completed``,
        :mod:`posedyn_cli.outcome`).
    completion_coverage : float
        Share of the demo path (0 … 1) a run must traverse in contact (``coverage``) to be
        ``completed``: a run that reaches the end without following the path did not do the
        task.
    completion_min_duration : float
        Shortest run (s) that can be ``completed``; a shorter one is also left out of
        ``compare``'s means (nothing was measured in it).
    coverage_tolerance : float
        A contact sample farther than this (m) from the demo path does not count as
        traversing it. Unless ``completion_axes`` is ``"all"``, the distance leaves out its
        component along the sample's tool axis z_E, as the done rule does in contact: a
        tool pressed deeper than the demo was recorded (a compliant tool, a mold not where
        the demo touched it) still traverses the path; the position RMSE keeps that depth.
    max_arc_step : float
        Arc-parameter jumps (m) between consecutive samples larger than this are not counted
        as traversed (the projection jumped between nearby parts of the path).
    completion_axes : {"contact", "all", "tangent"}
        How the final distance to the end point is measured for ``end_reached``. ``"contact"``
        (default): as the supervisor's done rule reads it
        (:meth:`posedyn_cli.control.supervisor.Supervisor.end_distance`), with its component
        along the final tool axis z_E left out when the last sample is in contact (the tip
        sits along that axis where the force and the tool's compliance put it) and in full
        otherwise. ``"all"``: always in full. ``"tangent"``: always without the component
        along z_E — for a cell whose normal axis is force-controlled on a mold that is not
        where the demo was recorded (a tool pressed onto the mold directly under the end
        point is complete, whatever the mold's height error; the position RMSE keeps that
        error). ``final_tangent_distance_m`` is reported whenever the tangent distance is
        the one used.
    strokes : {"single", "auto"}
        How a run is measured against the demo path. ``"single"`` (default): against the
        whole path, each pose at its nearest point. ``"auto"``: the demo is a task of many
        strokes (:func:`posedyn_cli.learning.strokes.split_strokes`); each pose is measured
        against the stroke its planner is on (by the planner's ``demo_index``;
        :class:`StrokedPath`), and the metrics are given per stroke too. A run of a model
        of many strokes is measured by its own strokes either way.
    """

    contact_force: Annotated[
        float, Range(0, 50, "N", "below the UR5e sensor's 50 N range", min_open=True)
    ] = 3.0
    settle_time: Annotated[float, Range(0, 60, "s", "a contact settles in seconds")] = 0.5
    completion_tolerance: Annotated[
        float, Range(0, 0.1, "m", "a few mm; 10 cm is not at the end", min_open=True)
    ] = 0.003
    completion_coverage: Annotated[
        float, Range(0, 1, "1", "a share of the demo path length", min_open=True)
    ] = 0.9
    completion_min_duration: Annotated[
        float, Range(0, 3600, "s", "a task takes seconds; an hour is no floor")
    ] = 1.0
    coverage_tolerance: Annotated[
        float, Range(0, 0.1, "m", "a few mm; 10 cm is not on the path", min_open=True)
    ] = 0.005
    max_arc_step: Annotated[
        float, Range(0, 1, "m", "samples at most 1 m/s x 1 s apart along the path", min_open=True)
    ] = 0.01
    completion_axes: str = "contact"
    strokes: str = "single"

    def __post_init__(self) -> None:
        if self.strokes not in ("single", "auto"):
            raise ValueError(f"strokes must be 'single' or 'auto', got {self.strokes!r}")
        if self.completion_axes not in ("contact", "all", "tangent"):
            raise ValueError(
                "completion_axes must be 'contact', 'all' or 'tangent', "
                f"got {self.completion_axes!r}"
            )
        for name in ("contact_force", "completion_tolerance", "coverage_tolerance", "max_arc_step"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name} must be > 0, got {getattr(self, name)!r}")
        for name in ("settle_time", "completion_min_duration"):
            if not getattr(self, name) >= 0:
                raise ValueError(f"{name} must be >= 0, got {getattr(self, name)!r}")
        if not 0 < self.completion_coverage <= 1:
            raise ValueError(
                f"completion_coverage must be in (0, 1], got {self.completion_coverage!r}"
            )


def _rms(v: NDArray[np.float64]) -> float:
    return float(np.sqrt(np.mean(v * v))) if v.size else math.nan


def _max(v: NDArray[np.float64]) -> float:
    return float(np.max(v)) if v.size else math.nan


def covered_length(arc: ArrayLike, valid: ArrayLike, max_step: float) -> float:
    """Length (m) of the union of arc intervals swept between consecutive valid samples.

    Parameters
    ----------
    arc : array_like, shape (M,)
        Arc parameter of each sample, m.
    valid : array_like of bool, shape (M,)
        Whether each sample counts (in contact, on the path).
    max_step : float
        Intervals longer than this (m) are left out.
    """
    s = np.asarray(arc, dtype=np.float64)
    ok = np.asarray(valid, dtype=bool)
    pair = ok[1:] & ok[:-1]
    lo = np.minimum(s[1:], s[:-1])[pair]
    hi = np.maximum(s[1:], s[:-1])[pair]
    keep = (hi - lo) <= max_step
    lo, hi = lo[keep], hi[keep]
    if lo.size == 0:
        return 0.0
    order = np.argsort(lo, kind="stable")
    lo, hi = lo[order], hi[order]
    prev = np.concatenate([[-np.inf], np.maximum.accumulate(hi)[:-1]])
    return float(np.sum(np.maximum(0.0, hi - np.maximum(lo, prev))))


def _tangent_distance(gap: NDArray[np.float64], quat: NDArray[np.float64]) -> NDArray[np.float64]:
    """Norms of the gaps (shape (M, 3)) without their components along each tool axis z_E
    (from the unit quaternions ``quat``, shape (M, 4))."""
    w, x, y, z = quat.T
    axis = np.stack([2 * (x * z + w * y), 2 * (y * z - w * x), 1 - 2 * (x * x + y * y)], axis=1)
    along = np.einsum("ij,ij->i", gap, axis)
    return np.asarray(np.linalg.norm(gap - along[:, None] * axis, axis=1), dtype=np.float64)


def _segment_starts(mask: NDArray[np.bool_]) -> NDArray[np.int64]:
    prev = np.concatenate([[False], mask[:-1]])
    return np.flatnonzero(mask & ~prev)


def hand_windows(
    t: ArrayLike, execute: ArrayLike, hand: Sequence[tuple[float, float]]
) -> tuple[NDArray[np.bool_], NDArray[np.int64]]:
    """The samples during the operator's interactions and the recontact of each.

    An interaction of the hand lasts from its grab to the first EXECUTE sample at or after
    its release (the recontact, the rule of the operator's resume distance,
    :func:`posedyn_cli.task.contact_task.operator_metrics`), to the run's end when there is
    none; a grab after the run's end is left out.

    Parameters
    ----------
    t : array_like, shape (M,)
        Sample times, s, rising.
    execute : array_like of bool, shape (M,)
        Whether each sample is in subtask EXECUTE.
    hand : sequence of (float, float)
        The hand's (grab time, release time) per interaction, s.

    Returns
    -------
    held : ndarray of bool, shape (M,)
        The samples from a grab to its recontact (the recontact sample itself excluded).
    recontacts : ndarray of int
        The sample index of each interaction's recontact, in the order of ``hand``, −1
        where the run ended before it; none for a grab after the run's end.
    """
    tt = np.asarray(t, dtype=np.float64)
    ex = np.flatnonzero(np.asarray(execute, dtype=bool))
    n = len(tt)
    held = np.zeros(n, dtype=bool)
    recontacts: list[int] = []
    for t_grab, t_release in hand:
        if t_grab > tt[-1]:
            continue
        i_rel = min(int(np.searchsorted(tt, t_release)), n - 1)
        later = ex[ex >= i_rel] if t_release <= tt[-1] else ex[:0]
        end = int(later[0]) if later.size else n
        held[(tt >= t_grab) & (np.arange(n) < end)] = True
        recontacts.append(end if later.size else -1)
    return held, np.asarray(recontacts, dtype=np.int64)


def compute_run_metrics(
    run_df: pd.DataFrame,
    events_df: pd.DataFrame,
    demo: Trajectory,
    settings: MetricSettings | None = None,
    strokes: ArrayLike | None = None,
    hand: Sequence[tuple[float, float]] = (),
) -> dict[str, Any]:
    """The task metrics of one run (docs/file-contracts.md), JSON-ready (NaN where undefined).

    Parameters
    ----------
    run_df : pandas.DataFrame
        ``run.parquet``'s columns (at least ``t x y z qw qx qy qz fd fn subtask``).
    events_df : pandas.DataFrame
        ``events.parquet``'s columns; a row whose ``to_subtask`` is INTERACTION is a grab,
        one whose ``from_subtask`` is INTERACTION a release.
    demo : Trajectory
        The demonstration the run reproduces (demo 2), poses in {B}.
    settings : MetricSettings, optional
        Thresholds (defaults: the paper's).
    strokes : array_like of int, optional
        The demo's stroke boundaries (sample indices, :class:`StrokedPath`) for a task of
        many strokes: each sample is measured against the stroke its planner is on (the
        ``demo_index`` column), and the result adds ``strokes`` (per stroke: ``stroke``,
        ``length_m``, ``coverage``, ``execute_time_s``, ``position_rmse_m``,
        ``orientation_rmse_rad``, ``force_rmse_n``) and each interaction's
        ``stroke_grab``/``stroke_recontact``; its release point is measured on the stroke
        it was grabbed in.
    hand : sequence of (float, float), optional
        The operator's (grab time, release time) of each scripted interaction, s: the
        windows "executing independently" leave out each from its grab to its recontact
        (:func:`hand_windows`). Empty (the default): no sample is the hand's.

    Returns
    -------
    dict
        ``duration_s``; ``execute_time_s``; over the samples of subtask EXECUTE (entered on
        contact; a loss of contact inside it still counts): ``position_rmse_m``,
        ``position_max_m``, ``orientation_rmse_rad``, ``orientation_max_rad``,
        ``force_rmse_n``, ``force_bias_n`` (mean of fn − fd) and ``max_force_error_n``
        (max |fn − fd| leaving out the first ``settle_time`` after *each* entry into
        EXECUTE, so recontacts after an interaction are treated like the first contact);
        ``contact_onsets``, ``first_contact_time_s``, ``max_impact_force_n`` (max fn within
        ``settle_time`` of an onset) and ``impact_ratio`` (that over the max fd there);
        The paper's windows beside these (§3.2): ``force_rmse_process_n`` over the whole
        process except while a hand holds the tool (the paper has no desired force then:
        reach and execute, free-space reach included), ``max_force_error_motion_start_n``
        (max |fn − fd| over EXECUTE leaving out only the first ``settle_time`` after the
        run starts, "except for the beginning of motion"), ``position_rmse_all_m``,
        ``position_max_all_m``, ``orientation_rmse_all_rad``, ``orientation_max_all_rad``
        over every sample (pulls included, as the paper's pose-error plots) and
        ``position_rmse_outside_m``, ``orientation_rmse_outside_rad`` over every sample
        outside INTERACTION; ``max_force_error_process_n`` (max |fn − fd| over the whole
        process, nothing left out: the paper's DMP maximum, Fig. 11) and
        ``max_force_error_execute_n`` (over every EXECUTE sample, the contact's first
        samples included: "when the robot tracks the desired force", Fig. 13);
        *executing independently* (§3.2, Figs. 14–15): the EXECUTE samples outside the
        hand's interactions (``hand``, from each grab to its recontact):
        ``position_max_independent_m``, ``orientation_max_independent_rad`` over them, and
        ``max_force_error_independent_n`` over them less the first ``settle_time`` of the
        run and after each recontact (the contact's onset, as the paper's "except for the
        beginning of motion"), with ``max_force_error_independent_at`` the share of the
        demo path (arc parameter / length, 0 … 1) where that maximum lies;
        ``release_to_recontact_s`` (per interaction of the hand that began in the run, the
        time from its let-go to its recontact, NaN when the run ended first);
        ``final_distance_m`` and ``end_reached`` (within ``completion_tolerance`` of the
        demo's last position; whether the run *completed* is the outcome's to say,
        :func:`posedyn_cli.outcome.decide_outcome`); ``coverage`` (share of the demo path
        length, 0 … 1, covered by the arc parameter between consecutive EXECUTE samples in
        contact and on the path);
        ``interactions`` (per grab: times, arc parameters of grab, release and recontact,
        ``resume_distance_m`` = arc at recontact − arc at release, positive forward along
        the demo, NaN when the run ended before recontact), ``resume_distances_m`` and
        ``resume_distance_max_m`` (max |resume distance|).
    """
    st = settings or MetricSettings()
    path = DemoPath.from_trajectory(demo)
    t = run_df["t"].to_numpy(np.float64)
    pos = run_df[list(POSITION_COLUMNS)].to_numpy(np.float64)
    quat = run_df[list(QUATERNION_COLUMNS)].to_numpy(np.float64)
    fn = run_df["fn"].to_numpy(np.float64)
    fd = run_df["fd"].to_numpy(np.float64)
    sub = run_df["subtask"].to_numpy(np.int64)
    n = len(t)
    if n == 0:
        raise ValueError("run_df has no rows")
    stroked = None
    stroke = None
    if strokes is not None and len(np.asarray(strokes)) > 2:
        stroked = StrokedPath(path, strokes)
        stroke = stroked.stroke_of(run_df["demo_index"].to_numpy(np.float64))
        proj = stroked.project(pos, stroke)
    else:
        proj = path.project(pos)
    pos_err, arc = proj.distance, proj.arc
    ori_err = angular_distance(path.orientation_at(proj.segment, proj.fraction), quat)
    dt = np.diff(t)
    step = np.concatenate([dt, [np.median(dt) if dt.size else 0.0]])

    execute = sub == int(Subtask.EXECUTE)
    starts = _segment_starts(execute)
    flag = np.zeros(n, dtype=np.int64)
    flag[starts] = 1
    seg_id = np.cumsum(flag)  # 1-based number of the EXECUTE entry each sample follows
    since_onset = np.full(n, np.inf)
    if starts.size:
        since_onset = np.where(seg_id > 0, t - t[starts[np.maximum(seg_id - 1, 0)]], np.inf)
    settled = execute & (since_onset >= st.settle_time)
    window = execute & (since_onset < st.settle_time)
    ferr = fn - fd

    impact = math.nan
    impact_ratio = math.nan
    if window.any():
        impact = float(np.max(fn[window]))
        ratios = []
        for i0 in starts:
            w = window & (seg_id == seg_id[i0])
            fdmax = float(np.max(fd[w]))
            if fdmax > 0:
                ratios.append(float(np.max(fn[w])) / fdmax)
        impact_ratio = max(ratios) if ratios else math.nan

    # on the path as the done rule reads the end: in contact, the offset along the tool
    # axis is where the force and the tool's compliance put the tip, not a departure from
    # the path (completion_axes "all" counts it)
    off_path = pos_err
    if st.completion_axes != "all":
        off_path = _tangent_distance(pos - proj.point, quat)
    on_path = execute & (fn >= st.contact_force) & (off_path <= st.coverage_tolerance)
    coverage = (
        covered_length(arc, on_path, st.max_arc_step) / path.length if path.length > 0 else math.nan
    )

    outside = sub != int(Subtask.INTERACTION)
    since_start = t - t[0]
    after_start = execute & (since_start >= st.settle_time)
    held, recontacts = hand_windows(t, execute, hand)
    independent = execute & ~held
    settling = np.zeros(n, dtype=bool)
    for i in recontacts[recontacts >= 0]:
        settling |= (t >= t[i]) & (t < t[i] + st.settle_time)
    begun = [t_release for t_grab, t_release in hand if t_grab <= t[-1]]
    back = [
        float(t[i] - t_release) if i >= 0 else math.nan
        for i, t_release in zip(recontacts, begun, strict=True)
    ]
    independent_force = independent & (since_start >= st.settle_time) & ~settling
    abs_err = np.abs(ferr)
    independent_at = math.nan
    if independent_force.any() and path.length > 0:
        rows = np.flatnonzero(independent_force)
        independent_at = float(arc[rows[np.argmax(abs_err[rows])]] / path.length)

    final_distance = float(np.linalg.norm(pos[-1] - path.positions[-1]))
    extra: dict[str, float] = {}
    done_distance = final_distance
    if st.completion_axes == "tangent" or (
        st.completion_axes == "contact" and fn[-1] >= st.contact_force
    ):
        z_axis = rotation_matrix(quat[-1])[:, 2]
        gap = pos[-1] - path.positions[-1]
        done_distance = float(np.linalg.norm(gap - float(gap @ z_axis) * z_axis))
        extra["final_tangent_distance_m"] = done_distance
    interactions = _interactions(t, arc, events_df, stroked, pos, stroke)
    per_stroke: dict[str, Any] = {}
    if stroked is not None and stroke is not None:
        per_stroke["strokes"] = _stroke_metrics(
            stroked, stroke, step, execute, on_path, arc, pos_err, ori_err, ferr, st
        )
    resume = [i["resume_distance_m"] for i in interactions]
    finite = [abs(r) for r in resume if math.isfinite(r)]
    return {
        "duration_s": float(t[-1] - t[0]),
        "n_samples": int(n),
        "execute_time_s": float(np.sum(step[execute])),
        "position_rmse_m": _rms(pos_err[execute]),
        "position_max_m": _max(pos_err[execute]),
        "orientation_rmse_rad": _rms(ori_err[execute]),
        "orientation_max_rad": _max(ori_err[execute]),
        "force_rmse_n": _rms(ferr[execute]),
        "force_bias_n": float(np.mean(ferr[execute])) if execute.any() else math.nan,
        "max_force_error_n": _max(np.abs(ferr[settled])),
        "force_rmse_process_n": _rms(ferr[outside]),
        "max_force_error_motion_start_n": _max(np.abs(ferr[after_start])),
        "position_rmse_all_m": _rms(pos_err),
        "position_max_all_m": _max(pos_err),
        "orientation_rmse_all_rad": _rms(ori_err),
        "orientation_max_all_rad": _max(ori_err),
        "position_rmse_outside_m": _rms(pos_err[outside]),
        "orientation_rmse_outside_rad": _rms(ori_err[outside]),
        "max_force_error_process_n": _max(abs_err[outside]),
        "max_force_error_execute_n": _max(abs_err[execute]),
        "position_max_independent_m": _max(pos_err[independent]),
        "orientation_max_independent_rad": _max(ori_err[independent]),
        "max_force_error_independent_n": _max(abs_err[independent_force]),
        "max_force_error_independent_at": independent_at,
        "release_to_recontact_s": back,
        "contact_onsets": int(starts.size),
        "first_contact_time_s": float(t[starts[0]] - t[0]) if starts.size else math.nan,
        "max_impact_force_n": impact,
        "impact_ratio": impact_ratio,
        "final_distance_m": final_distance,
        **extra,
        "end_reached": bool(done_distance <= st.completion_tolerance),
        "coverage": coverage,
        "demo_length_m": path.length,
        "n_interactions": len(interactions),
        "interactions": interactions,
        "resume_distances_m": resume,
        "resume_distance_max_m": max(finite) if finite else math.nan,
        **per_stroke,
    }


def _stroke_metrics(
    stroked: StrokedPath,
    stroke: NDArray[np.int64],
    step: NDArray[np.float64],
    execute: NDArray[np.bool_],
    on_path: NDArray[np.bool_],
    arc: NDArray[np.float64],
    pos_err: NDArray[np.float64],
    ori_err: NDArray[np.float64],
    ferr: NDArray[np.float64],
    st: MetricSettings,
) -> list[dict[str, Any]]:
    """The per-stroke rows of ``compute_run_metrics``'s ``strokes``."""
    full = stroked.path.arc
    out = []
    for k in range(stroked.n_strokes):
        mine = stroke == k
        ex = execute & mine
        length = float(full[stroked.bounds[k + 1]] - full[stroked.bounds[k]])
        covered = covered_length(arc, on_path & mine, st.max_arc_step)
        out.append(
            {
                "stroke": k,
                "length_m": length,
                "coverage": covered / length if length > 0 else math.nan,
                "execute_time_s": float(np.sum(step[ex])),
                "position_rmse_m": _rms(pos_err[ex]),
                "orientation_rmse_rad": _rms(ori_err[ex]),
                "force_rmse_n": _rms(ferr[ex]),
            }
        )
    return out


def _interactions(
    t: NDArray[np.float64],
    arc: NDArray[np.float64],
    events: pd.DataFrame,
    stroked: StrokedPath | None = None,
    pos: NDArray[np.float64] | None = None,
    stroke: NDArray[np.int64] | None = None,
) -> list[dict[str, Any]]:
    """Pair grabs with releases and the next entry into EXECUTE (see compute_run_metrics).

    With strokes, the release point is projected on the stroke the grab interrupted."""
    inter = int(Subtask.INTERACTION)
    ev = events.sort_values("t", kind="stable")
    et = ev["t"].to_numpy(np.float64)
    frm = ev["from_subtask"].to_numpy(np.int64)
    to = ev["to_subtask"].to_numpy(np.int64)

    def index_at(time: float) -> int:
        return min(int(np.searchsorted(t, time, side="left")), len(t) - 1)

    def arc_at(time: float) -> float:
        return float(arc[index_at(time)])

    def arc_on_grabbed(time: float, t_grab: float) -> float:
        if stroked is None or pos is None or stroke is None:
            return arc_at(time)
        i = index_at(time)
        return float(stroked.project(pos[i : i + 1], stroke[[index_at(t_grab)]]).arc[0])

    out: list[dict[str, float]] = []
    for g in np.flatnonzero((to == inter) & (frm != inter)):
        t_grab = float(et[g])
        # a release leaves INTERACTION for another subtask (an abort has to_subtask -1)
        rel = np.flatnonzero((frm == inter) & (to >= 0) & (to != inter) & (et >= t_grab))
        t_rel = float(et[rel[0]]) if rel.size else math.nan
        rec = np.flatnonzero((to == int(Subtask.EXECUTE)) & (et > t_rel)) if rel.size else rel
        t_rec = float(et[rec[0]]) if rec.size else math.nan
        s_grab = arc_at(t_grab)
        s_rel = arc_on_grabbed(t_rel, t_grab) if rel.size else math.nan
        s_rec = arc_at(t_rec) if rec.size else math.nan
        row: dict[str, Any] = {
            "t_grab_s": t_grab,
            "t_release_s": t_rel,
            "t_recontact_s": t_rec,
            "arc_grab_m": s_grab,
            "arc_release_m": s_rel,
            "arc_recontact_m": s_rec,
            "resume_distance_m": s_rec - s_rel,
        }
        if stroke is not None:
            row["stroke_grab"] = int(stroke[index_at(t_grab)])
            row["stroke_recontact"] = int(stroke[index_at(t_rec)]) if rec.size else -1
        out.append(row)
    return out
