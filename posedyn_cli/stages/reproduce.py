"""The ``reproduce`` stage: run a planner in the MuJoCo cell under a scenario, write a run dir.

One run writes ``RUN_DIR/{run.parquet, events.parquet, metrics.json, run.rrd}``
(:mod:`posedyn_cli.io.run_dir`). With ``repeats > 1`` each repeat ``k`` runs with seed
``seed + k`` and the seeded variations of ``[reproduce.variations]`` (sensor noise,
operator timing and pull, friction), in parallel worker processes, into
``RUN_DIR/rep-XX``, and ``RUN_DIR/repeats.json`` summarises them (mean and spread).

A run that ends with a safety stop (force over the sensor range, joint or speed limit, no
progress) is still written, marked aborted; :func:`reproduce` reports it and the command
exits with status 1.

What ``-o RUN_DIR`` may replace (:func:`posedyn_cli.io.outputs.check_output_run_dir`): a
run or repeats directory that posedyn wrote (its ``.posedyn-output`` marker says so) and
nothing was added to, or an empty one; anything else is refused before the run. The
output is locked while the command runs: a second ``reproduce`` into it fails at once.
A run that fails or is interrupted leaves ``RUN_DIR`` as it was. A run
that ends aborted does not replace a previous run without aborts unless
``allow_aborted``: it is written beside it, into ``RUN_DIR.aborted``, and the previous
run is kept.
"""

from __future__ import annotations

import functools
import json
import math
import os
import shlex
import sys
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from posedyn_cli import planners
from posedyn_cli.config import section
from posedyn_cli.errors import ConfigError
from posedyn_cli.geometry.mold import MoldConfig
from posedyn_cli.geometry.rigid import RigidTransform
from posedyn_cli.io.atomic import atomic_path, staged_directory
from posedyn_cli.io.markers import marker_writer
from posedyn_cli.io.outputs import check_output_run_dir, holds_aborted_run, writes_outputs
from posedyn_cli.io.provenance import environment, package_sha256
from posedyn_cli.io.run_dir import RunInfo, file_sha256, write_run_dir
from posedyn_cli.io.trajectory import Trajectory, read_trajectory
from posedyn_cli.stages.pipeline_tables import load_checked_pipeline
from posedyn_cli.stages.refixture import (
    MoldPose,
    check_pose_mold,
    mold_move,
    moved_demo,
    parse_mold_pose,
)
from posedyn_cli.stages.reproduce_run import (
    RunOutcome,
    RunRequest,
    load_run_planner,
    simulate,
)
from posedyn_cli.stages.workers import worker_pool
from posedyn_cli.task.config import load_reproduce_settings
from posedyn_cli.viz.rerun_log import MoldMesh, load_mold_mesh, write_run_rrd

#: Metrics summarised over repeats in ``repeats.json``.
SUMMARY_KEYS = (
    "position_rmse_m",
    "orientation_rmse_rad",
    "force_rmse_n",
    "max_force_error_n",
    "coverage",
    "final_distance_m",
    "resume_distance_max_m",
    "impact_ratio",
    "duration_s",
    "real_time_factor",
)


@dataclass(frozen=True)
class ReproduceResult:
    """What :func:`reproduce` did.

    Attributes
    ----------
    run_dirs : list of Path
        The run directories written (one, or one per repeat).
    metrics : list of dict
        Their ``metrics.json`` contents (as computed).
    aborted : list of str
        ``"<dir>: <reason>"`` for each aborted run.
    kept : Path or None
        The previous run directory that was kept because this run ended aborted (the run
        went to ``run_dirs``, beside it).
    """

    run_dirs: list[Path]
    metrics: list[dict[str, Any]]
    aborted: list[str]
    kept: Path | None = None


def check_request(request: RunRequest) -> None:
    """Refuse an unknown planner or a control period that is not > 0 (ConfigError)."""
    planners.get(request.planner)
    if request.control_period is not None and not request.control_period > 0:
        raise ConfigError(f"--control-period must be > 0 s, got {request.control_period}")


@dataclass(frozen=True)
class _RunFiles:
    """What the run directory needs of the input files, read once before any simulation."""

    mold_mesh: MoldMesh
    demo: Trajectory
    pipeline_sha256: str
    model_sha256: str | None


@functools.lru_cache(maxsize=4)
def _run_files(
    pipeline_path: Path, demo_path: Path, model_path: Path | None, mold_pose: MoldPose | None = None
) -> _RunFiles:
    # cached per process: repeats (forked workers) share the parent's copy
    pipeline = load_checked_pipeline(pipeline_path)
    mold = section(pipeline, "mold", MoldConfig)
    demo = read_trajectory(demo_path, kinds=("demo", "trajectory"), min_rows=3)
    if mold_pose is None and not any(mold.rotation):
        mesh = load_mold_mesh(pipeline.resolve(mold.stl), mold.position)
    else:  # shown where the mold stands now (turned), with the demo moved along
        place = RigidTransform.from_pose(*(mold.pose if mold_pose is None else mold_pose))
        mesh = load_mold_mesh(pipeline.resolve(mold.stl), (0.0, 0.0, 0.0))
        mesh = replace(
            mesh, vertices=place.points(mesh.vertices), normals=mesh.normals @ place.rotation.T
        )
        move = mold_move(pipeline, mold_pose)
        if move is not None:
            demo = moved_demo(demo, move)
    return _RunFiles(
        mold_mesh=mesh,
        demo=demo,
        pipeline_sha256=file_sha256(pipeline_path),
        model_sha256=None if model_path is None else file_sha256(model_path),
    )


def _write(out: Path, request: RunRequest, outcome: RunOutcome, command: str | None) -> Path:
    files = _run_files(request.pipeline, request.demo, request.model, request.mold_pose)
    mesh, demo = files.mold_mesh, files.demo
    aborted = outcome.end_state == "aborted"
    info = RunInfo(
        planner=outcome.planner_name,
        scenario=request.scenario,
        pipeline=str(request.pipeline),
        pipeline_sha256=files.pipeline_sha256,
        seed=request.seed,
        aborted=aborted,
        abort_reason=outcome.abort_reason,
        wall_time_s=outcome.wall_time,
        model=None if request.model is None else str(request.model),
        model_sha256=files.model_sha256,
        demo=str(request.demo),
        control_period=outcome.metrics.get("control_period_s"),
        command=command,
        code_sha256=package_sha256(),
        environment=environment(),
        extra={"end_state": outcome.end_state, **_jsonable(outcome.extra)},
    )
    name = f"{outcome.planner_name} / {request.scenario} / seed {request.seed}"

    def rrd(path: Path) -> None:
        write_run_rrd(
            path,
            outcome.run,
            outcome.events,
            demo=demo,
            mold=mesh,
            arm=outcome.arm,
            recording_name=name,
            properties={"end": outcome.end_state, "abort_reason": outcome.abort_reason or ""},
            metrics=outcome.metrics,
        )

    return write_run_dir(
        out, outcome.run, outcome.events, outcome.metrics, info, rrd, arm=outcome.arm
    )


def _jsonable(d: dict[str, Any]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for k, v in d.items():
        if isinstance(v, np.ndarray):
            v = v.tolist()
        elif isinstance(v, np.generic):
            v = v.item()
        elif isinstance(v, list | tuple):
            v = [x if isinstance(x, str) else float(x) for x in v]
        elif isinstance(v, dict):
            v = _jsonable(v)
        out[k] = v
    return out


def run_and_write(
    request: RunRequest, out: Path, command: str | None, extra: dict[str, Any] | None = None
) -> tuple[Path, dict[str, Any], str | None]:
    """Simulate one run and write its directory; its path, metrics and abort reason.

    Parameters
    ----------
    request : RunRequest
        The run.
    out : Path
        The run directory (written atomically).
    command : str or None
        The command line, stored in the run's metadata.
    extra : dict, optional
        Further facts stored in the run's ``extra`` metadata (e.g. a sweep point).
    """
    outcome = simulate(request)
    if extra:
        outcome = replace(outcome, extra={**outcome.extra, **extra})
    path = _write(out, request, outcome, command)
    metrics = json.loads((path / "metrics.json").read_text())
    reason = outcome.abort_reason if outcome.end_state == "aborted" else None
    return path, metrics, reason


def _one(args: tuple[RunRequest, Path, str | None]) -> tuple[Path, dict[str, Any], str | None]:
    request, out, command = args
    return run_and_write(request, out, command)


@writes_outputs("out")
def reproduce(
    pipeline: Path,
    demo: Path,
    model: Path | None,
    planner: str,
    scenario: str,
    out: Path,
    seed: int = 0,
    repeats: int = 1,
    control_period: float | None = None,
    jobs: int | None = None,
    progress: Callable[[float], None] | None = None,
    command: str | None = None,
    on_repeat_done: Callable[[], None] | None = None,
    allow_aborted: bool = False,
    mold_pose: str | Path | None = None,
) -> ReproduceResult:
    """Run the reproduction(s) and write the run directory (or one per repeat).

    Parameters
    ----------
    pipeline, demo : Path
        Pipeline file and demo 2 (the offline planner's trajectory and the metrics'
        reference).
    model : Path or None
        Model file of kind ``model-ds`` (``planner="ds"``) or ``model-dmp`` (``"dmp"``).
    planner : {"ds", "dmp", "offline"}
    scenario : str
        Name of a ``[scenarios.*]`` table.
    out : Path
        The run directory.
    seed : int
        Seed of the run (repeat k uses ``seed + k``).
    repeats : int
        Number of seeded variations (``>= 1``); above 1 they run in parallel.
    control_period : float, optional
        Overrides ``[cell].control_period``, s.
    jobs : int, optional
        Worker processes for repeats (default: the CPU count).
    progress : callable, optional
        Called with the simulated time (s) of a single run.
    command : str, optional
        The command line, stored in the run's metadata.
    on_repeat_done : callable, optional
        Called once per finished repeat (``repeats > 1``), e.g. to advance a progress bar.
    allow_aborted : bool
        Let a run that ends aborted replace a previous run without aborts (otherwise it
        goes to ``<out>.aborted`` and the previous run is kept; see the module docstring).
    mold_pose : str or Path, optional
        The mold's pose now, when it was fixtured again elsewhere than ``[mold]`` (a
        ``mold-pose/1`` file or ``x,y,z[,rx,ry,rz]``, m and rad): the taught task moves
        with it (:mod:`posedyn_cli.stages.refixture`).

    Raises
    ------
    ConfigError, DataError
        Before anything runs, for bad options, pipeline tables or input files, or an
        output that may not be replaced.
    """
    pose = None if mold_pose is None else parse_mold_pose(mold_pose)
    request = RunRequest(
        Path(pipeline),
        Path(demo),
        None if model is None else Path(model),
        planner,
        scenario,
        seed,
        False,
        control_period,
        pose,
    )
    check_request(request)
    if repeats < 1:
        raise ConfigError(f"--repeats must be >= 1, got {repeats}")
    # fail early, before any directory is made: tables, demo, model kind
    settings = load_reproduce_settings(load_checked_pipeline(request.pipeline), scenario)
    load_run_planner(
        request, read_trajectory(request.demo, kinds=("demo", "trajectory"), min_rows=3), settings
    )
    # the run dir's inputs, now
    _run_files(request.pipeline, request.demo, request.model, request.mold_pose)
    out = Path(out)
    pose_file = Path(mold_pose) if mold_pose is not None and Path(mold_pose).is_file() else None
    if pose_file is not None:
        check_pose_mold(pose_file, _mold_path(request.pipeline))
    inputs = (
        request.pipeline,
        request.demo,
        request.model,
        _mold_path(request.pipeline),
        pose_file,
    )
    check_output_run_dir(out, inputs)
    if repeats == 1:
        outcome = simulate(request, progress)
        target, kept = _target(out, outcome.end_state == "aborted", allow_aborted, inputs)
        path = _write(target, request, outcome, command)
        metrics = json.loads((path / "metrics.json").read_text())
        aborted = [f"{path}: {outcome.abort_reason}"] if outcome.end_state == "aborted" else []
        return ReproduceResult([path], [metrics], aborted, kept)
    workers = max(1, min(repeats, jobs or os.cpu_count() or 1))
    # the repeats directory is replaced whole: no rep-XX of an earlier, longer run lingers
    with staged_directory(out, marker_writer("repeats")) as staged:
        tmp = staged.path
        tasks = [
            (replace(request, seed=seed + k, vary=True), tmp / f"rep-{k:02d}", command)
            for k in range(repeats)
        ]
        results = []
        if workers == 1:
            for task in tasks:
                results.append(_one(task))
                if on_repeat_done is not None:
                    on_repeat_done()
        else:
            with worker_pool(workers) as pool:
                for r in pool.imap(_one, tasks, chunksize=1):
                    results.append(r)
                    if on_repeat_done is not None:
                        on_repeat_done()
        staged.target, kept = _target(
            out, any(r[2] is not None for r in results), allow_aborted, inputs
        )
        dest = staged.target
        dirs = [dest / r[0].name for r in results]
        metrics = [r[1] for r in results]
        aborted = [f"{dest / r[0].name}: {r[2]}" for r in results if r[2] is not None]
        write_repeats_summary(tmp / "repeats.json", request, dirs, metrics)
    return ReproduceResult(dirs, metrics, aborted, kept)


def _mold_path(pipeline_path: Path) -> Path:
    pipeline = load_checked_pipeline(pipeline_path)
    return pipeline.resolve(section(pipeline, "mold", MoldConfig).stl)


def _target(
    out: Path, aborted: bool, allow_aborted: bool, inputs: tuple[Path | None, ...]
) -> tuple[Path, Path | None]:
    """Where a finished run goes, and the previous run kept in ``out`` (if any).

    Checked again now, after the run: the output may have changed meanwhile.
    """
    state = check_output_run_dir(out, inputs)
    if aborted and not allow_aborted and state in ("run", "repeats") and not holds_aborted_run(out):
        beside = out.with_name(f"{out.name}.aborted")
        check_output_run_dir(beside, inputs)
        return beside, out
    return out, None


def write_repeats_summary(
    path: Path, request: RunRequest, dirs: list[Path], metrics: list[dict[str, Any]]
) -> None:
    """Write ``repeats.json``: the runs, their counts and mean/sd/min/max of each metric."""
    summary: dict[str, Any] = {
        "planner": metrics[0].get("planner"),
        "scenario": request.scenario,
        "repeats": len(dirs),
        "runs": [d.name for d in dirs],
        "completed": sum(bool(m.get("completed")) for m in metrics),
        "incomplete": sum(m.get("outcome") == "incomplete" for m in metrics),
        "aborted": sum(bool(m.get("aborted")) for m in metrics),
        "perturbation_missed": sum(bool(m.get("perturbation_missed")) for m in metrics),
    }
    for key in SUMMARY_KEYS:
        vals = np.array(
            [m.get(key) for m in metrics if isinstance(m.get(key), int | float)], dtype=float
        )
        vals = vals[np.isfinite(vals)]
        summary[key] = (
            {
                "mean": float(vals.mean()),
                "std": float(vals.std(ddof=1)) if vals.size > 1 else 0.0,
                "min": float(vals.min()),
                "max": float(vals.max()),
                "n": int(vals.size),
            }
            if vals.size
            else None
        )
    with atomic_path(path) as tmp:
        tmp.write_text(json.dumps(summary, indent=2) + "\n")


def command_line() -> str:
    """The current process's command line, shell-quoted (stored in the run metadata)."""
    return " ".join(shlex.quote(a) for a in sys.argv)


def format_summary(result: ReproduceResult) -> str:
    """A few lines for the terminal: where it went and the headline metrics."""
    lines = []
    for path, m in zip(result.run_dirs, result.metrics, strict=True):

        def f(key: str, scale: float, unit: str, m: dict[str, Any] = m) -> str:
            v = m.get(key)
            return (
                f"{v * scale:.2f} {unit}"
                if isinstance(v, int | float) and math.isfinite(v)
                else "n/a"
            )

        lines.append(
            f"{path}: {m.get('planner')} / {m.get('scenario')}: "
            f"pos {f('position_rmse_m', 1e3, 'mm')}, "
            f"ori {f('orientation_rmse_rad', 180 / math.pi, 'deg')}, "
            f"force {f('force_rmse_n', 1, 'N')} RMSE; coverage {f('coverage', 100, '%')}; "
            f"{m.get('outcome', '?')} ({m.get('outcome_reason') or m.get('end_state', '?')}), "
            f"{f('real_time_factor', 1, 'x')} real time"
        )
        extra = m.get("extra")
        for w in extra.get("warnings", []) if isinstance(extra, dict) else []:
            lines.append(f"{path}: warning: {w}")
    return "\n".join(lines)
