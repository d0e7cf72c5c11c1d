"""ur_rtde's control script, emulated natively: its command ids and register handshake.

ur_rtde (1.6.x) uploads one URScript program, ``rtde_control`` (its
``scripts/rtde_control.script``), to the controller's script port and then talks to it
only through RTDE registers. The emulator cannot run URScript; it recognises that program
(:func:`is_control_script`) and runs this class in its place, once per controller period,
doing what the script's main loop does:

* read the command id from ``input_int_register_0`` (plus the script's register offset,
  0 or 24 with ur_rtde's upper-range flag) and its parameters from the input int and
  double registers;
* ``output_int_register_0`` is the handshake: ``1`` ready for a command, ``2`` done with
  it. A *real-time* command (servoL, speedL, servoJ, speedJ, forceMode and a few
  queries, :data:`REALTIME`) is processed and the script signals ready at once; any
  other is processed once, signals done when finished (a synchronous move: when the
  move ends), and the script signals ready again only after the client has cleared the
  command register (``NO_CMD``, 0);
* ``output_int_register_2`` is the asynchronous-operation progress word;
* ``STOP_SCRIPT`` (255) ends the program.

Sources: ur_rtde's ``include/ur_rtde/rtde.h`` (``RobotCommand::Type``, the ids below) and
the control script embedded in ur_rtde 1.6.5's ``librtde.so`` (which ids are real-time,
which registers each command reads and writes).
"""

from __future__ import annotations

import re
from collections.abc import Callable
from enum import IntEnum

import numpy as np

from posedyn_cli.ursim.arm import Arm, Mode
from posedyn_cli.ursim.controller import ControllerState, log


class Cmd(IntEnum):
    """ur_rtde's command ids (``RTDE::RobotCommand::Type``)."""

    NO_CMD = 0
    MOVEJ = 1
    MOVEJ_IK = 2
    MOVEL = 3
    MOVEL_FK = 4
    FORCE_MODE = 6
    FORCE_MODE_STOP = 7
    ZERO_FT_SENSOR = 8
    SPEEDJ = 9
    SPEEDL = 10
    SERVOJ = 11
    SERVOC = 12
    SPEED_STOP = 15
    SERVO_STOP = 16
    SET_PAYLOAD = 17
    TEACH_MODE = 18
    END_TEACH_MODE = 19
    FORCE_MODE_SET_DAMPING = 20
    FORCE_MODE_SET_GAIN_SCALING = 21
    SERVOL = 24
    SET_TCP = 29
    PROTECTIVE_STOP = 31
    STOPL = 33
    STOPJ = 34
    SET_WATCHDOG = 35
    GET_TCP_OFFSET = 40
    GET_FORWARD_KINEMATICS_DEFAULT = 43
    IS_STEADY = 47
    GET_ACTUAL_TOOL_FLANGE_POSE = 58
    STOP_SCRIPT = 255


#: The ids the 1.6.5 script handles as real-time commands (signal ready, not done).
REALTIME = frozenset({24, 11, 9, 10, 6, 25, 26, 27, 38, 58, 66, 67, 68, 69, 70, 71})

#: The motion commands the emulator counts (a ``--dry-run`` client must send none).
MOTION = frozenset(
    {Cmd.MOVEJ, Cmd.MOVEJ_IK, Cmd.MOVEL, Cmd.MOVEL_FK, Cmd.SPEEDJ, Cmd.SPEEDL, Cmd.SERVOJ,
     Cmd.SERVOC, Cmd.SERVOL, Cmd.TEACH_MODE, Cmd.FORCE_MODE}
)  # fmt: skip

READY = 1
DONE = 2

#: Default deceleration of the stops that take none, m/s² (ur_rtde's stopL default).
DEFAULT_DECELERATION = 10.0


def is_control_script(program: str) -> bool:
    """Whether a program received on a script port is ur_rtde's control script."""
    return "def rtde_control():" in program and "RTDE Control Script" in program


def register_offset(program: str) -> int:
    """The script's register offset (0, or 24 for ur_rtde's upper range)."""
    m = re.search(r"global\s+reg_offset_int\s*=\s*(\d+)", program)
    return int(m.group(1)) if m else 0


def command_name(cmd: int) -> str:
    """The id's name (``SERVOL``) or ``#id`` for an id this module does not name."""
    try:
        return Cmd(cmd).name
    except ValueError:
        return f"#{cmd}"


class ControlScript:
    """The running ``rtde_control`` program (see the module docstring).

    Parameters
    ----------
    state : ControllerState
        Registers and modes.
    arm : Arm
        What the commands move.
    offset : int
        The register offset.
    on_watchdog : callable
        ``setWatchdog(min_frequency)``: arms the controller's watchdog on
        ``input_int_register_0``.
    on_protective_stop : callable
        ``triggerProtectiveStop()``: the controller's protective stop, with its reason.

    unsupported : set of str
        Collects the names of the commands received that the emulator does not emulate
        (each is acknowledged as the script would, and logged once).
    """

    def __init__(
        self,
        state: ControllerState,
        arm: Arm,
        offset: int,
        on_watchdog: Callable[[float], None],
        on_protective_stop: Callable[[str], None],
        unsupported: set[str],
    ) -> None:
        self.state = state
        self.arm = arm
        self.offset = offset
        self.on_watchdog = on_watchdog
        self.on_protective_stop = on_protective_stop
        self.unsupported = unsupported
        self.executing = False
        self._pending: int | None = None  # a synchronous command waiting for its motion
        self._async_count = 0
        self._async_op = 0
        self._async_running = False
        self._signal(READY)

    # ------------------------------------------------------------------ registers
    def _int(self, i: int) -> int:
        return self.state.registers.in_int[i + self.offset]

    def _double(self, i: int) -> float:
        return self.state.registers.in_double[i + self.offset]

    def _doubles(self, i: int, n: int = 6) -> np.ndarray:
        d = self.state.registers.in_double
        return np.array(d[i + self.offset : i + self.offset + n], dtype=np.float64)

    def _write_int(self, i: int, value: int) -> None:
        self.state.registers.out_int[i + self.offset] = int(value)

    def _write_doubles(self, i: int, values: list[float]) -> None:
        for k, v in enumerate(values):
            self.state.registers.out_double[i + k + self.offset] = float(v)

    def _signal(self, value: int) -> None:
        self._write_int(0, value)

    def _progress(self, value: int) -> None:
        """The async progress word: change count in bits 16-22, operation id in bits
        24-30, bit 15 set and the progress in bits 0-14 while an operation runs."""
        self._async_count = (self._async_count + 1) % 128
        if value == 0:
            self._async_op = (self._async_op + 1) % 128
        word = self._async_count * 65536 + self._async_op * 16777216
        if value >= 0:
            word += min(value, 32767) + 32768
        self._write_int(2, word)

    # ------------------------------------------------------------------ the main loop
    def cycle(self) -> bool:
        """One period of the script's main loop; False when the program has ended."""
        if self._async_running and not self.arm.moving:
            self._async_running = False
            self._progress(-1)
        if self._pending is not None:
            if self.arm.moving:
                return True
            self._pending = None
            self._signal(DONE)
            return True
        cmd = self._int(0)
        if cmd in REALTIME:
            keep = self._process(cmd)
            self._signal(READY)
            return keep
        if cmd == Cmd.NO_CMD:
            self.executing = False
            self._signal(READY)
            return True
        if self.executing:
            return True
        self.executing = True
        return self._process(cmd)

    def _done_now(self) -> None:
        self._signal(DONE)

    def _process(self, cmd: int) -> bool:
        arm = self.arm
        if cmd == Cmd.SERVOL:
            arm.servo(self._doubles(0), self._double(9), self._double(10))
        elif cmd == Cmd.SPEEDL:
            arm.speed(self._doubles(0), self._double(6))
        elif cmd == Cmd.MOVEL:
            arm.move(self._doubles(0), self._double(6), self._double(7))
            if self._int(1) == 1:  # asynchronous: progress in register 2, done at once
                self._async_running = True
                self._progress(0)
                self._done_now()
            else:
                self._pending = cmd
        elif cmd in (Cmd.STOPL, Cmd.STOPJ):
            a = self._double(0)
            arm.stop(a if a > 0 else DEFAULT_DECELERATION)
            if self._int(1) == 1 or not arm.moving:
                self._done_now()
            else:
                self._pending = cmd
        elif cmd in (Cmd.SPEED_STOP, Cmd.SERVO_STOP):
            a = self._double(0)
            if arm.mode in (Mode.SPEED, Mode.SERVO):
                arm.stop(a if a > 0 else DEFAULT_DECELERATION)
            self._done_now()
        elif cmd == Cmd.ZERO_FT_SENSOR:
            arm.zero_ft()
            self._done_now()
        elif cmd == Cmd.SET_PAYLOAD:
            self.state.payload = self._double(0)
            cog = [self._double(1), self._double(2), self._double(3)]
            if any(cog):
                self.state.payload_cog = cog
            self._done_now()
        elif cmd == Cmd.TEACH_MODE:
            arm.teach(True)
            self._done_now()
        elif cmd == Cmd.END_TEACH_MODE:
            arm.teach(False)
            self._done_now()
        elif cmd == Cmd.SET_TCP:
            arm.set_tcp(self._doubles(0))
            self._done_now()
        elif cmd == Cmd.SET_WATCHDOG:
            self.on_watchdog(self._double(0))
            self._done_now()
        elif cmd == Cmd.PROTECTIVE_STOP:
            self.on_protective_stop("triggerProtectiveStop()")
            return False
        elif cmd == Cmd.GET_TCP_OFFSET:
            self._write_doubles(0, [float(x) for x in arm.tcp])
            self._done_now()
        elif cmd == Cmd.GET_FORWARD_KINEMATICS_DEFAULT:
            self._write_doubles(0, arm.tcp_pose())
            self._done_now()
        elif cmd == Cmd.GET_ACTUAL_TOOL_FLANGE_POSE:
            self._write_doubles(0, arm.flange_pose())
        elif cmd == Cmd.IS_STEADY:
            self._write_int(1, 1 if arm.steady else 0)
            self._done_now()
        elif cmd == Cmd.STOP_SCRIPT:
            arm.stop(DEFAULT_DECELERATION)
            return False
        else:
            name = command_name(cmd)
            if name not in self.unsupported:
                log(f"command {name} is not emulated: acknowledged, nothing done")
                self.unsupported.add(name)
            if cmd not in REALTIME:
                self._done_now()
        return True
