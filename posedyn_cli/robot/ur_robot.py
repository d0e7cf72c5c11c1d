"""A UR e-series arm behind :class:`posedyn_cli.interfaces.robot.Robot`, through ur_rtde.

:class:`UrRobot` reads the robot's state each period from ``RTDEReceiveInterface`` (the TCP
pose, the TCP wrench, the TCP speed, the joints, the safety state) and streams the
controllers' tool-tip pose to ``RTDEControlInterface.servoL`` (``ServoSettings``). Its
:meth:`~UrRobot.command` is the period of the loop: it checks the command
(:class:`~posedyn_cli.robot.limits.SafetyLimits`), kicks the watchdog, sends the command and
waits out the period with ur_rtde's ``waitPeriod`` from the mark ``initPeriod`` set at the
period's start, so that the reading, the planner and the controllers of the next period
fall inside it.

**The period** ends when ur_rtde's ``waitPeriod`` has waited it out on the computer's
clock *and* the robot's clock (its RTDE timestamp) has advanced by a period
(:meth:`UrRobot._wait_robot_clock`): on a real controller the two clocks run together,
against an emulator that falls behind the wall clock the loop keeps the arm's time.

**Stops.** Every rule below ends the run with a :class:`RobotStopError` whose message is the
reason; the control loop (:func:`posedyn_cli.control.episode.run_episode`) records it as the
abort of the run, and the caller sends ``servoStop`` (:meth:`UrRobot.stop`):

* the robot reports a protective or an emergency stop, or ur_rtde's control script is no
  longer running on it;
* a lost connection: either interface reports it, a ur_rtde call raises, the robot's
  timestamp does not advance for ``stale_time`` s, or the external sensor's stream stops;
* a missed deadline: a period whose work (reading, planner, controllers, command) took
  longer than ``max_overrun`` control periods and longer than ``DEADLINE_FLOOR``
  (``waitPeriod`` can only wait, not catch up). The floor: a stall of 20 ms, one period of
  the paper's 50 Hz loop, leaves servoL's look-ahead (0.03–0.2 s) with its last target and
  the arm within a millimetre of its path at the task's speeds; a 2 ms loop in Python on a
  shared computer has stalls of that size (docs/real-robot.md, the timing table) that are
  not worth stopping the arm for;
* a planner exception (:class:`GuardedPlanner` hands it to :meth:`UrRobot.fail`);
* a limit of :class:`~posedyn_cli.robot.limits.SafetyLimits` before a command or after a
  reading.

With ``dry_run`` nothing is sent to the arm but the connection's reads: each command is
checked and logged (:attr:`UrRobot.dry_commands`) instead, the period still waited out, and
the run ends after ``dry_run_time`` s.

The watchdog (``setWatchdog``) is armed when streaming starts (:meth:`UrRobot.start`): if no
kick arrives for 1 / ``WATCHDOG_FREQUENCY`` s, ur_rtde's script stops the arm on its own.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from posedyn_cli.errors import SimulationError
from posedyn_cli.geometry.quaternion import rotvec_between
from posedyn_cli.interfaces.planner import Planner, PlannerStep
from posedyn_cli.interfaces.robot import RobotState, ToolGeometry
from posedyn_cli.robot.client import UrLink, call_with_timeout
from posedyn_cli.robot.frames import pose_from_ur, pose_to_ur, tcp_offset, wrench_at_sensor
from posedyn_cli.robot.limits import SafetyLimits
from posedyn_cli.robot.sensors import OuterSensor, SensorError

__all__ = [
    "WATCHDOG_FREQUENCY",
    "GuardedPlanner",
    "RobotStopError",
    "ServoSettings",
    "UrRobot",
]

#: The watchdog's minimum kick frequency, Hz (ur_rtde's default: 100 ms without a kick
#: stops the arm).
WATCHDOG_FREQUENCY = 10.0
#: A period's work shorter than this is never a missed deadline, s (see the module
#: docstring).
DEADLINE_FLOOR = 0.02
#: How long the controller may take to report a new TCP offset active, s.
TCP_SETTLE_TIMEOUT = 2.0
#: Then the state stream's frames after it (25 frames of 2 ms, beyond an RTDE latency), s.
TCP_SETTLE_FRAMES = 0.05
#: The deceleration of a stop, m/s² (ur_rtde's default of servoStop and stopL).
STOP_DECELERATION = 10.0
#: How long a stop command may block before it is left to the robot's watchdog, s.
STOP_TIMEOUT = 2.0


class RobotStopError(SimulationError):
    """The robot, the link or a safety rule ended the run; the message is the reason."""


@dataclass(frozen=True)
class ServoSettings:
    """How the pose is streamed.

    Attributes
    ----------
    mode : {"servoL", "speedL"}
        ``servoL``: the pose itself, the robot's servo follows it with its look-ahead;
        ``speedL``: the twist that reaches the pose in one period from the measured one.
    lookahead_time : float
        servoL's look-ahead, s (ur_rtde's range 0.03–0.2). The default, the shortest, is
        also ``[realism.servo]``'s: against ``posedyn ursim`` a look-ahead of 0.1 s (gain
        300) lagged the arm 4 mm behind its commands and made demo 2's admittance B (the
        paper's light 0.3 N·s/m) push the tool pad to its stop (docs/real-robot.md).
    gain : float
        servoL's proportional gain (100–2000; the default the stiffest).
    acceleration : float
        speedL's tool acceleration, m/s².
    """

    mode: str = "servoL"
    lookahead_time: float = 0.03
    gain: float = 2000.0
    acceleration: float = 1.0

    def __post_init__(self) -> None:
        if self.mode not in ("servoL", "speedL"):
            raise ValueError(f"mode must be 'servoL' or 'speedL', got {self.mode!r}")
        if not 0.03 <= self.lookahead_time <= 0.2:
            raise ValueError(f"lookahead_time must be in 0.03..0.2 s, got {self.lookahead_time}")
        if not 100 <= self.gain <= 2000:
            raise ValueError(f"gain must be in 100..2000, got {self.gain}")


@dataclass
class PeriodTiming:
    """Wall times of each period's parts, s (one entry per period)."""

    read: list[float] = field(default_factory=list)
    command: list[float] = field(default_factory=list)
    wait: list[float] = field(default_factory=list)
    work: list[float] = field(default_factory=list)
    overruns: int = 0

    def summary(self) -> dict[str, Any]:
        """Median, 95th and 99th percentile and maximum of each part, s."""
        out: dict[str, Any] = {"periods": len(self.command), "overruns": self.overruns}
        for name in ("read", "command", "wait", "work"):
            v = np.asarray(getattr(self, name), dtype=np.float64)
            if v.size:
                out[name] = {
                    "median_s": float(np.median(v)),
                    "p95_s": float(np.percentile(v, 95)),
                    "p99_s": float(np.percentile(v, 99)),
                    "max_s": float(v.max()),
                }
        return out


class UrRobot:
    """A UR arm over ur_rtde, with the safety rules of the module docstring.

    Parameters
    ----------
    link : UrLink
        The open interfaces (:func:`posedyn_cli.robot.client.connect`).
    tool : ToolGeometry
        The tool stack (the pipeline's ``[cell]`` offsets).
    period : float
        The control period, s.
    limits : SafetyLimits
    outer : OuterSensor or None
        S_out (None: the UR's own sensor, moved to {F}).
    servo : ServoSettings
    dry_run : bool
        Send no motion command (see the module docstring).
    dry_run_time : float
        How long a dry run logs commands, s.
    max_overrun : float
        A period's work longer than this many periods (and ``DEADLINE_FLOOR``) ends the run.
    stale_time : float or None
        The robot's timestamp may stand still this long, s (None: 10 periods, at least 0.1 s).
    """

    def __init__(
        self,
        link: UrLink,
        tool: ToolGeometry,
        period: float,
        limits: SafetyLimits,
        outer: OuterSensor | None = None,
        servo: ServoSettings | None = None,
        dry_run: bool = False,
        dry_run_time: float = 2.0,
        max_overrun: float = 3.0,
        stale_time: float | None = None,
    ) -> None:
        if not (math.isfinite(period) and period > 0):
            raise ValueError(f"period must be > 0 s, got {period}")
        if not max_overrun >= 1:
            raise ValueError(f"max_overrun must be >= 1 period, got {max_overrun}")
        self.link = link
        self.tool = tool
        self.control_period = float(period)
        self.limits = limits
        self.outer = outer
        self.servo = servo or ServoSettings()
        self.dry_run = dry_run
        self.dry_run_time = float(dry_run_time)
        self.max_overrun = float(max_overrun)
        self.stale_time = (
            max(0.1, 10 * self.control_period) if stale_time is None else float(stale_time)
        )
        self.timing = PeriodTiming()
        #: Motion commands sent (servoL or speedL calls).
        self.motion_commands = 0
        #: A dry run's commands: (robot time s, UR pose vector).
        self.dry_commands: list[tuple[float, list[float]]] = []
        #: The joints at each reading, rad.
        self.joints: list[list[float]] = []
        #: Why the run ended (the first reason), None while it runs.
        self.stop_reason: str | None = None
        self._pending: str | None = None
        self._mark: Any = None
        self._mark_wall = 0.0
        self._streaming = False
        self._started_wall = 0.0
        self._last_stamp = -math.inf
        self._stamp_wall = time.perf_counter()
        self._last: RobotState | None = None
        self._remark = False

    # -- set-up ---------------------------------------------------------------------

    def set_tool(self, payload: tuple[float, tuple[float, float, float]] | None = None) -> None:
        """Set the TCP to the tool tip (``setTcp``) and, if given, the payload (``setPayload``,
        kg and the centre of gravity in the flange frame, m); both are settings, not motion.

        Raises
        ------
        RobotStopError
            The controller refused either.
        """
        control = self.link.control
        tcp = tcp_offset(self.tool)
        if not self._call(lambda: control.setTcp(tcp), "setTcp"):
            raise RobotStopError("the controller refused setTcp")
        # the state stream carries the new TCP only a few RTDE frames later: wait for the
        # controller to report it active, then for the frames after it
        deadline = time.perf_counter() + TCP_SETTLE_TIMEOUT
        while time.perf_counter() < deadline:
            active = self._call(lambda: control.getTCPOffset(), "getTCPOffset")
            if np.allclose(np.asarray(active, dtype=np.float64), tcp, atol=1e-6):
                break
            time.sleep(0.01)
        else:
            raise RobotStopError(f"the controller did not take the TCP offset {tcp}")
        time.sleep(TCP_SETTLE_FRAMES)
        if payload is not None:
            mass, cog = payload
            if not self._call(lambda: control.setPayload(float(mass), list(cog)), "setPayload"):
                raise RobotStopError("the controller refused setPayload")

    def zero_sensors(self) -> None:
        """Zero the UR's sensor (``zeroFtSensor``) and tare an external S_out, with the
        tool in free space (before any contact)."""
        control = self.link.control
        if not self._call(lambda: control.zeroFtSensor(), "zeroFtSensor"):
            raise RobotStopError("the controller refused zeroFtSensor")
        tare = getattr(self.outer, "tare", None)
        if callable(tare):
            try:
                tare()
            except SensorError as exc:
                raise RobotStopError(f"lost connection: {exc}") from None
        self._stamp_wall = time.perf_counter()
        if self._streaming and not self.dry_run:
            # zeroFtSensor is a script command of its own: streaming resumes in a new mode
            self._streaming = False
            self._enter_mode()
            self._streaming = True
        self._remark = True

    def new_phase(self) -> None:
        """Start a new phase of streaming: clear the timings and the joints; the next
        reading marks a new period, so the set-up between two phases (building the
        controllers, zeroing the sensors) is not taken for a missed deadline."""
        self.timing = PeriodTiming()
        self.joints = []
        self._remark = True

    def start(self) -> None:
        """Arm the watchdog, enter the streaming mode and mark the first period (call right
        before streaming)."""
        control = self.link.control
        if not self.dry_run:
            self._call(lambda: control.setWatchdog(WATCHDOG_FREQUENCY), "setWatchdog")
            self._enter_mode()
        self._mark = self._call(lambda: control.initPeriod(), "initPeriod")
        self._mark_wall = time.perf_counter()
        self._started_wall = self._mark_wall
        self._streaming = True

    def _enter_mode(self) -> None:
        """One command that holds the pose the arm has (servoL to it, or speedL of zero).

        ur_rtde's first servo command after any other script command waits for the script
        to switch modes (~0.1 s against ``posedyn ursim``): that wait is no period's work.
        """
        control = self.link.control
        state = self.read()
        if self.servo.mode == "servoL":
            s, pose = self.servo, pose_to_ur(state.position, state.quaternion)
            self._call(
                lambda: control.servoL(
                    pose, 0.0, 0.0, self.control_period, s.lookahead_time, s.gain
                ),
                "servoL",
            )
        else:
            self._call(lambda: control.speedL([0.0] * 6, self.servo.acceleration, 0.0), "speedL")
        self.motion_commands += 1
        self._call(lambda: control.kickWatchdog(), "kickWatchdog")

    def fail(self, reason: str) -> None:
        """End the run at the next command with ``reason`` (a planner's exception)."""
        if self._pending is None:
            self._pending = reason

    # -- the Robot interface --------------------------------------------------------

    def read(self) -> RobotState:
        """The latest state, after the safety checks of a reading.

        Raises
        ------
        RobotStopError
            A stop, a lost connection or a limit (the module docstring).
        """
        tic = time.perf_counter()
        r = self.link.receive
        if self._remark and self._streaming:
            if not self.dry_run:
                self._call(lambda: self.link.control.kickWatchdog(), "kickWatchdog")
            self._mark = self._call(lambda: self.link.control.initPeriod(), "initPeriod")
            self._mark_wall = tic
            self._remark = False
        if not self._call(lambda: r.isConnected(), "isConnected"):
            self._stop_now(f"lost connection to {self.link.host} (RTDE receive)")
        if not self._call(lambda: self.link.control.isConnected(), "isConnected"):
            self._stop_now(f"lost connection to {self.link.host} (RTDE control)")
        if self._call(lambda: r.isEmergencyStopped(), "isEmergencyStopped"):
            self._stop_now("emergency stop on the robot")
        if self._call(lambda: r.isProtectiveStopped(), "isProtectiveStopped"):
            self._stop_now("protective stop on the robot")
        control = self.link.control
        if (
            self._streaming
            and not self.dry_run
            and not self._call(lambda: control.isProgramRunning(), "isProgramRunning")
        ):
            self._stop_now("ur_rtde's control script is no longer running on the robot")
        stamp = float(self._call(lambda: r.getTimestamp(), "getTimestamp"))
        pose = self._call(lambda: r.getActualTCPPose(), "getActualTCPPose")
        force = self._call(lambda: r.getActualTCPForce(), "getActualTCPForce")
        speed = self._call(lambda: r.getActualTCPSpeed(), "getActualTCPSpeed")
        joints = self._call(lambda: r.getActualQ(), "getActualQ")
        now = time.perf_counter()
        if stamp != self._last_stamp:
            self._last_stamp, self._stamp_wall = stamp, now
        elif now - self._stamp_wall > self.stale_time:
            self._stop_now(
                f"lost connection to {self.link.host}: no new robot state for "
                f"{now - self._stamp_wall:.3f} s (robot time {stamp:.3f} s)"
            )
        try:
            position, quaternion = pose_from_ur(pose)
        except ValueError as exc:
            self._stop_now(f"unusable TCP pose from the robot ({exc})")
        tool = self.tool
        inner = wrench_at_sensor(force, quaternion, tool.tip, tool.inner_sensor)
        if self.outer is None:
            outer = wrench_at_sensor(force, quaternion, tool.tip, tool.outer_sensor)
        else:
            try:
                outer = np.asarray(self.outer.read(), dtype=np.float64)
            except SensorError as exc:
                self._stop_now(f"lost connection: {exc}")
        reason = self.limits.check_reading(speed, inner, outer)
        if reason is not None:
            self._stop_now(reason)
        self.joints.append([float(v) for v in joints])
        state = RobotState(stamp, position, quaternion, inner, outer)
        self._last = state
        if self._streaming:
            self.timing.read.append(time.perf_counter() - tic)
        return state

    def command(self, position: np.ndarray, quaternion: np.ndarray) -> None:
        """Check and send the tip pose for this period, then wait the period out.

        Raises
        ------
        RobotStopError
            A pending failure, a limit, a refused command, a missed deadline or the end of
            a dry run (the module docstring). Nothing is sent then.
        """
        if not self._streaming:
            raise RuntimeError("UrRobot.start() must be called before streaming commands")
        tic = time.perf_counter()
        if self._pending is not None:
            self._stop_now(self._pending)
        last = self._last
        if last is None:
            raise RuntimeError("UrRobot.read() must be called before command()")
        reason = self.limits.check_command(position, quaternion, last.position, last.quaternion)
        if reason is not None:
            self._stop_now(reason)
        late = time.perf_counter() - self._mark_wall
        if late > max(self.max_overrun * self.control_period, DEADLINE_FLOOR):
            # the command of a period this late is not sent
            self._stop_now(
                f"missed deadline: a period's work took {1000 * late:.1f} ms, above "
                f"{self.max_overrun:g} x the {1000 * self.control_period:g} ms period "
                f"(and the {1000 * DEADLINE_FLOOR:g} ms floor)"
            )
        control = self.link.control
        pose = pose_to_ur(position, quaternion)
        if self.dry_run:
            self.dry_commands.append((last.t, pose))
        else:
            self._call(lambda: control.kickWatchdog(), "kickWatchdog")
            if self.servo.mode == "servoL":
                s = self.servo
                ok = self._call(
                    lambda: control.servoL(
                        pose, 0.0, 0.0, self.control_period, s.lookahead_time, s.gain
                    ),
                    "servoL",
                )
            else:
                dt = self.control_period
                v = (np.asarray(position, float) - last.position) / dt
                w = rotvec_between(np.asarray(quaternion, float), last.quaternion) / dt
                twist = [*v.tolist(), *np.asarray(w).tolist()]
                ok = self._call(
                    lambda: control.speedL(twist, self.servo.acceleration, 0.0), "speedL"
                )
            self.motion_commands += 1
            if ok is False:
                self._stop_now(f"the controller refused {self.servo.mode}")
        toc = time.perf_counter()
        self.timing.command.append(toc - tic)
        work = toc - self._mark_wall
        self.timing.work.append(work)
        if work > self.control_period:
            self.timing.overruns += 1
        self._call(lambda: control.waitPeriod(self._mark), "waitPeriod")
        self._wait_robot_clock(last.t)
        self.timing.wait.append(time.perf_counter() - toc)
        self._mark = self._call(lambda: control.initPeriod(), "initPeriod")
        self._mark_wall = time.perf_counter()
        if self.dry_run and self._mark_wall - self._started_wall >= self.dry_run_time:
            self._stop_now(
                f"dry run: {len(self.dry_commands)} commands over {self.dry_run_time:g} s "
                "checked and logged, none sent"
            )

    def _wait_robot_clock(self, t_read: float) -> None:
        """Hold the period's end until the robot's clock has advanced by a period since the
        reading ``t_read`` (less half an RTDE frame of 2 ms: its timestamps come in frames).

        A real controller's clock runs with the computer's, and this returns at once; an
        emulator that falls behind the wall clock (``posedyn ursim`` on a loaded
        computer) paces the loop to its own time, so the controllers' period is the arm's.
        A clock that stands still is left to the stale-state rule of :meth:`read`.
        """
        r = self.link.receive
        target = t_read + self.control_period - 0.001
        deadline = time.perf_counter() + self.stale_time
        while float(self._call(lambda: r.getTimestamp(), "getTimestamp")) < target:
            if time.perf_counter() > deadline:
                return
            time.sleep(0.0002)

    # -- stopping -------------------------------------------------------------------

    def stop(self, reason: str | None = None) -> None:
        """Bring the arm to rest (``servoStop`` or ``speedStop``); safe to call repeatedly
        and on a dead link (no stop is sent where the link or the program is gone: the
        controller holds the arm then; a stop that blocks is left after ``STOP_TIMEOUT``).
        ``reason`` is kept if no earlier one was."""
        if reason is not None and self.stop_reason is None:
            self.stop_reason = reason
        was = self._streaming
        self._streaming = False
        if self.dry_run or not was:
            return
        control = self.link.control
        try:
            alive = bool(control.isConnected()) and bool(control.isProgramRunning())
        except Exception:  # noqa: BLE001
            alive = False
        if not alive:  # a lost link or a stopped program: the controller holds the arm
            return
        if self.servo.mode == "servoL":
            call_with_timeout(lambda: control.servoStop(STOP_DECELERATION), STOP_TIMEOUT)
        else:
            call_with_timeout(lambda: control.speedStop(STOP_DECELERATION), STOP_TIMEOUT)

    def _stop_now(self, reason: str) -> None:
        if self.stop_reason is None:
            self.stop_reason = reason
        raise RobotStopError(reason)

    def _call(self, fn: Callable[[], Any], what: str) -> Any:
        """A ur_rtde call; its exception (a broken socket) becomes a lost connection."""
        try:
            return fn()
        except RobotStopError:
            raise
        except Exception as exc:  # noqa: BLE001  (ur_rtde raises RuntimeError and others)
            self._stop_now(f"lost connection to {self.link.host}: {what} failed ({exc})")


class GuardedPlanner:
    """A planner whose exceptions end the run on the robot instead of unwinding the loop.

    An exception in ``step`` or ``desired_force`` is handed to ``on_failure`` as a reason
    (the robot then refuses the next command, :meth:`UrRobot.fail`); the step returns the
    measured pose held still, which is never sent.
    """

    def __init__(self, planner: Planner, on_failure: Callable[[str], None]) -> None:
        self.inner = planner
        self.name = planner.name
        self._on_failure = on_failure
        self._index = 0.0
        self._t = 0.0

    @property
    def has_force(self) -> bool:
        """The wrapped planner's."""
        return self.inner.has_force

    def reset(self, position: np.ndarray, quaternion: np.ndarray) -> None:
        """Reset the wrapped planner."""
        self._t = 0.0
        self.inner.reset(position, quaternion)

    def step(self, position: np.ndarray, quaternion: np.ndarray, dt: float) -> PlannerStep:
        """The wrapped planner's step, or the measured pose held after an exception."""
        self._t += dt
        try:
            step = self.inner.step(position, quaternion, dt)
        except Exception as exc:  # noqa: BLE001  (any planner bug ends the run, named)
            self._on_failure(f"planner exception at t={self._t:.3f} s: {type(exc).__name__}: {exc}")
            return PlannerStep(
                np.zeros(3),
                np.zeros(3),
                np.array(position, float),
                np.array(quaternion, float),
                self._index,
                False,
            )
        self._index = float(step.demo_index)
        return step

    def desired_force(self, demo_index: float) -> float:
        """The wrapped planner's, 0 N after an exception."""
        try:
            return float(self.inner.desired_force(demo_index))
        except Exception as exc:  # noqa: BLE001
            self._on_failure(f"planner exception in desired_force: {type(exc).__name__}: {exc}")
            return 0.0
