"""3-D views with the tool's frames drawn along the path, drawn with matplotlib.

- :func:`paths_3d_figure` — runs or rollouts against the demo in {B} (the paper's 3-D plots
  of Figs. 7a, 8a, 12a, 14b and 16a): the demo path, every path given, the mold's top
  surface under them, and the tool axes (x red, y green, z blue, z drawn longer: it points
  into the surface) at equal arc-length intervals along the demo and the paths that ask
  for them, with the grab/release/recontact marks.
- :func:`spaces_figure` — Fig. 3: the demo's trajectory in the latent spaces A and C and in
  the space B of the pose DS (paper §2.2, eqs. 8–10), with the orientation frames along each.

All axes are drawn at one scale (a frame's arrows keep their right angles); each side of
the box is at least :data:`MIN_SIDE_SHARE` of its largest, so that a flat or straight path
is not drawn in a sliver.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import matplotlib

matplotlib.use("Agg")  # files only; never a window
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.lines import Line2D  # noqa: E402
from matplotlib.ticker import MaxNLocator  # noqa: E402
from numpy.typing import NDArray  # noqa: E402

from posedyn_cli.geometry.quaternion import matrix_from_quat  # noqa: E402
from posedyn_cli.viz.figures import Drawing, MoldTop  # noqa: E402

#: Colours of the tool axes x, y, z.
FRAME_COLORS = ("tab:red", "tab:green", "tab:blue")
#: Number of frames drawn along a path.
FRAME_COUNT = 12
#: Length of a frame's x and y arrows as a share of the box's largest side (z: 1.5 times).
FRAME_SHARE = 0.045
#: Each side of the box is at least this share of its largest side.
MIN_SIDE_SHARE = 0.3


@dataclass(frozen=True)
class PosePath:
    """One path of poses to draw in 3-D.

    Attributes
    ----------
    label : str
        Legend text.
    positions : ndarray, shape (N, 3)
        Positions, m.
    quaternions : ndarray, shape (N, 4)
        Unit ``(w, x, y, z)`` orientations.
    frames : bool
        Draw the tool axes along it.
    marks : list of (label, marker, points)
        Points to mark on it (``points`` of shape (k, 3)), e.g. the grab moments.
    """

    label: str
    positions: NDArray[np.float64]
    quaternions: NDArray[np.float64]
    frames: bool = False
    marks: list[tuple[str, str, NDArray[np.float64]]] = field(default_factory=list)


@dataclass(frozen=True)
class LatentSpaces:
    """The demo in the three spaces of the pose DS (Fig. 3), relative to its end pose.

    Attributes
    ----------
    b : PosePath
        Space B: ``x_B = x − x_end``, ``q_B = q_end⁻¹ ⊗ q`` (eq. 8).
    a : PosePath
        Latent space A: the demo's points mapped back onto the straight line
        (``x_A = h1⁻¹(x_B)``) with the interpolated orientation ``q_A = g2(x_A)``.
    c : PosePath
        Latent space C: the same line with the identity orientation.
    mapped : ndarray, shape (N, 3), optional
        ``h1(x_A)``: the line mapped into B by the fitted diffeomorphism.
    """

    b: PosePath
    a: PosePath
    c: PosePath
    mapped: NDArray[np.float64] | None = None


def frame_indices(positions: NDArray[np.float64], count: int = FRAME_COUNT) -> NDArray[np.int64]:
    """Indices of ``count`` samples at equal arc length along a path (first and last included).

    A path that does not move (zero length) gets samples equally spaced by index.
    """
    p = np.asarray(positions, dtype=np.float64)
    n = p.shape[0]
    if n == 0:
        return np.zeros(0, dtype=np.int64)
    count = max(1, min(count, n))
    s = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(p, axis=0), axis=1))]
    if s[-1] <= 0.0:
        return np.unique(np.linspace(0, n - 1, count).round().astype(np.int64))
    at = np.linspace(0.0, s[-1], count)
    idx = np.clip(np.searchsorted(s, at, side="left"), 0, n - 1)
    return np.unique(idx.astype(np.int64))


def _draw_frames(
    ax: Any,
    positions: NDArray[np.float64],
    quaternions: NDArray[np.float64],
    length: float,
    alpha: float,
    lw: float,
) -> int:
    idx = frame_indices(positions)
    p = positions[idx]
    rot = matrix_from_quat(quaternions[idx])  # columns: the tool axes in the path's frame
    for axis, color in enumerate(FRAME_COLORS):
        d = rot[:, :, axis] * (length * (1.5 if axis == 2 else 1.0))
        ax.quiver(
            p[:, 0],
            p[:, 1],
            p[:, 2],
            d[:, 0],
            d[:, 1],
            d[:, 2],
            color=color,
            lw=lw,
            alpha=alpha,
            arrow_length_ratio=0.0,
        )
    return len(idx)


def _equal_box(ax: Any, points: NDArray[np.float64]) -> float:
    """Limits of one scale on all axes around ``points``; returns the box's largest side."""
    lo = np.nanmin(points, axis=0)
    hi = np.nanmax(points, axis=0)
    span = np.maximum(hi - lo, 1e-3) * 1.08
    side = float(span.max())
    span = np.maximum(span, MIN_SIDE_SHARE * side)
    mid = (lo + hi) / 2.0
    ax.set_xlim(mid[0] - span[0] / 2, mid[0] + span[0] / 2)
    ax.set_ylim(mid[1] - span[1] / 2, mid[1] + span[1] / 2)
    ax.set_zlim(mid[2] - span[2] / 2, mid[2] + span[2] / 2)
    ax.set_box_aspect(tuple(float(v) for v in span))
    for axis in (ax.xaxis, ax.yaxis, ax.zaxis):
        axis.set_major_locator(MaxNLocator(5))
    return side


def _mold_surface(ax: Any, mold: MoldTop, lo: NDArray[np.float64], hi: NDArray[np.float64]) -> None:
    """The mold's top triangles whose centres lie within the paths' horizontal extent."""
    cx = mold.x[mold.faces].mean(axis=1)
    cy = mold.y[mold.faces].mean(axis=1)
    keep = (cx >= lo[0]) & (cx <= hi[0]) & (cy >= lo[1]) & (cy <= hi[1])
    faces = mold.faces[keep]
    if len(faces) == 0:
        return
    used, inverse = np.unique(faces, return_inverse=True)
    surf = ax.plot_trisurf(
        mold.x[used],
        mold.y[used],
        mold.z[used],
        triangles=inverse.reshape(faces.shape),
        color="0.75",
        alpha=0.35,
        lw=0.0,
        shade=True,
    )
    surf.set_rasterized(True)


def _frame_legend() -> list[Line2D]:
    return [
        Line2D([], [], color=c, lw=2, label=f"tool {a}")
        for a, c in zip("xyz", FRAME_COLORS, strict=True)
    ]


def _label_axes(ax: Any, frame: str) -> None:
    ax.set_xlabel(f"x (m, {frame})", labelpad=10)
    ax.set_ylabel(f"y (m, {frame})", labelpad=10)
    ax.set_zlabel(f"z (m, {frame})", labelpad=10)
    ax.tick_params(labelsize=7)


def paths_3d_figure(
    demo: PosePath,
    paths: Sequence[PosePath],
    mold: MoldTop | None = None,
    title: str = "",
) -> Drawing:
    """Paths against the demo in 3-D with the tool frames along them.

    Parameters
    ----------
    demo : PosePath
        The demo (drawn wide and grey; its frames faint when ``demo.frames``).
    paths : sequence of PosePath
        Runs or rollouts, one colour each (``C0``, ``C1``, ...).
    mold : MoldTop, optional
        The mold's top surface, drawn under the paths where they are.
    title : str
    """
    fig = plt.figure(figsize=(10, 7.5), layout="constrained")
    ax = fig.add_subplot(projection="3d")
    pts = np.concatenate([demo.positions, *(p.positions for p in paths)])
    side = _equal_box(ax, pts)
    if mold is not None:
        margin = 0.05 * side
        lo = np.nanmin(pts, axis=0) - margin
        hi = np.nanmax(pts, axis=0) + margin
        _mold_surface(ax, mold, lo, hi)
    length = FRAME_SHARE * side
    handles: list[Any] = []
    (line,) = ax.plot(*demo.positions.T, color="k", lw=4, alpha=0.3, label=demo.label)
    handles.append(line)
    if demo.frames:
        _draw_frames(ax, demo.positions, demo.quaternions, length, alpha=0.35, lw=1.5)
    n_framed = 0
    mark_handles: list[Any] = []
    for k, path in enumerate(paths):
        many = len(paths) > 3
        (line,) = ax.plot(
            *path.positions.T,
            color=f"C{k % 10}",
            lw=1.6 if path.frames or not many else 0.8,
            alpha=1.0 if path.frames or not many else 0.6,
            label=path.label,
        )
        handles.append(line)
        ax.scatter(*path.positions[0], color=line.get_color(), s=18, depthshade=False)
        if path.frames:
            n_framed += 1
            _draw_frames(ax, path.positions, path.quaternions, length, alpha=0.95, lw=1.4)
        for label, marker, where in path.marks:
            mark_handles.append(
                ax.scatter(
                    where[:, 0],
                    where[:, 1],
                    where[:, 2],
                    marker=marker,
                    s=70,
                    linewidths=2,
                    # a filled marker drawn as an outline; an unfilled one ("x") in colour
                    **(
                        {"color": "C3"}
                        if marker in ("x", "+")
                        else {"facecolors": "none", "edgecolors": "C3"}
                    ),
                    depthshade=False,
                    label=label,
                )
            )
    handles += mark_handles
    if demo.frames or n_framed:
        handles += _frame_legend()
    _label_axes(ax, "{B}")
    ax.view_init(elev=32, azim=-62)
    ax.legend(handles=handles, fontsize=8, loc="upper left", ncol=2 if len(handles) > 8 else 1)
    frames_note = f"tool frames every 1/{FRAME_COUNT - 1} of the path length"
    ax.set_title(f"{title}\n{frames_note}; dot: start" if title else frames_note, fontsize=10)
    panels = ["3-D path with tool frames"]
    ax.set_label(panels[0])
    return Drawing(fig, panels)


def spaces_figure(spaces: LatentSpaces, title: str = "") -> Drawing:
    """Fig. 3: the demo in the latent spaces A and C and in the space B, with frames.

    Each panel draws its path with the orientation frames along it, the start (dot) and the
    equilibrium at the origin (star); panel B also draws ``h1(x_A)``, the straight line of A
    mapped by the fitted diffeomorphism, which should lie on the demo.
    """
    fig = plt.figure(figsize=(15, 6.2), layout="constrained")
    order = (
        ("(a) latent space A: line, interpolated orientation", spaces.a, "A"),
        ("(b) latent space C: line, identity orientation", spaces.c, "C"),
        ("(c) space B: the demo relative to its end (eq. 8)", spaces.b, "B"),
    )
    panels = []
    for k, (name, path, frame) in enumerate(order):
        ax = fig.add_subplot(1, 3, k + 1, projection="3d")
        pts = path.positions
        if frame == "B" and spaces.mapped is not None:
            pts = np.concatenate([pts, spaces.mapped])
        side = _equal_box(ax, np.concatenate([pts, np.zeros((1, 3))]))
        handles: list[Any] = []
        (line,) = ax.plot(*path.positions.T, color="C0", lw=2.0, label=path.label)
        handles.append(line)
        if frame == "B" and spaces.mapped is not None:
            (mapped,) = ax.plot(
                *spaces.mapped.T, color="C1", lw=1.2, ls="--", label="$h_1$(line of A)"
            )
            handles.append(mapped)
        _draw_frames(ax, path.positions, path.quaternions, FRAME_SHARE * side, alpha=0.95, lw=1.3)
        handles.append(
            ax.scatter(*path.positions[0], color="C0", s=30, depthshade=False, label="start")
        )
        handles.append(
            ax.scatter(0, 0, 0, marker="*", color="k", s=90, depthshade=False, label="equilibrium")
        )
        handles += _frame_legend()
        _label_axes(ax, frame)
        # steep enough to show a turn about z (the demo's heading), which a low view hides
        ax.view_init(elev=55, azim=-60)
        ax.set_title(name, fontsize=10)
        ax.legend(handles=handles, fontsize=7, loc="upper left")
        ax.set_label(name)
        panels.append(name)
    if title:
        fig.suptitle(title)
    return Drawing(fig, panels)
