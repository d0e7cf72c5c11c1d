"""Every repeat of a run directory as bands over normalised time, drawn with matplotlib.

:func:`bands_figure` draws, for one planner × scenario, the pose errors, the normal force
(measured and desired), the force error and the share of the repeats in each subtask over
``u = (t − t_0) / T``, each repeat on its own duration ``T``: the median line, the band of
the 25th to 75th percentile and the band of the minimum to the maximum over the repeats.
Each repeat is sampled on the common grid by holding its last sample (no interpolation
across the spans where the desired force is not commanded, which are NaN and stay out of
the statistics there).
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import matplotlib

matplotlib.use("Agg")  # files only; never a window
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from numpy.typing import NDArray  # noqa: E402

from posedyn_cli.interfaces.subtask import Subtask  # noqa: E402
from posedyn_cli.viz.figures import Drawing, _rgb, commanded_force  # noqa: E402
from posedyn_cli.viz.style import SUBTASK_COLORS  # noqa: E402

#: Points of the normalised-time grid.
GRID_POINTS = 400

BAND_PANELS = (
    "position error",
    "orientation error",
    "normal force",
    "force error",
    "subtask share",
)


@dataclass(frozen=True)
class RepeatSeries:
    """One repeat of a run: its samples and the errors against the demo path.

    Attributes
    ----------
    t : ndarray
        Sample times, s (increasing).
    position_error, orientation_error : ndarray
        Errors against the demo path, m and rad.
    fn, fd : ndarray
        Measured and logged desired normal force, N.
    subtask : ndarray of int
        :class:`Subtask` code per sample.
    """

    t: NDArray[np.float64]
    position_error: NDArray[np.float64]
    orientation_error: NDArray[np.float64]
    fn: NDArray[np.float64]
    fd: NDArray[np.float64]
    subtask: NDArray[np.int64]


@dataclass(frozen=True)
class Band:
    """Statistics over the repeats at each grid point (NaN where no repeat has a value)."""

    grid: NDArray[np.float64]
    median: NDArray[np.float64]
    q25: NDArray[np.float64]
    q75: NDArray[np.float64]
    low: NDArray[np.float64]
    high: NDArray[np.float64]
    count: NDArray[np.int64]


def normalised_grid(points: int = GRID_POINTS) -> NDArray[np.float64]:
    """The grid ``u`` in [0, 1]."""
    return np.linspace(0.0, 1.0, points)


def hold_on_grid(
    t: NDArray[np.float64], values: NDArray[Any], grid: NDArray[np.float64]
) -> NDArray[Any]:
    """``values`` at normalised times ``grid``, each grid point taking the last sample at or
    before it (``u = (t − t_0) / (t_end − t_0)``; a single sample holds for all of them)."""
    t = np.asarray(t, dtype=np.float64)
    if t.shape[0] != np.shape(values)[0] or t.shape[0] == 0:
        raise ValueError("times and values must be of one non-zero length")
    span = t[-1] - t[0]
    u = (t - t[0]) / span if span > 0 else np.zeros_like(t)
    i = np.clip(np.searchsorted(u, grid, side="right") - 1, 0, t.shape[0] - 1)
    return np.asarray(values)[i]


def band_of(grid: NDArray[np.float64], rows: Sequence[NDArray[np.float64]]) -> Band:
    """The band of ``rows`` (one per repeat, each on ``grid``)."""
    stack = np.vstack([np.asarray(r, dtype=np.float64) for r in rows])
    count = np.isfinite(stack).sum(axis=0).astype(np.int64)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # all-NaN columns stay NaN
        q = np.nanpercentile(stack, [0.0, 25.0, 50.0, 75.0, 100.0], axis=0)
    return Band(grid, q[2], q[1], q[3], q[0], q[4], count)


def _draw_band(ax: Any, band: Band, color: str, label: str, line: str = "-") -> None:
    ax.fill_between(band.grid, band.low, band.high, color=color, alpha=0.15, lw=0)
    ax.fill_between(band.grid, band.q25, band.q75, color=color, alpha=0.35, lw=0)
    ax.plot(band.grid, band.median, color=color, lw=1.4, ls=line, label=label)


def bands_figure(title: str, repeats: Sequence[RepeatSeries]) -> Drawing:
    """All repeats of one planner × scenario as bands over normalised time.

    Parameters
    ----------
    title : str
        E.g. ``"ds / interaction: 10 repeats"``.
    repeats : sequence of RepeatSeries
        At least one.

    Returns
    -------
    Drawing
        Panels :data:`BAND_PANELS`; each panel's median, 25–75 % and min–max of the repeats.
    """
    if not repeats:
        raise ValueError("bands_figure needs at least one repeat")
    grid = normalised_grid()
    pos, ori, fn, fd, fe = [], [], [], [], []
    sub = []
    for r in repeats:
        commanded = commanded_force(r.fd, r.subtask)
        pos.append(hold_on_grid(r.t, r.position_error * 1e3, grid))
        ori.append(hold_on_grid(r.t, np.degrees(r.orientation_error), grid))
        fn.append(hold_on_grid(r.t, r.fn, grid))
        fd.append(hold_on_grid(r.t, commanded, grid))
        fe.append(hold_on_grid(r.t, r.fn - commanded, grid))
        sub.append(hold_on_grid(r.t, r.subtask, grid))
    fig, axes = plt.subplots(
        5,
        1,
        figsize=(11, 10),
        sharex=True,
        layout="constrained",
        gridspec_kw={"height_ratios": [1, 1, 1.2, 1, 0.7]},
    )
    a_pos, a_ori, a_f, a_fe, a_sub = axes
    _draw_band(a_pos, band_of(grid, pos), "C0", "median")
    a_pos.set_ylabel("position\nerror (mm)")
    _draw_band(a_ori, band_of(grid, ori), "C1", "median")
    a_ori.set_ylabel("orientation\nerror (deg)")
    _draw_band(a_f, band_of(grid, fn), "C2", "measured $f_n$ (median)")
    _draw_band(a_f, band_of(grid, fd), "C3", "desired $f_d$ where commanded (median)", "--")
    a_f.set_ylabel("normal\nforce (N)")
    a_f.legend(fontsize=8, loc="upper left")
    _draw_band(a_fe, band_of(grid, fe), "C4", "median")
    a_fe.axhline(0.0, color="k", lw=0.5)
    a_fe.set_ylabel("force error\n$f_n - f_d$ (N)")
    codes = np.vstack(sub)
    bottom = np.zeros_like(grid)
    present = sorted(int(c) for c in np.unique(codes))
    for code in present:
        share = (codes == code).mean(axis=0)
        name = Subtask(code).label if code in Subtask._value2member_map_ else str(code)
        a_sub.fill_between(
            grid,
            bottom,
            bottom + share,
            color=_rgb(SUBTASK_COLORS.get(code, (200, 60, 200))),
            lw=0,
            label=name,
        )
        bottom = bottom + share
    a_sub.set_ylim(0.0, 1.0)
    a_sub.set_ylabel("share of\nrepeats")
    a_sub.legend(fontsize=7, ncol=len(present), loc="upper center", bbox_to_anchor=(0.5, -0.45))
    a_sub.set_xlabel("normalised time $(t - t_0)/T$ (each repeat on its own duration $T$)")
    a_sub.set_xlim(0.0, 1.0)
    for ax in axes[:4]:
        ax.grid(alpha=0.3)
    fig.suptitle(f"{title}\nline: median; dark band: 25–75 %; light band: min–max", fontsize=11)
    for ax, name in zip(axes, BAND_PANELS, strict=True):
        ax.set_label(name)
    return Drawing(fig, list(BAND_PANELS))
