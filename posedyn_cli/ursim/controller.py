"""The controller's state: power, safety, the program, the RTDE registers.

One :class:`ControllerState` is shared by the servers (RTDE, dashboard, script ports) and
the control loop, all of which run in the emulator's one thread, so nothing here locks.
Mode changes are logged as one line each on stderr (``ursim: ...``).
"""

from __future__ import annotations

import sys
from dataclasses import dataclass, field

from posedyn_cli.ursim.protocol import (
    N_BITS,
    N_REGISTERS,
    ROBOT_STATUS_POWER_ON,
    ROBOT_STATUS_PROGRAM_RUNNING,
    RobotMode,
    RuntimeState,
    SafetyMode,
    safety_status_bits,
)

#: A real controller refuses to unlock a protective stop this soon after it, s (the
#: dashboard answers "Cannot unlock protective stop until 5s after occurrence").
UNLOCK_DELAY = 5.0


def log(message: str) -> None:
    """One line on stderr, prefixed ``ursim:``."""
    print(f"ursim: {message}", file=sys.stderr, flush=True)


@dataclass
class Registers:
    """The general-purpose RTDE registers (input: written by clients, output: by the
    program)."""

    in_int: list[int] = field(default_factory=lambda: [0] * N_REGISTERS)
    in_double: list[float] = field(default_factory=lambda: [0.0] * N_REGISTERS)
    in_bit: list[bool] = field(default_factory=lambda: [False] * N_BITS)
    out_int: list[int] = field(default_factory=lambda: [0] * N_REGISTERS)
    out_double: list[float] = field(default_factory=lambda: [0.0] * N_REGISTERS)
    out_bit: list[bool] = field(default_factory=lambda: [False] * N_BITS)

    def clear_outputs(self) -> None:
        """Zero the output registers (a program that starts begins from them zeroed)."""
        self.out_int[:] = [0] * N_REGISTERS
        self.out_double[:] = [0.0] * N_REGISTERS
        self.out_bit[:] = [False] * N_BITS


@dataclass
class ControllerState:
    """Power, safety and program state of the emulated controller.

    Attributes
    ----------
    robot_mode, safety_mode, runtime_state
        As RTDE serves them.
    program : str or None
        The program that runs or was last run (``rtde_control`` for ur_rtde's script).
    protective_stop_time : float or None
        Controller time of the last protective stop, s.
    reason : str
        Why the program last stopped (or "").
    """

    robot_mode: RobotMode = RobotMode.RUNNING
    safety_mode: SafetyMode = SafetyMode.NORMAL
    runtime_state: RuntimeState = RuntimeState.STOPPED
    program: str | None = None
    protective_stop_time: float | None = None
    reason: str = ""
    registers: Registers = field(default_factory=Registers)
    digital_out: int = 0
    payload: float = 0.0
    payload_cog: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    speed_slider: float = 1.0
    remote_control: bool = True
    popup: str | None = None

    # -------------------------------------------------------------- derived words
    @property
    def program_running(self) -> bool:
        """The program is playing."""
        return self.runtime_state == RuntimeState.PLAYING

    @property
    def robot_status_bits(self) -> int:
        """Bit 0 power on, bit 1 program running."""
        bits = 0
        if self.robot_mode in (RobotMode.POWER_ON, RobotMode.IDLE, RobotMode.RUNNING):
            bits |= ROBOT_STATUS_POWER_ON
        if self.program_running:
            bits |= ROBOT_STATUS_PROGRAM_RUNNING
        return bits

    @property
    def safety_status_bits(self) -> int:
        """The safety status word of the present safety mode."""
        return safety_status_bits(self.safety_mode)

    @property
    def can_move(self) -> bool:
        """Powered, brakes released, no safety stop."""
        return self.robot_mode == RobotMode.RUNNING and self.safety_mode == SafetyMode.NORMAL

    # -------------------------------------------------------------- transitions
    def start_program(self, name: str) -> bool:
        """Start a program (False, unchanged, if the arm cannot move)."""
        if not self.can_move:
            log(
                f"program {name} not started: robot mode {self.robot_mode.name}, "
                f"safety mode {self.safety_mode.name}"
            )
            return False
        self.registers.clear_outputs()
        self.program = name
        self.runtime_state = RuntimeState.PLAYING
        self.reason = ""
        log(f"program {name} started")
        return True

    def stop_program(self, reason: str) -> None:
        """Stop the running program (nothing if none runs)."""
        if self.runtime_state != RuntimeState.STOPPED:
            self.runtime_state = RuntimeState.STOPPED
            self.reason = reason
            log(f"program {self.program} stopped: {reason}")

    def protective_stop(self, now: float, reason: str) -> None:
        """Enter a protective stop: the program stops, the arm is held."""
        if self.safety_mode != SafetyMode.PROTECTIVE_STOP:
            self.safety_mode = SafetyMode.PROTECTIVE_STOP
            self.protective_stop_time = now
            log(f"protective stop at t={now:.3f} s: {reason}")
        self.stop_program(f"protective stop: {reason}")

    def emergency_stop(self, now: float, reason: str) -> None:
        """An emergency stop: the program stops, the arm is powered off on its brakes."""
        if self.safety_mode != SafetyMode.ROBOT_EMERGENCY_STOP:
            self.safety_mode = SafetyMode.ROBOT_EMERGENCY_STOP
            log(f"emergency stop at t={now:.3f} s: {reason}")
        self.stop_program(f"emergency stop: {reason}")
        self.robot_mode = RobotMode.POWER_OFF

    def unlock_protective_stop(self, now: float) -> str:
        """The dashboard's ``unlock protective stop``; returns its answer."""
        if self.safety_mode != SafetyMode.PROTECTIVE_STOP:
            return "Protective stop releasing"
        assert self.protective_stop_time is not None
        if now - self.protective_stop_time < UNLOCK_DELAY:
            return (
                "Cannot unlock protective stop until 5s after occurrence. Always inspect "
                "cause of protective stop before unlocking"
            )
        self.safety_mode = SafetyMode.NORMAL
        log(f"protective stop unlocked at t={now:.3f} s")
        return "Protective stop releasing"

    def power_on(self) -> None:
        """``power on``: to IDLE (brakes still engaged)."""
        if self.robot_mode in (RobotMode.POWER_OFF, RobotMode.POWER_ON):
            self.robot_mode = RobotMode.IDLE
            log("powered on (idle, brakes engaged)")

    def power_off(self) -> None:
        """``power off``: the program stops, the arm is held by its brakes."""
        self.stop_program("powered off")
        if self.robot_mode != RobotMode.POWER_OFF:
            self.robot_mode = RobotMode.POWER_OFF
            log("powered off")

    def brake_release(self) -> None:
        """``brake release``: from IDLE (or powered off: it powers on first) to RUNNING."""
        if self.robot_mode in (RobotMode.POWER_OFF, RobotMode.POWER_ON, RobotMode.IDLE):
            self.robot_mode = RobotMode.RUNNING
            log("brakes released (running)")
