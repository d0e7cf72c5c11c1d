"""The ``normals`` stage: the reference trajectory ξ1 = {x0, q1} of paper §2.1 (eqs. 4–5).

For every demo-1 sample the stage finds the nearest point on the mold, the smooth
(Phong-interpolated) outward surface normal ``n`` there and the distance to the surface,
and builds the reference orientation of the tool tip {E} in {B}:

- z = −n: the tool axis points *into* the surface (the pressing direction, DESIGN §3);
- y = the direction of motion projected on the tangent plane (``[normals] heading =
  "motion"``), or the demo's first direction of motion projected on each tangent plane
  (``heading = "fixed"``: a tool that goes back and forth keeps its heading);
- x = y × z, so that the frame is right-handed.

Eqs. 4–5 as printed (``N_x = N_z × N_y0``, ``N_y = N_z × N_x``) give a right-handed frame
whose y axis points *against* the motion; the paper's text says y is the direction of
motion, and we follow the text (DESIGN §5).

The direction of motion is the velocity from a local quadratic least-squares fit of the
positions over a centred time window (a Savitzky–Golay derivative that allows uneven
sampling), so sensor jitter does not make the orientation flicker. Where the tool moves
slower than ``min_speed`` along the surface, the last good direction is kept; samples
before the first good one take the first good direction. Positions stay the demo's.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from posedyn_cli.config import section
from posedyn_cli.errors import ConfigError, DataError
from posedyn_cli.geometry.frames import frame_from_z_and_y_hint, tangent_component
from posedyn_cli.geometry.mold import MoldConfig, MoldSurface
from posedyn_cli.geometry.path_derivative import local_velocity
from posedyn_cli.geometry.quaternion import make_continuous, quat_from_matrix
from posedyn_cli.io.outputs import check_output_file, writes_outputs
from posedyn_cli.io.trajectory import Trajectory, pose_frame, read_trajectory, write_trajectory
from posedyn_cli.stages.normals_settings import NormalsSettings
from posedyn_cli.stages.pipeline_tables import load_checked_pipeline

#: Demo kinds the stage accepts (files without a posedyn schema count as "trajectory").
DEMO_KINDS = ("demo", "trajectory")

#: Field metadata of the columns the stage adds.
REFERENCE_FIELDS: dict[str, dict[str, str]] = {
    **{
        c: {
            "frame": "B",
            "description": "outward unit normal of the mold surface (Phong-"
            "interpolated) at the nearest surface point; the tool z axis is its opposite",
        }
        for c in ("nx", "ny", "nz")
    },
    "surface_distance": {
        "unit": "m",
        "description": "signed distance from the tool tip to the "
        "mold surface, > 0 on the outward (upper) side",
    },
    **{
        c: {
            "frame": "B",
            "description": "reference orientation of {E} in {B}: z into the "
            "surface (-n), y along the motion on the tangent plane, x = y x z",
        }
        for c in ("qw", "qx", "qy", "qz")
    },
}


@dataclass(frozen=True)
class NormalsResult:
    """What :func:`run_normals` wrote and measured."""

    output: Path
    rows: int
    max_abs_distance: float
    median_abs_distance: float
    held_rows: int


def compute_reference(
    demo: Trajectory,
    mold: MoldSurface,
    settings: NormalsSettings | None = None,
    source: str | Path | None = None,
) -> pd.DataFrame:
    """Reference poses, surface normals and distances for every demo sample.

    Parameters
    ----------
    demo : Trajectory
        Demo-1 samples: tool-tip positions in {B}, m, at strictly increasing times.
    mold : MoldSurface
        The mold placed in {B}.
    settings : NormalsSettings, optional
        Distance tolerance, speed threshold and smoothing window (defaults if omitted).
    source : path-like, optional
        The demo file, named in error messages.

    Returns
    -------
    pandas.DataFrame
        Columns ``t x y z`` (the demo's), ``qw qx qy qz`` (the reference orientation, see
        the module docstring; hemisphere-continuous), ``nx ny nz`` (outward unit normal in
        {B}) and ``surface_distance`` (signed, m, > 0 above the surface).

    Raises
    ------
    DataError
        If a sample lies farther than ``settings.max_distance`` from the mold, or the tool
        never moves faster than ``settings.min_speed``.
    """
    settings = settings or NormalsSettings()
    t = demo.t
    pos = demo.positions
    _check_near(pos, mold, settings.max_distance, source)
    hit = mold.nearest(pos)
    far = hit.distance > settings.max_distance
    if far.any():
        _raise_far(
            int(np.argmax(hit.distance)),
            float(hit.distance.max()),
            int(far.sum()),
            len(pos),
            settings.max_distance,
            source,
        )
    normal = hit.normal
    direction, held = motion_directions(
        t, pos, normal, settings.min_speed, settings.smoothing, source
    )
    if settings.heading == "fixed":
        direction = fixed_heading(direction, normal, source)
    frames = frame_from_z_and_y_hint(-normal, direction)
    quats = make_continuous(quat_from_matrix(frames))
    df = pose_frame(
        t,
        pos,
        quats,
        nx=normal[:, 0],
        ny=normal[:, 1],
        nz=normal[:, 2],
        surface_distance=hit.signed_distance,
    )
    df.attrs["held_rows"] = int(held.sum())
    return df


def motion_directions(
    t: NDArray[np.float64],
    positions: NDArray[np.float64],
    normals: NDArray[np.float64],
    min_speed: float,
    smoothing: float,
    source: str | Path | None = None,
) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
    """Unit directions of motion on the tangent planes, with slow samples held.

    Parameters
    ----------
    t : ndarray, shape (N,)
        Strictly increasing times, s.
    positions : ndarray, shape (N, 3)
        Positions in {B}, m.
    normals : ndarray, shape (N, 3)
        Unit surface normals in {B}.
    min_speed : float
        Tangential speed (m/s) below which the last good direction is kept.
    smoothing : float
        Window length (s) of the local quadratic fit for the velocity.

    Returns
    -------
    directions : ndarray, shape (N, 3)
        Unit vectors orthogonal to ``normals``.
    held : ndarray of bool, shape (N,)
        Samples that took another sample's direction.
    """
    v = local_velocity(t, positions, smoothing)
    vt = tangent_component(v, normals)
    speed = np.linalg.norm(vt, axis=1)
    good = speed >= max(min_speed, 1e-12)
    if not good.any():
        i = int(np.argmax(speed))
        raise DataError(
            f"the tool never moves faster than --min-speed {min_speed:g} m/s along the mold "
            f"(fastest {speed[i]:.3g} m/s at row {i}): no direction of motion for the y axis",
            source,
        )
    src = np.where(good, np.arange(len(t)), -1)
    src = np.maximum.accumulate(src)
    src[src < 0] = int(np.argmax(good))
    direction = _unit_on_tangent(
        vt[src] / speed[src, None],
        normals,
        lambda i: (
            f"row {i}: the direction kept from row {src[i]} is normal to the surface "
            "here (the tool stood still while the surface turned by 90 degrees)"
        ),
        source,
    )
    return direction, ~good


def _unit_on_tangent(
    directions: NDArray[np.float64],
    normals: NDArray[np.float64],
    problem: Callable[[int], str],
    source: str | Path | None,
) -> NDArray[np.float64]:
    """``directions`` projected on the tangent planes and normalised; a DataError with
    ``problem(row)`` where one is normal to its plane (nothing left to normalise)."""
    projected = tangent_component(directions, normals)
    norm = np.linalg.norm(projected, axis=1)
    if np.any(norm < 1e-6):
        raise DataError(problem(int(np.argmax(norm < 1e-6))), source)
    return np.asarray(projected / norm[:, None], dtype=np.float64)


def fixed_heading(
    directions: NDArray[np.float64],
    normals: NDArray[np.float64],
    source: str | Path | None = None,
) -> NDArray[np.float64]:
    """The first direction of motion carried to every tangent plane (``heading = "fixed"``).

    Parameters
    ----------
    directions : ndarray, shape (N, 3)
        Unit directions of motion on the tangent planes (:func:`motion_directions`).
    normals : ndarray, shape (N, 3)
        Unit surface normals in {B}.

    Returns
    -------
    ndarray, shape (N, 3)
        Unit vectors orthogonal to ``normals``: ``directions[0]`` less its component along
        each normal, normalised.

    Raises
    ------
    DataError
        The surface turns so far that the first direction is normal to it somewhere.
    """
    return _unit_on_tangent(
        np.broadcast_to(directions[0], directions.shape),
        normals,
        lambda i: (
            f"row {i}: the demo's first direction of motion is normal to the surface "
            'here ([normals] heading = "fixed" needs a surface that turns by less than 90 degrees)'
        ),
        source,
    )


@writes_outputs("output")
def run_normals(
    demo_path: str | Path,
    output: str | Path,
    mold_path: str | Path | None = None,
    mold_position: tuple[float, float, float] | None = None,
    pipeline_path: str | Path | None = None,
    max_distance: float | None = None,
    min_speed: float | None = None,
    smoothing: float | None = None,
    heading: str | None = None,
) -> NormalsResult:
    """Read a demo and a mold, compute the reference and write it atomically.

    Values given here win over the pipeline's ``[mold]`` / ``[normals]`` tables, which win
    over the defaults of :class:`NormalsSettings` (the mold position defaults to the origin).

    Raises
    ------
    ConfigError
        If no mold is given (neither ``mold_path`` nor a pipeline), or a setting is invalid.
    DataError
        If the demo or the mold cannot be used (see :func:`compute_reference`).
    """
    demo_path = Path(demo_path)
    settings_table: dict[str, Any] = {}
    position: tuple[float, float, float] = (0.0, 0.0, 0.0)
    rotation: tuple[float, float, float] = (0.0, 0.0, 0.0)
    stl: Path | None = None
    if pipeline_path is not None:
        pipeline = load_checked_pipeline(pipeline_path)
        mold_cfg = section(pipeline, "mold", MoldConfig)
        stl = pipeline.resolve(mold_cfg.stl)
        position, rotation = mold_cfg.position, mold_cfg.rotation
        settings_table = asdict(section(pipeline, "normals", NormalsSettings, required=False))
    if mold_path is not None:
        stl = Path(mold_path)
    if mold_position is not None:
        position = tuple(float(v) for v in mold_position)  # type: ignore[assignment]
    if stl is None:
        raise ConfigError("no mold: give --mold STL or --pipeline with a [mold] table")
    overrides = {
        "max_distance": max_distance,
        "min_speed": min_speed,
        "smoothing": smoothing,
        "heading": heading,
    }
    settings_table.update({k: v for k, v in overrides.items() if v is not None})
    try:
        settings = NormalsSettings(**settings_table)
    except ValueError as exc:
        option = str(exc).split()[0].replace("_", "-")
        raise ConfigError(f"--{option}: {exc}") from None

    demo = read_trajectory(demo_path, kinds=DEMO_KINDS, min_rows=2)
    mold = MoldSurface.from_stl(stl, position, rotation)
    check_output_file(output, (demo_path, stl, pipeline_path))
    df = compute_reference(demo, mold, settings, source=demo_path)
    dist = np.abs(df["surface_distance"].to_numpy())
    meta = {
        "stage": "normals",
        "source": demo.meta.get("source"),
        "demo_file": str(demo_path),
        "mold": {
            "path": str(stl),
            "sha256": mold.sha256,
            "faces": mold.n_faces,
            "position": [float(v) for v in position],
            "placement": "{M} translated to 'position' in {B}, axes parallel to {B}",
        }
        if not any(rotation)
        else {
            "path": str(stl),
            "sha256": mold.sha256,
            "faces": mold.n_faces,
            "position": [float(v) for v in position],
            "rotation": [float(v) for v in rotation],
            "placement": "{M} turned by the rotation vector 'rotation' (rad) and translated "
            "to 'position' in {B}",
        },
        "settings": asdict(settings),
        "orientation": "z = -n (into the surface), y = "
        + (
            "motion direction on the tangent plane"
            if settings.heading == "motion"
            else "the demo's first motion direction on each tangent plane (heading fixed)"
        )
        + ", x = y x z; eqs. 4-5 as printed would give y against the motion",
        "stats": {
            "max_abs_distance": float(dist.max()),
            "median_abs_distance": float(np.median(dist)),
            "held_rows": int(df.attrs.get("held_rows", 0)),
        },
        "demo": demo.meta,
    }
    out = write_trajectory(output, df, kind="reference", meta=meta, fields=REFERENCE_FIELDS)
    return NormalsResult(
        output=out,
        rows=len(df),
        max_abs_distance=float(dist.max()),
        median_abs_distance=float(np.median(dist)),
        held_rows=int(df.attrs.get("held_rows", 0)),
    )


def _check_near(
    pos: NDArray[np.float64],
    mold: MoldSurface,
    max_distance: float,
    source: str | Path | None,
) -> None:
    """Fail fast, before the exact search, when samples are clearly far from the mold."""
    lower = mold.distance_lower_bound(pos)
    far = lower > max_distance
    if far.any():
        i = int(np.argmax(lower))
        exact = float(mold.nearest(pos[i : i + 1]).distance[0])
        _raise_far(i, exact, int(far.sum()), len(pos), max_distance, source, at_least=True)


def _raise_far(
    row: int,
    distance: float,
    count: int,
    total: int,
    max_distance: float,
    source: str | Path | None,
    at_least: bool = False,
) -> None:
    some = f"at least {count}" if at_least else str(count)
    raise DataError(
        f"demo sample at row {row} is {distance:.4g} m from the mold surface "
        f"(--max-distance {max_distance:g} m; {some} of {total} rows are farther): "
        "positions must be the tool tip in {B} in metres; check the units (mm?) and the mold "
        "placement (--mold-position / [mold].position)",
        source,
    )
