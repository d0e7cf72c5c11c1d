"""``posedyn figures``: the paper's figures from run directories, plans, demos and models.

Inputs are classified by what they are:

- a **plan** file (trajectory Parquet of kind ``plan``, ``posedyn plan``): all plans given
  go into one ``fig7-rollouts`` figure (Fig. 7) and its 3-D view ``fig7-rollouts-3d``, with
  their pose errors against the demo path of the model that made them (or ``--demo``);
- a **demo** file (kind ``demo``, ``demo-record``): a ``fig6-NAME`` figure (Fig. 6) of its
  pose and contact force over time, beside the normals reference it followed: the
  ``reference`` file given among the inputs, else the one the demo records (``posedyn.meta``
  ``reference_file``), else none;
- a **model** file of the pose DS (``posedyn fit --method ds``): a ``fig3-NAME`` figure
  (Fig. 3) of the demo in the latent spaces A and C and in the space B;
- a **run directory** of ``posedyn reproduce`` (or a directory of its ``rep-XX`` repeats):
  ``run-PLANNER-SCENARIO`` (its first repeat in detail, top view), ``bands-PLANNER-SCENARIO``
  (every usable repeat as bands over normalised time) and ``3d-PLANNER-SCENARIO`` (every
  repeat's path in 3-D against the demo, the tool frames along the first); every repeat of
  every run directory goes into the ``compare`` bar chart (mean ± sd per planner and
  scenario, as ``posedyn compare`` tabulates them).

The demo path (for the errors) and the mold (drawn under the paths) come from the files the
runs and plans record (``metrics.json``'s ``demo`` and ``pipeline``; the plan's ``model``),
resolved from the current directory, unless ``demo``/``pipeline`` are given. The files are
read here; :mod:`posedyn_cli.viz` only draws arrays.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from posedyn_cli.config import section
from posedyn_cli.errors import ConfigError, DataError
from posedyn_cli.geometry.mold import MoldConfig
from posedyn_cli.geometry.quaternion import (
    make_continuous,
    quat_conj,
    quat_from_rotvec,
    quat_mul,
)
from posedyn_cli.interfaces.subtask import Subtask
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
from posedyn_cli.viz import figures_3d as v3
from posedyn_cli.viz import figures_bands as vb
from posedyn_cli.viz import figures_demo as vd
from posedyn_cli.viz.rerun_log import load_mold_mesh

if TYPE_CHECKING:
    from posedyn_cli.learning.pose_ds import PoseDSModel

__all__ = ["COMPARE_METRICS", "FiguresResult", "latent_spaces", "make_figures"]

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


def _resolve(recorded: object, what: str, source: Path, hint: str = "") -> Path:
    hint = hint or f"give --{what}"
    if not isinstance(recorded, str) or not recorded:
        raise DataError(f"records no {what} path; {hint}", source)
    path = Path(recorded)
    if not path.exists():
        raise DataError(
            f"its {what} {recorded!r} is not found from the current directory; "
            f"run from where it was made or {hint}",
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


#: The inputs a file can be, by its kind.
_FILE_KINDS = ("plan", "demo", "reference", "model")


def _file_kind(path: Path) -> str | None:
    """``plan``, ``demo``, ``reference`` or ``model`` (a ``.npz``), None for anything else."""
    if path.suffix == ".npz":
        return "model"
    kind, _ = parse_schema(read_parquet_table(path), path)
    return kind if kind in _FILE_KINDS else None


def _plan_demo(plan: Trajectory, path: Path, demo: Path | None) -> tuple[Path, DemoPath]:
    if demo is not None:
        d = read_trajectory(demo, min_rows=2)
        return demo, DemoPath.from_trajectory(d)
    from posedyn_cli.learning.models import load_model_file

    model_path = _resolve(plan.meta.get("model"), "model", path)
    arrays = load_model_file(model_path).arrays
    return model_path, DemoPath(arrays["demo_positions"], arrays["demo_quaternions"])


def _rollouts(
    plans: Sequence[Path], demo: Path | None, mold: vf.MoldTop | None
) -> tuple[vf.Drawing, vf.Drawing]:
    """Fig. 7 (top view and errors) and its 3-D view with the tool frames."""
    series = []
    paths = []
    demo_path: DemoPath | None = None
    sources = []
    for path in plans:
        plan = read_trajectory(path, kinds=("plan",), min_rows=1)
        src, dpath = _plan_demo(plan, path, demo)
        if demo_path is None:
            demo_path = dpath
            sources.append(str(src))
        pos_err, ori_err, _ = dpath.errors(plan.positions, plan.quaternions)
        pert = (
            plan.data["perturbation"].to_numpy() != 0
            if "perturbation" in plan.data
            else np.zeros(len(plan), dtype=bool)
        )
        series.append(vf.RolloutSeries(path.stem, plan.t, plan.positions, pos_err, ori_err, pert))
        paths.append(v3.PosePath(path.stem, plan.positions, plan.quaternions, frames=True))
        sources.append(str(path))
    assert demo_path is not None
    drawing = vf.rollouts_figure(demo_path.positions, series, mold)
    drawing.sources = sources
    demo_q = demo_path.quaternions
    assert demo_q is not None  # both demo sources carry orientations
    view = v3.paths_3d_figure(
        v3.PosePath("demo", demo_path.positions, demo_q, frames=False),
        paths,
        mold,
        title="Fig. 7: kinematic rollouts of the pose DS against the demo",
    )
    view.sources = list(sources)
    return drawing, view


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


def _usable(run: RunDir) -> bool:
    """Whether ``compare`` counts the run in its means (not aborted, not left out)."""
    return not run.aborted and not run.metrics.get("unusable_reason")


def _bands(runs: Sequence[RunDir], series: Sequence[vf.RunSeries]) -> vf.Drawing:
    """All usable repeats of one run directory as bands (all of them when none is usable)."""
    keep = [k for k, r in enumerate(runs) if _usable(r)]
    first = runs[0]
    title = f"{first.planner} / {first.scenario}: "
    if keep:
        title += f"{len(keep)} repeat{'s' if len(keep) != 1 else ''}"
        if len(keep) < len(runs):
            title += f" ({len(runs) - len(keep)} aborted or left out, not drawn)"
    else:
        keep = list(range(len(runs)))
        title += f"{len(runs)} repeat{'s' if len(runs) != 1 else ''}, none usable (all drawn)"
    durations = [float(series[k].t[-1] - series[k].t[0]) for k in keep]
    title += f"; T = {min(durations):.1f}–{max(durations):.1f} s"
    repeats = [
        vb.RepeatSeries(
            t=series[k].t,
            position_error=series[k].position_error,
            orientation_error=series[k].orientation_error,
            fn=series[k].fn,
            fd=series[k].fd,
            subtask=series[k].subtask,
        )
        for k in keep
    ]
    drawing = vb.bands_figure(title, repeats)
    drawing.sources = [str(runs[k].path) for k in keep]
    return drawing


def _view_3d(
    runs: Sequence[RunDir],
    series: Sequence[vf.RunSeries],
    demo: Trajectory,
    mold: vf.MoldTop | None,
) -> vf.Drawing:
    """Every repeat's path in 3-D against the demo; frames and marks on the first.

    The first repeat's marks are its grabs, releases and recontacts and, when it starts in
    free space (reach), the point where it first reaches contact.
    """
    paths = []
    for k, (r, s) in enumerate(zip(runs, series, strict=True)):
        assert r.run is not None
        seed = r.metrics.get("seed")
        label = f"seed {seed}" if seed is not None else r.path.name
        if r.aborted:
            label += " (aborted)"
        marks = []
        if k == 0:
            marks = vf.interaction_points(s.t, s.positions, s.interactions)
            # a run that starts in free space (Figs. 12-13): where it first reaches contact
            reached = np.flatnonzero(s.subtask == int(Subtask.EXECUTE))
            if s.subtask[0] == int(Subtask.REACH) and len(reached):
                marks.append(("first contact", "D", s.positions[reached[:1]]))
        paths.append(v3.PosePath(label, s.positions, r.run.quaternions, frames=k == 0, marks=marks))
    first = runs[0]
    title = f"{first.planner} / {first.scenario}: {len(runs)} repeat{'s' if len(runs) != 1 else ''}"
    title += f", tool frames on {paths[0].label} and the demo"
    drawing = v3.paths_3d_figure(
        v3.PosePath("demo", demo.positions, demo.quaternions, frames=True), paths, mold, title
    )
    drawing.sources = [str(r.path) for r in runs]
    return drawing


def _demo_figure(path: Path, reference: Path | None) -> vf.Drawing:
    """Fig. 6 of one demo file, beside its normals reference when there is one."""
    from posedyn_cli.learning.force_profile import demo_force_profile

    demo = read_trajectory(path, kinds=("demo",), min_rows=2)
    if reference is None and demo.meta.get("reference_file") is not None:
        reference = _resolve(
            demo.meta.get("reference_file"),
            "reference",
            path,
            hint="give the reference file (posedyn normals) among the inputs",
        )
    ref = None
    if reference is not None:
        r = read_trajectory(reference, kinds=("reference",), min_rows=2)
        ref = vd.PoseSeries(
            f"normals reference ({reference.name})", r.t, r.positions, r.quaternions
        )
    force = smoothed = None
    smoothing = ""
    frame = demo.wrench_frame
    if demo.has_wrench:
        force = demo.wrench[:, 2]
        if frame in (None, "E"):
            profile = demo_force_profile(demo, path=path)
            assert profile is not None
            smoothed = profile.values
            smoothing = f"GCV, λ = {profile.lam:.3g}"
    series = vd.DemoSeries(
        pose=vd.PoseSeries(path.name, demo.t, demo.positions, demo.quaternions),
        force=force,
        force_frame=frame,
        smoothed=smoothed,
        smoothing=smoothing,
        reference=ref,
    )
    drawing = vd.demo_figure(series, title=f"Fig. 6: the demonstration {path.name}")
    drawing.sources = [str(path)] + ([str(reference)] if reference is not None else [])
    return drawing


def latent_spaces(model: PoseDSModel) -> v3.LatentSpaces:
    """The demo of a fitted pose DS in the spaces A, C and B (Fig. 3).

    Parameters
    ----------
    model : PoseDSModel
        A fitted (or loaded) pose DS.

    Returns
    -------
    LatentSpaces
        B from eq. 8; A the straight line at the line parameters of the demo's points mapped
        back by ``h1⁻¹`` (so the figure shows the model's own latent line, whatever sample
        spacing the fit used), with ``q_A = g2(x_A)``; C the line with the identity;
        ``mapped`` is ``h1`` of the line, to lie on the demo where the matching fits.
    """
    x_b = model.demo_positions - model.x_end
    q_b = make_continuous(quat_mul(quat_conj(model.q_end), model.demo_quaternions))
    t = model.line_parameter(model.h1.inverse(x_b))
    x_a = t[:, None] * model.x_a1
    q_a = make_continuous(quat_from_rotvec(t[:, None] * model.rot_b1))
    identity = np.tile([1.0, 0.0, 0.0, 0.0], (len(t), 1))
    return v3.LatentSpaces(
        b=v3.PosePath("demo in B", x_b, q_b),
        a=v3.PosePath("line in A", x_a, q_a),
        c=v3.PosePath("line in C", x_a.copy(), identity),
        mapped=model.h1.forward(x_a),
    )


def _spaces_figure(path: Path) -> vf.Drawing:
    """Fig. 3 of a pose-DS model file."""
    from posedyn_cli.learning import pose_ds
    from posedyn_cli.learning.models import load_model_file, model_from_file

    mf = load_model_file(path)
    if mf.kind != pose_ds.MODEL_KIND:
        raise DataError(
            f"is a {mf.kind} model; Fig. 3 draws the spaces of one pose DS "
            f"({pose_ds.MODEL_KIND}, posedyn fit --method ds)",
            path,
        )
    model = model_from_file(mf, path)
    assert isinstance(model, pose_ds.PoseDSModel)  # the kind was checked above
    drawing = v3.spaces_figure(
        latent_spaces(model),
        title=f"Fig. 3: the trajectories in the spaces of the pose DS ({path.name})",
    )
    drawing.sources = [str(path)]
    return drawing


def _unique(name: str, taken: dict[str, list[Path]]) -> str:
    if name not in taken:
        return name
    k = 2
    while f"{name}-{k}" in taken:
        k += 1
    return f"{name}-{k}"


@dataclass
class _Inputs:
    plans: list[Path] = field(default_factory=list)
    demos: list[Path] = field(default_factory=list)
    references: list[Path] = field(default_factory=list)
    models: list[Path] = field(default_factory=list)
    run_groups: list[list[Path]] = field(default_factory=list)


def _classify(inputs: Sequence[str | Path]) -> _Inputs:
    found = _Inputs()
    for item in map(Path, inputs):
        if item.is_dir():
            found.run_groups.append(expand_run_dirs([item]))
            continue
        if not item.exists():
            raise DataError("no such file or directory", item)
        kind = _file_kind(item) if item.is_file() else None
        if kind is None:
            raise DataError(
                "is neither a plan file (posedyn plan), a demo (posedyn demo-record), a "
                "normals reference (posedyn normals), a model file (posedyn fit) nor a run "
                "directory (posedyn reproduce)",
                item,
            )
        {
            "plan": found.plans,
            "demo": found.demos,
            "reference": found.references,
            "model": found.models,
        }[kind].append(item)
    if len(found.references) > 1:
        raise ConfigError(
            "figures: give at most one normals reference (the one the demos followed), got "
            + ", ".join(map(str, found.references))
        )
    if found.references and not found.demos:
        raise ConfigError(
            f"figures: the normals reference {found.references[0]} is drawn beside a demo; "
            "give the demo file too"
        )
    return found


def make_figures(
    inputs: Sequence[str | Path],
    out_dir: str | Path,
    demo: str | Path | None = None,
    pipeline: str | Path | None = None,
    formats: Sequence[str] = ("png",),
    dpi: int = 110,
) -> FiguresResult:
    """Draw the figures of the given plans, demos, models and run directories into ``out_dir``.

    Parameters
    ----------
    inputs : sequence of path-like
        Plan files, demo files, at most one normals reference, pose-DS model files and run
        directories (see the module docstring).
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
        An input that is none of the above, a file or column that is missing or bad (a run
        directory without ``run.parquet``, a run without its ``fn`` column, a model of
        another kind given for Fig. 3), or a recorded file not found.
    ConfigError
        Bad formats or dpi, more than one reference, a reference without a demo.
    """
    if not inputs:
        raise ConfigError("figures: give at least one RUN_DIR, PLAN, DEMO or MODEL")
    bad = [f for f in formats if f not in vf.FORMATS]
    if bad or not formats:
        raise ConfigError(
            f"option --format: {', '.join(bad) or 'none'}, expected " + " and/or ".join(vf.FORMATS)
        )
    if not 10 <= dpi <= 1000:
        raise ConfigError(f"option --dpi: {dpi}, expected 10..1000")
    demo_path = Path(demo) if demo is not None else None
    found = _classify(inputs)
    out = Path(out_dir)
    inputs_used = [*inputs, demo, pipeline]
    with claim_output(out):
        check_output_dir(out, ("figures",), inputs_used, what="posedyn figures")
        with staged_directory(out, marker_writer("figures")) as staged:
            result = _draw(found, staged.path, demo_path, pipeline, formats, dpi)
    # the figures were drawn into the staging directory: name them where they are now
    result.out_dir = out
    result.files = {name: [out / p.name for p in paths] for name, paths in result.files.items()}
    return result


def _draw(
    found: _Inputs,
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

    reference = found.references[0] if found.references else None
    for path in found.models:
        save(_spaces_figure(path), f"fig3-{path.stem}")
    for path in found.demos:
        save(_demo_figure(path, reference), f"fig6-{path.stem}")
    molds: dict[Path, vf.MoldTop] = {}
    if pipeline is not None:
        molds[Path(pipeline)] = _mold_top(Path(pipeline))
    if found.plans:
        mold = molds[Path(pipeline)] if pipeline is not None else None
        top, view = _rollouts(found.plans, demo_path, mold)
        save(top, "fig7-rollouts")
        save(view, "fig7-rollouts-3d")
    all_runs: list[RunDir] = []
    for group in found.run_groups:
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
        dpath = DemoPath.from_trajectory(dtraj)
        series = [_run_series(r, dpath) for r in runs]
        drawing = vf.run_figure(series[0], dtraj.positions, molds[psrc])
        drawing.sources = [str(first.path), str(dsrc), str(psrc)]
        name = f"{first.planner}-{first.scenario}"
        save(drawing, f"run-{name}")
        bands = _bands(runs, series)
        bands.sources += [str(dsrc)]
        save(bands, f"bands-{name}")
        view = _view_3d(runs, series, dtraj, molds[psrc])
        view.sources += [str(dsrc), str(psrc)]
        save(view, f"3d-{name}")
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
