"""``import-rtde``: a recording of a real UR e-series → a demo trajectory Parquet.

Both common layouts are read (:mod:`posedyn_cli.io.ur_recording`): UR's RTDE client
``record.py`` (space-separated) and ur_rtde's ``startFileRecording`` (comma-separated), with
the columns in any order among any others. Used: ``timestamp`` (s), ``actual_TCP_pose_0..5``
(the TCP in the base frame {B}: position, m, then an axis-angle rotation vector, rad) and
``actual_TCP_force_0..5`` (UR's TCP wrench, N and N·m: the external wrench on the tool,
expressed in base axes {B}, about the TCP).

Written: the tool tip {E} in {B} (``tool_offset`` — x, y, z[, rx, ry, rz] in the TCP
frame, m / rad — moves the robot's TCP to the tip if it was not set there), and the
**contact wrench F_e in {E}**: minus ``actual_TCP_force``, moved to the tip and rotated into
the tool axes (field metadata ``frame = "E"``). That is the tool's action on the surface, as
a simulated demo 2 stores it: a press along the tool axis gives ``fz > 0``.

Then, in this order: ``t_start``/``t_end`` crop (s from the recording's first sample);
``contact_only`` keeps the span from the first to the last sample whose normal force
``fz`` reaches ``contact_force`` (the free-space approach and the retreat go), minus the
first ``contact_settle`` s of it (the impact at touch-down); the samples are resampled to a
uniform period when the sampling is irregular or ``rate`` is given (positions and wrench
linearly, orientations by slerp). The summary and the warnings are returned with the result.

The force comes from the robot's one built-in sensor at the flange. The paper's tool has
two sensors, one for the hand's push (S_in) and one for the contact (S_out); with one
sensor, the reading is the contact force only if the operator's hand acts *above* the
sensor (on the wrist or the arm). A hand that holds the tool below the sensor cancels its
push out of the reading (see the README, "Bring your own robot recording").
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from posedyn_cli.errors import ConfigError, DataError
from posedyn_cli.geometry.quaternion import (
    make_continuous,
    quat_conj,
    quat_from_rotvec,
    quat_mul,
    quat_rotate,
    quat_slerp,
)
from posedyn_cli.io.outputs import check_output_file, writes_outputs
from posedyn_cli.io.trajectory import WRENCH_COLUMNS, pose_frame, write_trajectory
from posedyn_cli.io.ur_recording import numeric_column, read_ur_table
from posedyn_cli.learning.recording_kind import KINDS, RecordingKind, check_kind, classify
from posedyn_cli.learning.settings import MIN_DEMO_DURATION, MIN_DEMO_SAMPLES
from posedyn_cli.ranges import Range
from posedyn_cli.workspace import (
    CONTACT_SETTLE,
    FORCE,
    RECORDING_TIME,
    SAMPLE_RATE,
    TOOL_OFFSET_NAMES,
    TOOL_OFFSET_RANGES,
    parse_components,
)

POSE_COLUMNS = tuple(f"actual_TCP_pose_{i}" for i in range(6))
#: Largest rotation-vector angle accepted, rad: UR reports at most π; up to 2π is the same
#: rotation written the long way round; beyond that the file is not a pose recording.
MAX_ROTVEC_ANGLE = 2.0 * np.pi + 1e-6
#: Largest TCP distance from the base accepted, m (a UR e-series reaches at most 1.3 m).
MAX_REACH = 10.0
FORCE_COLUMNS = tuple(f"actual_TCP_force_{i}" for i in range(6))
#: Ranges of a recorded actual_TCP_force (N) and torque (N·m): far beyond any sensor a UR
#: carries (the UR5e's own reads 50 N and 10 N·m), so a value outside is a corrupt file.
RECORDED_FORCE = Range(-5000.0, 5000.0, "N", "100 x the UR5e sensor's 50 N range")
RECORDED_TORQUE = Range(-1000.0, 1000.0, "N·m", "100 x the UR5e sensor's 10 N·m range")
#: A recording whose tip travels less than this is motionless, m.
MIN_TRAVEL = 1e-3
#: Sampling counts as irregular when a period leaves [1/2, 3/2] × the median.
IRREGULAR_FACTOR = 0.5
#: Timestamps within this share of the median period of a uniform grid are kept as they are.
UNIFORM_TOLERANCE = 1e-3
#: Speed below which the tip counts as still (for the motionless-tail warning), m/s.
STILL_SPEED = 1e-3
#: A still tail longer than this is worth a warning, s.
STILL_TAIL = 1.0

SENSOR_NOTE = (
    "force from actual_TCP_force (the UR's built-in flange sensor; one sensor: it "
    "reads the contact force only if the hand pushed above it, on the wrist)"
)


@dataclass(frozen=True)
class ImportOptions:
    """What ``import-rtde`` does besides the conversion (see the module docstring).

    Attributes
    ----------
    tool_offset : ndarray, shape (6,)
        Tool tip in the TCP frame (m, rad axis-angle).
    rate : float or None
        Resample at this rate, Hz (None: the recording's median, and only if irregular).
    t_start, t_end : float or None
        Keep the samples from/to these times, s from the recording's first sample.
    contact_only : bool
        Keep only the contact span (needs the force columns).
    contact_force : float
        Normal force that counts as contact, N.
    contact_settle : float
        With ``contact_only``: trim this long after the touch-down, s.
    max_force : float
        The pipeline's force limit, N: a normal force beyond it is a warning.
    allow_no_force : bool
        Accept a recording without force columns (poses only, e.g. for ``normals``).
    accept : str or None
        A recording kind other than ``stroke`` to go on with
        (:data:`~posedyn_cli.learning.recording_kind.KINDS`).
    """

    tool_offset: np.ndarray = field(default_factory=lambda: np.zeros(6))
    rate: float | None = None
    t_start: float | None = None
    t_end: float | None = None
    contact_only: bool = False
    contact_force: float = 3.0
    contact_settle: float = 0.25
    max_force: float = 50.0
    allow_no_force: bool = False
    accept: str | None = None

    def __post_init__(self) -> None:
        off = np.asarray(self.tool_offset, dtype=np.float64).reshape(-1)
        if off.shape != (6,):
            raise ConfigError(f"--tool-offset: expected 6 numbers, got {off.tolist()}")
        for name, rng, v in zip(TOOL_OFFSET_NAMES, TOOL_OFFSET_RANGES, off, strict=True):
            _check("--tool-offset " + name, rng, float(v))
        checks = (
            ("--rate", SAMPLE_RATE, self.rate),
            ("--t-start", RECORDING_TIME, self.t_start),
            ("--t-end", RECORDING_TIME, self.t_end),
            ("--contact-force", FORCE, self.contact_force),
            ("--contact-settle", CONTACT_SETTLE, self.contact_settle),
            ("--max-force", FORCE, self.max_force),
        )
        for name, rng, value in checks:
            if value is not None:
                _check(name, rng, value)
        if self.accept is not None and self.accept not in KINDS:
            raise ConfigError(f"--accept: {self.accept!r}, expected one of {', '.join(KINDS)}")
        if self.t_start is not None and self.t_end is not None and not self.t_end > self.t_start:
            raise ConfigError(f"--t-end ({self.t_end}) must be after --t-start ({self.t_start})")


def _check(name: str, rng: Range, value: float) -> None:
    """ConfigError ``"<name> is <value>, expected a number in <range> (<why>)"`` outside."""
    try:
        rng.check(value, name)
    except ValueError as exc:
        raise ConfigError(str(exc)) from None


@dataclass(frozen=True)
class RecordingSummary:
    """Figures of the recording and of what was kept (times in s, lengths in m, forces N)."""

    layout: str
    columns: int
    rows_in: int
    duration_in: float
    period: float
    dt_min: float
    dt_max: float
    dt_sd: float
    kept: tuple[float, float]
    rows: int
    resampled: bool
    out_period: float
    path_length: float
    force_range: tuple[float, float] | None
    contact_span: tuple[float, float] | None
    kind: RecordingKind | None = None
    accepted: bool = False

    def lines(self) -> list[str]:
        """The summary as the command prints it."""
        out = [
            f"layout: {self.layout}, {self.columns} columns, {self.rows_in} rows over "
            f"{self.duration_in:.2f} s",
            f"sampling: median {self.period * 1e3:.2f} ms ({1.0 / self.period:.1f} Hz), dt "
            f"{self.dt_min * 1e3:.1f} to {self.dt_max * 1e3:.1f} ms, jitter (sd) "
            f"{self.dt_sd * 1e3:.2f} ms",
        ]
        a, b = self.kept
        span = f"kept {a:.2f} to {b:.2f} s ({b - a:.2f} s), {self.rows} rows"
        if self.resampled:
            span += (
                f", resampled to {self.out_period * 1e3:.2f} ms ({1.0 / self.out_period:.1f} Hz)"
            )
        out.append(span)
        out.append(f"path length {self.path_length:.3f} m")
        if self.force_range is not None:
            out.append(f"normal force fz {self.force_range[0]:.1f} to {self.force_range[1]:.1f} N")
        if self.contact_span is not None:
            a, b = self.contact_span
            out.append(f"contact span {a:.2f} to {b:.2f} s of the recording ({b - a:.2f} s)")
        elif self.force_range is not None:
            out.append("contact span: none (the normal force never reaches the contact force)")
        if self.kind is not None:
            out.append(
                self.kind.line()
                + (f"; accepted with --accept {self.kind.kind}" if self.accepted else "")
            )
        return out


@dataclass(frozen=True)
class ImportResult:
    """The written file, its row count, duration (s), summary and warnings."""

    output: Path
    rows: int
    duration: float
    summary: RecordingSummary | None = None
    warnings: tuple[str, ...] = ()
    notes: tuple[str, ...] = ()


def parse_tool_offset(text: str | None) -> np.ndarray:
    """``"x,y,z[,rx,ry,rz]"`` → array of 6 (m, rad); ConfigError naming --tool-offset.

    Each component must lie in its range (:data:`~posedyn_cli.workspace.TOOL_OFFSET_RANGES`:
    a tip within 0.5 m of the TCP, a rotation vector's component within pi rad).
    """
    if text is None or text == "":
        return np.zeros(6)
    try:
        vals = parse_components(text, TOOL_OFFSET_NAMES, TOOL_OFFSET_RANGES, (3, 6))
    except ValueError as exc:
        raise ConfigError(f"--tool-offset: {exc}") from None
    return np.array(vals + [0.0] * (6 - len(vals)))


def _check_wrench(w: np.ndarray, csv: Path) -> None:
    """DataError naming the column and row of a recorded force or torque out of its range."""
    for j, col in enumerate(FORCE_COLUMNS):
        rng = RECORDED_FORCE if j < 3 else RECORDED_TORQUE
        bad = ~(np.abs(w[:, j]) <= rng.max)
        if bad.any():
            i = int(np.argmax(bad))
            raise DataError(
                f"column {col!r} is {w[i, j]:.6g} at row {i}, expected a number in "
                f"{rng.describe()} ({rng.why})",
                csv,
            )


def check_timestamps(t: np.ndarray, csv: Path, column: str = "timestamp") -> None:
    """DataError naming ``column`` and the row where the time stamps stop increasing."""
    d = np.diff(t)
    if np.any(d <= 0):
        i = int(np.argmax(d <= 0)) + 1
        what = "repeats the previous one" if d[i - 1] == 0 else "goes backwards"
        raise DataError(
            f"column {column!r} is not strictly increasing at row {i}: "
            f"{t[i]:.17g} {what} ({t[i - 1]:.17g})",
            csv,
        )


def tip_pose_and_wrench(
    p_tcp: np.ndarray, q_tcp: np.ndarray, w: np.ndarray | None, off: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """The tool tip and the contact wrench F_e from a recorded TCP and its wrench.

    Parameters
    ----------
    p_tcp : ndarray, shape (N, 3)
        The recorded TCP in {B}, m.
    q_tcp : ndarray, shape (N, 4)
        Its orientation in {B}, unit ``(w, x, y, z)``.
    w : ndarray, shape (N, 6), or None
        The external wrench on the tool (N, N·m), in {B}'s axes, about the TCP (UR's
        ``actual_TCP_force``).
    off : ndarray, shape (6,)
        The tip in the TCP frame (m, rad axis-angle).

    Returns
    -------
    positions, quaternions : ndarray
        The tip in {B} (m, unit quaternions, hemisphere-continuous).
    wrench : ndarray, shape (N, 6), or None
        F_e in {E} about the tip: the tool's action on the surface (``fz > 0`` pressing).
    """
    n = len(p_tcp)
    pos = p_tcp + quat_rotate(q_tcp, np.broadcast_to(off[:3], (n, 3)))
    q = make_continuous(quat_mul(q_tcp, quat_from_rotvec(off[3:])))
    if w is None:
        return pos, q, None
    # UR's actual_TCP_force is the external wrench on the tool in base axes about the
    # TCP (a push along -z_B reads fz < 0). The demo stores the contact wrench F_e of
    # eq. 7: the tool's action on the environment (its negative), about the tip, in {E}
    # axes, so that a press along the tool axis gives fz > 0 as in a simulated demo 2.
    lever = pos - p_tcp  # TCP → tip, {B}
    tau = w[:, 3:] - np.cross(lever, w[:, :3])  # torque about the tip, {B}
    q_inv = quat_conj(q)
    return pos, q, np.hstack([-quat_rotate(q_inv, w[:, :3]), -quat_rotate(q_inv, tau)])


def resample(
    t: np.ndarray, pos: np.ndarray, q: np.ndarray, wrench: np.ndarray | None, period: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray | None]:
    """Samples on the uniform grid ``t[0] + k·period`` within ``[t[0], t[-1]]``.

    Positions and the wrench are interpolated linearly, orientations by slerp between the
    two neighbouring samples (on the short arc: the input is hemisphere-continuous).
    """
    n = int(np.floor((t[-1] - t[0]) / period * (1.0 + 1e-12) + 1e-9)) + 1
    tn = t[0] + period * np.arange(n)
    tn[-1] = min(tn[-1], t[-1])
    i = np.clip(np.searchsorted(t, tn, side="right") - 1, 0, len(t) - 2)
    u = np.clip((tn - t[i]) / (t[i + 1] - t[i]), 0.0, 1.0)
    p = pos[i] + u[:, None] * (pos[i + 1] - pos[i])
    qn = make_continuous(quat_slerp(q[i], q[i + 1], u))
    wn = None if wrench is None else wrench[i] + u[:, None] * (wrench[i + 1] - wrench[i])
    return tn, p, qn, wn


def _still_tail(t: np.ndarray, pos: np.ndarray) -> float:
    """How long the tip stays within a millimetre of its last position at the end, s."""
    far = np.linalg.norm(pos - pos[-1], axis=1) > MIN_TRAVEL
    if not far.any():
        return float(t[-1] - t[0])
    return float(t[-1] - t[int(np.nonzero(far)[0][-1])])


@writes_outputs("output")
def import_rtde(
    csv: str | Path,
    output: str | Path,
    tool_offset: np.ndarray | None = None,
    options: ImportOptions | None = None,
) -> ImportResult:
    """Convert a UR recording to a ``demo`` trajectory file (source = robot).

    Parameters
    ----------
    csv : path-like
        The recording (``record.py`` or ur_rtde layout).
    output : path-like
        The demo Parquet to write (atomically; nothing is left behind on an error).
    tool_offset : ndarray, optional
        Overrides ``options.tool_offset``.
    options : ImportOptions, optional
        Cropping, resampling, limits (defaults: none, as needed, 50 N).

    Raises
    ------
    DataError
        If the file is missing, not a recording, lacks a column, holds non-finite values,
        timestamps that repeat or go backwards, too few rows, no motion, no force (unless
        ``allow_no_force``), or no contact with ``contact_only``.
    """
    opt = options or ImportOptions()
    if tool_offset is not None:  # checked as the options' own
        opt = replace(opt, tool_offset=np.asarray(tool_offset, float))
    off = opt.tool_offset
    csv = Path(csv)
    if not csv.is_file():
        raise DataError("no such file", csv)
    check_output_file(output, (csv,))
    table = read_ur_table(csv)
    df = table.data
    needed = ("timestamp", *POSE_COLUMNS)
    missing = [c for c in needed if c not in df.columns]
    if missing:
        shown = ", ".join(list(df.columns[:6])) + (", ..." if len(df.columns) > 6 else "")
        raise DataError(
            f"missing column(s) {', '.join(missing)} (a UR recording needs "
            "timestamp, actual_TCP_pose_0..5 and actual_TCP_force_0..5; the "
            f"header ({table.layout}) has {len(df.columns)}: {shown})",
            csv,
        )
    has_force = all(c in df.columns for c in FORCE_COLUMNS)
    if not has_force and (opt.contact_only or not opt.allow_no_force):
        raise DataError(
            "no force columns actual_TCP_force_0..5: fit and reproduce need the "
            "demo's force (add actual_TCP_force to the recipe; --no-force imports "
            "the poses alone, e.g. for normals)",
            csv,
        )
    if len(df) < 2:
        raise DataError(f"has {len(df)} sample rows, expected at least 2", csv)
    t = numeric_column(table, "timestamp", csv)
    pose = np.column_stack([numeric_column(table, c, csv) for c in POSE_COLUMNS])
    w = (
        np.column_stack([numeric_column(table, c, csv) for c in FORCE_COLUMNS])
        if has_force
        else None
    )
    check_timestamps(t, csv)
    with np.errstate(over="ignore"):
        angle = np.linalg.norm(pose[:, 3:], axis=1)
        reach = np.linalg.norm(pose[:, :3], axis=1)
    if not np.all(angle <= MAX_ROTVEC_ANGLE):
        i = int(np.argmax(~(angle <= MAX_ROTVEC_ANGLE)))
        raise DataError(
            f"columns actual_TCP_pose_3..5: rotation vector of {angle[i]:.6g} rad "
            f"at row {i}, expected an axis-angle of at most 2 pi rad",
            csv,
        )
    if not np.all(reach <= MAX_REACH):
        i = int(np.argmax(~(reach <= MAX_REACH)))
        raise DataError(
            f"columns actual_TCP_pose_0..2: TCP {reach[i]:.6g} m from the base at "
            f"row {i}, expected metres within {MAX_REACH:g} m",
            csv,
        )
    if w is not None:
        _check_wrench(w, csv)
    pos, q, fe = tip_pose_and_wrench(pose[:, :3], quat_from_rotvec(pose[:, 3:]), w, off)
    meta = {
        "source": "robot",
        "robot": f"UR e-series ({table.layout})",
        "stage": "import-rtde",
        "input": str(csv),
        "tool_offset": off.tolist(),
        "wrench": (
            "contact wrench F_e in {E} about the tip: minus actual_TCP_force (UR's "
            "external wrench in {B}), moved to the tip and rotated into tool axes"
            if fe is not None
            else "none in the recording"
        ),
        "force_sensor": (
            "UR built-in flange sensor (one sensor: hand and contact together)"
            if fe is not None
            else None
        ),
    }
    samples = TipSamples(t, pos, q, fe, table.layout, len(df.columns))
    return write_demo(samples, csv, output, opt, meta, notes=(SENSOR_NOTE,))


@dataclass(frozen=True)
class TipSamples:
    """A recording converted to the tool tip, before cropping and resampling.

    Attributes
    ----------
    t : ndarray, shape (N,)
        The recording's timestamps, s (strictly increasing, any origin).
    positions, quaternions : ndarray
        The tip in {B}: m, unit ``(w, x, y, z)`` (hemisphere-continuous).
    wrench : ndarray, shape (N, 6), or None
        The contact wrench F_e in {E} about the tip, N and N·m (``fz > 0`` pressing).
    layout : str
        The file's layout, for the summary.
    columns : int
        The file's column count, for the summary.
    """

    t: np.ndarray
    positions: np.ndarray
    quaternions: np.ndarray
    wrench: np.ndarray | None
    layout: str
    columns: int


def write_demo(
    samples: TipSamples,
    source: Path,
    output: str | Path,
    opt: ImportOptions,
    meta: dict[str, Any],
    notes: tuple[str, ...] = (),
) -> ImportResult:
    """Crop, classify, check and resample a converted recording; write the demo Parquet.

    The part every importer shares (``import-rtde``, ``import-table``): the
    ``t_start``/``t_end`` crop, the contact span and ``contact_only``, the recording's
    kind (:mod:`posedyn_cli.learning.recording_kind`: only a stroke goes on unless
    ``opt.accept`` names its kind), the shortest demo (:data:`MIN_DEMO_SAMPLES` samples
    over :data:`MIN_DEMO_DURATION` s), the summary and warnings, the resampling.

    Parameters
    ----------
    samples : TipSamples
        The recording at the tip.
    source : Path
        The recording's file (named by the errors).
    output : path-like
        The demo to write (its ownership is checked by the caller).
    opt : ImportOptions
    meta : dict
        The importer's metadata (source, robot, stage, input, wrench, …); the crop, the
        resampling and the recording's kind are added.
    notes : tuple of str
        Lines printed with the summary when the recording has a wrench.

    Raises
    ------
    DataError
        Too little kept, no contact with ``contact_only``, a motionless tip, a recording
        shorter than the shortest demo, or one that is not a stroke (and not accepted).
    """
    csv = source
    t, pos, q, fe = samples.t, samples.positions, samples.quaternions, samples.wrench
    trel = t - t[0]
    dt_all = np.diff(trel)
    period_in = float(np.median(dt_all))

    # ---- crop: explicit times, then the contact span
    keep = np.ones(len(trel), dtype=bool)
    if opt.t_start is not None:
        keep &= trel >= opt.t_start
    if opt.t_end is not None:
        keep &= trel <= opt.t_end
    if keep.sum() < 2:
        raise DataError(
            f"--t-start/--t-end keep {int(keep.sum())} sample(s) of the "
            f"{trel[-1]:.3f} s recording, expected at least 2",
            csv,
        )
    contact_span = None
    if fe is not None:
        touching = (fe[:, 2] >= opt.contact_force) & keep
        if touching.any():
            idx = np.nonzero(touching)[0]
            contact_span = (float(trel[idx[0]]), float(trel[idx[-1]]))
    if opt.contact_only:
        if contact_span is None:
            # fe is there: contact_only without a force was refused above
            peak = f" (max {float(fe[keep, 2].max()):.3g} N)" if fe is not None else ""
            raise DataError(
                f"--contact-only: the normal force never reaches {opt.contact_force:g} N{peak}", csv
            )
        a, b = contact_span
        keep &= (trel >= a + opt.contact_settle) & (trel <= b)
        if keep.sum() < 2:
            raise DataError(
                f"--contact-only: the contact lasts {b - a:.3f} s, not more than "
                f"--contact-settle {opt.contact_settle:g} s",
                csv,
            )
    sel = np.nonzero(keep)[0]
    tk, pk, qk = trel[sel], pos[sel], q[sel]
    fk = None if fe is None else fe[sel]
    if len(tk) < MIN_DEMO_SAMPLES or not tk[-1] - tk[0] >= MIN_DEMO_DURATION:
        raise DataError(
            f"{len(tk)} samples over {tk[-1] - tk[0]:.3g} s kept, too short for a demo: "
            f"expected at least {MIN_DEMO_SAMPLES} samples over {MIN_DEMO_DURATION:g} s "
            "(fit needs as many)",
            csv,
        )

    # ---- figures and warnings
    dt = np.diff(tk)
    period = float(np.median(dt))
    travel = float(np.linalg.norm(np.diff(pk, axis=0), axis=1).sum())
    if not travel >= MIN_TRAVEL:
        raise DataError(
            f"the recording is motionless: the tool tip travels {travel * 1e3:.3g} mm "
            f"in {tk[-1] - tk[0]:.2f} s (expected at least {MIN_TRAVEL * 1e3:g} mm; "
            "was the robot in teach mode?)",
            csv,
        )
    warnings: list[str] = []
    printed: list[str] = []
    irregular = bool(
        dt.max() > (1 + IRREGULAR_FACTOR) * period or dt.min() < (1 - IRREGULAR_FACTOR) * period
    )
    # a uniform grid within the timestamps' rounding (the mean period, not the median)
    mean_period = float((tk[-1] - tk[0]) / (len(tk) - 1))
    grid_dev = np.abs(tk - tk[0] - mean_period * np.arange(len(tk))).max()
    uniform = bool(grid_dev <= UNIFORM_TOLERANCE * period + 1e-9)
    out_period = period if opt.rate is None else 1.0 / opt.rate
    do_resample = opt.rate is not None or not uniform
    if irregular:
        warnings.append(
            f"irregular sampling: periods from {dt.min() * 1e3:.1f} to "
            f"{dt.max() * 1e3:.1f} ms around a median of {period * 1e3:.2f} ms; "
            f"resampled to a uniform {out_period * 1e3:.2f} ms (slerp for the "
            "orientation)"
        )
    tail = _still_tail(tk, pk)
    if tail > STILL_TAIL:
        # with --contact-only the still tail is in contact: only --t-end crops it
        crop = "--t-end" if opt.contact_only else "--t-end or --contact-only"
        warnings.append(
            f"the tip is still for the last {tail:.1f} s of what is kept (crop it with {crop})"
        )
    force_range = None
    if fk is None:
        warnings.append(
            "no force columns: the demo has poses only (fit and reproduce need the force)"
        )
    else:
        printed += notes
        force_range = (float(fk[:, 2].min()), float(fk[:, 2].max()))
        # the normal force fz, as the summary reports it (the limit bounds the desired
        # normal force reproduce follows)
        if force_range[1] > opt.max_force:
            i = int(np.argmax(fk[:, 2]))
            over = float(np.mean(fk[:, 2] > opt.max_force)) * 100
            warnings.append(
                f"normal force fz up to {force_range[1]:.1f} N (t = {tk[i]:.2f} s; "
                f"{over:.1f} % of the "
                f"samples) beyond the pipeline's {opt.max_force:g} N limit: "
                "reproduce clips the desired force to it (an impact at touch-down? "
                "--contact-only trims it)"
            )
        if contact_span is None:
            warnings.append(
                f"the normal force never reaches {opt.contact_force:g} N: no "
                "contact in the recording (the wrong sign or frame?)"
            )
    kind = None if fk is None else classify(pk, qk, fk[:, :3], opt.contact_force)
    try:
        accepted = check_kind(kind, opt.accept)
    except ValueError as exc:
        raise DataError(str(exc), csv) from None
    if do_resample:
        tk, pk, qk, fk = resample(tk, pk, qk, fk, out_period)
    summary = RecordingSummary(
        layout=samples.layout,
        columns=samples.columns,
        rows_in=len(trel),
        duration_in=float(trel[-1]),
        period=period_in,
        dt_min=float(dt_all.min()),
        dt_max=float(dt_all.max()),
        dt_sd=float(dt_all.std()),
        kept=(float(trel[sel[0]]), float(trel[sel[-1]])),
        rows=len(tk),
        resampled=do_resample,
        out_period=out_period if do_resample else period,
        path_length=travel,
        force_range=force_range,
        contact_span=contact_span,
        kind=kind,
        accepted=accepted,
    )

    t0 = float(tk[0])
    out = pose_frame(tk - t0, pk, qk)
    if fk is not None:
        for k, c in enumerate(WRENCH_COLUMNS):
            out[c] = fk[:, k]
    meta = {
        **meta,
        "start_timestamp": float(t[0] + t0),
        "recording_time_offset": t0,
        "contact_only": opt.contact_only,
        "resampled_period": out_period if do_resample else None,
        "recording_kind": None if kind is None else kind.meta(accepted),
    }
    values = out.to_numpy(np.float64)
    if not np.all(np.isfinite(values)):
        row, col = (int(k[0]) for k in np.nonzero(~np.isfinite(values)))
        raise DataError(
            f"conversion gave a non-finite {out.columns[col]!r} at row {row}; nothing written", csv
        )
    path = write_trajectory(
        output,
        pd.DataFrame(out),
        kind="demo",
        meta=meta,
        wrench_frame="E" if fk is not None else None,
    )
    return ImportResult(
        path, len(out), float(tk[-1] - tk[0]), summary, tuple(warnings), tuple(printed)
    )
