"""``posedyn ursim`` in a subprocess, for tests and scripts whose client is ur_rtde.

ur_rtde's Python binding holds the GIL while it waits for the controller, so an emulator
thread in the client's process would never answer it; this runs the emulator in its own
process::

    from posedyn_cli.ursim.process import UrSimProcess
    with UrSimProcess("pipelines/realistic.toml", "127.0.0.5", "--hand", "nominal",
                      "--demo", "demo2.parquet") as sim:
        control = rtde_control.RTDEControlInterface(sim.host)
        ...
        print(sim.stats()["motion_commands"])
"""

from __future__ import annotations

import json
import select
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path
from typing import Any


class UrSimProcess:
    """``posedyn ursim --host HOST --pipeline PIPELINE ARGS...``, started and ready.

    Parameters
    ----------
    pipeline : path-like
        The pipeline.
    host : str
        The loopback address.
    *args
        More options of ``posedyn ursim`` (``--hand``, ``--pstop-at``, …).
    timeout : float
        Seconds to wait for the ready line.

    Raises
    ------
    RuntimeError
        If the emulator exits or prints no ready line in time (with its stderr).
    """

    def __init__(
        self, pipeline: str | Path, host: str, *args: object, timeout: float = 120.0
    ) -> None:
        self.host = host
        cmd = [sys.executable, "-m", "posedyn_cli", "ursim", "--host", host,
               "--pipeline", str(pipeline), *map(str, args)]  # fmt: skip
        self.proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        assert self.proc.stdout is not None
        end, line = time.monotonic() + timeout, ""
        while time.monotonic() < end and self.proc.poll() is None:
            if select.select([self.proc.stdout], [], [], 0.5)[0]:
                line = self.proc.stdout.readline()
                break
        if not line.startswith("ursim ready"):
            self.proc.kill()
            err = self.proc.communicate()[1]
            raise RuntimeError(f"posedyn ursim did not start: {line.strip()!r} {err.strip()}")
        self.ready_line = line.strip()
        self.stderr = ""

    def dashboard(self, command: str, timeout: float = 10.0) -> str:
        """One dashboard command's answer."""
        with socket.create_connection((self.host, 29999), timeout=timeout) as s:
            f = s.makefile("rw")
            f.readline()  # the welcome line
            f.write(command + "\n")
            f.flush()
            return f.readline().rstrip("\n")

    def stats(self) -> dict[str, Any]:
        """The emulator's counters and timing (the dashboard's ``ursim stats``)."""
        return dict(json.loads(self.dashboard("ursim stats")))

    def stop(self) -> int:
        """SIGINT, wait, and the exit code (130: interrupted, as any posedyn command);
        the emulator's stderr is then in :attr:`stderr`."""
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)
            try:
                self.proc.wait(30)
            except subprocess.TimeoutExpired:
                self.proc.kill()
        self.stderr = self.proc.communicate()[1]
        return int(self.proc.returncode)

    def __enter__(self) -> UrSimProcess:
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()
