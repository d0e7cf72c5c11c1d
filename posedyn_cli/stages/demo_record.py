"""``demo-record``: the two kinesthetic demonstrations in the simulated cell (paper §2.1).

Stage 1: the arm is under 6-D admittance A (eqs. 1–3) driven by S_in moved to the tool
tip in {B} axes (eq. 2, about the tip since the commanded pose is the tip's); the
simulated hand drives the ``[stroke]`` over the mold. Output: the tool-tip trajectory
(kind ``demo``), the S_in wrench (frame ``S_in``, about its origin), ``contact_fz``
(F_e,z of eq. 7, N) and ``script_x``/``script_y`` (the hand's scripted tip path, {B}).

Stage 2: the arm follows the reference (kind ``reference``, from ``normals``) in position
and orientation, except along the reference's tool z axis where admittance B (eq. 6)
follows the S_in force along that axis; the hand pushes with the ``[demo2]`` profile.
Output: the trajectory and the contact wrench F_e in {E} (eq. 7; ``fz > 0`` pressing),
and ``operator_force`` (the hand's scripted push, N). With ``force_sensor="inner"`` the
wrench columns hold what a robot with one sensor at the flange would record instead:
−S_in moved to the tip in {E}, which is F_e less the hand's wrench on the handle (the hand
holds the tool below that sensor); the motion is the same (admittance B reads S_in either
way).

Both start with an unrecorded settle (landing on the mold; demo 1 also leaves out the
first and last ``MOVING_ARC`` of the stroke, where the tool is nearly at rest), are
sampled once per
``[cell].control_period`` (the controllers' period, 50 Hz by default), and carry
``source = "sim"`` and the pipeline tables in their metadata.
"""

from __future__ import annotations

import math
import sys
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from posedyn_cli.config import PipelineFile, section
from posedyn_cli.control.admittance import (
    Admittance1D,
    Admittance1DParams,
    Admittance6D,
    AdmittanceParams,
)
from posedyn_cli.control.sensing import contact_wrench, inner_wrench
from posedyn_cli.errors import ConfigError, DataError, SimulationError
from posedyn_cli.geometry.mold import MoldConfig
from posedyn_cli.geometry.quaternion import matrix_from_quat, quat_from_matrix
from posedyn_cli.geometry.quaternion_jit import qexp_step
from posedyn_cli.interfaces.planner import MAX_STEPS, steps_for
from posedyn_cli.io.outputs import check_output_file, writes_outputs
from posedyn_cli.io.run_dir import file_sha256
from posedyn_cli.io.trajectory import pose_frame, read_trajectory, write_trajectory
from posedyn_cli.sim.config import CellConfig, Demo2Config, OperatorConfig, StrokeConfig
from posedyn_cli.sim.mold_field import MoldField, sample_mold
from posedyn_cli.sim.operator import Grip, PushScript, StrokeScript, force_profile, smooth_path
from posedyn_cli.sim.setup import cell_for_run
from posedyn_cli.stages.pipeline_tables import load_checked_pipeline

#: Demo 1 is recorded while the scripted tip is this far (m) from both ends of its path:
#: at rest the direction of motion (the reference's y axis) would be the tremor's.
MOVING_ARC = 0.002


@dataclass(frozen=True)
class DemoResult:
    """What a recording produced: the file, its row count, its duration (s) and the
    simulated time including the unrecorded settle (s)."""

    output: Path
    rows: int
    duration: float
    simulated: float


def _progress(total: int, enabled: bool | None, desc: str):
    from tqdm import tqdm

    show = sys.stderr.isatty() if enabled is None else enabled
    return tqdm(total=total, desc=desc, disable=not show, unit="step", leave=False)


@dataclass
class _Setup:
    pipeline: PipelineFile
    cell_cfg: CellConfig
    operator: OperatorConfig
    mold_cfg: MoldConfig
    mold_path: Path
    field: MoldField


def _setup(pipeline_path: str | Path) -> _Setup:
    pl = load_checked_pipeline(pipeline_path)
    cell_cfg = section(pl, "cell", CellConfig)
    op = section(pl, "operator", OperatorConfig)
    mold_cfg = section(pl, "mold", MoldConfig)
    if any(mold_cfg.rotation):
        raise ConfigError(
            "[mold].rotation: demo-record lays the stroke out in {M} with its "
            "axes parallel to {B}, expected no rotation (record at an unturned "
            "mold; reproduce --mold-pose moves the taught task to a turned one)",
            pl.path,
        )
    mold_path = pl.resolve(mold_cfg.stl)
    field = sample_mold(mold_path, mold_cfg.position, cell_cfg.hfield_cell)
    return _Setup(pl, cell_cfg, op, mold_cfg, mold_path, field)


def _meta(s: _Setup, stage: int, seed: int, extra: dict) -> dict:
    return {
        "source": "sim",
        "stage": f"demo-record --stage {stage}",
        "robot": "UR5e (MuJoCo, posedyn_cli.sim)",
        "seed": seed,
        "pipeline": str(s.pipeline.path),
        "mold": {
            "path": str(s.mold_path),
            "sha256": file_sha256(s.mold_path),
            "position": list(s.mold_cfg.position),
        },
        "tool_offset": {"tip_along_flange_z": s.cell_cfg.tip},
        "sample_period": s.cell_cfg.control_period,
        "cell": asdict(s.cell_cfg),
        "operator": asdict(s.operator),
        **extra,
    }


def _rotvec_step(q: np.ndarray, omega: np.ndarray, dt: float) -> np.ndarray:
    """``exp(ω dt / 2) ⊗ q``, unit: rotate ``q`` (``(w, x, y, z)``) by the angular velocity
    ω ({B}, rad/s) for ``dt`` (:func:`posedyn_cli.geometry.quaternion_jit.qexp_step`).

    Below a rotation of 1e-12 rad ``q`` is returned unchanged, not renormalised, as this
    recorder always did (the shared step would renormalise it, which can move the last bit
    of a recorded demo).
    """
    r = omega * dt
    if math.sqrt(float(r @ r)) < 1e-12:
        return q.copy()
    out = np.empty(4)
    qexp_step(np.asarray(q, dtype=np.float64), np.asarray(omega, dtype=np.float64), dt, out)
    return out


def _nlerp(q0: np.ndarray, q1: np.ndarray, a: float) -> np.ndarray:
    """Normalised linear interpolation of neighbouring unit quaternions (≈ slerp for the
    sub-degree steps between reference samples; exact at a = 0 and 1)."""
    q1 = q1 if float(q0 @ q1) >= 0 else -q1
    q = (1 - a) * q0 + a * q1
    return q / math.sqrt(float(q @ q))


def check_planned_steps(total: float, period: float, what: str, pipeline: Path) -> None:
    """Refuse a recording of more than ``MAX_STEPS`` control periods before it starts.

    Raises
    ------
    ConfigError
        Naming what was planned, its duration, the period and the count.
    """
    n_steps = steps_for(total, period)
    if n_steps > MAX_STEPS:
        raise ConfigError(
            f"{what} is {total:g} s at a control period of {period:g} s: {n_steps:,} "
            f"periods, above the limit of {MAX_STEPS:,}",
            pipeline,
        )


def stroke_path(stroke: StrokeConfig, s: _Setup) -> np.ndarray:
    """The smoothed tip path in {B} xy (m); ConfigError if it leaves the mold."""
    pts = np.asarray(stroke.waypoints, dtype=np.float64) + np.asarray(s.mold_cfg.position)[:2]
    path = smooth_path(pts)
    margin = stroke.edge_margin + s.cell_cfg.tip_radius
    inside = s.field.contains(path, margin)
    if not inside.all():
        k = int(np.argmax(~inside))
        mp = np.asarray(s.mold_cfg.position)
        pm = path[k] - mp[:2]
        x0, x1 = s.field.x[0] - mp[0], s.field.x[-1] - mp[0]
        y0, y1 = s.field.y[0] - mp[1], s.field.y[-1] - mp[1]
        raise ConfigError(
            f"[stroke].waypoints: the stroke leaves the mold at ({pm[0]:.3f}, {pm[1]:.3f}) m "
            f"in {{M}} (it must stay {margin * 1e3:.0f} mm inside the footprint "
            f"x {x0:.3f}..{x1:.3f}, y {y0:.3f}..{y1:.3f})",
            s.pipeline.path,
        )
    return path


@writes_outputs("output")
def record_demo1(
    pipeline_path: str | Path, output: str | Path, seed: int = 0, progress: bool | None = None
) -> DemoResult:
    """Record demonstration 1 (see the module docstring) and write it atomically.

    Raises
    ------
    ConfigError
        Bad pipeline table or a stroke that leaves the mold.
    DataError
        Unusable mold STL.
    SimulationError
        The simulation left its valid range.
    """
    s = _setup(pipeline_path)
    check_output_file(output, (pipeline_path, s.mold_path))
    stroke = section(s.pipeline, "stroke", StrokeConfig)
    adm_p = section(s.pipeline, "control.admittance_a", AdmittanceParams)
    path = stroke_path(stroke, s)
    length = float(np.sum(np.linalg.norm(np.diff(path, axis=0), axis=1)))
    # the operator's script runs over length / speed plus its soft start and stop (<= 2.4 s)
    check_planned_steps(
        stroke.settle_time + length / stroke.speed + 2.4,
        s.cell_cfg.control_period,
        f"demo 1 (settle_time {stroke.settle_time:g} s + a {length:g} m stroke at "
        f"{stroke.speed:g} m/s)",
        s.pipeline.path,
    )
    rng = np.random.default_rng(seed)
    cell, _ = cell_for_run(s.pipeline, s.cell_cfg, seed=seed, demo=True)
    tool = cell.tool
    # tool z down, tool y along the first stroke direction (the reference's convention)
    d0 = path[min(5, len(path) - 1)] - path[0]
    y = np.array([d0[0], d0[1], 0.0]) / np.linalg.norm(d0)
    z = np.array([0.0, 0.0, -1.0])
    q0 = quat_from_matrix(np.column_stack([np.cross(y, z), y, z]))
    h0 = float(cell.mold.height(path[0]))  # the operator lands on the real surface
    cell.reset(np.array([path[0, 0], path[0, 1], h0 + stroke.start_height]), q0)
    script = StrokeScript(
        path,
        s.field.height,
        q0,
        tool.tip - tool.handle,
        stroke.speed,
        stroke.press_force,
        stroke.settle_time,
        s.operator,
        rng,
        stroke.turn_acceleration,
    )
    cell.set_hand(Grip(s.operator, script))
    adm = Admittance6D(adm_p)
    dt = cell.control_period
    n_settle = int(round(stroke.settle_time / dt))
    n_run = int(np.ceil(script.duration / dt)) + 1
    rows = []
    with _progress(n_settle + n_run, progress, "demo 1") as bar:
        for k in range(n_settle + n_run):
            st = cell.read()
            w = inner_wrench(st, tool, "B")
            v = adm.update(w, dt)
            arc = script.scripted_arc(st.t - stroke.settle_time)
            if k >= n_settle and MOVING_ARC <= arc <= script.length - MOVING_ARC:
                rows.append(
                    (
                        st.t - stroke.settle_time,
                        st.position,
                        st.quaternion,
                        st.wrench_inner,
                        contact_wrench(st, tool)[2],
                    )
                )
            cell.command(st.position + v[:3] * dt, _rotvec_step(st.quaternion, v[3:], dt))
            bar.update()
    t = np.array([r[0] for r in rows])
    t_rec = t - t[0]
    df = pose_frame(t_rec, np.array([r[1] for r in rows]), np.array([r[2] for r in rows]))
    wr = np.array([r[3] for r in rows])
    for i, c in enumerate(("fx", "fy", "fz", "tx", "ty", "tz")):
        df[c] = wr[:, i]
    df["contact_fz"] = np.array([r[4] for r in rows])
    scripted = script.scripted_tip(t)
    df["script_x"] = scripted[:, 0]
    df["script_y"] = scripted[:, 1]
    meta = _meta(
        s,
        1,
        seed,
        {
            "stroke": asdict(stroke),
            "control": {"admittance_a": asdict(adm_p)},
            "wrench": "S_in reading: external wrench on handle + tool in the S_in frame about "
            "its origin, gravity-compensated (operator + contact)",
        },
    )
    fields = {
        "contact_fz": {
            "unit": "N",
            "frame": "E",
            "description": "F_e,z of eq. 7 (> 0 pressing), from S_out",
        },
        **{
            c: {
                "unit": "m",
                "frame": "B",
                "description": "the operator's scripted tip path (no tremor)",
            }
            for c in ("script_x", "script_y")
        },
    }
    out = write_trajectory(output, df, kind="demo", meta=meta, wrench_frame="S_in", fields=fields)
    return DemoResult(out, len(df), float(t_rec[-1]), cell.time)


def _check_reference_mold(ref_meta: dict, s: _Setup, reference: Path) -> None:
    mold = ref_meta.get("mold") if isinstance(ref_meta, dict) else None
    if not isinstance(mold, dict) or "sha256" not in mold:
        raise DataError(
            "the reference names no mold (posedyn.meta.mold.sha256): make it "
            "with 'posedyn normals'",
            reference,
        )
    sha = file_sha256(s.mold_path)
    if mold.get("sha256") != sha:
        raise DataError(
            f"the reference was made from another mold ({mold.get('path')}, sha256 "
            f"{str(mold.get('sha256'))[:12]}…) than the pipeline's {s.mold_path} "
            f"(sha256 {sha[:12]}…)",
            reference,
        )
    pos = mold.get("position")
    if pos is not None and not np.allclose(pos, s.mold_cfg.position, atol=1e-9):
        raise DataError(
            f"the reference's mold was placed at {list(pos)}, the pipeline's [mold].position "
            f"is {list(s.mold_cfg.position)}",
            reference,
        )


#: What the wrench columns of demo 2 hold, by ``force_sensor``.
DEMO2_WRENCH = {
    "outer": "contact wrench F_e of eq. 7 in {E} about the tool tip (fz > 0 pressing)",
    "inner": "single-sensor wrench -S_in in {E} about the tool tip: F_e less the hand's "
    "wrench on the handle (a robot with only a flange sensor, the hand below it)",
}


@writes_outputs("output")
def record_demo2(
    pipeline_path: str | Path,
    reference: str | Path,
    output: str | Path,
    seed: int = 0,
    progress: bool | None = None,
    force_sensor: str = "outer",
) -> DemoResult:
    """Record demonstration 2 along ``reference`` (see the module docstring).

    ``force_sensor`` picks what the wrench columns hold: ``"outer"`` the contact wrench
    (S_out, the paper's two-sensor tool), ``"inner"`` the flange sensor S_in alone (the
    single-sensor case).

    Raises
    ------
    ConfigError
        Bad pipeline table.
    DataError
        Unusable reference (wrong kind, another mold) or mold STL.
    SimulationError
        The simulation left its valid range.
    """
    if force_sensor not in DEMO2_WRENCH:
        raise ConfigError(
            f"--force-sensor must be one of {', '.join(DEMO2_WRENCH)}, got {force_sensor!r}"
        )
    s = _setup(pipeline_path)
    cfg = section(s.pipeline, "demo2", Demo2Config)
    adm_p = section(s.pipeline, "control.admittance_b", Admittance1DParams)
    reference = Path(reference)
    ref = read_trajectory(reference, kinds=("reference",), min_rows=2)
    _check_reference_mold(ref.meta, s, reference)
    check_output_file(output, (pipeline_path, s.mold_path, reference))
    rt = ref.t - ref.t[0]
    rp = ref.positions
    rq = ref.quaternions
    rz = matrix_from_quat(rq)[:, :, 2]
    duration = float(rt[-1])
    check_planned_steps(
        cfg.settle_time + duration,
        s.cell_cfg.control_period,
        f"demo 2 (settle_time {cfg.settle_time:g} s + the reference's {duration:g} s)",
        s.pipeline.path,
    )

    def ref_at(t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        u = min(max(t, 0.0), duration)
        i = min(int(np.searchsorted(rt, u, side="right")) - 1, len(rt) - 2)
        a = (u - rt[i]) / (rt[i + 1] - rt[i])
        p = (1 - a) * rp[i] + a * rp[i + 1]
        q = _nlerp(rq[i], rq[i + 1], a)
        zz = (1 - a) * rz[i] + a * rz[i + 1]
        return p, q, zz / np.linalg.norm(zz)

    rng = np.random.default_rng(seed)
    cell, _ = cell_for_run(s.pipeline, s.cell_cfg, seed=seed, demo=True)
    tool = cell.tool
    dt = cell.control_period
    t_settle = cfg.settle_time
    times = np.arange(0.0, t_settle + duration + 2 * dt, dt)
    push_run = force_profile(
        cfg.force_knots, duration, times - t_settle, cfg.jitter, cfg.jitter_frequency, rng
    )
    ramp = np.clip(times / max(0.6 * t_settle, 1e-9), 0, 1)
    push = np.where(times < t_settle, ramp * push_run[np.searchsorted(times, t_settle)], push_run)
    script = PushScript(times, push)
    p0, q0, z0 = ref_at(0.0)
    try:
        cell.reset(p0 - cfg.start_gap * z0, q0)
    except SimulationError as exc:
        raise DataError(
            f"demo 2 starts at the reference's first pose, which the arm cannot take ({exc})",
            reference,
        ) from None
    cell.set_hand(Grip(s.operator, script))
    adm = Admittance1D(adm_p)
    n = int(round((t_settle + duration) / dt)) + 1
    rows = []
    with _progress(n, progress, "demo 2") as bar:
        for _k in range(n):
            st = cell.read()
            tr = st.t - t_settle
            p_r, q_r, z_r = ref_at(tr)
            f_axis = float(np.dot(inner_wrench(st, tool, "B")[:3], z_r))
            v = adm.update(f_axis, dt)
            if tr >= -1e-9:
                wrench = (
                    contact_wrench(st, tool)
                    if force_sensor == "outer"
                    else -inner_wrench(st, tool, "E")
                )
                rows.append((tr, st.position, st.quaternion, wrench, script.push(st.t)))
            # tangent-plane position and orientation from the reference; along the tool
            # axis the measured position plus the admittance step (the reference's own
            # position along that axis is not used: eq. 6 owns that direction)
            p_next, q_next, z_next = ref_at(tr + dt)
            along = float(np.dot(st.position - p_next, z_next)) + v * dt
            cell.command(p_next + along * z_next, q_next)
            bar.update()
    t = np.array([r[0] for r in rows])
    df = pose_frame(t, np.array([r[1] for r in rows]), np.array([r[2] for r in rows]))
    wr = np.array([r[3] for r in rows])
    for i, c in enumerate(("fx", "fy", "fz", "tx", "ty", "tz")):
        df[c] = wr[:, i]
    df["operator_force"] = np.array([r[4] for r in rows])
    meta = _meta(
        s,
        2,
        seed,
        {
            "demo2": asdict(cfg),
            "control": {"admittance_b": asdict(adm_p)},
            "reference_file": str(reference),
            "reference": ref.meta,
            "wrench": DEMO2_WRENCH[force_sensor],
            **({} if force_sensor == "outer" else {"force_sensor": "S_in (single sensor)"}),
        },
    )
    fields = {
        "operator_force": {
            "unit": "N",
            "frame": "E",
            "description": "the simulated hand's push along tool z",
        }
    }
    out = write_trajectory(output, df, kind="demo", meta=meta, wrench_frame="E", fields=fields)
    return DemoResult(out, len(df), float(t[-1] - t[0]), cell.time)
