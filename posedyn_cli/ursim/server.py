"""``UrSim``: a UR e-series controller whose arm is the project's MuJoCo cell.

It serves, on one loopback address, the ports a UR controller has (RTDE 30004, the
dashboard 29999, the script ports 30001-30003) and the external sensor S_out's stream
(63351 by default), so the unmodified ur_rtde client drives the simulated arm. In a
program of its own::

    from posedyn_cli.ursim import UrSim
    sim = UrSim("pipelines/realistic.toml", "127.0.0.5", hand="demo1")
    sim.run(duration=60.0, on_ready=print)

A client in Python talks to it from another process (``posedyn ursim`` in a subprocess:
:class:`posedyn_cli.ursim.process.UrSimProcess`): ur_rtde's binding holds the GIL while
it waits for the controller, so an emulator thread (:meth:`UrSim.start`, the context
manager) in the client's process never answers it; the thread is for clients that
release the GIL (raw sockets, another language).

Everything runs in one thread (the caller's with :meth:`UrSim.run`, a background one
with :meth:`UrSim.start`): every 2 ms of wall time one controller period, in this order:
the faults due, the RTDE inputs whose transport latency has passed, the watchdog, one
cycle of the emulated control script, one physics period of the cell, the RTDE data
packages due and the S_out line; between periods the sockets are served. Physics is
locked to the wall clock: a period that starts more than one period late is an
*overrun* (counted, and the late periods are run back to back to catch up); a lag above
:data:`MAX_CATCH_UP` is given up as *slip* (counted: the controller's clock then runs
behind the wall clock by that much). Both are reported in :meth:`UrSim.summary`.

Run it in its own process (``posedyn ursim``) when a client runs in Python: the GIL would
otherwise share the 2 ms periods with the client.
"""

from __future__ import annotations

import dataclasses
import json
import math
import threading
import time
from collections import Counter, deque
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from posedyn_cli.config import PipelineFile, load_pipeline, section
from posedyn_cli.control.admittance import AdmittanceParams
from posedyn_cli.errors import ConfigError
from posedyn_cli.io.atomic import atomic_path
from posedyn_cli.sim.calibration import draw_calibration, true_field
from posedyn_cli.sim.cell import Cell
from posedyn_cli.sim.config import CellConfig
from posedyn_cli.sim.real_cell import RealisticCell
from posedyn_cli.sim.setup import mold_field_from_pipeline, realism_from_pipeline
from posedyn_cli.ursim.arm import Arm, Freedrive, Mode
from posedyn_cli.ursim.control_script import (
    DEFAULT_DECELERATION,
    MOTION,
    ControlScript,
    command_name,
    is_control_script,
    register_offset,
)
from posedyn_cli.ursim.controller import ControllerState, log
from posedyn_cli.ursim.dashboard import DashboardConnection
from posedyn_cli.ursim.faults import FaultPlan
from posedyn_cli.ursim.ft_stream import FtConnection, format_wrench
from posedyn_cli.ursim.hands import HandClock, build_operator
from posedyn_cli.ursim.net import Net
from posedyn_cli.ursim.outputs import output_getters
from posedyn_cli.ursim.protocol import (
    CONTROLLER_PERIOD,
    MAX_FREQUENCY,
    RobotMode,
    RuntimeState,
    SafetyMode,
)
from posedyn_cli.ursim.rtde_server import RtdeConnection
from posedyn_cli.ursim.script_port import ScriptConnection

#: The ports of a UR controller.
RTDE_PORT = 30004
DASHBOARD_PORT = 29999
SCRIPT_PORTS = (30001, 30002, 30003)
#: The S_out stream's default port (the Robotiq FT sensors' stream port).
FT_PORT = 63351
#: Lag behind the wall clock that is caught up by running periods back to back, s.
MAX_CATCH_UP = 0.025

_BIN = 1e-5  # s: the resolution of the step-time histogram
_BINS = 2000  # up to 20 ms


@dataclass
class Stats:
    """What the emulator counts (see :meth:`UrSim.summary`)."""

    commands: Counter[str] = field(default_factory=Counter)
    connections: Counter[str] = field(default_factory=Counter)
    dashboard: Counter[str] = field(default_factory=Counter)
    scripts: Counter[str] = field(default_factory=Counter)
    unsupported: set[str] = field(default_factory=set)
    protective_stops: list[str] = field(default_factory=list)
    bad_packages: int = 0
    cycles: int = 0
    overruns: int = 0
    max_late: float = 0.0
    slip: float = 0.0
    step_sum: float = 0.0
    cpu: float = 0.0
    step_max: float = 0.0
    step_hist: np.ndarray = field(default_factory=lambda: np.zeros(_BINS + 1, dtype=np.int64))

    def add_step(self, seconds: float) -> None:
        """One period's step time."""
        self.step_sum += seconds
        self.step_max = max(self.step_max, seconds)
        self.step_hist[min(int(seconds / _BIN), _BINS)] += 1

    def step_percentile(self, q: float) -> float:
        """The ``q``-th percentile of the step times, s (to the histogram's 10 µs)."""
        n = int(self.step_hist.sum())
        if n == 0:
            return 0.0
        k = int(np.searchsorted(np.cumsum(self.step_hist), math.ceil(q / 100 * n)))
        return (k + 1) * _BIN

    @property
    def motion_commands(self) -> int:
        """RTDE packages carrying a motion command (servoL, speedL, moveL, teachMode …)."""
        return sum(n for name, n in self.commands.items() if name in {c.name for c in MOTION})


def _cell_for(pipeline: PipelineFile, seed: int) -> tuple[Cell, float, dict[str, float], Any]:
    """The cell stepped once per controller period, the RTDE latency (s), the
    calibration facts and the nominal mold."""
    base = section(pipeline, "cell", CellConfig)
    try:
        cfg = dataclasses.replace(base, control_period=CONTROLLER_PERIOD)
    except ValueError as exc:
        raise ConfigError(
            f"[cell].timestep {base.timestep} s must divide the UR's controller period "
            f"{CONTROLLER_PERIOD} s ({exc})",
            pipeline.path,
        ) from None
    nominal = mold_field_from_pipeline(pipeline, cfg)
    realism = realism_from_pipeline(pipeline)
    if realism is None:
        return Cell(cfg, nominal, seed=seed), 0.0, {}, nominal
    sv = realism.servo
    latency = sv.latency_periods * sv.servo_period
    # the UR's servo model and the transport latency are the emulator's (the arm, the
    # RTDE inputs); the cell keeps its sensor models and calibration errors
    plain = dataclasses.replace(
        realism, servo=dataclasses.replace(sv, mode="ideal", latency_periods=0, compute_delay=0.0)
    )
    cal_seed = seed if realism.vary_calibration else realism.calibration_seed
    draw = draw_calibration(realism.calibration, cal_seed)
    try:
        cell = RealisticCell(cfg, true_field(nominal, draw), plain, seed=seed, calibration=draw)
    except ValueError as exc:
        raise ConfigError(str(exc), pipeline.path) from None
    return cell, latency, {**draw.facts(), "calibration_seed": float(cal_seed)}, nominal


class UrSim:
    """The emulated controller (see the module docstring).

    Parameters
    ----------
    pipeline : path-like or PipelineFile
        The cell, the mold, the ``[realism]`` tables (sensor models, RTDE latency), the
        operator and the scenarios.
    host : str
        The loopback address to serve on (any ``127.x.y.z``).
    seed : int
        Seed of the sensors, the calibration draw and the hand.
    hand, start, demo, reference
        The simulated operator and the start pose (:mod:`posedyn_cli.ursim.hands`).
    faults : FaultPlan, optional
        Faults to inject.
    powered_off : bool
        Start powered off (a client must power on and release the brakes), not running.
    ft_port : int
        Port of the S_out stream (0: any free port).
    ft_rate : float
        Lines per second of the S_out stream (at most 500).
    ports : dict, optional
        Other ports than a UR's (``rtde``, ``dashboard``, ``script``: a tuple), e.g. 0
        for any free one.

    Attributes
    ----------
    host, rtde_port, dashboard_port, script_ports, ft_port
        Where it serves.
    state : ControllerState
    arm : Arm
    stats : Stats
    faults : FaultPlan
    """

    def __init__(
        self,
        pipeline: str | Path | PipelineFile,
        host: str,
        seed: int = 0,
        hand: str = "none",
        start: str | None = None,
        demo: str | Path | None = None,
        reference: str | Path | None = None,
        faults: FaultPlan | None = None,
        powered_off: bool = False,
        ft_port: int = FT_PORT,
        ft_rate: float = MAX_FREQUENCY,
        ports: dict[str, Any] | None = None,
    ) -> None:
        if not (0 < ft_rate <= MAX_FREQUENCY):
            raise ConfigError(f"--ft-rate must be in (0, {MAX_FREQUENCY:g}] Hz, got {ft_rate:g}")
        pl = pipeline if isinstance(pipeline, PipelineFile) else load_pipeline(pipeline)
        self.pipeline = pl
        self.host = host
        self.seed = int(seed)
        cell, self.latency, self.calibration, nominal = _cell_for(pl, seed)
        self.operator = build_operator(
            pl,
            cell,
            nominal,
            hand=hand,
            start=start,
            demo=Path(demo) if demo is not None else None,
            reference=Path(reference) if reference is not None else None,
            seed=seed,
        )
        cell.reset(*self.operator.start)
        self.hand: HandClock | None = self.operator.hand
        cell.set_hand(self.hand)
        fd = section(pl, "control.admittance_a", AdmittanceParams)
        self.arm = Arm(cell, Freedrive(tuple(fd.mass), tuple(fd.damping)))
        self.state = ControllerState(
            robot_mode=RobotMode.POWER_OFF if powered_off else RobotMode.RUNNING
        )
        self.stats = Stats()
        self.faults = faults or FaultPlan()
        self.script: ControlScript | None = None
        self._last_program: str | None = None
        self._inputs: deque[tuple[float, dict[str, object]]] = deque()
        self._watchdog: float | None = None
        self._kicked = 0.0
        self._ft_every = max(1, round(MAX_FREQUENCY / ft_rate))
        self._ft_offset = np.zeros(6)
        self._getters = output_getters(self)
        self._stop = threading.Event()
        self._stop_reason = ""
        self._thread: threading.Thread | None = None
        self._cpu0: float | None = None
        self.k = 0
        self.net = Net()
        p = ports or {}
        try:
            self.rtde_port = self.net.listen(
                host, p.get("rtde", RTDE_PORT), "RTDE", lambda n, s: RtdeConnection(n, s, self)
            )
            self.dashboard_port = self.net.listen(
                host,
                p.get("dashboard", DASHBOARD_PORT),
                "dashboard",
                lambda n, s: DashboardConnection(n, s, self),
            )
            script_ports = []
            for port in p.get("script", SCRIPT_PORTS):
                script_ports.append(self._listen_script(port))
            self.script_ports = tuple(script_ports)
            self.ft_port = self.net.listen(
                host, ft_port, "S_out stream", lambda n, s: FtConnection(n, s, self)
            )
        except OSError as exc:
            self.net.close()
            raise ConfigError(
                f"--host {host}: cannot serve there ({exc.strerror or exc})"
            ) from None

    def _listen_script(self, port: int) -> int:
        holder: list[int] = []
        got = self.net.listen(
            self.host,
            port,
            "script",
            lambda n, s: ScriptConnection(n, s, self, holder[0] if holder else port),
        )
        holder.append(got)
        return got

    # ------------------------------------------------------------------ readiness
    def ready_line(self) -> str:
        """The one line printed when serving."""
        sp = "/".join(str(p) for p in self.script_ports)
        return (
            f"ursim ready on {self.host} (rtde {self.rtde_port}, dashboard "
            f"{self.dashboard_port}, script {sp}, ft {self.ft_port})"
        )

    # ------------------------------------------------------------------ services' hooks
    def rtde_inputs(self, values: dict[str, object]) -> None:
        """An RTDE input package; applied after the transport latency."""
        for reg in ("input_int_register_0", "input_int_register_24"):
            if reg in values:
                self.stats.commands[command_name(int(values[reg]))] += 1  # type: ignore[call-overload]
        self._inputs.append((self.now + self.latency, values))

    def _apply_inputs(self) -> None:
        regs = self.state.registers
        offset = self.script.offset if self.script is not None else 0
        while self._inputs and self._inputs[0][0] <= self.now + 1e-9:
            values = self._inputs.popleft()[1]
            for name, v in values.items():
                if name.startswith("input_int_register_"):
                    i = int(name.rsplit("_", 1)[1])
                    regs.in_int[i] = int(v)  # type: ignore[call-overload]
                    if i == offset:
                        self._kicked = self.now
                elif name.startswith("input_double_register_"):
                    regs.in_double[int(name.rsplit("_", 1)[1])] = float(v)  # type: ignore[arg-type]
                elif name.startswith("input_bit_register_"):
                    regs.in_bit[int(name.rsplit("_", 1)[1])] = bool(v)
                elif name == "input_bit_registers0_to_31":
                    for b in range(32):
                        regs.in_bit[b] = bool(int(v) >> b & 1)  # type: ignore[call-overload]
                elif name == "input_bit_registers32_to_63":
                    for b in range(32):
                        regs.in_bit[32 + b] = bool(int(v) >> b & 1)  # type: ignore[call-overload]
            mask = values.get("standard_digital_output_mask")
            if mask is not None and "standard_digital_output" in values:
                m, d = int(mask), int(values["standard_digital_output"])  # type: ignore[call-overload]
                self.state.digital_out = (self.state.digital_out & ~m) | (d & m)
            if values.get("speed_slider_mask") and "speed_slider_fraction" in values:
                self.state.speed_slider = float(values["speed_slider_fraction"])  # type: ignore[arg-type]

    def output_values(self, names: tuple[str, ...]) -> list[object]:
        """The values of an output recipe now."""
        g = self._getters
        return [g[n]() for n in names]

    def script_received(self, program: str) -> None:
        """A program arrived on a script port."""
        if not is_control_script(program):
            first = program.strip().splitlines()[0][:80] if program.strip() else ""
            self.stats.scripts["other"] += 1
            log(f"a program that is not ur_rtde's control script is not run: {first!r}")
            return
        self.stats.scripts["rtde_control"] += 1
        self._last_program = program
        self._start_script(program)

    def _start_script(self, program: str) -> bool:
        if self.state.program_running:
            self.stop_program("replaced by a new program")
        if not self.state.start_program("rtde_control"):
            return False
        self._watchdog = None
        self.script = ControlScript(
            self.state, self.arm, register_offset(program), self._set_watchdog,
            self._protective_stop, self.stats.unsupported,
        )  # fmt: skip
        if self.hand is not None:
            self.hand.start(self.arm.cell.time)
        return True

    def restart_program(self) -> bool:
        """The dashboard's ``play``: resume a paused program, else restart the last
        control script."""
        st = self.state
        if st.program_running:
            return True
        if st.runtime_state == RuntimeState.PAUSED and self.script is not None:
            if not st.can_move:
                return False
            st.runtime_state = RuntimeState.PLAYING
            log("program rtde_control resumed")
            return True
        return self._last_program is not None and self._start_script(self._last_program)

    def pause_program(self) -> bool:
        """The dashboard's ``pause``: the program halts where it is, the arm stops."""
        st = self.state
        if not st.program_running:
            return False
        st.runtime_state = RuntimeState.PAUSED
        log("program rtde_control paused")
        if self.arm.mode == Mode.TEACH:
            self.arm.teach(False)
        elif self.arm.mode in (Mode.SERVO, Mode.SPEED, Mode.MOVE):
            self.arm.stop(DEFAULT_DECELERATION)
        return True

    def _set_watchdog(self, min_frequency: float) -> None:
        if min_frequency > 0:
            self._watchdog = 1.0 / min_frequency
            self._kicked = self.now
            log(f"watchdog on input_int_register: at least {min_frequency:g} Hz")

    def stop_program(self, reason: str) -> None:
        """Stop the program; the arm stops as a UR's does when its program ends."""
        self.state.stop_program(reason)
        self._end_script()

    def _end_script(self) -> None:
        self.script = None
        self._watchdog = None
        if self.arm.mode == Mode.TEACH:
            self.arm.teach(False)
        elif self.arm.mode in (Mode.SERVO, Mode.SPEED, Mode.MOVE):
            self.arm.stop(DEFAULT_DECELERATION)

    def zero_outer(self, clear: bool = False) -> None:
        """Tare the S_out stream (or remove its offset)."""
        self._ft_offset = (
            np.zeros(6) if clear else np.asarray(self.arm.cell.read().wrench_outer).copy()
        )

    def request_shutdown(self, reason: str) -> None:
        """End :meth:`run` after this period."""
        self._stop_reason = reason
        self._stop.set()

    # ------------------------------------------------------------------ one period
    @property
    def now(self) -> float:
        """Controller time, s (periods since the start × 2 ms)."""
        return self.k * CONTROLLER_PERIOD

    def _period(self, wall: float) -> None:
        st, arm, t = self.state, self.arm, self.now
        f = self.faults
        if f.due("drop_at", t):
            n = self.net.drop_all(stop_listening=True)
            log(f"fault at t={t:.3f} s: dropped {n} connections and stopped listening")
        if f.due("protective_stop_at", t):
            self._protective_stop("injected fault (--pstop-at)")
        if f.due("estop_at", t):
            self.stats.protective_stops.append(f"t={t:.3f} s: emergency stop (--estop-at)")
            st.emergency_stop(t, "injected fault (--estop-at)")
            self._end_script()
            arm.hold_measured()
        self._apply_inputs()
        if (
            self._watchdog is not None
            and st.program_running
            and t - self._kicked > self._watchdog + 1e-9
        ):
            self.stop_program(
                f"RTDE watchdog: input_int_register not updated for {t - self._kicked:.3f} s"
            )
        if self.script is not None and st.runtime_state != RuntimeState.PAUSED:
            if not st.program_running:
                self._end_script()
            elif not self.script.cycle():
                if st.program_running:
                    self.stop_program("the control script ended (stopScript)")
                else:
                    self._end_script()
        arm.step(st.can_move)
        fault = arm.take_fault()
        if fault is not None:
            self._protective_stop(fault)
        delay = f.output_delay(t)
        for c in list(self.net.connections):
            if isinstance(c, RtdeConnection):
                c.on_cycle(self.k, wall, delay)
        if self.k % self._ft_every == 0:
            line = None
            for c in list(self.net.connections):
                if isinstance(c, FtConnection):
                    if line is None:
                        line = format_wrench(
                            np.asarray(arm.cell.read().wrench_outer) - self._ft_offset
                        )
                    c.send(line)

    def _protective_stop(self, reason: str) -> None:
        if self.state.safety_mode != SafetyMode.NORMAL:
            # the cause may persist while the arm holds (a force still above the limit),
            # or another stop is on already: one stop, counted once
            self.arm.hold_measured()
            return
        self.stats.protective_stops.append(f"t={self.now:.3f} s: {reason}")
        self.state.protective_stop(self.now, reason)
        self._end_script()
        self.arm.hold_measured()

    # ------------------------------------------------------------------ the loop
    def run(
        self, duration: float | None = None, on_ready: Callable[[str], None] | None = None
    ) -> dict[str, Any]:
        """Serve until :meth:`stop` (or SIGINT in the caller), a dashboard ``shutdown`` or
        ``duration`` s; returns :meth:`summary`."""
        period = CONTROLLER_PERIOD
        stats = self.stats
        if on_ready is not None:
            on_ready(self.ready_line())
        t0 = time.perf_counter()
        self._cpu0 = time.process_time()
        try:
            while not self._stop.is_set():
                if duration is not None and self.now >= duration:
                    self._stop_reason = f"--duration {duration:g} s"
                    break
                target = t0 + self.k * period
                now = time.perf_counter()
                while now < target:
                    self.net.poll(target - now)
                    now = time.perf_counter()
                late = now - target
                if late > period:
                    stats.overruns += 1
                    stats.max_late = max(stats.max_late, late)
                    if late > MAX_CATCH_UP:
                        t0 += late
                        stats.slip += late
                    self.net.poll(0)
                begin = time.perf_counter()
                self._period(now)
                stats.add_step(time.perf_counter() - begin)
                stats.cycles += 1
                self.k += 1
        finally:
            stats.cpu = time.process_time() - self._cpu0
            self._cpu0 = None
            self.net.close()
        return self.summary()

    def start(self) -> UrSim:
        """Serve in a background thread (for tests and notebooks; a client in the same
        process shares the GIL with it)."""
        self._thread = threading.Thread(target=self.run, name="ursim", daemon=True)
        self._thread.start()
        return self

    def stop(self) -> None:
        """End :meth:`run` and wait for its thread."""
        self.request_shutdown(self._stop_reason or "stopped")
        if self._thread is not None:
            self._thread.join(timeout=5)
            self._thread = None

    def __enter__(self) -> UrSim:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()

    # ------------------------------------------------------------------ reports
    def summary(self) -> dict[str, Any]:
        """The counters, the timing and the final state, as plain JSON values."""
        s = self.stats
        n = max(s.cycles, 1)
        cpu = s.cpu if self._cpu0 is None else time.process_time() - self._cpu0
        return {
            "host": self.host,
            "controller_time_s": round(self.now, 6),
            "cycles": s.cycles,
            "step_ms": {
                "mean": round(1e3 * s.step_sum / n, 4),
                "cpu_per_period": round(1e3 * cpu / n, 4),
                "p50": round(1e3 * s.step_percentile(50), 3),
                "p99": round(1e3 * s.step_percentile(99), 3),
                "max": round(1e3 * s.step_max, 4),
                "period": 1e3 * CONTROLLER_PERIOD,
            },
            "overruns": s.overruns,
            "max_late_ms": round(1e3 * s.max_late, 3),
            "slip_ms": round(1e3 * s.slip, 3),
            "commands": dict(s.commands),
            "motion_commands": s.motion_commands,
            "unsupported_commands": sorted(s.unsupported),
            "connections": dict(s.connections),
            "dashboard": dict(s.dashboard),
            "scripts": dict(s.scripts),
            "bad_packages": s.bad_packages,
            "protective_stops": list(s.protective_stops),
            "faults_fired": dict(self.faults.fired),
            "robot_mode": self.state.robot_mode.name,
            "safety_mode": self.state.safety_mode.name,
            "program_running": self.state.program_running,
            "stop_reason": self._stop_reason,
            "operator": self.operator.description,
            "rtde_latency_s": self.latency,
            "calibration": self.calibration,
        }

    def write_summary(self, path: str | Path) -> None:
        """:meth:`summary` as a JSON file (written atomically)."""
        with atomic_path(path) as tmp:
            tmp.write_text(json.dumps(self.summary(), indent=2, sort_keys=True) + "\n")
