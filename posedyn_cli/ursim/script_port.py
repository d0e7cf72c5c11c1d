"""The script ports (30001, 30002, 30003): where ur_rtde uploads its control script.

A UR controller compiles and runs any URScript sent there. The emulator runs none: it
splits the stream into programs (``def NAME():`` … ``end``, ``sec NAME():`` … ``end``, or
a single line) and hands each to :meth:`posedyn_cli.ursim.server.UrSim.script_received`,
which starts the emulation of ur_rtde's ``rtde_control`` program
(:mod:`posedyn_cli.ursim.control_script`) and logs any other program as not emulated.
The state stream a real controller sends on these ports is not emulated (ur_rtde does not
read it).
"""

from __future__ import annotations

import re
import socket
from typing import TYPE_CHECKING

from posedyn_cli.ursim.net import Connection, Net

if TYPE_CHECKING:
    from posedyn_cli.ursim.server import UrSim

_START = re.compile(r"^[ \t]*(def|sec)[ \t]+\w+[ \t]*\(", re.M)
_END = re.compile(r"^end[ \t]*$", re.M)
#: A program larger than this is refused (a client sending endless bytes).
MAX_PROGRAM = 4 * 1024 * 1024


def split_programs(text: str) -> tuple[list[str], str]:
    """Complete programs at the start of ``text`` and the rest (incomplete)."""
    out: list[str] = []
    while text:
        stripped = text.lstrip()
        if not stripped:
            return out, ""
        m = _START.match(stripped)
        if m is None:
            if "\n" not in stripped:
                return out, text
            line, text = stripped.split("\n", 1)
            out.append(line)
            continue
        # the program ends at the first "end" in column 0 after its start; ur_rtde's
        # script begins with comments and globals before its def, so look from the first
        # def or sec anywhere
        e = _END.search(stripped, m.end())
        if e is None:
            return out, text
        out.append(stripped[: e.end()])
        text = stripped[e.end() :]
    return out, ""


class ScriptConnection(Connection):
    """One client of a script port."""

    def __init__(self, net: Net, sock: socket.socket, sim: UrSim, port: int) -> None:
        super().__init__(net, sock, f"script port {port}")
        self.sim = sim
        self._text = ""
        sim.stats.connections["script"] += 1

    def on_data(self, data: bytes) -> None:
        self._text += data.decode("utf-8", "replace")
        if len(self._text) > MAX_PROGRAM:
            self._text = ""
            self.sim.script_received("<a program above 4 MiB, refused>")
            return
        programs, self._text = split_programs(self._text)
        for p in programs:
            self.sim.script_received(p)
