"""Fig. 6: the demonstration — its pose and its contact force over time (matplotlib).

:func:`demo_figure` draws a demo trajectory's position ``x y z`` and orientation
``qw qx qy qz`` in {B} over time (the paper's Fig. 6a) and its normal contact force ``fz``
(Fig. 6b): the force as recorded and, where the demo's force is the contact force in {E},
its cubic smoothing spline, the desired force the planners follow (paper §3.1). The normals
reference the demo followed (``posedyn normals``, whose orientation is the surface's) is
drawn thin, black and dashed over the pose when it is given.
"""

from __future__ import annotations

from dataclasses import dataclass

import matplotlib

matplotlib.use("Agg")  # files only; never a window
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from numpy.typing import NDArray  # noqa: E402

from posedyn_cli.viz.figures import Drawing  # noqa: E402

DEMO_PANELS = ("position", "orientation", "contact force")


@dataclass(frozen=True)
class PoseSeries:
    """Poses over time: times (s), positions (m) and unit ``(w, x, y, z)`` quaternions."""

    label: str
    t: NDArray[np.float64]
    positions: NDArray[np.float64]
    quaternions: NDArray[np.float64]


@dataclass(frozen=True)
class DemoSeries:
    """A demonstration for Fig. 6.

    Attributes
    ----------
    pose : PoseSeries
        The demo's samples.
    force : ndarray, optional
        Its ``fz`` column, N (None: the demo has no wrench columns).
    force_frame : str, optional
        The frame ``fz`` is expressed in (``"E"``: the contact force, pressing positive).
    smoothed : ndarray, optional
        The cubic smoothing spline of ``force`` at the samples, N.
    smoothing : str
        How ``smoothed`` was chosen, for the legend (e.g. ``"GCV, lambda = 0.012"``).
    reference : PoseSeries, optional
        The normals reference the demo followed.
    """

    pose: PoseSeries
    force: NDArray[np.float64] | None = None
    force_frame: str | None = None
    smoothed: NDArray[np.float64] | None = None
    smoothing: str = ""
    reference: PoseSeries | None = None


def demo_figure(demo: DemoSeries, title: str = "") -> Drawing:
    """Fig. 6: the demo's position, orientation and contact force over time.

    Returns
    -------
    Drawing
        Panels :data:`DEMO_PANELS`; the force panel says so when the demo has no force.
    """
    fig, axes = plt.subplots(3, 1, figsize=(10, 8.5), sharex=True, layout="constrained")
    a_pos, a_ori, a_f = axes
    pose, ref = demo.pose, demo.reference
    for i, name in enumerate("xyz"):
        a_pos.plot(pose.t, pose.positions[:, i], color=f"C{i}", lw=1.5, label=name)
        if ref is not None:
            a_pos.plot(ref.t, ref.positions[:, i], color="k", lw=0.8, ls="--", zorder=3)
    a_pos.set_ylabel("position (m, {B})")
    for i, name in enumerate(("qw", "qx", "qy", "qz")):
        a_ori.plot(pose.t, pose.quaternions[:, i], color=f"C{i + 3}", lw=1.5, label=name)
        if ref is not None:
            a_ori.plot(ref.t, ref.quaternions[:, i], color="k", lw=0.8, ls="--", zorder=3)
    a_ori.set_ylabel("orientation\n(quaternion, {B})")
    if ref is not None:
        for ax in (a_pos, a_ori):
            ax.plot([], [], color="k", ls="--", lw=0.8, label=ref.label)
    a_pos.legend(fontsize=8, loc="best", ncol=4)
    a_ori.legend(fontsize=8, loc="best", ncol=5)
    if demo.force is not None:
        frame = demo.force_frame or "unstated frame"
        a_f.plot(pose.t, demo.force, color="0.55", lw=0.8, label=f"measured $f_z$ ({{{frame}}})")
        if demo.smoothed is not None:
            label = "cubic smoothing spline: the desired force"
            if demo.smoothing:
                label += f" ({demo.smoothing})"
            a_f.plot(pose.t, demo.smoothed, color="C3", lw=1.8, label=label)
        a_f.legend(fontsize=8, loc="best")
        a_f.set_ylabel("normal contact\nforce $f_z$ (N)")
    else:
        a_f.text(0.5, 0.5, "the demo has no wrench columns", ha="center", va="center")
        a_f.set_yticks([])
    a_f.set_xlabel("t (s)")
    for ax in axes:
        ax.grid(alpha=0.3)
    fig.suptitle(title or f"the demonstration: {pose.label}")
    for ax, name in zip(axes, DEMO_PANELS, strict=True):
        ax.set_label(name)
    return Drawing(fig, list(DEMO_PANELS))
