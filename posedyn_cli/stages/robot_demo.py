"""``demo-record --robot``: the two kinesthetic demonstrations on a UR arm (paper §2.1).

The same controllers as the simulated ``demo-record`` (:mod:`posedyn_cli.stages.demo_record`)
and the same Parquet contract (docs/file-contracts.md), with a person (or the hand of
``posedyn ursim``) as the operator and :class:`~posedyn_cli.robot.ur_robot.UrRobot` as the
arm. One demonstration per call:

* **demo 1** under admittance A (eqs. 1–3, ``[control.admittance_a]``), driven by S_in
  moved to the tool tip in {B} axes, as in the paper: the arm follows the hand for
  ``duration`` s from where it stands. This rather than the robot's own teach mode
  (``teachMode``): the paper's demo is admittance A, whose mass and damping set how the
  tool feels and that the interaction controller reuses; under teach mode the controller
  moves the arm by itself and posedyn could neither check a workspace or speed limit nor
  stop the arm on a rule of its own. Columns: the tip pose, the S_in wrench (frame
  ``S_in``, about its origin) and ``contact_fz`` (F_e,z of eq. 7 from S_out, N).
* **demo 2** along the reference from ``posedyn normals``: the pose follows the reference
  in the tangent plane and in orientation, admittance B (eq. 6, ``[control.admittance_b]``)
  along the reference's tool axis follows the S_in force along it; the operator pushes.
  The arm moves to ``[demo2] start_gap`` above the first pose (through an approach
  ``approach_height`` back along the first tool axis, unless it stands there already),
  the sensors are zeroed there in free space, and the reference waits ``[demo2]
  settle_time`` s for the push to land the tool. Columns:
  the tip pose and the contact wrench F_e in {E} (from S_out; with the UR's own sensor
  alone, what that one sensor reads, as ``demo-record --force-sensor inner`` writes it).

Both are sampled every control period, by default 2 ms: the RTDE rate of an e-series, so
the demos are recorded at 500 Hz (``fit`` thins a long demo, ``FitSettings.max_samples``).
``source = "robot"`` and the robot's facts are in the metadata. The stop rules, limits and
the confirmation are those of ``reproduce --robot`` (:mod:`posedyn_cli.stages.robot_run`);
a stop writes nothing and ends the command with its reason.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from posedyn_cli.config import section
from posedyn_cli.control.admittance import (
    Admittance1D,
    Admittance1DParams,
    Admittance6D,
    AdmittanceParams,
)
from posedyn_cli.control.kernels import warm_up as warm_up_kernels
from posedyn_cli.control.sensing import contact_wrench, inner_wrench
from posedyn_cli.control.supervisor import SupervisorParams
from posedyn_cli.errors import ConfigError, DataError
from posedyn_cli.geometry.quaternion import angular_distance, matrix_from_quat
from posedyn_cli.interfaces.planner import MAX_STEPS, steps_for
from posedyn_cli.io.outputs import check_output_file, writes_outputs
from posedyn_cli.io.trajectory import pose_frame, read_trajectory, write_trajectory
from posedyn_cli.robot.client import UrLink, connect
from posedyn_cli.robot.limits import SafetyLimits, workspace_box
from posedyn_cli.robot.motion import move_to
from posedyn_cli.robot.sensors import SensorError, SocketSensor, TaredSensor, parse_sensor_address
from posedyn_cli.robot.ur_robot import RobotStopError, UrRobot
from posedyn_cli.sim.config import Demo2Config
from posedyn_cli.stages.demo_record import (
    DEMO2_WRENCH,
    DemoResult,
    _check_reference_mold,
    _meta,
    _nlerp,
    _rotvec_step,
    _setup,
)
from posedyn_cli.stages.robot_run import RobotOptions
from posedyn_cli.task.config import ReproduceConfig

__all__ = ["DEMO_PERIOD", "record_demo_on_robot"]

#: The default sample and control period of a demonstration on the robot, s (500 Hz).
DEMO_PERIOD = 0.002
#: Demo 2 starts where the arm stands when it is this close to the start, m and rad;
#: else it approaches from ``approach_height`` back along the tool axis first.
START_TOLERANCE = 0.005
START_TURN_TOLERANCE = 0.05


@dataclass
class _Session:
    robot: UrRobot
    outer: SocketSensor | None


def _limits(
    pipeline: Any, points: np.ndarray, period: float, options: RobotOptions
) -> SafetyLimits:
    # the speed and force limits of the pipeline's runs apply to its demonstrations
    rc = section(pipeline, "reproduce", ReproduceConfig)
    sp = section(pipeline, "supervisor", SupervisorParams)
    lo, hi = workspace_box(points, options.workspace_margin)
    return SafetyLimits(
        max_linear_speed=rc.max_linear_speed,
        max_angular_speed=rc.max_angular_speed,
        max_force=sp.max_contact_force,
        lo=lo,
        hi=hi,
        lead_time=options.servo.lookahead_time + period,
    )


@writes_outputs("output")
def record_demo_on_robot(
    pipeline_path: str | Path,
    demo: int,
    output: str | Path,
    options: RobotOptions,
    reference: str | Path | None = None,
    duration: float | None = None,
    period: float = DEMO_PERIOD,
    confirm: Callable[[str], bool] | None = None,
    say: Callable[[str], None] | None = None,
    link_factory: Callable[[str, float], UrLink] = connect,
) -> DemoResult:
    """Record demonstration 1 or 2 on the robot (see the module docstring).

    Parameters
    ----------
    pipeline_path : path-like
        The pipeline ([mold], [cell] tool offsets, [control.admittance_a/b], [demo2]).
    demo : {1, 2}
    output : path-like
        The demo Parquet, written atomically.
    options : RobotOptions
        The robot and its limits (``dry_run``: connect, read and log, no motion).
    reference : path-like, optional
        Demo 2's reference (``posedyn normals``).
    duration : float, optional
        Demo 1's length, s.
    period : float
        The control and sample period, s.
    confirm, say, link_factory
        As for :func:`posedyn_cli.stages.robot_run.reproduce_on_robot`.

    Raises
    ------
    ConfigError, DataError
        Bad files or options, an unreachable robot, no confirmation, or a stop during the
        demonstration (its reason; nothing is written).
    """
    if demo not in (1, 2):
        raise ConfigError(f"--stage must be 1 or 2, got {demo}")
    if not (math.isfinite(period) and 0 < period <= 0.1):
        raise ConfigError(f"--control-period must be in (0, 0.1] s, got {period}")
    s = _setup(pipeline_path)
    tool = s.cell_cfg.tool
    tell = say or (lambda line: None)
    ref = None
    if demo == 1:
        if reference is not None:
            raise ConfigError("--reference is for --stage 2 only")
        if duration is None or not (math.isfinite(duration) and duration > 0):
            raise ConfigError("--stage 1 --robot needs --duration S (> 0): how long to record")
        total = float(duration)
        fld = s.field
        h = fld.heights
        points = np.array(
            [[fld.x[0], fld.y[0], float(h.min())], [fld.x[-1], fld.y[-1], float(h.max()) + 0.1]]
        )
        inputs: tuple[Any, ...] = (pipeline_path, s.mold_path)
    else:
        if reference is None:
            raise ConfigError("--stage 2 needs --reference (from `posedyn normals`)")
        if duration is not None:
            raise ConfigError("--duration is for --stage 1: demo 2 lasts as long as its reference")
        reference = Path(reference)
        ref = read_trajectory(reference, kinds=("reference",), min_rows=2)
        _check_reference_mold(ref.meta, s, reference)
        cfg2 = section(s.pipeline, "demo2", Demo2Config)
        total = cfg2.settle_time + float(ref.t[-1] - ref.t[0])
        z0 = matrix_from_quat(ref.quaternions[0])[:, 2]
        points = np.vstack([ref.positions, ref.positions[0] - options.approach_height * z0])
        inputs = (pipeline_path, s.mold_path, reference)
    if steps_for(total, period) > MAX_STEPS:
        raise ConfigError(
            f"demo {demo} of {total:g} s at {period:g} s is above {MAX_STEPS:,} periods"
        )
    if not options.dry_run:
        check_output_file(output, inputs)
        if confirm is None:
            raise ConfigError(
                "--robot: nothing moves without --yes or a typed confirmation at the prompt "
                "(or --dry-run to connect, read and log without moving)"
            )
    warm_up_kernels()
    link = link_factory(options.host, period)
    session = None
    try:
        session = _open(link, tool, period, s.pipeline, points, options)
        robot = session.robot
        here = robot.read()
        robot.limits = _limits(s.pipeline, np.vstack([points, here.position]), period, options)
        lim = robot.limits
        tell(f"robot {options.host}: tip at {np.round(here.position, 4).tolist()} m")
        tell(
            f"demo {demo}: {total:g} s at {1000 * period:g} ms; workspace x "
            f"{lim.lo[0]:.3f}..{lim.hi[0]:.3f}, y {lim.lo[1]:.3f}..{lim.hi[1]:.3f}, z "
            f"{lim.lo[2]:.3f}..{lim.hi[2]:.3f} m; speed {lim.max_linear_speed:g} m/s; force "
            f"{lim.max_force:g} N"
        )
        if options.dry_run:
            robot.start()
            n = min(int(round(options.dry_run_time / period)), 100_000)
            for _ in range(n):
                st = robot.read()
                robot.command(st.position, st.quaternion)
            robot.stop()
            tell(
                f"dry run: {len(robot.dry_commands)} commands checked and logged, "
                f"{robot.motion_commands} motion commands sent"
            )
            return DemoResult(Path(output), 0, 0.0, 0.0)
        if confirm is None or not confirm(
            f"demo {demo}: the arm will move under admittance {'A' if demo == 1 else 'B'}"
        ):
            raise ConfigError("--robot: not confirmed, the arm was not moved")
        try:
            if demo == 1:
                rows = _demo1(robot, s, total, tell)
            else:
                assert ref is not None
                rows = _demo2(robot, s, ref, options, tell)
        except RobotStopError as exc:
            robot.stop(str(exc))
            raise DataError(f"--robot {options.host}: demo {demo} stopped: {exc}") from None
        except BaseException:
            robot.stop("interrupted")
            raise
        robot.stop()
        facts = {
            "host": options.host,
            "servo": asdict(options.servo),
            "motion_commands": robot.motion_commands,
            "outer_sensor": options.outer_sensor or "the UR's own sensor (single sensor)",
            "timing": robot.timing.summary(),
        }
        return _write(output, demo, s, rows, ref, reference, options, period, facts)
    finally:
        link.close()
        if session is not None and session.outer is not None:
            session.outer.close()


def _open(
    link: UrLink, tool: Any, period: float, pipeline: Any, points: np.ndarray, options: RobotOptions
) -> _Session:
    outer = None
    if options.outer_sensor is not None:
        host, port = parse_sensor_address(options.outer_sensor)
        try:
            outer = SocketSensor(host, port)
        except SensorError as exc:
            raise DataError(f"--outer-sensor: {exc}") from None
    robot = UrRobot(
        link,
        tool,
        period,
        _limits(pipeline, points, period, options),
        TaredSensor(outer) if outer is not None else None,
        options.servo,
        dry_run=options.dry_run,
        dry_run_time=math.inf,
        max_overrun=options.max_overrun,
    )
    try:
        robot.set_tool(options.payload)  # settings, not motion: a dry run reads the tip too
    except RobotStopError as exc:
        raise DataError(f"--robot {options.host}: {exc}") from None
    return _Session(robot, outer)


def _demo1(robot: UrRobot, s: Any, total: float, tell: Callable[[str], None]) -> list[tuple]:
    """Admittance A on S_in for ``total`` s from where the arm stands."""
    adm = Admittance6D(section(s.pipeline, "control.admittance_a", AdmittanceParams))
    dt = robot.control_period
    st = robot.read()
    # one throw-away update compiles what the periods call, outside them
    adm.update(inner_wrench(st, robot.tool, "B"), dt)
    contact_wrench(st, robot.tool)
    adm.reset()
    tell("hands off the tool: zeroing the sensors")
    robot.start()
    st = robot.read()
    robot.command(st.position, st.quaternion)
    robot.zero_sensors()
    robot.new_phase()
    tell("demo 1: guide the tool")
    rows: list[tuple] = []
    st = robot.read()
    t0 = st.t
    for _ in range(int(math.ceil(total / dt))):
        v = adm.update(inner_wrench(st, robot.tool, "B"), dt)
        rows.append(
            (
                st.t - t0,
                st.position,
                st.quaternion,
                st.wrench_inner,
                contact_wrench(st, robot.tool)[2],
            )
        )
        robot.command(st.position + v[:3] * dt, _rotvec_step(st.quaternion, v[3:], dt))
        st = robot.read()
    return rows


def _demo2(
    robot: UrRobot, s: Any, ref: Any, options: RobotOptions, tell: Callable[[str], None]
) -> list[tuple]:
    """The reference, admittance B along its tool axis (see the module docstring)."""
    cfg = section(s.pipeline, "demo2", Demo2Config)
    adm = Admittance1D(section(s.pipeline, "control.admittance_b", Admittance1DParams))
    rt = ref.t - ref.t[0]
    rp, rq = ref.positions, ref.quaternions
    rz = matrix_from_quat(rq)[:, :, 2]
    span = float(rt[-1])

    def ref_at(t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        u = min(max(t, 0.0), span)
        i = min(int(np.searchsorted(rt, u, side="right")) - 1, len(rt) - 2)
        a = (u - rt[i]) / (rt[i + 1] - rt[i])
        zz = (1 - a) * rz[i] + a * rz[i + 1]
        return (1 - a) * rp[i] + a * rp[i + 1], _nlerp(rq[i], rq[i + 1], a), zz / np.linalg.norm(zz)

    p0, q0, z0 = ref_at(0.0)
    st = robot.read()  # one throw-away update compiles what the periods call
    adm.update(float(np.dot(inner_wrench(st, robot.tool, "B")[:3], z0)), robot.control_period)
    contact_wrench(st, robot.tool)
    adm.reset()
    speed, turn = options.approach_speed, options.approach_angular_speed
    gap_p = p0 - cfg.start_gap * z0
    robot.start()
    if (
        float(np.linalg.norm(st.position - gap_p)) > START_TOLERANCE
        or float(angular_distance(st.quaternion, q0)) > START_TURN_TOLERANCE
    ):
        move_to(robot, p0 - options.approach_height * z0, q0, speed, turn)
        move_to(robot, gap_p, q0, speed, turn)
    # zeroed in free space, start_gap above the first pose, right before the push lands it
    tell("hands off the tool: zeroing the sensors")
    robot.zero_sensors()
    robot.new_phase()
    tell(f"demo 2: push the tool onto the mold ({cfg.settle_time:g} s), then along the reference")
    dt = robot.control_period
    rows: list[tuple] = []
    st = robot.read()
    t0 = st.t + cfg.settle_time
    for _ in range(int(round((cfg.settle_time + span) / dt)) + 1):
        tr = st.t - t0
        _, _, z_r = ref_at(tr)
        v = adm.update(float(np.dot(inner_wrench(st, robot.tool, "B")[:3], z_r)), dt)
        if tr >= -1e-9:
            rows.append((tr, st.position, st.quaternion, contact_wrench(st, robot.tool)))
        p_next, q_next, z_next = ref_at(tr + dt)
        along = float(np.dot(st.position - p_next, z_next)) + v * dt
        robot.command(p_next + along * z_next, q_next)
        st = robot.read()
    return rows


def _write(
    output: str | Path,
    demo: int,
    s: Any,
    rows: list[tuple],
    ref: Any,
    reference: Any,
    options: RobotOptions,
    period: float,
    facts: dict[str, Any],
) -> DemoResult:
    if len(rows) < 3:
        raise DataError(f"demo {demo} recorded {len(rows)} samples, too few to write")
    t = np.array([r[0] for r in rows])
    t = t - t[0]
    df = pose_frame(t, np.array([r[1] for r in rows]), np.array([r[2] for r in rows]))
    wr = np.array([r[3] for r in rows])
    for i, c in enumerate(("fx", "fy", "fz", "tx", "ty", "tz")):
        df[c] = wr[:, i]
    meta = _meta(s, demo, 0, {})
    single = options.outer_sensor is None
    meta.update(
        source="robot",
        stage=f"demo-record --stage {demo} --robot",
        robot=f"UR e-series at {options.host} (ur_rtde)",
        sample_period=period,
        robot_facts=facts,
    )
    meta.pop("seed", None)
    fields: dict[str, dict[str, str]] = {}
    if demo == 1:
        df["contact_fz"] = np.array([r[4] for r in rows])
        adm = section(s.pipeline, "control.admittance_a", AdmittanceParams)
        meta.update(
            control={"admittance_a": asdict(adm)},
            wrench="S_in reading: external wrench on handle + tool in the S_in frame about "
            "its origin, gravity-compensated (operator + contact)",
        )
        fields["contact_fz"] = {
            "unit": "N",
            "frame": "E",
            "description": "F_e,z of eq. 7 (> 0 pressing), from S_out"
            + (" (the UR's own sensor: operator + contact)" if single else ""),
        }
        out = write_trajectory(
            output, df, kind="demo", meta=meta, wrench_frame="S_in", fields=fields
        )
    else:
        cfg = section(s.pipeline, "demo2", Demo2Config)
        adm_b = section(s.pipeline, "control.admittance_b", Admittance1DParams)
        meta.update(
            demo2=asdict(cfg),
            control={"admittance_b": asdict(adm_b)},
            reference_file=str(reference),
            reference=ref.meta,
            wrench=DEMO2_WRENCH["inner" if single else "outer"],
            **({"force_sensor": "S_in (single sensor)"} if single else {}),
        )
        out = write_trajectory(output, df, kind="demo", meta=meta, wrench_frame="E", fields=fields)
    return DemoResult(out, len(df), float(t[-1]), float(t[-1]))
