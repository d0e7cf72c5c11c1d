"""Small synthetic run directories for the metrics, viz and compare tests.

A fake run is a straight 0.1 m stroke along x_B at constant speed over a straight demo,
written through the real writers (``write_run_dir`` and ``write_run_rrd``), so the files are
exactly what ``reproduce`` would leave; the metrics can be overridden to set up a table.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from posedyn_cli.io.provenance import environment as provenance_environment
from posedyn_cli.io.provenance import package_sha256
from posedyn_cli.io.run_dir import (
    RUN_COLUMNS,
    Event,
    RunInfo,
    Subtask,
    events_frame,
    write_run_dir,
)
from posedyn_cli.io.trajectory import Trajectory, pose_frame
from posedyn_cli.metrics import compute_run_metrics
from posedyn_cli.outcome import decide_outcome
from posedyn_cli.viz.rerun_log import write_run_rrd

PIPELINE_SHA = "a" * 64


def straight_demo(n: int = 51, length: float = 0.1, duration: float = 2.0) -> Trajectory:
    """A straight demo along x_B from (0.4, 0, 0.15), identity orientation."""
    s = np.linspace(0.0, length, n)
    pos = np.stack([0.4 + s, np.zeros(n), np.full(n, 0.15)], axis=1)
    quat = np.tile([1.0, 0.0, 0.0, 0.0], (n, 1))
    return Trajectory(pose_frame(np.linspace(0.0, duration, n), pos, quat), kind="demo")


def run_frame(
    positions: np.ndarray,
    quaternions: np.ndarray,
    t: np.ndarray,
    subtask: np.ndarray,
    fn: np.ndarray,
    fd: np.ndarray,
) -> pd.DataFrame:
    """A ``run.parquet`` frame with the given pose/force/subtask columns, zeros elsewhere."""
    n = len(t)
    extra: dict[str, Any] = {
        c: np.zeros(n) for c in RUN_COLUMNS if c not in ("t", "x", "y", "z", "qw", "qx", "qy", "qz")
    }
    df = pose_frame(t, positions, quaternions, **extra)
    df[["cx", "cy", "cz"]] = positions
    df[["cqw", "cqx", "cqy", "cqz"]] = quaternions
    df["subtask"] = np.asarray(subtask, dtype=np.int64)
    df["fn"] = fn
    df["fz"] = fn
    df["fd"] = fd
    df["alpha"] = 1.0
    df["demo_index"] = np.linspace(0.0, 50.0, n)
    return df


def simple_run(n: int = 40, offset: float = 0.001) -> tuple[pd.DataFrame, Trajectory]:
    """A run that follows the straight demo ``offset`` m beside it, in contact throughout."""
    demo = straight_demo()
    t = np.arange(n) * 0.05
    pos = np.stack([np.linspace(0.4, 0.5, n), np.full(n, offset), np.full(n, 0.15)], axis=1)
    quat = np.tile([1.0, 0.0, 0.0, 0.0], (n, 1))
    sub = np.full(n, int(Subtask.EXECUTE))
    df = run_frame(pos, quat, t, sub, fn=np.full(n, 10.2), fd=np.full(n, 10.0))
    return df, demo


def make_run_dir(
    path: Path,
    planner: str = "ds",
    scenario: str = "nominal",
    seed: int = 0,
    overrides: Mapping[str, Any] | None = None,
    aborted: bool = False,
    abort_reason: str | None = None,
    pipeline_sha256: str = PIPELINE_SHA,
    wall_time_s: float = 0.1,
    code_sha256: str | None = None,
    environment: Mapping[str, str] | None = None,
) -> Path:
    """Write a fake run directory; ``overrides`` replace entries of the computed metrics.

    The run records the installed package's code hash unless ``code_sha256`` is given, and
    this process's environment unless ``environment`` is given.
    """
    df, demo = simple_run()
    events = [Event(0.0, "transition", int(Subtask.REACH), int(Subtask.EXECUTE), "|f_z| >= 3 N")]
    if aborted:
        events.append(Event(float(df["t"].iloc[-1]), "abort", reason=abort_reason or "stop"))
    ev = events_frame(events)
    metrics = compute_run_metrics(df, ev, demo)
    metrics.update(
        decide_outcome("aborted" if aborted else "done", abort_reason, metrics).as_metrics()
    )
    metrics.update(overrides or {})
    info = RunInfo(
        planner=planner,
        scenario=scenario,
        pipeline="pipelines/layup.toml",
        pipeline_sha256=pipeline_sha256,
        seed=seed,
        aborted=aborted,
        abort_reason=abort_reason,
        wall_time_s=wall_time_s,
        code_sha256=code_sha256 or package_sha256(),
        environment=dict(provenance_environment() if environment is None else environment),
    )
    return write_run_dir(
        path, df, events, metrics, info, rrd_writer=lambda p: write_run_rrd(p, df, ev, demo=demo)
    )
