"""``import-table``: any arm's recording as a plain table (CSV or Parquet) → a demo Parquet.

The table holds time, the TCP's pose in the robot's base frame {B} (a position and a
quaternion, a rotation vector, ZYX Euler angles or a 4x4 matrix) and, optionally, a wrench;
a column map (:mod:`posedyn_cli.io.column_map`, docs/import-table.md) names the columns,
their units, the wrench's frame ({B}, the TCP's axes {E}, or a sensor frame given in the
TCP frame) and what it acts on (the external wrench on the tool, as UR and Franka report
it, or the tool's action on the surface).

The wrench is first brought to UR's convention (the external wrench on the tool, {B}'s
axes, about the TCP), then everything goes the way of ``import-rtde``
(:func:`posedyn_cli.stages.import_rtde.tip_pose_and_wrench` moves it to the tip and into
{E} as the contact wrench F_e; :func:`~posedyn_cli.stages.import_rtde.write_demo` crops,
classifies, resamples and writes), so a Franka or KUKA demonstration reaches ``fit`` as a
UR one does.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
from scipy.spatial.transform import Rotation

from posedyn_cli.errors import ConfigError, DataError
from posedyn_cli.geometry.quaternion import (
    quat_from_matrix,
    quat_from_rotvec,
    quat_mul,
    quat_rotate,
)
from posedyn_cli.io.column_map import ColumnMap, read_column_map
from posedyn_cli.io.outputs import check_output_file, writes_outputs
from posedyn_cli.io.trajectory import read_parquet_table
from posedyn_cli.io.ur_recording import URTable, detect_delimiter, numeric_column
from posedyn_cli.stages.import_rtde import (
    MAX_REACH,
    MAX_ROTVEC_ANGLE,
    RECORDED_FORCE,
    RECORDED_TORQUE,
    ImportOptions,
    ImportResult,
    TipSamples,
    check_timestamps,
    tip_pose_and_wrench,
    write_demo,
)
from posedyn_cli.workspace import TOOL_OFFSET_NAMES, TOOL_OFFSET_RANGES

#: How far a quaternion's norm or a matrix's rotation part may be off unit, as the
#: trajectory files allow.
UNIT_TOLERANCE = 1e-3


def read_table(path: Path) -> URTable:
    """A CSV (comma, tab, semicolon or space separated, one header line) or Parquet table.

    Raises
    ------
    DataError
        Missing, empty, not text or Parquet, or rows that do not split into the header's
        columns.
    """
    if not path.is_file():
        raise DataError("no such file", path)
    if path.suffix.lower() in (".parquet", ".pq"):
        df = read_parquet_table(path).to_pandas()
        return URTable(df.astype(str), "", "Parquet table")
    try:
        with open(path, encoding="utf-8") as fh:
            header = next((ln for ln in fh if ln.strip()), "")
    except UnicodeDecodeError:
        raise DataError("not a table (not a text file: not valid UTF-8)", path) from None
    if not header:
        raise DataError("the table is empty, expected a header line and samples", path)
    delim = detect_delimiter(header)
    try:
        df = pd.read_csv(
            path,
            sep=r"\s+" if delim == " " else delim,
            dtype=str,
            skipinitialspace=True,
            engine="python" if delim == " " else "c",
        )
    except (pd.errors.ParserError, pd.errors.EmptyDataError) as exc:
        first = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise DataError(f"the rows do not match the header's columns ({first})", path) from None
    df.columns = [str(c).strip() for c in df.columns]
    name = {",": "comma", "\t": "tab", ";": "semicolon", " ": "space"}[delim]
    return URTable(df, delim, f"{name}-separated table")


def _columns(
    table: URTable, names: tuple[str, ...], key: str, path: Path, cmap: ColumnMap
) -> np.ndarray:
    missing = [n for n in names if n not in table.data.columns]
    if missing:
        shown = ", ".join(list(table.data.columns[:8]))
        more = ", ..." if len(table.data.columns) > 8 else ""
        raise DataError(
            f"no column(s) {', '.join(repr(m) for m in missing)} (key columns.{key} of "
            f"{cmap.path}; the table has {shown}{more})",
            path,
        )
    return np.column_stack([numeric_column(table, n, path) for n in names])


def _orientation(raw: np.ndarray, cmap: ColumnMap, path: Path) -> tuple[np.ndarray, np.ndarray]:
    """Unit quaternions (N, 4) of the orientation columns, and the matrix's positions (m)."""
    names = ",".join(cmap.rotation)
    if cmap.orientation == "quaternion":
        norms = np.linalg.norm(raw, axis=1)
        off = np.abs(norms - 1.0)
        if not np.all(off <= UNIT_TOLERANCE):
            i = int(np.argmax(~(off <= UNIT_TOLERANCE)))
            raise DataError(
                f"columns {names}: quaternion norm {norms[i]:.6g} at row {i}, expected 1 "
                f"within {UNIT_TOLERANCE:g} (w, x, y, z in the order columns.quaternion lists)",
                path,
            )
        return raw / norms[:, None], np.empty((0, 3))
    if cmap.orientation in ("rotvec", "euler_zyx"):
        angles = raw * cmap.factor("angle")
        if cmap.orientation == "euler_zyx":
            return Rotation.from_euler("ZYX", angles).as_quat(scalar_first=True), np.empty((0, 3))
        angle = np.linalg.norm(angles, axis=1)
        if not np.all(angle <= MAX_ROTVEC_ANGLE):
            i = int(np.argmax(~(angle <= MAX_ROTVEC_ANGLE)))
            raise DataError(
                f"columns {names}: rotation vector of {angle[i]:.6g} rad at row {i}, expected "
                f"at most 2 pi rad (units.angle is {cmap.units['angle']!r})",
                path,
            )
        return quat_from_rotvec(angles), np.empty((0, 3))
    m = raw.reshape(-1, 4, 4).transpose(0, 2, 1)  # column-major, as libfranka's O_T_EE
    rot = m[:, :3, :3]
    err = np.abs(rot @ rot.transpose(0, 2, 1) - np.eye(3)).max(axis=(1, 2))
    det = np.linalg.det(rot)
    bad = ~((err <= UNIT_TOLERANCE) & (det > 0))
    if bad.any():
        i = int(np.argmax(bad))
        raise DataError(
            f"columns {names}: the 4x4 matrix at row {i} has no rotation in its upper-left "
            f"3x3 (off orthonormal by {err[i]:.3g}, determinant {det[i]:.3g}), expected a "
            "homogeneous transform in column-major order",
            path,
        )
    return quat_from_matrix(rot), m[:, :3, 3] * cmap.factor("length")


def _check_forces(w: np.ndarray, cmap: ColumnMap, path: Path) -> None:
    """DataError naming the column and row of a force or torque beyond a sensor's range."""
    names = (*(cmap.force or ()), *(cmap.torque or ("", "", "")))
    for j in range(6):
        rng = RECORDED_FORCE if j < 3 else RECORDED_TORQUE
        bad = ~(np.abs(w[:, j]) <= rng.max)
        if bad.any():
            i = int(np.argmax(bad))
            raise DataError(
                f"column {names[j]!r} is {w[i, j]:.6g} {rng.unit} at row {i}, expected a "
                f"number in {rng.describe()} ({rng.why}; units.{'force' if j < 3 else 'torque'} "
                f"is {cmap.units['force' if j < 3 else 'torque']!r})",
                path,
            )


def external_wrench_in_base(
    w: np.ndarray, p_tcp: np.ndarray, q_tcp: np.ndarray, cmap: ColumnMap
) -> np.ndarray:
    """The table's wrench as UR reports its own: on the tool, {B}'s axes, about the TCP.

    Parameters
    ----------
    w : ndarray, shape (N, 6)
        The table's force (N) and torque (N·m), in ``cmap.frame``.
    p_tcp, q_tcp : ndarray
        The TCP in {B} (m, unit quaternions).
    cmap : ColumnMap
        The frame (``B``, ``E``, ``sensor`` at ``cmap.sensor`` in the TCP frame, about its
        origin) and what the wrench acts on (``surface``: the tool's action, negated here).
    """
    w = -w if cmap.acts_on == "surface" else w
    if cmap.frame == "B":
        return w
    n = len(w)
    q = q_tcp
    origin = p_tcp
    if cmap.frame == "sensor":
        s = np.asarray(cmap.sensor)
        q_s = quat_from_rotvec(s[3:] * cmap.factor("angle"))
        origin = p_tcp + quat_rotate(q_tcp, np.broadcast_to(s[:3] * cmap.factor("length"), (n, 3)))
        q = quat_mul(q_tcp, np.broadcast_to(q_s, (n, 4)))
    f = quat_rotate(q, w[:, :3])
    tau = quat_rotate(q, w[:, 3:]) + np.cross(origin - p_tcp, f)  # about the TCP
    return np.hstack([f, tau])


def _check_sensor(cmap: ColumnMap) -> None:
    """ConfigError naming wrench.sensor if its offset is beyond a tool's size."""
    if cmap.frame != "sensor":
        return
    for k, (name, rng) in enumerate(zip(TOOL_OFFSET_NAMES, TOOL_OFFSET_RANGES, strict=True)):
        value = cmap.sensor[k] * cmap.factor("length" if k < 3 else "angle")
        problem = rng.problem(value)
        if problem is not None:
            raise ConfigError(f"key wrench.sensor {name}: {problem}", cmap.path)


@writes_outputs("output")
def import_table(
    table_path: str | Path,
    column_map: str | Path,
    output: str | Path,
    options: ImportOptions | None = None,
) -> ImportResult:
    """Convert a plain table of time, pose and wrench to a ``demo`` trajectory file.

    Parameters
    ----------
    table_path : path-like
        The recording: a CSV (one header line) or a Parquet file.
    column_map : path-like
        The column map TOML (:mod:`posedyn_cli.io.column_map`).
    output : path-like
        The demo Parquet to write (atomically).
    options : ImportOptions, optional
        As ``import-rtde``'s: the tool offset, crop, contact span, resampling, limits,
        ``accept``.

    Raises
    ------
    ConfigError
        A bad column map (naming its key).
    DataError
        A missing or unreadable table, a column the map names that it lacks, a non-numeric
        or non-finite value, time that does not increase, a non-unit rotation, a pose out
        of reach or a force beyond any sensor (units?), too little data, no motion, no
        force (unless ``allow_no_force``), a recording that is not a stroke.
    """
    opt = options or ImportOptions()
    path = Path(table_path)
    cmap = read_column_map(column_map)
    _check_sensor(cmap)
    if not path.is_file():
        raise DataError("no such file", path)
    check_output_file(output, (path, cmap.path))
    if cmap.force is None and (opt.contact_only or not opt.allow_no_force):
        raise DataError(
            f"no force columns in {cmap.path} (key columns.force): fit and reproduce need the "
            "demo's force (--no-force imports the poses alone, e.g. for normals)",
            path,
        )
    table = read_table(path)
    if len(table.data) < 2:
        raise DataError(f"has {len(table.data)} sample rows, expected at least 2", path)
    t = _columns(table, (cmap.t,), "t", path, cmap)[:, 0] * cmap.factor("time")
    check_timestamps(t, path, cmap.t)
    q_tcp, p_matrix = _orientation(
        _columns(table, cmap.rotation, cmap.orientation, path, cmap), cmap, path
    )
    if cmap.position is not None:
        p_tcp = _columns(table, cmap.position, "position", path, cmap) * cmap.factor("length")
        where = ",".join(cmap.position)
    else:
        p_tcp, where = p_matrix, "of the matrix (entries 13-15)"
    reach = np.linalg.norm(p_tcp, axis=1)
    if not np.all(reach <= MAX_REACH):
        i = int(np.argmax(~(reach <= MAX_REACH)))
        raise DataError(
            f"columns {where}: TCP {reach[i]:.6g} m from the base at row {i}, expected "
            f"within {MAX_REACH:g} m (units.length is {cmap.units['length']!r})",
            path,
        )
    w = None
    if cmap.force is not None:
        f = _columns(table, cmap.force, "force", path, cmap) * cmap.factor("force")
        tau = (
            _columns(table, cmap.torque, "torque", path, cmap) * cmap.factor("torque")
            if cmap.torque is not None
            else np.zeros_like(f)
        )
        w = np.hstack([f, tau])
        _check_forces(w, cmap, path)
        w = external_wrench_in_base(w, p_tcp, q_tcp, cmap)
    pos, q, fe = tip_pose_and_wrench(p_tcp, q_tcp, w, opt.tool_offset)
    meta = {
        "source": "robot",
        "robot": cmap.robot or "any arm (import-table)",
        "stage": "import-table",
        "input": str(path),
        "column_map": cmap.as_meta(),
        "tool_offset": opt.tool_offset.tolist(),
        "wrench": (
            f"contact wrench F_e in {{E}} about the tip: the table's wrench "
            f"(frame {cmap.frame}, acting on the {cmap.acts_on}) as the tool's action on the "
            "surface, moved to the tip and rotated into tool axes"
            if fe is not None
            else "none in the recording"
        ),
    }
    samples = TipSamples(t, pos, q, fe, table.layout, len(table.data.columns))
    return write_demo(samples, path, output, opt, meta)
