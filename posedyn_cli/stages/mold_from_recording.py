"""``mold --from-recording``: a mold STL from a demonstration's contact trace, without CAD.

The samples in contact (normal force ``fz`` of F_e at least ``contact_force``) give the
surface points and normals of :mod:`posedyn_cli.geometry.tip_contact` (a ball tip, the
force along the normal); a smoothing height field (:mod:`posedyn_cli.geometry.height_field`)
is fitted to the points' heights and to the slopes their normals give across the path, on
a grid over the trace's extent plus a margin, and written as an open sheet with upward
normals, like ``datasets/mold.stl``: the layout the simulator's height field and the
``normals`` stage read.

Frames and units: the recording is in {B}, m. The STL is written in a frame {M} with
{B}'s axes and its origin at ``mold_position`` in {B} (default the origin: the STL is in
{B}), so ``normals --mold-position`` / ``[mold] position`` take the same numbers. The
pipeline's own ``[mold]`` (the CAD's pose, if any) is not read.

Where the surface is known: the *covered* region is the band within one tip radius of the
trace (the ball's swept footprint). Everything else is extrapolated, and the report says
how much and how far from the trace.
"""

from __future__ import annotations

import math
import typing
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import trimesh
from numpy.typing import NDArray
from scipy.spatial import cKDTree

from posedyn_cli.config import section
from posedyn_cli.errors import ConfigError, DataError
from posedyn_cli.geometry.height_field import HeightField, fit_height_field, grid_over
from posedyn_cli.geometry.mold import MoldSurface
from posedyn_cli.geometry.tip_contact import BallTip, TcpOnBall, contact_surface
from posedyn_cli.io.atomic import atomic_path
from posedyn_cli.io.outputs import check_output_file, writes_outputs
from posedyn_cli.io.trajectory import Trajectory, read_trajectory
from posedyn_cli.ranges import range_of
from posedyn_cli.sim.config import CellConfig
from posedyn_cli.stages.pipeline_tables import load_checked_pipeline

#: Demo kinds read (files without a posedyn schema count as "trajectory").
DEMO_KINDS = ("demo", "trajectory", "run")
#: Fewest contact samples a surface is built from (as ``register``).
MIN_CONTACT_SAMPLES = 20
#: Shortest extent of the trace, m: the real UR presses of issue 19 wandered 3-19 mm along
#: the table; a stroke covers centimetres.
MIN_SPAN = 0.03
#: Contact normals tilted more than this from +z_B cannot lie on a height field z(x, y).
MAX_TILT_DEG = 60.0
#: The shipped cell's tip radius (pipelines/layup.toml [cell] tip_radius), m.
DEFAULT_TIP_RADIUS = 0.01
#: The shipped cell's height-field spacing ([cell] hfield_cell), m.
DEFAULT_CELL = 0.005
#: How far the surface reaches beyond the trace's extent, m: the free-start scenario
#: starts 3 cm to the side of the first pose, and the tool must land on a surface.
DEFAULT_MARGIN = 0.05
#: The fit's noise scales and weights (see :func:`fit_height_field`): a contact point's
#: height noise (m) and a contact normal's slope noise (a tangent: 11 degrees, friction
#: and sensor noise), the bending and tension weights (dimensionless).
HEIGHT_SD = 3e-4
SLOPE_SD = 0.2
STIFFNESS = 50.0
TENSION = 1e-3
#: A step between consecutive contact samples longer than this is a jump between strokes, m.
MAX_STEP = 0.01
#: Spacing of the points the trace's length is measured between, m.
LENGTH_STEP = 0.002
#: Spacing of the tangent's central difference along the trace, m.
TANGENT_STEP = 0.005


@dataclass(frozen=True)
class MoldFromRecording:
    """What :func:`run_mold_from_recording` built, measured and wrote.

    Attributes
    ----------
    output : Path
        The STL written.
    field : HeightField
        The fitted heights in {B}, m.
    tip : BallTip
        The tip model used.
    tip_source : str
        Where the tip's numbers came from (options, pipeline, recording, defaults).
    n_rows, n_contact, n_used : int
        Samples of the recording, samples in contact, samples used (normals not tilted
        beyond :data:`MAX_TILT_DEG`).
    contact_force : float
        The contact threshold, N.
    trace_length : float
        Length of the contact trace in xy, m.
    covered_area, footprint_area : float
        Area within one tip radius of the trace, area of the STL's rectangle, m².
    residual_rms, residual_max : float
        Distance of the surface points to the meshed surface, m.
    farthest_extrapolation : float
        Largest xy distance of a footprint point from the trace, m.
    mold_position : tuple of 3 floats
        Origin in {B} of the STL's frame {M}, m.
    faces : int
        Triangles written.
    """

    output: Path
    field: HeightField
    tip: BallTip
    tip_source: str
    n_rows: int
    n_contact: int
    n_used: int
    contact_force: float
    trace_length: float
    covered_area: float
    footprint_area: float
    residual_rms: float
    residual_max: float
    farthest_extrapolation: float
    mold_position: tuple[float, float, float]
    faces: int

    def lines(self) -> list[str]:
        """The report the command prints."""
        x0, y0, x1, y1 = self.field.footprint
        z = self.field.heights
        left_out = self.n_contact - self.n_used
        tcp = "the ball's end" if self.tip.tcp == "end" else "the ball's centre"
        pos = ",".join(f"{v:g}" for v in self.mold_position)
        return [
            f"contact samples: {self.n_used} of {self.n_rows} (fz >= {self.contact_force:g} N"
            + (
                f"; {left_out} left out, force over {MAX_TILT_DEG:g} deg from vertical"
                if left_out
                else ""
            )
            + f"), a trace of {self.trace_length * 1e3:.0f} mm",
            f"tip: radius {self.tip.radius * 1e3:g} mm, compliance "
            f"{self.tip.compliance * 1e3:g} mm/N, TCP at {tcp} ({self.tip_source})",
            f"footprint: x {x0:.4f}..{x1:.4f} m, y {y0:.4f}..{y1:.4f} m in {{B}} "
            f"({self.footprint_area * 1e4:.0f} cm^2), z {z.min():.4f}..{z.max():.4f} m, "
            f"{self.field.cell * 1e3:g} mm grid",
            f"covered (within the tip radius of the trace): {self.covered_area * 1e4:.1f} cm^2, "
            f"{100 * self.covered_area / self.footprint_area:.1f} % of the footprint",
            f"residual: RMS {self.residual_rms * 1e3:.3f} mm, max {self.residual_max * 1e3:.3f} "
            "mm (offset contact points to the surface)",
            f"extrapolated: the other {100 * (1 - self.covered_area / self.footprint_area):.1f} % "
            f"of the footprint, up to {self.farthest_extrapolation * 1e3:.0f} mm from the trace "
            "(not measured: keep the task on the trace)",
            f"wrote {self.output}: {self.faces} triangles, an open sheet in {{M}} = {{B}} "
            f"shifted to {pos} m (give --mold-position {pos} to normals, or [mold] "
            f"position = [{pos}])",
        ]


def resolve_tip(
    radius: float | None,
    compliance: float | None,
    tcp: TcpOnBall,
    pipeline_path: str | Path | None,
    demo: Trajectory,
) -> tuple[BallTip, str]:
    """The tip model: options, else ``[cell]`` of the pipeline, else the recording's cell.

    The recording's cell is the ``cell`` table posedyn's ``demo-record`` stores in the
    file's metadata; without any of them the radius is :data:`DEFAULT_TIP_RADIUS` and the
    tip rigid. The compliance of a ``[cell]`` is ``1 / pad_stiffness``.

    Returns
    -------
    tip : BallTip
    source : str
        Where the numbers came from, for the report.
    """
    cell_radius: float | None = None
    cell_compliance: float | None = None
    source = "default"
    if pipeline_path is not None:
        pipeline = load_checked_pipeline(pipeline_path)
        if pipeline.table("cell", required=False):
            cell = section(pipeline, "cell", CellConfig)
            cell_radius, cell_compliance = cell.tip_radius, 1.0 / cell.pad_stiffness
            source = f"[cell] of {pipeline_path}"
    if cell_radius is None:
        recorded = _recorded_cell(demo.meta)
        if recorded is not None:
            cell_radius, cell_compliance = recorded
            source = "the recording's cell"
    given = [
        n for n, v in (("--tip-radius", radius), ("--tip-compliance", compliance)) if v is not None
    ]
    r = radius if radius is not None else (cell_radius or DEFAULT_TIP_RADIUS)
    c = compliance if compliance is not None else (cell_compliance or 0.0)
    if given:
        source = " and ".join(given) + ("" if len(given) == 2 else f", else {source}")
    return BallTip(radius=float(r), compliance=float(c), tcp=tcp), source


def _recorded_cell(meta: dict[str, Any]) -> tuple[float, float] | None:
    """``(tip_radius, 1 / pad_stiffness)`` of the recording's ``cell`` metadata, if valid."""
    cell = meta.get("cell")
    if not isinstance(cell, dict):
        return None
    hints = typing.get_type_hints(CellConfig, include_extras=True)
    values: list[float] = []
    for key in ("tip_radius", "pad_stiffness"):
        rng = range_of(hints[key])
        value = cell.get(key)
        if not isinstance(value, int | float) or rng is None or not rng.contains(value):
            return None
        values.append(float(value))  # within the [cell] key's own range
    return values[0], 1.0 / values[1]


def trace_tangents(xy: NDArray[np.float64], step: float = TANGENT_STEP) -> NDArray[np.float64]:
    """Unit tangents (xy, {B}) of a path of points, by central differences over arc length.

    Parameters
    ----------
    xy : ndarray, shape (N, 2)
        The path's points in the order they were visited, m.
    step : float
        Half the arc length the difference spans, m.
    """
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(xy, axis=0), axis=1))])
    ahead = np.column_stack([np.interp(s + step, s, xy[:, k]) for k in (0, 1)])
    behind = np.column_stack([np.interp(s - step, s, xy[:, k]) for k in (0, 1)])
    d = ahead - behind
    n = np.linalg.norm(d, axis=1, keepdims=True)
    return np.where(n > 0, d / np.where(n > 0, n, 1.0), np.array([1.0, 0.0]))


def contact_samples(demo: Trajectory, contact_force: float, source: Path) -> NDArray[np.bool_]:
    """Which samples are in contact (``fz`` of F_e in {E} at least ``contact_force``, N).

    Raises
    ------
    DataError
        If the recording has no wrench in {E}, or fewer than :data:`MIN_CONTACT_SAMPLES`
        samples in contact.
    """
    if not demo.has_wrench:
        raise DataError(
            "no wrench columns fx..tz: the contact samples and the surface normal come from "
            "the contact force (import the recording with its wrench)",
            source,
        )
    if demo.wrench_frame not in ("E", None):
        raise DataError(
            f"the wrench is in {{{demo.wrench_frame}}}, expected the contact wrench F_e in "
            "{E} (import-rtde writes it so)",
            source,
        )
    fz = demo.wrench[:, 2]
    touching = fz >= contact_force
    n = int(touching.sum())
    if n < MIN_CONTACT_SAMPLES:
        what = (
            "the force pulls on the tool throughout (a payload?), it never presses on a surface"
            if fz.max() < 0
            else "a motion in free space touches no surface to build a mold from"
        )
        raise DataError(
            f"{n} contact samples (fz >= {contact_force:g} N; fz runs {fz.min():.1f} to "
            f"{fz.max():.1f} N over {len(fz)} samples), expected at least "
            f"{MIN_CONTACT_SAMPLES}: {what}",
            source,
        )
    return touching


@writes_outputs("output")
def run_mold_from_recording(
    recording: str | Path,
    output: str | Path,
    *,
    pipeline_path: str | Path | None = None,
    contact_force: float = 3.0,
    tip_radius: float | None = None,
    tip_compliance: float | None = None,
    tcp: TcpOnBall = "end",
    cell: float | None = None,
    margin: float = DEFAULT_MARGIN,
    mold_position: tuple[float, float, float] = (0.0, 0.0, 0.0),
) -> MoldFromRecording:
    """Build the height-field mold STL from a recording's contact trace and write it.

    Parameters
    ----------
    recording : path-like
        Demo Parquet: tool-tip poses in {B} (m), the contact wrench F_e in {E} (N).
    output : path-like
        The STL to write (binary), replaced only on success.
    pipeline_path : path-like, optional
        Pipeline TOML whose ``[cell]`` gives the tip radius, compliance and grid spacing.
    contact_force : float
        Samples with ``fz`` at least this are in contact, N.
    tip_radius, tip_compliance : float, optional
        The ball tip's radius (m) and give along the tool axis (m/N); see
        :func:`resolve_tip` for the defaults.
    tcp : {"end", "centre"}
        Where the recorded TCP lies on the ball.
    cell : float, optional
        Grid spacing, m (default: ``[cell] hfield_cell``, else :data:`DEFAULT_CELL`).
    margin : float
        Reach of the surface beyond the trace's extent, m.
    mold_position : 3 floats
        Origin in {B} of the frame {M} the STL is written in, m.

    Raises
    ------
    DataError
        Too few contact samples, a press at one spot, contact normals that do not face up.
    ConfigError
        A grid too fine for the footprint.
    """
    recording = Path(recording)
    output = Path(output)
    demo = read_trajectory(recording, kinds=DEMO_KINDS, min_rows=2)
    check_output_file(output, (recording, pipeline_path))
    tip, tip_source = resolve_tip(tip_radius, tip_compliance, tcp, pipeline_path, demo)
    if cell is None:
        cell = _pipeline_cell(pipeline_path)
    touching = contact_samples(demo, contact_force, recording)
    points, normals = contact_surface(
        demo.positions[touching], demo.quaternions[touching], demo.wrench[touching, :3], tip
    )
    n_contact = len(points)
    upright = normals[:, 2] >= math.cos(math.radians(MAX_TILT_DEG))
    if upright.sum() < MIN_CONTACT_SAMPLES:
        raise DataError(
            f"{int(upright.sum())} of {n_contact} contact samples push within "
            f"{MAX_TILT_DEG:g} deg of vertical, expected at least {MIN_CONTACT_SAMPLES}: the "
            "force presses sideways (a wall, or a hand), not on a surface z(x, y)",
            recording,
        )
    points, normals = points[upright], normals[upright]
    _check_span(points[:, :2], tip.radius, recording)

    across = trace_tangents(points[:, :2]) @ np.array([[0.0, 1.0], [-1.0, 0.0]])
    slopes = -(normals[:, :2] * across).sum(axis=1) / normals[:, 2]
    try:
        x, y = grid_over(points[:, :2], cell, margin)
    except ValueError as exc:
        raise ConfigError(f"--cell: {exc}; give a coarser grid") from None
    field = fit_height_field(
        points,
        x,
        y,
        height_sd=HEIGHT_SD,
        stiffness=STIFFNESS,
        tension=TENSION,
        slopes=slopes,
        slope_directions=across,
        slope_sd=SLOPE_SD,
    )
    mesh = field.mesh()
    offset = np.asarray(mold_position, dtype=np.float64)
    surface = MoldSurface(mesh.vertices, mesh.faces)
    residual = surface.nearest(points).distance
    covered, footprint, farthest = _coverage(field, points[:, :2], tip.radius)
    written = trimesh.Trimesh(vertices=mesh.vertices - offset, faces=mesh.faces, process=False)
    with atomic_path(output) as tmp:
        tmp.write_bytes(trimesh.exchange.stl.export_stl(written))
    return MoldFromRecording(
        output=output,
        field=field,
        tip=tip,
        tip_source=tip_source,
        n_rows=len(demo),
        n_contact=n_contact,
        n_used=len(points),
        contact_force=contact_force,
        trace_length=_trace_length(points[:, :2]),
        covered_area=covered,
        footprint_area=footprint,
        residual_rms=float(np.sqrt(np.mean(residual**2))),
        residual_max=float(residual.max()),
        farthest_extrapolation=farthest,
        mold_position=(float(offset[0]), float(offset[1]), float(offset[2])),
        faces=len(mesh.faces),
    )


def _trace_length(xy: NDArray[np.float64]) -> float:
    """Length of the trace in xy (m), without the jumps between separate strokes.

    Measured between points at least :data:`LENGTH_STEP` apart, so the samples' jitter
    (a tenth of a millimetre each) does not add up along the path.
    """
    kept = [0]
    for i in range(1, len(xy)):
        if np.hypot(*(xy[i] - xy[kept[-1]])) >= LENGTH_STEP:
            kept.append(i)
    steps = np.linalg.norm(np.diff(xy[kept], axis=0), axis=1)
    return float(steps[steps <= MAX_STEP].sum())


def _pipeline_cell(pipeline_path: str | Path | None) -> float:
    """``[cell] hfield_cell`` of the pipeline, else :data:`DEFAULT_CELL` (m)."""
    if pipeline_path is not None:
        pipeline = load_checked_pipeline(pipeline_path)
        if pipeline.table("cell", required=False):
            return section(pipeline, "cell", CellConfig).hfield_cell
    return DEFAULT_CELL


def _check_span(xy: NDArray[np.float64], radius: float, source: Path) -> None:
    """Refuse a trace that covers no area: all points within :data:`MIN_SPAN` (m)."""
    centred = xy - xy.mean(axis=0)
    # the extent along the trace's principal axis (its longest direction)
    axis = np.linalg.svd(centred, full_matrices=False)[2][0]
    along = centred @ axis
    span = float(along.max() - along.min())
    if span < MIN_SPAN:
        reach = 0.5 * span + radius
        raise DataError(
            f"a press at one spot ({span * 1e3:.0f} mm along the surface), not a stroke: the "
            f"surface from it would be a guess beyond {reach * 1e3:.0f} mm of the spot "
            f"(a trace of at least {MIN_SPAN * 1e3:g} mm is needed; stroke over the part)",
            source,
        )


def covered(
    trace_xy: NDArray[np.float64], radius: float, xy: NDArray[np.float64]
) -> NDArray[np.bool_]:
    """Which points ``xy`` (N, 2) lie within ``radius`` of the trace's points (m, one frame)."""
    distance, _ = cKDTree(trace_xy).query(xy)
    return np.asarray(distance <= radius)


def _coverage(
    field: HeightField, trace_xy: NDArray[np.float64], radius: float
) -> tuple[float, float, float]:
    """Covered area, footprint area (m²) and farthest footprint point from the trace (m)."""
    x0, y0, x1, y1 = field.footprint
    footprint = (x1 - x0) * (y1 - y0)
    step = max(1e-3, math.sqrt(footprint / 4e5))  # at most ~400k raster points
    gx, gy = np.meshgrid(
        np.arange(x0 + 0.5 * step, x1, step), np.arange(y0 + 0.5 * step, y1, step), indexing="ij"
    )
    raster = np.column_stack([gx.ravel(), gy.ravel()])
    distance, _ = cKDTree(trace_xy).query(raster)
    covered = float(np.mean(distance <= radius)) * footprint
    return covered, footprint, float(distance.max())
