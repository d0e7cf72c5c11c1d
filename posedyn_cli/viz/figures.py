"""The paper's figures as PNG (and SVG) files, drawn with matplotlib.

Each ``*_figure`` function takes plain arrays (the stage :mod:`posedyn_cli.stages.figures`
reads the files) and returns a :class:`Drawing`: the matplotlib figure and the names of its
panels. :func:`save_drawing` writes it atomically and, beside each image, a sidecar
``NAME.json`` (schema ``posedyn.figure/1``) that lists the panels, the image size in pixels
and the input files, so a reader (or a test) knows what the image shows without looking.

Figures:

- :func:`rollouts_figure` — Fig. 7: kinematic rollouts of the DS over the demo path (top
  view) and their position and orientation errors against it.
- :func:`run_figure` — one reproduction (Figs. 8–17): the tool-tip path over the mold with
  the grab, release and recontact marks; position and orientation error over time; the
  measured and desired normal force and the force error; the subtask timeline. The desired
  force is drawn only where one is commanded (not while the operator holds the arm).
- :func:`compare_figure` — ``compare``'s table as bars (mean) with error bars (sd).

The 3-D views and Fig. 3 are in :mod:`posedyn_cli.viz.figures_3d`, all repeats as bands in
:mod:`posedyn_cli.viz.figures_bands`, Fig. 6 in :mod:`posedyn_cli.viz.figures_demo`; they
return a :class:`Drawing` too.
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")  # files only; never a window
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402
from numpy.typing import NDArray  # noqa: E402

from posedyn_cli.interfaces.subtask import Subtask  # noqa: E402
from posedyn_cli.io.atomic import atomic_path  # noqa: E402
from posedyn_cli.viz.style import OTHER_COLOR, SUBTASK_COLORS  # noqa: E402

FIGURE_SCHEMA = "posedyn.figure/1"
FORMATS = ("png", "svg")

#: Marks of the interaction moments on the path: metrics key → (label, marker).
INTERACTION_MARKS = {
    "t_grab_s": ("grab", "o"),
    "t_release_s": ("release", "x"),
    "t_recontact_s": ("recontact", "^"),
}


def _rgb(color: tuple[int, int, int]) -> tuple[float, float, float]:
    return (color[0] / 255.0, color[1] / 255.0, color[2] / 255.0)


@dataclass
class Drawing:
    """A figure and the names of its panels (one per axes, in reading order)."""

    figure: Figure
    panels: list[str]
    sources: list[str] = field(default_factory=list)


@dataclass(frozen=True)
class MoldTop:
    """The mold's top surface seen from above: vertex x, y (m, {B}), height z, triangles."""

    x: NDArray[np.float64]
    y: NDArray[np.float64]
    z: NDArray[np.float64]
    faces: NDArray[np.int64]


@dataclass(frozen=True)
class RolloutSeries:
    """One kinematic rollout (a plan file): times, positions, errors, perturbed samples."""

    label: str
    t: NDArray[np.float64]
    positions: NDArray[np.float64]
    position_error: NDArray[np.float64]
    orientation_error: NDArray[np.float64]
    perturbed: NDArray[np.bool_]


@dataclass(frozen=True)
class RunSeries:
    """One reproduction (a run directory's ``run.parquet`` and metrics).

    Attributes
    ----------
    title : str
        E.g. ``"ds / interaction / seed 0"``.
    t, positions : ndarray
        Times (s) and tool-tip positions in {B} (m).
    position_error, orientation_error : ndarray
        Errors against the demo path, m and rad.
    fn, fd : ndarray
        Measured and desired normal force, N.
    subtask : ndarray of int
        :class:`Subtask` code per sample.
    interactions : list of dict
        ``metrics.json``'s ``interactions`` (grab/release/recontact times, s).
    """

    title: str
    t: NDArray[np.float64]
    positions: NDArray[np.float64]
    position_error: NDArray[np.float64]
    orientation_error: NDArray[np.float64]
    fn: NDArray[np.float64]
    fd: NDArray[np.float64]
    subtask: NDArray[np.int64]
    interactions: list[dict[str, Any]] = field(default_factory=list)


def commanded_force(fd: NDArray[np.float64], subtask: NDArray[np.int64]) -> NDArray[np.float64]:
    """The desired force where one is commanded, NaN elsewhere (the operator holds the arm).

    During the interaction subtask the controller runs admittance A and regulates no force,
    so a desired force there (the logged ``fd`` keeps its last value) would read as an error.
    """
    out = np.asarray(fd, dtype=np.float64).copy()
    out[np.asarray(subtask) == int(Subtask.INTERACTION)] = np.nan
    return out


def _demo_and_mold(ax: Any, demo_xyz: NDArray[np.float64], mold: MoldTop | None) -> None:
    if mold is not None:
        filled = ax.tricontourf(
            mold.x, mold.y, mold.faces, mold.z * 1e3, levels=14, cmap="Greys", alpha=0.55
        )
        filled.set_rasterized(True)  # a vector file of the contours would be megabytes
        plt.colorbar(filled, ax=ax, label="mold height (mm)", shrink=0.8)
    ax.plot(demo_xyz[:, 0], demo_xyz[:, 1], color="k", lw=4, alpha=0.25, label="demo")
    ax.set_xlabel("x (m, {B})")
    ax.set_ylabel("y (m, {B})")
    ax.set_aspect("equal", adjustable="datalim")


def rollouts_figure(
    demo_xyz: NDArray[np.float64], rollouts: Sequence[RolloutSeries], mold: MoldTop | None = None
) -> Drawing:
    """Fig. 7: rollouts over the demo path and their pose errors over time."""
    fig = plt.figure(figsize=(12, 6), layout="constrained")
    grid = fig.add_gridspec(2, 2, width_ratios=[1.1, 1.0])
    top = fig.add_subplot(grid[:, 0])
    a_pos = fig.add_subplot(grid[0, 1])
    a_ori = fig.add_subplot(grid[1, 1], sharex=a_pos)
    _demo_and_mold(top, demo_xyz, mold)
    for ro in rollouts:
        (line,) = top.plot(ro.positions[:, 0], ro.positions[:, 1], lw=1.5, label=ro.label)
        top.plot(*ro.positions[0, :2], "o", color=line.get_color())
        a_pos.plot(ro.t, ro.position_error * 1e3, color=line.get_color(), label=ro.label)
        a_ori.plot(ro.t, np.degrees(ro.orientation_error), color=line.get_color())
        for ax in (a_pos, a_ori):
            ax.fill_between(
                ro.t,
                0,
                1,
                where=ro.perturbed,
                color=line.get_color(),
                alpha=0.12,
                transform=ax.get_xaxis_transform(),
                lw=0,
            )
    top.set_title("rollouts from three starts (o start)")
    top.legend(fontsize=8)
    a_pos.set_ylabel("position error (mm)")
    a_pos.set_title("pose error to the demo path (shaded: perturbed)")
    a_ori.set_ylabel("orientation error (deg)")
    a_ori.set_xlabel("t (s)")
    panels = ["rollouts (top view)", "position error", "orientation error"]
    for ax, name in zip((top, a_pos, a_ori), panels, strict=True):
        ax.set_label(name)
    return Drawing(fig, panels)


def interaction_points(
    t: NDArray[np.float64],
    positions: NDArray[np.float64],
    interactions: Sequence[Mapping[str, Any]],
) -> list[tuple[str, str, NDArray[np.float64]]]:
    """Where the run was at each grab, release and recontact: (label, marker, points (k, 3)).

    ``interactions`` is ``metrics.json``'s list; a moment missing, not finite or after the
    run's end is left out, and a kind with no moment gives no entry.
    """
    out = []
    for key, (label, marker) in INTERACTION_MARKS.items():
        pts = []
        for inter in interactions:
            when = inter.get(key)
            if when is None or not np.isfinite(when) or when > t[-1]:
                continue
            i = min(int(np.searchsorted(t, when)), len(t) - 1)
            pts.append(positions[i])
        if pts:
            out.append((label, marker, np.array(pts, dtype=np.float64)))
    return out


def _mark_interactions(ax: Any, run: RunSeries) -> None:
    for label, marker, p in interaction_points(run.t, run.positions, run.interactions):
        ax.plot(p[:, 0], p[:, 1], marker, ms=9, mfc="none", mew=2, color="C3", label=label)


def _subtask_spans(
    t: NDArray[np.float64], subtask: NDArray[np.int64]
) -> list[tuple[int, float, float]]:
    """(code, start, end) of each run of equal subtask codes."""
    if len(t) == 0:
        return []
    change = np.flatnonzero(np.diff(subtask)) + 1
    starts = np.r_[0, change]
    ends = np.r_[change, len(t) - 1]
    return [(int(subtask[a]), float(t[a]), float(t[b])) for a, b in zip(starts, ends, strict=True)]


def run_figure(
    run: RunSeries, demo_xyz: NDArray[np.float64], mold: MoldTop | None = None
) -> Drawing:
    """One reproduction: path over the mold, pose errors, forces, subtask timeline."""
    fig = plt.figure(figsize=(13, 8.5), layout="constrained")
    grid = fig.add_gridspec(5, 2, width_ratios=[1.0, 1.3], height_ratios=[1, 1, 1.2, 1, 0.45])
    top = fig.add_subplot(grid[:, 0])
    a_pos = fig.add_subplot(grid[0, 1])
    a_ori = fig.add_subplot(grid[1, 1], sharex=a_pos)
    a_f = fig.add_subplot(grid[2, 1], sharex=a_pos)
    a_fe = fig.add_subplot(grid[3, 1], sharex=a_pos)
    a_sub = fig.add_subplot(grid[4, 1], sharex=a_pos)

    _demo_and_mold(top, demo_xyz, mold)
    top.plot(run.positions[:, 0], run.positions[:, 1], color="C0", lw=1.2, label="tool tip")
    _mark_interactions(top, run)
    top.set_title("tool-tip path over the mold")
    top.legend(fontsize=8, loc="best")

    a_pos.plot(run.t, run.position_error * 1e3, color="C0")
    a_pos.set_ylabel("position\nerror (mm)")
    a_ori.plot(run.t, np.degrees(run.orientation_error), color="C1")
    a_ori.set_ylabel("orientation\nerror (deg)")
    fd = commanded_force(run.fd, run.subtask)
    a_f.plot(run.t, run.fn, color="C2", lw=0.9, label="measured $f_n$")
    a_f.plot(run.t, fd, color="C3", lw=1.4, label="desired $f_d$ (where commanded)")
    a_f.set_ylabel("normal\nforce (N)")
    a_f.legend(fontsize=8, loc="upper left")
    a_fe.plot(run.t, run.fn - fd, color="C4", lw=0.9)
    a_fe.axhline(0.0, color="k", lw=0.5)
    a_fe.set_ylabel("force error\n$f_n - f_d$ (N)")
    spans = _subtask_spans(run.t, run.subtask)
    seen: set[int] = set()
    for code, t0, t1 in spans:
        name = Subtask(code).name.lower() if code in Subtask._value2member_map_ else str(code)
        a_sub.broken_barh(
            [(t0, max(t1 - t0, 1e-9))],
            (0, 1),
            color=_rgb(SUBTASK_COLORS.get(code, OTHER_COLOR)),
            label=None if code in seen else name,
        )
        seen.add(code)
    a_sub.set_yticks([])
    a_sub.set_ylabel("subtask")
    a_sub.set_xlabel("t (s)")
    a_sub.legend(fontsize=7, ncol=4, loc="upper center", bbox_to_anchor=(0.5, -0.9))
    for ax in (a_pos, a_ori, a_f, a_fe):
        ax.tick_params(labelbottom=False)
        for code, t0, t1 in spans:
            if code == int(Subtask.INTERACTION):
                ax.axvspan(t0, t1, color=_rgb(SUBTASK_COLORS[code]), alpha=0.15, lw=0)
    fig.suptitle(run.title)
    panels = [
        "path over the mold",
        "position error",
        "orientation error",
        "normal force",
        "force error",
        "subtask timeline",
    ]
    for ax, name in zip((top, a_pos, a_ori, a_f, a_fe, a_sub), panels, strict=True):
        ax.set_label(name)
    return Drawing(fig, panels)


def compare_figure(
    rows: Sequence[tuple[str, str, Mapping[str, tuple[float, float]], str]], metrics: Sequence[str]
) -> Drawing:
    """``compare``'s table as grouped bars: one panel per metric, bars per planner.

    Parameters
    ----------
    rows : sequence of (planner, scenario, {metric label: (mean, sd)}, note)
        ``note`` (e.g. ``"10/10 aborted"``) is written where the row has no bar.
    metrics : sequence of str
        The metric labels to draw, one panel each.
    """
    planners = list(dict.fromkeys(r[0] for r in rows))
    scenarios = list(dict.fromkeys(r[1] for r in rows))
    ncol = 2
    nrow = (len(metrics) + ncol - 1) // ncol
    fig, axes = plt.subplots(
        nrow, ncol, figsize=(12, 2.8 * nrow), layout="constrained", squeeze=False
    )
    width = 0.8 / max(len(planners), 1)
    x = np.arange(len(scenarios))
    for ax, label in zip(axes.flat, metrics, strict=False):
        for j, planner in enumerate(planners):
            mean = np.full(len(scenarios), np.nan)
            sd = np.full(len(scenarios), np.nan)
            where = x + (j - (len(planners) - 1) / 2) * width
            for p, s, stats, note in rows:
                if p != planner:
                    continue
                if label in stats:
                    mean[scenarios.index(s)], sd[scenarios.index(s)] = stats[label]
                elif note:
                    ax.text(
                        where[scenarios.index(s)],
                        0.02,
                        note,
                        rotation=90,
                        ha="center",
                        va="bottom",
                        fontsize=7,
                        transform=ax.get_xaxis_transform(),
                    )
            ax.bar(
                where, mean, width, yerr=np.nan_to_num(sd), capsize=3, label=planner, color=f"C{j}"
            )
        ax.set_xticks(x, scenarios)
        ax.set_xlim(-0.5, len(scenarios) - 0.5)
        ax.set_title(label)
        ax.set_label(label)
    for ax in list(axes.flat)[len(metrics) :]:
        ax.remove()
    axes.flat[0].legend(fontsize=8)
    fig.suptitle("reproduce runs: mean ± sd over the repeats")
    return Drawing(fig, list(metrics))


def save_drawing(
    drawing: Drawing,
    out_dir: str | Path,
    name: str,
    formats: Sequence[str] = ("png",),
    dpi: int = 110,
) -> list[Path]:
    """Write ``NAME.png`` (and the other formats) and the sidecar ``NAME.json``, atomically.

    Returns
    -------
    list of Path
        The files written (images, then the sidecar).
    """
    out_dir = Path(out_dir)
    written = []
    fig = drawing.figure
    for fmt in formats:
        if fmt not in FORMATS:
            raise ValueError(f"figure format {fmt!r}, expected one of {', '.join(FORMATS)}")
        path = out_dir / f"{name}.{fmt}"
        with atomic_path(path) as tmp:
            meta = {"Title": name, "Description": "panels: " + "; ".join(drawing.panels)}
            fig.savefig(tmp, format=fmt, dpi=dpi, metadata=meta)
        written.append(path)
    width, height = (int(round(v * dpi)) for v in fig.get_size_inches())
    sidecar = {
        "schema": FIGURE_SCHEMA,
        "name": name,
        "panels": drawing.panels,
        "formats": list(formats),
        "size_px": [width, height],
        "sources": drawing.sources,
    }
    path = out_dir / f"{name}.json"
    with atomic_path(path) as tmp:
        Path(tmp).write_text(json.dumps(sidecar, indent=2) + "\n")
    written.append(path)
    plt.close(fig)
    return written
