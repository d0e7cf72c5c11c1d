"""Per-period timing of the robot path against ``posedyn ursim``, and its errors.

Run::

    .venv/bin/python benchmarks/robot_timing.py --model build/model-ds.npz \
        [--periods 0.02 0.002] [--host 127.0.0.61] [--sim-run build/runs/ds-nominal/rep-00] \
        [--servo servoL|speedL] [--lookahead-time 0.1] [--servo-gain 300]

For each control period it starts ``posedyn ursim`` (``pipelines/layup.toml``, the arm at
the ``nominal`` start of the shipped demo 2) in a subprocess, runs ``reproduce --robot``'s
stage (:func:`posedyn_cli.stages.robot_run.reproduce_on_robot`, ``--planner ds``,
``--scenario nominal``, ``--max-overrun 10`` so that the timing is measured, not cut
short) and prints, from the run's ``run.parquet``, the median, 95th and 99th percentile and
maximum of each part of a period, ms: ``receive`` (``robot_read_s``: the RTDE state read
and converted, the safety checks of a reading), ``planner`` (``step_time``), ``command``
(``robot_command_s``: the limits checked, the watchdog kicked, ``servoL`` sent),
``work`` (``robot_work_s``: the period from its start to the command sent) and ``wait``
(``robot_wait_s``: ``waitPeriod`` and the robot's clock); then the run's errors beside
those of an in-process run (``--sim-run``, a run directory of ``posedyn reproduce``) and
the emulator's own overruns and slip. The model file is fitted with ``posedyn fit
datasets/demos/layup-demo2.parquet -o MODEL``.
"""

from __future__ import annotations

import argparse
import json
import math
import select
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from posedyn_cli.io.run_dir import RunDir, read_run_dir
from posedyn_cli.robot.client import connect
from posedyn_cli.robot.ur_robot import ServoSettings
from posedyn_cli.stages.robot_run import RobotOptions, reproduce_on_robot

REPO = Path(__file__).resolve().parents[1]
PIPELINE = REPO / "pipelines" / "layup.toml"
DEMO = REPO / "datasets" / "demos" / "layup-demo2.parquet"
PARTS = (
    ("receive", "robot_read_s"),
    ("planner", "step_time"),
    ("command", "robot_command_s"),
    ("work", "robot_work_s"),
    ("wait", "robot_wait_s"),
)
ERRORS = (
    ("position_rmse_m", 1e3, "position RMSE (mm)"),
    ("orientation_rmse_rad", 180 / math.pi, "orientation RMSE (deg)"),
    ("force_rmse_n", 1.0, "force RMSE (N)"),
    ("coverage", 100.0, "coverage (%)"),
    ("duration_s", 1.0, "duration (s)"),
)


def _emulator(host: str, stats: Path) -> subprocess.Popen[str]:
    cmd = [sys.executable, "-m", "posedyn_cli", "ursim", "--host", host,
           "--pipeline", str(PIPELINE), "--start", "nominal", "--demo", str(DEMO),
           "--stats", str(stats)]  # fmt: skip
    proc = subprocess.Popen(
        cmd, cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )
    assert proc.stdout is not None
    end = time.monotonic() + 120
    while time.monotonic() < end and proc.poll() is None:
        ready = select.select([proc.stdout], [], [], 0.5)[0]
        if ready and proc.stdout.readline().startswith("ursim ready"):
            return proc
    proc.kill()
    raise SystemExit(f"posedyn ursim did not start: {proc.communicate()[1]}")


def measure(
    model: Path, period: float, host: str, out: Path, servo: ServoSettings
) -> tuple[dict[str, Any], Path]:
    """One run at ``period``; the emulator's summary and the run directory."""
    stats = out / f"ursim-{period:g}.json"
    procs: list[subprocess.Popen[str]] = []

    def link(_host: str, p: float):  # the emulator's clock starts at the connection
        procs.append(_emulator(host, stats))
        return connect(host, p)

    try:
        res = reproduce_on_robot(
            PIPELINE, DEMO, model, "ds", "nominal", out / f"run-{period:g}",
            RobotOptions(host=host, max_overrun=10.0, servo=servo), control_period=period,
            confirm=lambda plan: True, link_factory=link,
        )  # fmt: skip
    finally:
        for proc in procs:
            proc.send_signal(signal.SIGINT)
            proc.wait(30)
    if res.run_dir is None:
        raise SystemExit("no run directory")
    if res.aborted:
        print(f"aborted: {res.aborted}", file=sys.stderr)
    return json.loads(stats.read_text()), res.run_dir


def _table(run: RunDir) -> pd.DataFrame:
    if run.run is None:
        raise SystemExit(f"{run.path}: no run.parquet")
    return run.run.data


def _row(values: np.ndarray) -> str:
    v = 1e3 * values
    return " | ".join(f"{x:.3f}" for x in (np.median(v), *np.percentile(v, [95, 99]), v.max()))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--model", type=Path, required=True, help="model-ds file of demo 2")
    ap.add_argument("--periods", type=float, nargs="+", default=[0.02, 0.002])
    ap.add_argument("--host", default="127.0.0.61")
    ap.add_argument("--sim-run", type=Path, default=None, help="an in-process run directory")
    ap.add_argument("--out", type=Path, default=None, help="keep the runs here")
    ap.add_argument("--servo", choices=("servoL", "speedL"), default="servoL")
    ap.add_argument("--lookahead-time", type=float, default=ServoSettings.lookahead_time)
    ap.add_argument("--servo-gain", type=float, default=ServoSettings.gain)
    args = ap.parse_args()
    out = args.out or Path(tempfile.mkdtemp(prefix="robot-timing-"))
    out.mkdir(parents=True, exist_ok=True)
    runs = []
    for period in args.periods:
        servo = ServoSettings(args.servo, args.lookahead_time, args.servo_gain)
        summary, run_dir = measure(args.model, period, args.host, out, servo)
        runs.append((period, summary, read_run_dir(run_dir)))
    print("| period | part | median (ms) | p95 (ms) | p99 (ms) | max (ms) |")
    print("|---:|---|---:|---:|---:|---:|")
    for period, _, run in runs:
        df = _table(run).iloc[:-1]  # the last row has no command after it
        for name, col in PARTS:
            print(f"| {1e3 * period:g} ms | {name} | {_row(df[col].to_numpy(float))} |")
    print()
    heads = [f"robot {1e3 * p:g} ms" for p, _, _ in runs]
    sim = read_run_dir(args.sim_run).metrics if args.sim_run is not None else None
    print("| metric | " + " | ".join([*(["in-process"] if sim else []), *heads]) + " |")
    print("|---|" + "---:|" * (len(heads) + (1 if sim else 0)))
    for key, scale, label in ERRORS:
        vals = [*([sim] if sim else []), *(r.metrics for _, _, r in runs)]
        print(f"| {label} | " + " | ".join(f"{scale * float(m[key]):.3f}" for m in vals) + " |")
    outcomes = [*([sim] if sim else []), *(r.metrics for _, _, r in runs)]
    print("| outcome | " + " | ".join(str(m.get("outcome")) for m in outcomes) + " |")
    print()
    for period, summary, run in runs:
        rt = run.metrics.get("real_time_factor")
        sent = run.metrics["extra"]["robot"]["motion_commands"]
        print(
            f"{1e3 * period:g} ms: {len(_table(run))} periods, {sent} "
            f"motion commands; emulator overruns {summary.get('overruns')}, slip "
            f"{summary.get('slip_ms')} ms, real-time factor of the run {rt:.2f}"
        )
    print(
        f"{args.servo} (look-ahead {args.lookahead_time:g} s, gain {args.servo_gain:g}); "
        f"runs in {out}"
    )


if __name__ == "__main__":
    main()
