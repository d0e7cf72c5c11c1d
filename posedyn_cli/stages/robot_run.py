"""``reproduce --robot``: the contact task on a UR arm over ur_rtde, into a run directory.

The same planner (:mod:`posedyn_cli.planners`), supervisor, admittance controllers and
safety limits as in the cell run the task (:func:`posedyn_cli.task.run_task`); the robot is a
:class:`~posedyn_cli.robot.ur_robot.UrRobot`, with no simulated operator: the scenario's
interactions, if it has any, are left to whoever holds the handle (a person, or the hand of
``posedyn ursim``), and only their time is added to the run's time limit. The steps:

1. read the files (pipeline, demo, model), build the planner and compile its kernels and the
   controllers' (no compile inside the periods);
2. connect (:func:`posedyn_cli.robot.client.connect`), set the TCP to the tool tip and the
   payload, read the arm (refused farther than ``MAX_APPROACH_DISTANCE`` from the
   approach pose); the plan is printed: where the tip is, the approach pose
   ``approach_height`` back from the start along the tool axis, the start;
3. a dry run stops here and streams ``dry_run_time`` s of the task's commands from where
   the arm stands, checked and logged, none sent; otherwise nothing moves until
   ``confirm`` (``--yes``, or the word typed at the prompt) agrees;
4. move to the approach pose, zero the sensors there (free space), then for a scenario that
   starts in contact move down the tool axis until the contact force reaches
   ``[supervisor] contact_force`` (the start), else to the start pose;
5. run the task; ``servoStop`` at its end, whatever ended it; a stop of the robot, a lost
   link, a missed deadline, a planner exception or a limit ends it as ``aborted`` with the
   reason (:mod:`posedyn_cli.robot.ur_robot`); Ctrl-C stops the arm, then the command ends
   as interrupted and writes nothing;
6. write the run directory as ``reproduce`` does (run.parquet, events.parquet,
   metrics.json, run.rrd; the joints drawn on the cell's UR5e), with the robot's facts
   (host, streaming, per-period timings, motion commands sent) under ``extra.robot``.
"""

from __future__ import annotations

import dataclasses
import json
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from posedyn_cli import planners
from posedyn_cli.control.kernels import warm_up as warm_up_kernels
from posedyn_cli.errors import ConfigError, DataError
from posedyn_cli.geometry.quaternion import rotation_matrix
from posedyn_cli.io.outputs import check_output_run_dir, writes_outputs
from posedyn_cli.io.trajectory import Trajectory, read_trajectory
from posedyn_cli.robot.client import UrLink, connect
from posedyn_cli.robot.limits import SafetyLimits, workspace_box
from posedyn_cli.robot.motion import move_to, touch_down
from posedyn_cli.robot.sensors import SensorError, SocketSensor, TaredSensor, parse_sensor_address
from posedyn_cli.robot.ur_robot import GuardedPlanner, RobotStopError, ServoSettings, UrRobot
from posedyn_cli.sim.arm_record import arm_model
from posedyn_cli.stages.demo_checks import check_demo_motion
from posedyn_cli.stages.pipeline_tables import load_checked_pipeline
from posedyn_cli.stages.reproduce import _mold_path, _run_files, _target, _write, check_request
from posedyn_cli.stages.reproduce_run import RunOutcome, RunRequest, load_run_planner
from posedyn_cli.task.contact_task import TaskPlan, TaskSettings, plan_task, run_task, task_strokes
from posedyn_cli.task.hand import make_hand
from posedyn_cli.task.scenario import start_pose
from posedyn_cli.task.setup import simulated_cell, task_settings_of

__all__ = ["MAX_APPROACH_DISTANCE", "RobotOptions", "RobotRunResult", "reproduce_on_robot"]

#: The farthest the tip may stand from the approach pose at connection, m: posedyn moves
#: the arm only near its task (the straight move there stays inside the workspace box).
MAX_APPROACH_DISTANCE = 0.3


@dataclass(frozen=True)
class RobotOptions:
    """How the robot is reached and what it may do.

    Attributes
    ----------
    host : str
        The UR controller's address (or ``posedyn ursim``'s).
    dry_run : bool
        Connect, read, check and log the commands; send none.
    outer_sensor : str or None
        ``HOST:PORT`` of an external S_out's stream (None: the UR's own sensor).
    servo : ServoSettings
        servoL or speedL and their parameters.
    workspace_margin : float
        The workspace box is the demo's positions, the start and approach poses and the
        arm's pose at connection, grown by this, m.
    max_overrun : float
        A period's work longer than this many periods ends the run.
    approach_height : float
        The approach pose lies this far back from the start along the tool axis, m.
    approach_speed : float
        Peak tip speed of the moves before the task, m/s.
    approach_angular_speed : float
        Peak turn rate of the moves before the task, rad/s.
    touch_speed : float
        Speed of the move onto the mold, m/s.
    dry_run_time : float
        How long a dry run logs the task's commands, s.
    payload : (float, (float, float, float)) or None
        The tool's mass (kg) and centre of gravity in the flange frame (m) for
        ``setPayload`` (None: as set on the robot).
    """

    host: str
    dry_run: bool = False
    outer_sensor: str | None = None
    servo: ServoSettings = field(default_factory=ServoSettings)
    workspace_margin: float = 0.05
    max_overrun: float = 3.0
    approach_height: float = 0.02
    approach_speed: float = 0.05
    approach_angular_speed: float = 0.3
    touch_speed: float = 0.01
    dry_run_time: float = 2.0
    payload: tuple[float, tuple[float, float, float]] | None = None

    def __post_init__(self) -> None:
        positive = {
            "workspace_margin": self.workspace_margin,
            "approach_height": self.approach_height,
            "approach_speed": self.approach_speed,
            "approach_angular_speed": self.approach_angular_speed,
            "touch_speed": self.touch_speed,
            "dry_run_time": self.dry_run_time,
        }
        for name, v in positive.items():
            if not (math.isfinite(v) and v > 0):
                raise ConfigError(f"--{name.replace('_', '-')} must be > 0, got {v}")
        if not self.max_overrun >= 1:
            raise ConfigError(f"--max-overrun must be >= 1 period, got {self.max_overrun}")


@dataclass
class RobotRunResult:
    """What :func:`reproduce_on_robot` did.

    Attributes
    ----------
    run_dir : Path or None
        The run directory (None for a dry run).
    metrics : dict
        Its ``metrics.json`` (a dry run: its summary).
    aborted : str or None
        ``"<dir>: <reason>"`` when the run ended aborted.
    kept : Path or None
        The previous run kept because this one ended aborted.
    lines : list of str
        What was planned and done, for the terminal.
    """

    run_dir: Path | None
    metrics: dict[str, Any]
    aborted: str | None
    kept: Path | None = None
    lines: list[str] = field(default_factory=list)


def _robot_plan(plan: TaskPlan, task: TaskSettings) -> TaskPlan:
    """The plan without a simulated hand: on the robot the operator is real (its time
    stays in the plan's time limit)."""
    hand, script = make_hand([], [], task.operator, 0.0)
    return dataclasses.replace(plan, specs=[], grab_times=[], hand=hand, script=script)


def _limits(
    task: TaskSettings,
    demo: Trajectory,
    points: list[np.ndarray],
    options: RobotOptions,
) -> SafetyLimits:
    rs = task.reproduce
    lo, hi = workspace_box(np.vstack([demo.positions, *points]), options.workspace_margin)
    return SafetyLimits(
        max_linear_speed=rs.reproduce.max_linear_speed,
        max_angular_speed=rs.reproduce.max_angular_speed,
        max_force=rs.supervisor.max_contact_force,
        lo=lo,
        hi=hi,
        lead_time=options.servo.lookahead_time + task.period,
    )


def _fmt(p: np.ndarray) -> str:
    return "[" + ", ".join(f"{v:.4f}" for v in p) + "]"


@writes_outputs("out")
def reproduce_on_robot(
    pipeline: Path,
    demo: Path,
    model: Path | None,
    planner: str,
    scenario: str,
    out: Path,
    options: RobotOptions,
    control_period: float | None = None,
    confirm: Callable[[str], bool] | None = None,
    command: str | None = None,
    allow_aborted: bool = False,
    say: Callable[[str], None] | None = None,
    link_factory: Callable[[str, float], UrLink] = connect,
) -> RobotRunResult:
    """Run the task on the robot and write the run directory (see the module docstring).

    Parameters
    ----------
    pipeline, demo, model, planner, scenario, out, control_period, command, allow_aborted
        As for :func:`posedyn_cli.stages.reproduce.reproduce`.
    options : RobotOptions
    confirm : callable, optional
        Asked with the plan before anything moves; the arm moves only if it returns True
        (None: nothing may move, only a dry run is possible).
    say : callable, optional
        Called with each line of the plan as it is known.
    link_factory : callable
        Opens the link to a host at a control period
        (:func:`~posedyn_cli.robot.client.connect`; a test's stand-in).

    Raises
    ------
    ConfigError, DataError
        Bad files or options, an output that may not be replaced, a robot that cannot be
        reached, or no confirmation. A stop during the run does not raise: the run is
        written, aborted, with its reason.
    """
    lines: list[str] = []

    def tell(line: str) -> None:
        lines.append(line)
        if say is not None:
            say(line)

    request = RunRequest(
        Path(pipeline),
        Path(demo),
        None if model is None else Path(model),
        planner,
        scenario,
        control_period=control_period,
    )
    check_request(request)
    pl = load_checked_pipeline(request.pipeline)
    task = task_settings_of(pl, scenario, control_period)
    trajectory = read_trajectory(request.demo, kinds=("demo", "trajectory"), min_rows=3)
    check_demo_motion(trajectory, request.demo)
    the_planner, planner_name = load_run_planner(request, trajectory, task.reproduce)
    task = dataclasses.replace(
        task, strokes=task_strokes(the_planner, trajectory, task.metrics, request.demo)
    )
    scripted = plan_task(task, trajectory, 0, False)
    plan = _robot_plan(scripted, task)
    inputs = (request.pipeline, request.demo, request.model, _mold_path(request.pipeline), None)
    _run_files(request.pipeline, request.demo, request.model, None)
    out = Path(out)
    if not options.dry_run:
        check_output_run_dir(out, inputs)
        if confirm is None:
            raise ConfigError(
                "--robot: nothing moves without --yes or a typed confirmation at the prompt "
                "(or --dry-run to connect, read and log without moving)"
            )
    start_p, start_q = start_pose(trajectory, task.reproduce.scenario)
    in_contact = task.reproduce.scenario.in_contact
    z_axis = rotation_matrix(start_q)[:, 2]
    approach_p = start_p - options.approach_height * z_axis
    # compile before any period is timed: the planner's step and the controllers' kernels
    the_planner.reset(start_p, start_q)
    the_planner.step(start_p, start_q, task.period)
    warm_up_kernels()
    cell, _ = simulated_cell(pl, task)  # the tool stack and the arm drawn in run.rrd
    arm, tool = arm_model(cell.model), cell.tool
    del cell

    link = link_factory(options.host, task.period)
    outer_sensor = None
    try:
        if options.outer_sensor is not None:
            host, port = parse_sensor_address(options.outer_sensor)
            try:
                outer_sensor = SocketSensor(host, port)
            except SensorError as exc:
                raise DataError(f"--outer-sensor: {exc}") from None
        robot = UrRobot(
            link,
            tool,
            task.period,
            _limits(task, trajectory, [start_p, approach_p], options),
            TaredSensor(outer_sensor) if outer_sensor is not None else None,
            options.servo,
            dry_run=options.dry_run,
            dry_run_time=options.dry_run_time,
            max_overrun=options.max_overrun,
        )
        try:
            robot.set_tool(options.payload)  # settings, not motion: a dry run reads the tip too
            here = robot.read()
        except RobotStopError as exc:
            raise DataError(f"--robot {options.host}: {exc}") from None
        # the arm's pose at connection is inside the box: a straight move from it to the
        # approach pose stays inside; a pose far away would make the box meaningless
        away = float(np.linalg.norm(approach_p - here.position))
        if away > MAX_APPROACH_DISTANCE:
            raise DataError(
                f"--robot {options.host}: the tip is {away:.3f} m from the approach pose "
                f"{_fmt(approach_p)} m, more than {MAX_APPROACH_DISTANCE:g} m: bring the arm "
                "near the task's start first (freedrive on the pendant)"
            )
        robot.limits = _limits(task, trajectory, [start_p, approach_p, here.position], options)
        _tell_plan(tell, robot, here.position, approach_p, start_p, in_contact, options, task)
        if scripted.specs:
            tell(
                f"the scenario's {len(scripted.specs)} interaction(s) are left to the "
                "operator at the robot: no simulated hand"
            )
        if options.dry_run:
            return _dry_run(robot, the_planner, trajectory, task, plan, tell, lines)
        if confirm is None or not confirm(
            "the arm will move to the approach pose, then run the task"
        ):
            raise ConfigError("--robot: not confirmed, the arm was not moved")
        try:
            _go_to_start(robot, task, options, approach_p, start_p, start_q, in_contact)
            robot.new_phase()
            result = run_task(
                robot,
                GuardedPlanner(the_planner, robot.fail),
                trajectory,
                task,
                plan,
                own_interaction_gains=planners.get(planner).own_interaction_gains,
                source=request.demo,
            )
        except RobotStopError as exc:  # before the task: nothing to write
            robot.stop(str(exc))
            raise DataError(
                f"--robot {options.host}: the move to the start stopped: {exc}"
            ) from None
        except BaseException:  # Ctrl-C, or a bug: the arm stops before anything unwinds
            robot.stop("interrupted")
            raise
        robot.stop(result.abort_reason)
        extra = {**result.facts, "robot": _robot_facts(robot, options, scripted)}
        outcome = RunOutcome(
            _with_robot_columns(result.run, robot, arm),
            result.events,
            result.metrics,
            planner_name,
            result.end_state,
            result.abort_reason,
            result.wall_time,
            arm,
            extra,
        )
        aborted = result.end_state == "aborted"
        target, kept = _target(out, aborted, allow_aborted, inputs)
        path = _write(target, request, outcome, command)
        metrics = json.loads((path / "metrics.json").read_text())
        tell(
            f"{robot.motion_commands} motion commands sent; ended {result.end_state}"
            + (f" ({result.abort_reason})" if result.abort_reason else "")
        )
        return RobotRunResult(
            path, metrics, f"{path}: {result.abort_reason}" if aborted else None, kept, lines
        )
    finally:
        link.close()
        if outer_sensor is not None:
            outer_sensor.close()


def _tell_plan(
    tell: Callable[[str], None],
    robot: UrRobot,
    here: np.ndarray,
    approach_p: np.ndarray,
    start_p: np.ndarray,
    in_contact: bool,
    options: RobotOptions,
    task: TaskSettings,
) -> None:
    lim = robot.limits
    away = 1000 * float(np.linalg.norm(approach_p - here))
    tell(
        f"robot {options.host}: tip at {_fmt(here)} m (TCP at the tip, {robot.tool.tip:g} m "
        "along the flange z)"
    )
    tell(
        f"plan: approach {_fmt(approach_p)} m ({away:.0f} mm away, at {options.approach_speed:g}"
        f" m/s), zero the sensors, "
        + (
            f"touch down at {options.touch_speed:g} m/s to "
            f"{task.reproduce.supervisor.contact_force:g} N"
            if in_contact
            else f"move to the start {_fmt(start_p)} m"
        )
        + f", run the task with {options.servo.mode} at {1000 * task.period:g} ms"
    )
    tell(
        f"limits: workspace x {lim.lo[0]:.3f}..{lim.hi[0]:.3f}, y {lim.lo[1]:.3f}..{lim.hi[1]:.3f}"
        f", z {lim.lo[2]:.3f}..{lim.hi[2]:.3f} m; speed {lim.max_linear_speed:g} m/s, "
        f"{lim.max_angular_speed:g} rad/s; force {lim.max_force:g} N; a period's work over "
        f"{options.max_overrun:g} x {1000 * task.period:g} ms ends the run"
    )


def _go_to_start(
    robot: UrRobot,
    task: TaskSettings,
    options: RobotOptions,
    approach_p: np.ndarray,
    start_p: np.ndarray,
    start_q: np.ndarray,
    in_contact: bool,
) -> None:
    """Approach, zero the sensors in free space, then down onto the mold or to the start."""
    robot.start()
    move_to(robot, approach_p, start_q, options.approach_speed, options.approach_angular_speed)
    robot.zero_sensors()
    if in_contact:
        touch_down(
            robot,
            approach_p,
            start_q,
            options.touch_speed,
            task.reproduce.supervisor.contact_force,
            2.0 * options.approach_height,
        )
    else:
        move_to(robot, start_p, start_q, options.approach_speed, options.approach_angular_speed)


def _dry_run(
    robot: UrRobot,
    planner: Any,
    demo: Trajectory,
    task: TaskSettings,
    plan: TaskPlan,
    tell: Callable[[str], None],
    lines: list[str],
) -> RobotRunResult:
    """Stream the task's commands from where the arm stands for ``dry_run_time`` s,
    checked and logged, none sent."""
    robot.start()
    robot.new_phase()
    result = run_task(robot, GuardedPlanner(planner, robot.fail), demo, task, plan)
    robot.stop(result.abort_reason)
    cmds = robot.dry_commands
    every = max(1, len(cmds) // 10)
    for i in range(0, len(cmds), every):
        t, pose = cmds[i]
        tell(f"  t {t:8.3f} s  would command {_fmt(np.asarray(pose))}")
    reason = result.abort_reason or ""
    breach = None if reason.startswith("dry run:") else reason or result.end_state
    tell(
        f"dry run: {len(cmds)} commands checked and logged, {robot.motion_commands} motion "
        "commands sent" + (f"; a limit would stop the run: {breach}" if breach else "")
    )
    summary = {
        "dry_run": True,
        "commands_logged": len(cmds),
        "motion_commands_sent": robot.motion_commands,
        "end": reason,
        "timing": robot.timing.summary(),
    }
    return RobotRunResult(None, summary, breach, None, lines)


def _robot_facts(robot: UrRobot, options: RobotOptions, scripted: TaskPlan) -> dict[str, Any]:
    return {
        "host": options.host,
        "servo": dataclasses.asdict(options.servo),
        "outer_sensor": options.outer_sensor or "the UR's own sensor (single sensor)",
        "motion_commands": robot.motion_commands,
        "stop_reason": robot.stop_reason or "",
        "max_overrun_periods": options.max_overrun,
        "operator_interactions_scripted": len(scripted.specs),
        "limits": {
            "workspace_lo_m": list(robot.limits.lo),
            "workspace_hi_m": list(robot.limits.hi),
            "max_linear_speed_m_s": robot.limits.max_linear_speed,
            "max_angular_speed_rad_s": robot.limits.max_angular_speed,
            "max_force_n": robot.limits.max_force,
        },
        "timing": robot.timing.summary(),
    }


#: Per-period timing columns of a robot run (s): the reading that made the row, the
#: command after it, the wait to the period's end, the period's work (reading to sent);
#: 0 on the last row, which no command follows.
TIMING_COLUMNS = ("robot_read_s", "robot_command_s", "robot_wait_s", "robot_work_s")


def _with_robot_columns(run_df: pd.DataFrame, robot: UrRobot, arm: Any) -> pd.DataFrame:
    """The run table with the joints (the arm's columns, the UR's six joints; a joint the
    cell has beyond them, the tip pad's, at 0) and the timing columns."""
    n = len(run_df)
    q = np.asarray(robot.joints[-n:], dtype=np.float64).reshape(n, -1)
    out = run_df.copy()
    for i, c in enumerate(arm.columns):
        out[c] = q[:, i] if i < q.shape[1] else 0.0
    t = robot.timing
    for name, values in zip(TIMING_COLUMNS, (t.read, t.command, t.wait, t.work), strict=True):
        v = np.zeros(n)  # the last row has no command after it: 0 s
        tail = np.asarray(values[-n:], dtype=np.float64)
        v[: len(tail)] = tail
        out[name] = v
    return out
