"""The dashboard server (port 29999): one text command per line, one answer line each.

The answers are the e-series manual's (``Powering on``, ``Robotmode: RUNNING``, …), so
ur_rtde's ``DashboardClient`` parses them. Two commands are the emulator's own:
``ursim stats`` answers the counters as one JSON line, ``ursim faults`` the faults
injected so far.
"""

from __future__ import annotations

import json
import socket
from typing import TYPE_CHECKING

from posedyn_cli.ursim.net import Connection, Net
from posedyn_cli.ursim.protocol import RobotMode, RuntimeState, SafetyMode

if TYPE_CHECKING:
    from posedyn_cli.ursim.server import UrSim

POLYSCOPE_VERSION = "URSoftware 5.15.0.116627 (ursim: posedyn's MuJoCo cell)"
SERIAL_NUMBER = "20000000000"
ROBOT_MODEL = "UR5"
WELCOME = "Connected: Universal Robots Dashboard Server"


class DashboardConnection(Connection):
    """One dashboard client."""

    def __init__(self, net: Net, sock: socket.socket, sim: UrSim) -> None:
        super().__init__(net, sock, "dashboard")
        self.sim = sim
        self._buf = b""
        sim.stats.connections["dashboard"] += 1
        self.send((WELCOME + "\n").encode())

    def on_data(self, data: bytes) -> None:
        self._buf += data
        while b"\n" in self._buf:
            line, self._buf = self._buf.split(b"\n", 1)
            text = line.decode("utf-8", "replace").strip()
            if not text:
                continue
            answer = self.answer(text)
            self.send((answer + "\n").encode())
            if text.lower() == "quit":
                self.close()
                return

    def answer(self, text: str) -> str:
        """The answer to one command line."""
        sim, st = self.sim, self.sim.state
        cmd = text.lower()
        key = cmd.split(" ")[0] if cmd.startswith(("popup", "load", "addtolog")) else cmd
        sim.stats.dashboard[key[:40]] += 1
        now = sim.arm.cell.time
        if cmd == "power on":
            st.power_on()
            return "Powering on"
        if cmd == "power off":
            st.power_off()
            return "Powering off"
        if cmd == "brake release":
            st.brake_release()
            return "Brake releasing"
        if cmd == "unlock protective stop":
            return st.unlock_protective_stop(now)
        if cmd == "close safety popup":
            return "closing safety popup"
        if cmd == "close popup":
            st.popup = None
            return "closing popup"
        if cmd.startswith("popup"):
            st.popup = text[5:].strip()
            return "showing popup"
        if cmd == "robotmode":
            return f"Robotmode: {st.robot_mode.name}"
        if cmd == "safetymode":
            return f"Safetymode: {st.safety_mode.name}"
        if cmd == "safetystatus":
            return f"Safetystatus: {st.safety_mode.name}"
        if cmd == "programstate":
            name = f"{st.program}.urp" if st.program else "<unnamed>"
            label = {
                RuntimeState.PLAYING: "PLAYING",
                RuntimeState.PAUSED: "PAUSED",
            }.get(st.runtime_state, "STOPPED")
            return f"{label} {name}"
        if cmd == "running":
            return f"Program running: {'true' if st.program_running else 'false'}"
        if cmd == "is in remote control":
            return "true" if st.remote_control else "false"
        if cmd == "polyscopeversion":
            return POLYSCOPE_VERSION
        if cmd == "get robot model":
            return ROBOT_MODEL
        if cmd == "get serial number":
            return SERIAL_NUMBER
        if cmd == "get loaded program":
            return f"Loaded program: {st.program}.urp" if st.program else "No program loaded"
        if cmd == "stop":
            # a stopped program stops again without complaint: ur_rtde sends "stop" right
            # after its own stopScript when it finds its script running at connect
            if st.program_running:
                sim.stop_program("dashboard stop")
            return "Stopped"
        if cmd == "pause":
            return "Pausing program" if sim.pause_program() else "Failed to execute: pause"
        if cmd == "play":
            return "Starting program" if sim.restart_program() else "Failed to execute: play"
        if cmd == "restart safety":
            if st.safety_mode != SafetyMode.NORMAL:
                st.safety_mode = SafetyMode.NORMAL
                st.robot_mode = RobotMode.POWER_OFF
            return "Restarting safety"
        if cmd == "shutdown":
            sim.request_shutdown("dashboard shutdown")
            return "Shutting down"
        if cmd == "isprogramsaved":
            return f"true {st.program or '<unnamed>'}.urp"
        if cmd.startswith("addtolog"):
            return "Added log message"
        if cmd.startswith("load "):
            return f"File not found: {text[5:].strip()}"
        if cmd == "quit":
            return "Disconnected"
        if cmd == "ursim stats":
            return json.dumps(sim.summary(), sort_keys=True)
        if cmd == "ursim faults":
            return json.dumps(sim.faults.fired, sort_keys=True)
        return f"could not understand: '{text}'"
