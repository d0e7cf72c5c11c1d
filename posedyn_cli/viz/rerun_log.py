"""Write a run as a Rerun recording (``run.rrd``) without a viewer, and summarise one.

Entities (all positions in {B} = ``world``, m; timeline ``sim_time``, a duration in s):

- ``world`` — view coordinates right-handed, z up (static).
- ``world/mold`` — the mold mesh placed in {B} (static).
- ``world/demo`` — the demo path as a line strip (static).
- ``world/run/measured_path`` — the whole measured tool-tip path (static).
- ``world/tool`` and ``world/commanded`` — measured and commanded tool poses
  (Transform3D with axes) over time; ``world/tip`` — the tool tip coloured by subtask.
- ``world/arm/capsules``, ``world/arm/cylinders``, ``world/arm/spheres`` — the arm drawn
  with the cell's own shapes (links and tool as capsules, joint housings as cylinders, the
  tip as a sphere) placed at each sample by the stored geometry and the joint columns
  (:mod:`posedyn_cli.geometry.arm`), when the run has them.
- ``world/hand`` — the operator's hand (a point where it holds the grip point C0, present
  only while it holds the handle) and ``world/hand/spring`` — the hand's spring from the
  hand to C0; when the run has the ``hand_*``, ``grip_*`` and ``hand_holds`` columns.
- ``world/contact_force`` — the contact force F_e as an arrow at the tool tip
  (:data:`FORCE_ARROW_SCALE` m per N), turned from {E} into {B}.
- ``world/hand_force`` — the force of the operator's hand (``hand_fx..hand_fz``, {B}) as an
  arrow at the grip point C0 (at the tool tip for runs without ``grip_*``), when the run
  has those columns.
- ``plots/force/measured``, ``plots/force/desired``, ``plots/force/error`` — N; the desired
  force and the error are left out (NaN) while the operator holds the arm, since no force
  is commanded then.
- ``plots/subtask`` — the subtask code (1 reach, 2 execute, 3 interaction, 4 done) as a
  step series: the subtask lane under the force plot; ``plots/subtask/stroke`` beside it,
  the stroke index (0 … S − 1) of a run whose planner runs many strokes (its ``stroke``
  column).
- ``run/metrics`` — the run's metrics (``metrics.json``) as a Markdown document (if given).
- ``plots/error/position_mm``, ``plots/error/orientation_deg`` — the pose errors against the
  demo path (:mod:`posedyn_cli.metrics`).
- ``events`` — the events as a text log.

Everything time-varying is sent with ``send_columns`` (one call per entity). The stored
blueprint opens the viewer on the 3-D scene, the force plot, the error plot and the event
log. Rerun wants quaternions as ``(x, y, z, w)``: the conversion happens here only.
"""

from __future__ import annotations

import uuid
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import rerun as rr
import rerun.blueprint as rrb
import trimesh
from numpy.typing import ArrayLike, NDArray

from posedyn_cli.errors import DataError
from posedyn_cli.geometry.arm import ArmModel
from posedyn_cli.geometry.quaternion import quat_rotate
from posedyn_cli.interfaces.subtask import SUBTASK_NAMES, Subtask
from posedyn_cli.io.atomic import atomic_path
from posedyn_cli.io.run_dir import GRIP_COLUMNS, HAND_COLUMNS, HOLDS_COLUMN
from posedyn_cli.io.trajectory import POSITION_COLUMNS, QUATERNION_COLUMNS, Trajectory
from posedyn_cli.metrics import DemoPath
from posedyn_cli.viz.style import OTHER_COLOR, SUBTASK_COLORS

TIMELINE = "sim_time"
#: Length of the force arrows, m per N (10 N draws 5 cm).
FORCE_ARROW_SCALE = 0.005
APPLICATION_ID = "posedyn"


@dataclass(frozen=True)
class MoldMesh:
    """A triangle mesh of the mold in {B}.

    Attributes
    ----------
    vertices : ndarray, shape (V, 3)
        Vertex positions in {B}, m.
    faces : ndarray of int, shape (F, 3)
        Vertex indices of each triangle.
    normals : ndarray, shape (V, 3)
        Unit vertex normals.
    """

    vertices: NDArray[np.float64]
    faces: NDArray[np.int64]
    normals: NDArray[np.float64]


def load_mold_mesh(stl: str | Path, position: ArrayLike) -> MoldMesh:
    """Load the mold STL (in {M}, m) and place it in {B} ({M} axes are parallel to {B}'s).

    Parameters
    ----------
    stl : path-like
        The mold STL file.
    position : array_like, shape (3,)
        Origin of {M} in {B}, m (the pipeline's ``[mold].position``).

    Raises
    ------
    DataError
        If the file is missing or holds no triangles.
    """
    stl = Path(stl)
    if not stl.is_file():
        raise DataError("no such mold file", stl)
    if stl.stat().st_size == 0:
        raise DataError("mold file is empty, expected an STL mesh", stl)
    try:
        mesh = trimesh.load(stl, force="mesh")
    except Exception as exc:  # trimesh raises many types for bad files
        first = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise DataError(f"not an STL mesh ({first})", stl) from None
    if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
        raise DataError("holds no triangles", stl)
    offset = np.asarray(position, dtype=np.float64).reshape(3)
    return MoldMesh(
        vertices=np.asarray(mesh.vertices, dtype=np.float64) + offset,
        faces=np.asarray(mesh.faces, dtype=np.int64),
        normals=np.asarray(mesh.vertex_normals, dtype=np.float64),
    )


def default_blueprint() -> rrb.Blueprint:
    """The stored layout, as the paper's panels: the 3-D scene left; right, top to bottom,
    the pose errors, the normal force, the subtask lane and the event log.

    The event log shares its panel (as tabs) with the metrics and the run facts.
    """
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Spatial3DView(origin="world", name="cell"),
            rrb.Vertical(
                rrb.TimeSeriesView(origin="plots/error", name="pose error (mm, deg)"),
                rrb.TimeSeriesView(origin="plots/force", name="normal force (N)"),
                rrb.TimeSeriesView(origin="plots/subtask", name="subtask"),
                rrb.Tabs(
                    rrb.TextLogView(origin="events", name="events"),
                    rrb.TextDocumentView(origin="run/metrics", name="metrics"),
                    rrb.TextDocumentView(origin="run/info", name="run"),
                ),
                row_shares=[2, 2, 1, 2],
            ),
            column_shares=[3, 2],
        ),
        collapse_panels=True,
    )


def _xyzw(q: NDArray[np.float64]) -> NDArray[np.float64]:
    return np.ascontiguousarray(q[:, [1, 2, 3, 0]])


def _event_lines(events: pd.DataFrame) -> tuple[list[str], list[str]]:
    def name(code: int) -> str:
        return SUBTASK_NAMES.get(int(code), str(int(code)))

    texts, levels = [], []
    for row in events.itertuples(index=False):
        if int(row.from_subtask) >= 0 and int(row.to_subtask) >= 0:
            text = f"{row.kind}: {name(row.from_subtask)} -> {name(row.to_subtask)}"
        elif int(row.from_subtask) >= 0:
            text = f"{row.kind} in {name(row.from_subtask)}"
        else:
            text = str(row.kind)
        if row.reason:
            text += f" ({row.reason})"
        if row.detail:
            text += f" {row.detail}"
        texts.append(text)
        levels.append("ERROR" if row.kind == "abort" else "INFO")
    return texts, levels


def write_run_rrd(
    path: str | Path,
    run_df: pd.DataFrame,
    events: pd.DataFrame,
    demo: Trajectory | None = None,
    mold: MoldMesh | None = None,
    arm: ArmModel | None = None,
    recording_name: str | None = None,
    properties: Mapping[str, str] | None = None,
    metrics: Mapping[str, Any] | None = None,
) -> Path:
    """Write a run as a Rerun recording file with a stored blueprint (atomically).

    Parameters
    ----------
    path : path-like
        The ``.rrd`` file to write.
    run_df : pandas.DataFrame
        ``run.parquet``'s columns (:mod:`posedyn_cli.io.run_dir`); ``t`` becomes ``sim_time``.
    events : pandas.DataFrame
        ``events.parquet``'s columns.
    demo : Trajectory, optional
        The demonstration: drawn as a path, and the pose errors are plotted against it.
    mold : MoldMesh, optional
        The mold mesh in {B} (:func:`load_mold_mesh`).
    arm : ArmModel, optional
        The arm's geometry; drawn when ``run_df`` has its joint columns.
    recording_name : str, optional
        Name shown in the viewer (e.g. ``"ds / nominal / seed 3"``).
    properties : mapping of str to str, optional
        Extra facts stored as static text under ``run/info``.
    metrics : mapping, optional
        The run's metrics, stored as a Markdown document under ``run/metrics``.

    Returns
    -------
    Path
        The file written.
    """
    t = run_df["t"].to_numpy(np.float64)
    pos = run_df[list(POSITION_COLUMNS)].to_numpy(np.float64)
    quat = run_df[list(QUATERNION_COLUMNS)].to_numpy(np.float64)
    cpos = run_df[["cx", "cy", "cz"]].to_numpy(np.float64)
    cquat = run_df[["cqw", "cqx", "cqy", "cqz"]].to_numpy(np.float64)
    fn = run_df["fn"].to_numpy(np.float64)
    sub = run_df["subtask"].to_numpy(np.int64)
    # no force is commanded while the operator holds the arm: no desired force, no error
    fd = np.where(sub == int(Subtask.INTERACTION), np.nan, run_df["fd"].to_numpy(np.float64))
    contact = quat_rotate(quat, run_df[["fx", "fy", "fz"]].to_numpy(np.float64))
    if arm is not None:
        missing = [c for c in arm.columns if c not in run_df.columns]
        if missing:
            raise ValueError(f"run_df lacks the arm's joint column(s) {', '.join(missing)}")

    path = Path(path)
    with atomic_path(path) as tmp:
        rec = rr.RecordingStream(APPLICATION_ID, recording_id=uuid.uuid4(), send_properties=True)
        rec.save(tmp, default_blueprint=default_blueprint())
        if recording_name:
            rec.send_recording_name(recording_name)
        _log_static(rec, demo, mold, pos, properties, metrics)
        times = rr.TimeColumn(TIMELINE, duration=t)
        rec.send_columns(
            "world/tool", [times], rr.Transform3D.columns(translation=pos, quaternion=_xyzw(quat))
        )
        rec.send_columns(
            "world/commanded",
            [times],
            rr.Transform3D.columns(translation=cpos, quaternion=_xyzw(cquat)),
        )
        colors = np.array(
            [SUBTASK_COLORS.get(int(s), OTHER_COLOR) for s in range(5)] + [OTHER_COLOR],
            dtype=np.uint8,
        )
        rec.send_columns(
            "world/tip",
            [times],
            rr.Points3D.columns(positions=pos, colors=colors[np.clip(sub, 0, 5)]),
        )
        if arm is not None:
            _send_arm(rec, times, arm, run_df)
        _send_hand(rec, times, run_df)
        rec.send_columns("plots/force/measured", [times], rr.Scalars.columns(scalars=fn))
        rec.send_columns("plots/force/desired", [times], rr.Scalars.columns(scalars=fd))
        rec.send_columns("plots/force/error", [times], rr.Scalars.columns(scalars=fn - fd))
        rec.send_columns(
            "plots/subtask", [times], rr.Scalars.columns(scalars=sub.astype(np.float64))
        )
        if "stroke" in run_df:
            rec.log(
                "plots/subtask/stroke",
                rr.SeriesLines(names="stroke (0 ... S - 1)", colors=[(70, 130, 230)]),
                static=True,
            )
            rec.send_columns(
                "plots/subtask/stroke",
                [times],
                rr.Scalars.columns(scalars=run_df["stroke"].to_numpy(np.float64)),
            )
        rec.send_columns(
            "world/contact_force",
            [times],
            rr.Arrows3D.columns(origins=pos, vectors=contact * FORCE_ARROW_SCALE),
        )
        if all(c in run_df for c in ("hand_fx", "hand_fy", "hand_fz")):
            hand = run_df[["hand_fx", "hand_fy", "hand_fz"]].to_numpy(np.float64)
            at = (
                run_df[list(GRIP_COLUMNS)].to_numpy(np.float64)
                if all(c in run_df for c in GRIP_COLUMNS)
                else pos
            )
            rec.send_columns(
                "world/hand_force",
                [times],
                rr.Arrows3D.columns(origins=at, vectors=hand * FORCE_ARROW_SCALE),
            )
        if demo is not None:
            pos_err, ori_err, _ = DemoPath.from_trajectory(demo).errors(pos, quat)
            rec.send_columns(
                "plots/error/position_mm", [times], rr.Scalars.columns(scalars=pos_err * 1e3)
            )
            rec.send_columns(
                "plots/error/orientation_deg",
                [times],
                rr.Scalars.columns(scalars=np.degrees(ori_err)),
            )
        if len(events):
            texts, levels = _event_lines(events)
            rec.send_columns(
                "events",
                [rr.TimeColumn(TIMELINE, duration=events["t"].to_numpy(np.float64))],
                rr.TextLog.columns(text=texts, level=levels),
            )
        rec.flush()
        rec.disconnect()
    return path


def _rgba(rgba: tuple[float, ...]) -> tuple[int, int, int, int]:
    r, g, b, a = (int(round(255 * min(max(c, 0.0), 1.0))) for c in rgba)
    return r, g, b, a


def _send_arm(
    rec: rr.RecordingStream, times: rr.TimeColumn, arm: ArmModel, run_df: pd.DataFrame
) -> None:
    """The arm's shapes at every sample: one batch of instances per sample and shape kind."""
    centres, quats = arm.geom_poses({c: run_df[c].to_numpy(np.float64) for c in arm.columns})
    n = len(run_df)
    for shape in ("capsule", "cylinder", "sphere"):
        idx = [i for i, g in enumerate(arm.geoms) if g.shape == shape]
        if not idx:
            continue
        geoms = [arm.geoms[i] for i in idx]
        c, q = centres[:, idx], quats[:, idx]
        radii = np.array([g.radius for g in geoms], dtype=np.float32)
        half = np.array([g.half_length for g in geoms])
        colors = np.array([_rgba(g.rgba) for g in geoms], dtype=np.uint8)
        entity = f"world/arm/{shape}s"
        xyzw = _xyzw(q.reshape(-1, 4))
        if shape == "capsule":
            # Rerun's capsule starts at its translation and runs along +z; MuJoCo's is centred
            start = c - quat_rotate(q, np.array([0.0, 0.0, 1.0])) * half[None, :, None]
            rec.log(
                entity,
                rr.Capsules3D.from_fields(lengths=2 * half, radii=radii, colors=colors),
                static=True,
            )
            cols = rr.Capsules3D.columns(translations=start.reshape(-1, 3), quaternions=xyzw)
        elif shape == "cylinder":
            rec.log(
                entity,
                rr.Cylinders3D.from_fields(lengths=2 * half, radii=radii, colors=colors),
                static=True,
            )
            cols = rr.Cylinders3D.columns(centers=c.reshape(-1, 3), quaternions=xyzw)
        else:
            rec.log(
                entity,
                rr.Ellipsoids3D.from_fields(
                    half_sizes=np.repeat(radii[:, None], 3, axis=1),
                    colors=colors,
                    fill_mode=rr.components.FillMode.Solid,
                ),
                static=True,
            )
            cols = rr.Ellipsoids3D.columns(centers=c.reshape(-1, 3), quaternions=xyzw)
        rec.send_columns(entity, [times], cols.partition(np.full(n, len(idx))))


def _send_hand(rec: rr.RecordingStream, times: rr.TimeColumn, run_df: pd.DataFrame) -> None:
    """The hand while it holds the handle (an empty batch while it does not)."""
    if not all(c in run_df for c in (*HAND_COLUMNS, *GRIP_COLUMNS, HOLDS_COLUMN)):
        return
    hand = run_df[list(HAND_COLUMNS)].to_numpy(np.float64)
    grip = run_df[list(GRIP_COLUMNS)].to_numpy(np.float64)
    held = run_df[HOLDS_COLUMN].to_numpy() != 0
    lengths = held.astype(np.int64)
    rec.send_columns(
        "world/hand", [times], rr.Points3D.columns(positions=hand[held]).partition(lengths)
    )
    strips = np.stack([hand[held], grip[held]], axis=1)
    rec.send_columns(
        "world/hand/spring",
        [times],
        rr.LineStrips3D.columns(strips=list(strips)).partition(lengths),
    )


def _metrics_markdown(metrics: Mapping[str, Any]) -> str:
    """The scalar metrics as a Markdown table (lists and tables summarised by their size)."""
    lines = ["| metric | value |", "|---|---|"]
    for key, value in metrics.items():
        if isinstance(value, float):
            text = f"{value:.6g}"
        elif isinstance(value, list | dict):
            text = f"{len(value)} item(s)"
        else:
            text = str(value)
        lines.append(f"| {key} | {text} |")
    return "\n".join(lines)


def _log_static(
    rec: rr.RecordingStream,
    demo: Trajectory | None,
    mold: MoldMesh | None,
    pos: NDArray[np.float64],
    properties: Mapping[str, str] | None,
    metrics: Mapping[str, Any] | None = None,
) -> None:
    rec.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
    if mold is not None:
        rec.log(
            "world/mold",
            rr.Mesh3D(
                vertex_positions=mold.vertices,
                triangle_indices=mold.faces,
                vertex_normals=mold.normals,
                albedo_factor=(180, 170, 150, 255),
            ),
            static=True,
        )
    if demo is not None:
        # 2 mm wide: visible at the default zoom over the whole cell
        rec.log(
            "world/demo",
            rr.LineStrips3D([demo.positions], colors=[(230, 60, 60)], radii=[0.002]),
            static=True,
        )
    rec.log(
        "world/run/measured_path",
        rr.LineStrips3D([pos], colors=[(40, 180, 90)], radii=[0.0005]),
        static=True,
    )
    rec.log("world/tool", rr.TransformAxes3D(0.04), static=True)
    rec.log("world/commanded", rr.TransformAxes3D(0.02), static=True)
    rec.log("world/tip", rr.Points3D.from_fields(radii=[0.003]), static=True)
    for entity, name, color in (
        ("plots/force/measured", "measured fn", (40, 180, 90)),
        ("plots/force/desired", "desired fd", (230, 60, 60)),
        ("plots/force/error", "fn - fd", (120, 120, 120)),
        ("plots/subtask", "subtask (1 reach, 2 execute, 3 interaction, 4 done)", (240, 140, 30)),
        ("plots/error/position_mm", "position error (mm)", (70, 130, 230)),
        ("plots/error/orientation_deg", "orientation error (deg)", (240, 140, 30)),
    ):
        rec.log(entity, rr.SeriesLines(names=name, colors=[color]), static=True)
    rec.log(
        "world/contact_force",
        rr.Arrows3D.from_fields(colors=[(40, 180, 90)], radii=[0.0015]),
        static=True,
    )
    rec.log(
        "world/hand_force",
        rr.Arrows3D.from_fields(colors=[(240, 140, 30)], radii=[0.0015]),
        static=True,
    )
    rec.log(
        "world/hand", rr.Points3D.from_fields(colors=[(230, 180, 150)], radii=[0.02]), static=True
    )
    rec.log(
        "world/hand/spring",
        rr.LineStrips3D.from_fields(colors=[(230, 180, 150)], radii=[0.002]),
        static=True,
    )
    if metrics:
        rec.log(
            "run/metrics",
            rr.TextDocument(_metrics_markdown(metrics), media_type=rr.MediaType.MARKDOWN),
            static=True,
        )
    if properties:
        text = "\n".join(f"- **{k}**: {v}" for k, v in properties.items())
        rec.log("run/info", rr.TextDocument(text, media_type=rr.MediaType.MARKDOWN), static=True)


@dataclass(frozen=True)
class RrdSummary:
    """What a ``.rrd`` file holds (for tests and quick inspection).

    Attributes
    ----------
    entity_paths : tuple of str
        Entity paths of the recording (``/`` prefixed), sorted.
    timelines : tuple of str
        Timeline names used by any chunk, sorted.
    has_blueprint : bool
        Whether the file stores a blueprint.
    application_id : str
        The recording's application id.
    rows : dict of str to int
        Number of time-stamped rows per entity.
    components : dict of str to tuple of str
        Component columns per entity (e.g. ``"Scalars:scalars"``).
    event_texts : tuple of str
        The ``events`` text-log lines in time order.
    time_range : tuple of float
        First and last ``sim_time`` stamp, s (NaN if none).
    blueprint_views : tuple of (str, str, str)
        The stored blueprint's views as ``(class, name, origin)``, e.g.
        ``("TimeSeries", "normal force (N)", "plots/force")``, sorted.
    """

    entity_paths: tuple[str, ...]
    timelines: tuple[str, ...]
    has_blueprint: bool
    application_id: str
    rows: dict[str, int]
    components: dict[str, tuple[str, ...]]
    event_texts: tuple[str, ...]
    time_range: tuple[float, float]
    blueprint_views: tuple[tuple[str, str, str], ...] = ()


def read_rrd_summary(path: str | Path) -> RrdSummary:
    """Read a ``.rrd`` file with ``rerun.chunk.RrdReader`` and summarise it.

    Raises
    ------
    DataError
        If the file is missing or is not a Rerun recording.
    """
    from rerun.chunk import RrdReader

    path = Path(path)
    if not path.is_file():
        raise DataError("no such file", path)
    try:
        reader = RrdReader(path)
        recordings = reader.recordings()
        if not recordings:
            raise DataError("holds no Rerun recording", path)
        blueprints = reader.blueprints()
        chunks = list(reader.stream().collect().stream())
        views = _blueprint_views(reader, blueprints[0]) if blueprints else ()
    except DataError:
        raise
    except Exception as exc:  # the bindings raise plain exceptions on bad files
        raise DataError(f"not a readable Rerun recording ({exc})", path) from None
    entities: set[str] = set()
    timelines: set[str] = set()
    rows: dict[str, int] = {}
    components: dict[str, set[str]] = {}
    events: list[tuple[float, str]] = []
    t_lo, t_hi = np.inf, -np.inf
    for chunk in chunks:
        ep = chunk.entity_path
        if ep.startswith("/__"):
            continue
        entities.add(ep)
        timelines.update(chunk.timeline_names)
        batch = chunk.to_record_batch()
        names = [
            n
            for n in batch.schema.names
            if ":" in n and not n.startswith("rerun.") and n not in chunk.timeline_names
        ]
        components.setdefault(ep, set()).update(names)
        if chunk.is_static:
            continue
        rows[ep] = rows.get(ep, 0) + chunk.num_rows
        if TIMELINE in chunk.timeline_names:
            ts = batch.column(TIMELINE).cast("int64").to_numpy(zero_copy_only=False) * 1e-9
            if ts.size:
                t_lo, t_hi = min(t_lo, float(ts.min())), max(t_hi, float(ts.max()))
            if ep == "/events" and "TextLog:text" in batch.schema.names:
                texts = batch.column("TextLog:text").to_pylist()
                events += [(float(a), " ".join(b or [])) for a, b in zip(ts, texts, strict=True)]
    events.sort(key=lambda e: e[0])
    return RrdSummary(
        entity_paths=tuple(sorted(entities)),
        timelines=tuple(sorted(timelines)),
        has_blueprint=bool(blueprints),
        application_id=recordings[0].application_id,
        rows=rows,
        components={k: tuple(sorted(v)) for k, v in components.items()},
        event_texts=tuple(e[1] for e in events),
        time_range=(t_lo, t_hi) if np.isfinite(t_lo) else (float("nan"), float("nan")),
        blueprint_views=views,
    )


def _first_strings(batch: Any, name: str) -> list[str]:
    """One string per row of a component column (its first element), "" where absent."""
    if name not in batch.schema.names:
        return [""] * batch.num_rows
    out = []
    for v in batch.column(name).to_pylist():
        v = v[0] if isinstance(v, list) and v else v
        out.append(v if isinstance(v, str) else "")
    return out


def _blueprint_views(reader: Any, store: Any) -> tuple[tuple[str, str, str], ...]:
    views: list[tuple[str, str, str]] = []
    for chunk in reader.stream(store=store).collect().stream():
        batch = chunk.to_record_batch()
        if "ViewBlueprint:class_identifier" not in batch.schema.names:
            continue
        views += zip(
            _first_strings(batch, "ViewBlueprint:class_identifier"),
            _first_strings(batch, "ViewBlueprint:display_name"),
            _first_strings(batch, "ViewBlueprint:space_origin"),
            strict=True,
        )
    return tuple(sorted(views))
