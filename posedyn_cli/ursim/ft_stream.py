"""The external sensor S_out on its own TCP port: one ASCII line per sample.

Format (one line per sample, ``\\n``-terminated, the Robotiq FT 300 stream's layout)::

    ( fx , fy , fz , mx , my , mz )

N and N·m with 4 decimals: S_out's reading in {F} (the sensor's frame, about its
origin), the external wrench on the tool below the sensor, gravity-compensated, exactly
the ``wrench_outer`` of :class:`posedyn_cli.interfaces.robot.RobotState` (with the
pipeline's ``[realism.sensor_out]`` model: noise, bias, drift, saturation). Sent every
``round(500 / rate)`` controller periods to every connected client. A client may send
the line ``zero`` to tare the sensor (the present reading becomes its offset, for that
client and all others) and ``unzero`` to remove the offset.
"""

from __future__ import annotations

import socket
from typing import TYPE_CHECKING

import numpy as np

from posedyn_cli.ursim.net import Connection, Net

if TYPE_CHECKING:
    from posedyn_cli.ursim.server import UrSim


def format_wrench(w: np.ndarray) -> bytes:
    """One stream line of a wrench."""
    return ("( " + " , ".join(f"{float(x):.4f}" for x in w) + " )\n").encode()


def parse_wrench(line: str) -> np.ndarray:
    """The wrench of one stream line (``ValueError`` if it is not one)."""
    body = line.strip()
    if not (body.startswith("(") and body.endswith(")")):
        raise ValueError(f"not a wrench line: {line!r}")
    values = [float(x) for x in body[1:-1].split(",")]
    if len(values) != 6:
        raise ValueError(f"a wrench line has 6 values, got {len(values)}: {line!r}")
    return np.array(values)


class FtConnection(Connection):
    """One client of the S_out stream."""

    def __init__(self, net: Net, sock: socket.socket, sim: UrSim) -> None:
        super().__init__(net, sock, "S_out stream")
        self.sim = sim
        self._buf = b""
        sim.stats.connections["ft"] += 1

    def on_data(self, data: bytes) -> None:
        self._buf += data
        while b"\n" in self._buf:
            line, self._buf = self._buf.split(b"\n", 1)
            word = line.decode("ascii", "replace").strip().lower()
            if word == "zero":
                self.sim.zero_outer()
            elif word == "unzero":
                self.sim.zero_outer(clear=True)
        if len(self._buf) > 4096:
            self._buf = b""
