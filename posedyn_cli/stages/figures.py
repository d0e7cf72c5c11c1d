"""``posedyn figures``: the paper's figures from run directories and plan files.

Inputs are classified by what they are:

- a **plan** file (trajectory Parquet of kind ``plan``, ``posedyn plan``): all plans given
  go into one ``fig7-rollouts`` figure (Fig. 7), with their pose errors against the demo
  path of the model that made them (or ``--demo``);
- a **run directory** of ``posedyn reproduce`` (or a directory of its ``rep-XX`` repeats):
  a ``run-PLANNER-SCENARIO`` figure of its first repeat, and every repeat of every run
  directory goes into the ``compare`` bar chart (mean ± sd per planner and scenario, as
  ``posedyn compare`` tabulates them).

The demo path (for the errors) and the mold (drawn under the paths) come from the files the
runs and plans record (``metrics.json``'s ``demo`` and ``pipeline``; the plan's ``model``),
resolved from the current directory, unless ``demo``/``pipeline`` are given.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from posedyn_cli.config import section
from posedyn_cli.errors import ConfigError, DataError
from posedyn_cli.geometry.mold import MoldConfig
from posedyn_cli.io.atomic import staged_directory
from posedyn_cli.io.markers import marker_writer
from posedyn_cli.io.outputs import check_output_dir, claim_output
from posedyn_cli.io.run_dir import RunDir, read_run_dir
from posedyn_cli.io.trajectory import (
    Trajectory,
    parse_schema,
    read_parquet_table,
    read_trajectory,
)
from posedyn_cli.metrics import DemoPath
from posedyn_cli.report.columns import METRICS
from posedyn_cli.report.statistics import aggregate, expand_run_dirs
from posedyn_cli.stages.pipeline_tables import load_checked_pipeline
from posedyn_cli.viz import figures as vf
from posedyn_cli.viz.rerun_log import load_mold_mesh

__all__ = ["COMPARE_METRICS", "FiguresResult", "make_figures"]

#: The metrics of ``compare`` drawn as bars (its keys); the machine-dependent ones are not.
COMPARE_METRICS = (
    "position_rmse_mm",
    "orientation_rmse_deg",
    "force_rmse_n",
    "max_force_error_n",
    "coverage_pct",
    "resume_distance_mm",
)


@dataclass
class FiguresResult:
    """The files ``make_figures`` wrote (images and sidecars), by figure name."""

    out_dir: Path
    files: dict[str, list[Path]] = field(default_factory=dict)

    @property
    def images(self) -> list[Path]:
        """The image files, in the order written."""
        return [p for paths in self.files.values() for p in paths if p.suffix != ".json"]


def _resolve(recorded: object, what: str, source: Path) -> Path:
    if not isinstance(recorded, str) or not recorded:
        raise DataError(f"records no {what} path; give --{what}", source)
    path = Path(recorded)
    if not path.exists():
        raise DataError(
            f"its {what} {recorded!r} is not found from the current directory; "
            f"run from where it was made or give --{what}",
            source,
        )
    return path


def _mold_top(pipeline_path: Path) -> vf.MoldTop:
    pipeline = load_checked_pipeline(pipeline_path)
    mold = section(pipeline, "mold", MoldConfig)
    mesh = load_mold_mesh(pipeline.resolve(mold.stl), mold.position)
    v = mesh.vertices
    # the top surface: the triangles that face up (the sides and the bottom would cover it)
    up = mesh.normals[mesh.faces, 2].mean(axis=1) > 0.3
    return vf.MoldTop(v[:, 0].copy(), v[:, 1].copy(), v[:, 2].copy(), mesh.faces[up])


def _is_plan(path: Path) -> bool:
    if not path.is_file():
        return False
    kind, _ = parse_schema(read_parquet_table(path), path)
    return kind == "plan"


def _plan_demo(plan: Trajectory, path: Path, demo: Path | None) -> tuple[Path, DemoPath]:
    if demo is not None:
        d = read_trajectory(demo, min_rows=2)
        return demo, DemoPath.from_trajectory(d)
    from posedyn_cli.learning.models import load_model_file

    model_path = _resolve(plan.meta.get("model"), "model", path)
    arrays = load_model_file(model_path).arrays
    return model_path, DemoPath(arrays["demo_positions"], arrays["demo_quaternions"])


def _rollouts(plans: Sequence[Path], demo: Path | None, mold: vf.MoldTop | None) -> vf.Drawing:
    series = []
    demo_xyz = None
    sources = []
    for path in plans:
        plan = read_trajectory(path, kinds=("plan",), min_rows=1)
        src, dpath = _plan_demo(plan, path, demo)
        if demo_xyz is None:
            demo_xyz = dpath.positions
            sources.append(str(src))
        pos_err, ori_err, _ = dpath.errors(plan.positions, plan.quaternions)
        pert = (
            plan.data["perturbation"].to_numpy() != 0
            if "perturbation" in plan.data
            else np.zeros(len(plan), dtype=bool)
        )
        series.append(vf.RolloutSeries(path.stem, plan.t, plan.positions, pos_err, ori_err, pert))
        sources.append(str(path))
    assert demo_xyz is not None
    drawing = vf.rollouts_figure(demo_xyz, series, mold)
    drawing.sources = sources
    return drawing


def _run_series(run: RunDir, dpath: DemoPath) -> vf.RunSeries:
    assert run.run is not None
    d = run.run.data
    pos_err, ori_err, _ = dpath.errors(run.run.positions, run.run.quaternions)
    seed = run.metrics.get("seed")
    title = f"{run.planner} / {run.scenario}" + (f" / seed {seed}" if seed is not None else "")
    if run.aborted:
        title += f" (aborted: {run.metrics.get('abort_reason')})"
    return vf.RunSeries(
        title=title,
        t=run.run.t,
        positions=run.run.positions,
        position_error=pos_err,
        orientation_error=ori_err,
        fn=d["fn"].to_numpy(np.float64),
        fd=d["fd"].to_numpy(np.float64),
        subtask=d["subtask"].to_numpy(np.int64),
        interactions=list(run.metrics.get("interactions") or []),
    )


def _unique(name: str, taken: dict[str, list[Path]]) -> str:
    if name not in taken:
        return name
    k = 2
    while f"{name}-{k}" in taken:
        k += 1
    return f"{name}-{k}"


def make_figures(
    inputs: Sequence[str | Path],
    out_dir: str | Path,
    demo: str | Path | None = None,
    pipeline: str | Path | None = None,
    formats: Sequence[str] = ("png",),
    dpi: int = 110,
) -> FiguresResult:
    """Draw the figures of the given plans and run directories into ``out_dir``.

    Parameters
    ----------
    inputs : sequence of path-like
        Plan files and run directories (see the module docstring).
    out_dir : path-like
        Directory for the figures: a new or empty one, or one ``figures`` wrote before,
        which is replaced whole (:func:`posedyn_cli.io.outputs.check_output_dir`); the
        figures are drawn into a staging directory, so a failure leaves nothing.
    demo : path-like, optional
        The demo trajectory the pose errors are measured against (default: the one each
        input records).
    pipeline : path-like, optional
        The pipeline whose ``[mold]`` is drawn (default: the one each run records).
    formats : sequence of {"png", "svg"}
    dpi : int
        Resolution of the PNG files.

    Raises
    ------
    DataError
        An input that is neither a plan nor a run directory, or a recorded file not found.
    ConfigError
        Bad formats or dpi.
    """
    if not inputs:
        raise ConfigError("figures: give at least one RUN_DIR or PLAN")
    bad = [f for f in formats if f not in vf.FORMATS]
    if bad or not formats:
        raise ConfigError(
            f"option --format: {', '.join(bad) or 'none'}, expected " + " and/or ".join(vf.FORMATS)
        )
    if not 10 <= dpi <= 1000:
        raise ConfigError(f"option --dpi: {dpi}, expected 10..1000")
    demo_path = Path(demo) if demo is not None else None
    plans: list[Path] = []
    run_groups: list[list[Path]] = []
    for item in map(Path, inputs):
        if item.is_dir():
            reps = expand_run_dirs([item])
            run_groups.append(reps)
        elif item.is_file() and _is_plan(item):
            plans.append(item)
        elif item.exists():
            raise DataError(
                "is neither a plan file (posedyn plan) nor a run directory (posedyn reproduce)",
                item,
            )
        else:
            raise DataError("no such file or directory", item)
    out = Path(out_dir)
    inputs_used = [*inputs, demo, pipeline]
    with claim_output(out):
        check_output_dir(out, ("figures",), inputs_used, what="posedyn figures")
        with staged_directory(out, marker_writer("figures")) as staged:
            result = _draw(plans, run_groups, staged.path, demo_path, pipeline, formats, dpi)
    # the figures were drawn into the staging directory: name them where they are now
    result.out_dir = out
    result.files = {name: [out / p.name for p in paths] for name, paths in result.files.items()}
    return result


def _draw(
    plans: list[Path],
    run_groups: list[list[Path]],
    out: Path,
    demo_path: Path | None,
    pipeline: str | Path | None,
    formats: Sequence[str],
    dpi: int,
) -> FiguresResult:
    result = FiguresResult(out)

    def save(drawing: vf.Drawing, name: str) -> None:
        name = _unique(name, result.files)
        result.files[name] = vf.save_drawing(drawing, out, name, formats, dpi)

    molds: dict[Path, vf.MoldTop] = {}
    if pipeline is not None:
        molds[Path(pipeline)] = _mold_top(Path(pipeline))
    if plans:
        mold = molds[Path(pipeline)] if pipeline is not None else None
        save(_rollouts(plans, demo_path, mold), "fig7-rollouts")
    all_runs: list[RunDir] = []
    for group in run_groups:
        runs = [read_run_dir(p) for p in group]
        all_runs += runs
        first = runs[0]
        dsrc = demo_path or _resolve(first.metrics.get("demo"), "demo", first.path)
        dtraj = read_trajectory(dsrc, min_rows=2)
        psrc = (
            Path(pipeline)
            if pipeline is not None
            else _resolve(first.metrics.get("pipeline"), "pipeline", first.path)
        )
        if psrc not in molds:
            molds[psrc] = _mold_top(psrc)
        drawing = vf.run_figure(
            _run_series(first, DemoPath.from_trajectory(dtraj)), dtraj.positions, molds[psrc]
        )
        drawing.sources = [str(first.path), str(dsrc), str(psrc)]
        save(drawing, f"run-{first.planner}-{first.scenario}")
    if all_runs:
        rows = aggregate(all_runs)
        by_key = {m.key: m for m in METRICS}
        labels = [by_key[k].label for k in COMPARE_METRICS]
        bar_rows = []
        for row in rows:
            stats = {}
            for key, label in zip(COMPARE_METRICS, labels, strict=True):
                s = row.stats.get(key)
                if s is not None and math.isfinite(s.mean):
                    stats[label] = (s.mean, s.std if math.isfinite(s.std) else 0.0)
            notes = [
                f"{len(group)}/{row.n_runs} {what}"
                for group, what in ((row.aborted, "aborted"), (row.left_out, "left out"))
                if group
            ]
            note = ", ".join(notes)
            bar_rows.append((row.planner, row.scenario, stats, note))
        drawing = vf.compare_figure(bar_rows, labels)
        drawing.sources = [str(r.path) for r in all_runs]
        save(drawing, "compare")
    return result
