"""Measure the emulator's per-period step time with a ur_rtde client streaming servoL.

::

    python -m posedyn_cli.ursim.timing --pipeline pipelines/realistic.toml --seconds 20

starts ``posedyn ursim`` in a subprocess, connects ``RTDEControlInterface`` and
``RTDEReceiveInterface``, streams a servoL target (a 2 cm circle, 0.1 Hz) every ``--period``
s with ``initPeriod``/``waitPeriod`` while reading the TCP pose, and prints one JSON object:
the emulator's summary (step time mean/p50/p99/max of its 2 ms period, overruns, slip),
the machine's load average, and the client's view (periods run, the share of periods that
saw a new controller timestamp). Needs ur_rtde.
"""

from __future__ import annotations

import argparse
import importlib
import json
import math
import os
import select
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path


def _stats(host: str) -> dict:
    with socket.create_connection((host, 29999), timeout=10) as s:
        f = s.makefile("rw")
        f.readline()
        f.write("ursim stats\n")
        f.flush()
        return dict(json.loads(f.readline()))


def measure(pipeline: Path, host: str, seconds: float, period: float) -> dict:
    """Run the measurement (see the module docstring) and return its JSON object."""
    rtde_control = importlib.import_module("rtde_control")
    rtde_receive = importlib.import_module("rtde_receive")

    proc = subprocess.Popen(
        [sys.executable, "-m", "posedyn_cli", "ursim", "--host", host, "--pipeline",
         str(pipeline)],
        stdout=subprocess.PIPE,
        stderr=subprocess.DEVNULL,
        text=True,
    )  # fmt: skip
    assert proc.stdout is not None
    try:
        if not select.select([proc.stdout], [], [], 180)[0]:
            raise RuntimeError("posedyn ursim did not start within 180 s")
        proc.stdout.readline()
        # waitPeriod waits out the control interface's own period: give it the loop's
        c = rtde_control.RTDEControlInterface(host, 1.0 / period)
        r = rtde_receive.RTDEReceiveInterface(host)
        before = _stats(host)
        p0 = list(r.getActualTCPPose())
        n = int(seconds / period)
        fresh, last = 0, r.getTimestamp()
        t_start = time.perf_counter()
        for k in range(n):
            t0 = c.initPeriod()
            ts = r.getTimestamp()
            fresh += ts != last
            last = ts
            r.getActualTCPPose()
            a = 2 * math.pi * 0.1 * k * period
            target = list(p0)
            target[0] += 0.02 * (math.cos(a) - 1)
            target[1] += 0.02 * math.sin(a)
            target[2] += 0.02
            c.servoL(target, 0.1, 0.1, period, 0.1, 300)
            c.waitPeriod(t0)
        wall = time.perf_counter() - t_start
        c.servoStop()
        after = _stats(host)
        c.stopScript()
        c.disconnect()
        r.disconnect()
    finally:
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(30)
        except subprocess.TimeoutExpired:
            proc.kill()
    return {
        "command": f"python -m posedyn_cli.ursim.timing --pipeline {pipeline} "
        f"--seconds {seconds:g} --period {period:g}",
        "load_average_1min": os.getloadavg()[0],
        "cpus": os.cpu_count(),
        "client": {
            "periods": n,
            "period_s": period,
            "wall_s": round(wall, 3),
            "fresh_state_share": round(fresh / max(n, 1), 4),
        },
        "emulator_before_client_loop": {
            k: before[k] for k in ("cycles", "step_ms", "overruns", "slip_ms")
        },
        "emulator_after": {
            k: after[k]
            for k in (
                "cycles",
                "controller_time_s",
                "step_ms",
                "overruns",
                "max_late_ms",
                "slip_ms",
                "motion_commands",
            )
        },  # fmt: skip
    }


def main(argv: list[str] | None = None) -> None:
    """Command-line entry (see the module docstring)."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--pipeline", type=Path, default=Path("pipelines/realistic.toml"))
    ap.add_argument("--host", default="127.0.9.200")
    ap.add_argument("--seconds", type=float, default=20.0)
    ap.add_argument("--period", type=float, default=0.002)
    a = ap.parse_args(argv)
    print(json.dumps(measure(a.pipeline, a.host, a.seconds, a.period), indent=2))


if __name__ == "__main__":
    main()
