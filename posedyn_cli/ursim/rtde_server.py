"""The RTDE server (port 30004): handshake, recipes, start/pause, data packages.

Per client, as the RTDE guide describes: the protocol version request (1 and 2 are
accepted), the controller version, one output recipe (frequency 1 … 500 Hz, sent every
``round(500 / frequency)`` controller periods once started) and any number of input
recipes (ids from 1 in the order they are set up); a client's text message is logged. A
variable the controller does not have is answered ``NOT_FOUND`` (and the recipe is
refused, id 0). Input packages are handed to
the emulator (:meth:`posedyn_cli.ursim.server.UrSim.rtde_inputs`), which applies them
after the configured transport latency.
"""

from __future__ import annotations

import socket
import struct
from collections import deque
from typing import TYPE_CHECKING

from posedyn_cli.ursim.controller import log
from posedyn_cli.ursim.net import Connection, Net
from posedyn_cli.ursim.protocol import (
    CONTROLLER_VERSION,
    INPUT_TYPES,
    MAX_FREQUENCY,
    OUTPUT_TYPES,
    Package,
    PackageReader,
    Recipe,
    package,
    parse_names,
)

if TYPE_CHECKING:
    from posedyn_cli.ursim.server import UrSim

_VERSION = struct.Struct(">IIII")


def parse_text_message(payload: bytes, protocol: int) -> str:
    """The text of a client's RTDE_TEXT_MESSAGE (protocol 2: message, source, level;
    protocol 1: level, message)."""
    try:
        if protocol >= 2:
            n = payload[0]
            message = payload[1 : 1 + n].decode("utf-8", "replace")
            m = payload[1 + n]
            source = payload[2 + n : 2 + n + m].decode("utf-8", "replace")
            return f"[{source}] {message}"
        return payload[1:].decode("utf-8", "replace")
    except IndexError:
        return payload.decode("utf-8", "replace")


class RtdeConnection(Connection):
    """One RTDE client."""

    def __init__(self, net: Net, sock: socket.socket, sim: UrSim) -> None:
        super().__init__(net, sock, "RTDE")
        self.sim = sim
        self.reader = PackageReader()
        self.protocol = 1
        self.output: Recipe | None = None
        self.every = 1
        self.inputs: dict[int, Recipe] = {}
        self.started = False
        self._late: deque[tuple[float, bytes]] = deque()
        sim.stats.connections["rtde"] += 1

    def on_data(self, data: bytes) -> None:
        try:
            packages = self.reader.feed(data)
        except ValueError as exc:
            log(f"RTDE client {self.peer}: {exc}; disconnected")
            self.close()
            return
        for kind, payload in packages:
            self._handle(kind, payload)

    def _reply(self, kind: int, payload: bytes) -> None:
        self.send(package(kind, payload))

    def _handle(self, kind: int, payload: bytes) -> None:
        if kind == Package.DATA_PACKAGE:
            if not payload:
                return
            recipe = self.inputs.get(payload[0])
            if recipe is None or recipe.codec is None or len(payload) - 1 != recipe.codec.size:
                self.sim.stats.bad_packages += 1
                return
            self.sim.rtde_inputs(recipe.unpack(payload[1:]))
        elif kind == Package.REQUEST_PROTOCOL_VERSION:
            version = struct.unpack(">H", payload[:2])[0] if len(payload) >= 2 else 0
            ok = version in (1, 2)
            if ok:
                self.protocol = version
            self._reply(kind, bytes([1 if ok else 0]))
        elif kind == Package.GET_URCONTROL_VERSION:
            self._reply(kind, _VERSION.pack(*CONTROLLER_VERSION))
        elif kind == Package.CONTROL_PACKAGE_SETUP_OUTPUTS:
            frequency = MAX_FREQUENCY
            if self.protocol >= 2:
                frequency = struct.unpack(">d", payload[:8])[0]
                payload = payload[8:]
            recipe = Recipe.of(1, parse_names(payload), OUTPUT_TYPES)
            ok = recipe.codec is not None and 0 < frequency <= MAX_FREQUENCY
            if ok:
                self.output = recipe
                self.every = max(1, round(MAX_FREQUENCY / frequency))
            self._reply(kind, bytes([1 if ok else 0]) + ",".join(recipe.types).encode())
        elif kind == Package.CONTROL_PACKAGE_SETUP_INPUTS:
            rid = len(self.inputs) + 1
            recipe = Recipe.of(rid, parse_names(payload), INPUT_TYPES)
            if recipe.codec is not None:
                self.inputs[rid] = recipe
            else:
                rid = 0
            self._reply(kind, bytes([rid]) + ",".join(recipe.types).encode())
        elif kind == Package.CONTROL_PACKAGE_START:
            self.started = self.output is not None or bool(self.inputs)
            self._reply(kind, bytes([1 if self.started else 0]))
        elif kind == Package.CONTROL_PACKAGE_PAUSE:
            self.started = False
            self._reply(kind, bytes([1]))
        elif kind == Package.TEXT_MESSAGE:
            log(f"RTDE client {self.peer} says: {parse_text_message(payload, self.protocol)}")
        else:
            self.sim.stats.bad_packages += 1

    def on_cycle(self, k: int, now: float, delay: float) -> None:
        """Controller period ``k`` at wall time ``now``: the data package if one is due,
        held back ``delay`` s when an output-delay fault is active."""
        if self.started and self.output is not None and k % self.every == 0:
            data = self.output.pack(self.sim.output_values(self.output.names))
            if delay > 0 or self._late:
                self._late.append((now + delay, data))
            else:
                self.send(data)
        while self._late and self._late[0][0] <= now:
            self.send(self._late.popleft()[1])
