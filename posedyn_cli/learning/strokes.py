"""Strokes of a demonstration: where a single pose DS cannot follow it, and where to split it.

A pose DS maps a straight latent line onto the demo path by a diffeomorphism, so its path
is a simple curve travelled once: it cannot reverse along itself, cross itself or come back
over a part it has already passed (a time-invariant DS has one velocity per pose). Surface
work (wiping, polishing, a zig-zag layup) does all three. This module finds them and cuts
the demonstration into *strokes*, each a simple curve one DS can follow
(:mod:`posedyn_cli.learning.stroke_ds` fits one DS per stroke).

Geometry, all in {B}: the motion *along the surface* is the motion with its component
along the tool axis (the tool's z axis, from the demo quaternions) removed. The path is
resampled by that arc length at a spacing ``h`` (samples closer than ``h`` to the last kept
one are skipped, so a still tool or mm-level jitter adds no length).

- **Reversal**: the direction of the path over the ``L = min_length / 2`` of arc before a
  point and over the ``L`` after it (each window leaving out the ``footprint`` next to the
  point, so a rounded turn of a raster counts as one turn) differ by more than
  :data:`REVERSAL_ANGLE`; the boundary is the point of the turn furthest along the incoming
  direction (the apex), strokes shorter than ``min_length`` are merged.
- **Revisit**: two points of the path closer than ``footprint`` whose arc separation is
  above ``REVISIT_ARC * footprint``; a **crossing** is a revisit whose two passes cross
  (tangents more than 30 deg apart) within a quarter of the footprint.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from posedyn_cli.geometry.quaternion import matrix_from_quat
from posedyn_cli.ranges import Range

__all__ = [
    "DEFAULT_FOOTPRINT",
    "DEFAULT_MIN_STROKE",
    "FOOTPRINT_RANGE",
    "MAX_STROKES",
    "MIN_STROKE_RANGE",
    "REVERSAL_ANGLE",
    "STROKE_COUNT_RANGE",
    "StrokeReport",
    "assess_demo",
    "split_strokes",
    "strokes_at_times",
]

#: A turn of the motion along the surface above this angle is a reversal, rad.
REVERSAL_ANGLE = math.radians(150.0)
#: Shortest stroke by default, m (arc length along the surface).
DEFAULT_MIN_STROKE = 0.03
#: The tool's footprint radius by default, m (the shipped cell's ``tip_radius``).
DEFAULT_FOOTPRINT = 0.01
#: Two points closer than the footprint revisit each other if this many footprints of
#: arc lie between them (closer in arc they are the same pass of a curved path).
REVISIT_ARC = 4.0
#: Most strokes one model file holds: each takes three arrays, and a model archive holds at
#: most 64 (:data:`posedyn_cli.io.model_file.MAX_MEMBERS`, with the header and 5 demo arrays).
MAX_STROKES = 16
STROKE_COUNT_RANGE = Range(
    1, MAX_STROKES, "1", "three arrays each within a model file's 64 members", integer=True
)
MIN_STROKE_RANGE = Range(
    0.005, 1.0, "m", "5 mm (several footprints' jitter) to 1 m (the arm's reach)"
)
FOOTPRINT_RANGE = Range(1e-3, 0.05, "m", "a tool tip of 1 mm to 5 cm (as the [cell] tip_radius)")


@dataclass(frozen=True)
class StrokeReport:
    """What keeps a single pose DS from following a demo.

    Attributes
    ----------
    reversals : tuple of float
        Times of the reversals along the surface, s (from the demo's first sample).
    revisits : tuple of (float, float, float)
        ``(t_later, t_earlier, distance)``: the first point of each separate revisit, the
        time of the pass it comes back over (s) and their distance (m).
    crossings : int
        How many of the revisits cross the earlier pass.
    footprint : float
        The footprint radius used, m.
    """

    reversals: tuple[float, ...]
    revisits: tuple[tuple[float, float, float], ...]
    crossings: int
    footprint: float

    @property
    def single_stroke(self) -> bool:
        """Whether one DS can follow the demo (no reversal, no revisit)."""
        return not self.reversals and not self.revisits

    def line(self) -> str | None:
        """The one-line warning for ``fit`` (None for a single stroke)."""
        advice = "one DS follows one stroke; use --strokes auto"
        if self.reversals:
            n = len(self.reversals)
            also = ""
            if self.crossings:
                c = self.crossings
                also = f" and crosses itself {c} time{'s' if c != 1 else ''}"
            return (
                f"the demo reverses {n} time{'s' if n != 1 else ''} along the surface "
                f"(first at {self.reversals[0]:.1f} s){also}: {advice}"
            )
        if not self.revisits:
            return None
        t1, t0, d = self.revisits[0]
        n = len(self.revisits)
        if self.crossings:
            what = f"crosses itself {self.crossings} time{'s' if self.crossings != 1 else ''}"
        else:
            what = f"comes back over itself {n} time{'s' if n != 1 else ''}"
        return (
            f"the demo {what} within the tool's footprint ({self.footprint * 1e3:.0f} mm; "
            f"first at {t1:.1f} s, {d * 1e3:.1f} mm from its pass at {t0:.1f} s): {advice}"
        )


@dataclass(frozen=True)
class _Path:
    """The demo path resampled by arc length along the surface."""

    points: np.ndarray  # (M, 3) m, {B}
    index: np.ndarray  # (M,) fractional demo sample index of each point
    axes: np.ndarray  # (M, 3) tool axis at each point
    h: float  # spacing, m


def _resample(positions: np.ndarray, quaternions: np.ndarray, h: float | None) -> _Path:
    p = np.asarray(positions, dtype=np.float64)
    z = matrix_from_quat(np.asarray(quaternions, dtype=np.float64))[:, :, 2]
    d = np.diff(p, axis=0)
    tang = d - np.einsum("ij,ij->i", d, z[:-1])[:, None] * z[:-1]
    total = float(np.linalg.norm(tang, axis=1).sum())
    if h is None:
        # 1 mm, coarser on very long paths (the revisit pairs grow with the points)
        h = max(1e-3, total / 20_000)
    # keep a sample once it is h along the surface from the last kept one
    keep = [0]
    last = p[0]
    for i in range(1, len(p)):
        step = p[i] - last
        step = step - (step @ z[i]) * z[i]
        if step @ step >= h * h:
            keep.append(i)
            last = p[i]
    if keep[-1] != len(p) - 1:
        keep.append(len(p) - 1)
    k = np.asarray(keep)
    pk = p[k]
    seg = np.diff(pk, axis=0)
    zk = z[k]
    seg_t = seg - np.einsum("ij,ij->i", seg, zk[:-1])[:, None] * zk[:-1]
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(seg_t, axis=1))])
    m = max(int(s[-1] / h), 1) + 1
    grid = np.linspace(0.0, s[-1], m)
    idx = np.interp(grid, s, k.astype(np.float64))
    lo = np.minimum(np.floor(idx).astype(int), len(p) - 2) if len(p) > 1 else np.zeros(m, int)
    f = (idx - lo)[:, None]
    pts = (1 - f) * p[lo] + f * p[np.minimum(lo + 1, len(p) - 1)]
    axes = z[np.clip(np.rint(idx).astype(int), 0, len(p) - 1)]
    return _Path(pts, idx, axes, float(grid[1] - grid[0]) if m > 1 else h)


def _unit(v: np.ndarray) -> np.ndarray:
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    return np.divide(v, n, out=np.zeros_like(v), where=n > 0)


def _reversal_points(
    path: _Path, positions: np.ndarray, min_length: float, footprint: float
) -> list[tuple[int, float]]:
    """The reversal apexes: grid index and demo sample index (strokes under ``min_length``
    merged)."""
    pts, m = path.points, len(path.points)
    w = max(int(round(0.5 * min_length / path.h)), 1)
    g = int(round(footprint / path.h))
    k = np.arange(g + w, m - g - w)
    if k.size == 0:
        return []
    z = path.axes[k]

    def along(v: np.ndarray) -> np.ndarray:
        return _unit(v - np.einsum("ij,ij->i", v, z)[:, None] * z)

    before = along(pts[k - g] - pts[k - g - w])
    after = along(pts[k + g + w] - pts[k + g])
    cos = np.einsum("ij,ij->i", before, after)
    hit = cos < math.cos(REVERSAL_ANGLE)
    apexes: list[tuple[int, float]] = []
    j = 0
    while j < k.size:
        if not hit[j]:
            j += 1
            continue
        e = j
        while e + 1 < k.size and hit[e + 1]:
            e += 1
        # the apex: furthest along the incoming direction over the turn; a raster's lane
        # change ties over its whole width (within a quarter footprint): its middle in arc
        d = _unit(before[j : e + 1].mean(axis=0) - after[j : e + 1].mean(axis=0))
        lo, hi = max(k[j] - g, 0), min(k[e] + g, m - 1)
        reach = pts[lo : hi + 1] @ d
        near = np.flatnonzero(reach >= reach.max() - 0.25 * footprint)
        apex = int(lo + (near[0] + near[-1]) // 2)
        apexes.append((apex, _apex_sample(path, positions, apex, d, g, footprint)))
        j = e + 1
    # merge strokes shorter than min_length (arc from the previous boundary or the start)
    n_min = min_length / path.h
    kept: list[tuple[int, float]] = []
    for a, i in apexes:
        if a - (kept[-1][0] if kept else 0) >= n_min and (m - 1 - a) >= n_min:
            kept.append((a, i))
    return kept


def _apex_sample(
    path: _Path, positions: np.ndarray, apex: int, d: np.ndarray, g: int, footprint: float
) -> float:
    """The demo sample of a reversal: the middle, in arc, of the turn's furthest part.

    The samples within a quarter footprint of the furthest along ``d`` (a reversal's tip, a
    raster's lane change); the middle in arc, not in time, since the tool stops there.
    """
    lo = int(np.floor(path.index[max(apex - 2 * g, 0)]))
    hi = int(np.ceil(path.index[min(apex + 2 * g, len(path.index) - 1)]))
    seg = positions[lo : hi + 1]
    reach = seg @ d
    near = np.flatnonzero(reach >= reach.max() - 0.25 * footprint)
    a, b = int(near[0]), int(near[-1])
    arc = np.concatenate(
        [[0.0], np.cumsum(np.linalg.norm(np.diff(seg[a : b + 1], axis=0), axis=1))]
    )
    return float(lo + a + int(np.searchsorted(arc, 0.5 * arc[-1])))


def _revisit_pairs(path: _Path, a: int, b: int, footprint: float) -> np.ndarray:
    """Pairs ``(i, j)``, ``a <= i < j <= b``, of grid points that revisit each other."""
    tree = cKDTree(path.points[a : b + 1])
    pairs = tree.query_pairs(footprint, output_type="ndarray")
    if pairs.size == 0:
        return np.zeros((0, 2), dtype=int)
    pairs = np.sort(pairs, axis=1) + a
    sep = REVISIT_ARC * footprint / path.h
    return pairs[(pairs[:, 1] - pairs[:, 0]) > sep]


def _revisit_events(path: _Path, pairs: np.ndarray, footprint: float) -> list[tuple[int, int]]:
    """The first pair of each separate revisit (runs of the later point over one earlier pass)."""
    if len(pairs) == 0:
        return []
    order = np.lexsort((pairs[:, 0], pairs[:, 1]))
    pairs = pairs[order]
    gap = footprint / path.h
    events: list[tuple[int, int]] = []
    last_j = -np.inf
    for i, j in pairs:
        if j - last_j > gap:
            events.append((int(i), int(j)))
        last_j = j
    return events


def assess_demo(
    t: np.ndarray,
    positions: np.ndarray,
    quaternions: np.ndarray,
    min_length: float = DEFAULT_MIN_STROKE,
    footprint: float = DEFAULT_FOOTPRINT,
) -> StrokeReport:
    """Find what keeps one pose DS from following a demo (reversals, revisits, crossings).

    Parameters
    ----------
    t : ndarray, shape (N,)
        Sample times, s.
    positions : ndarray, shape (N, 3)
        Tool-tip positions in {B}, m.
    quaternions : ndarray, shape (N, 4)
        Tool orientations in {B}, unit ``(w, x, y, z)``; the tool axis is their z axis.
    min_length : float
        Shortest stroke, m (arc along the surface).
    footprint : float
        Tool footprint radius, m.

    Returns
    -------
    StrokeReport
    """
    t = np.asarray(t, dtype=np.float64)
    path = _resample(positions, quaternions, None)
    n = len(t)

    def time_at(k: int) -> float:
        return float(np.interp(path.index[k], np.arange(n), t) - t[0])

    p = np.asarray(positions, dtype=np.float64)
    apexes = _reversal_points(path, p, min_length, footprint)
    reversals = tuple(float(np.interp(i, np.arange(n), t) - t[0]) for _, i in apexes)
    pairs = _revisit_pairs(path, 0, len(path.points) - 1, footprint)
    revisits = []
    crossings = 0
    pts = path.points
    for i, j in _revisit_events(path, pairs, footprint):
        # the closest pair of this revisit: where the later pass is nearest the earlier one
        run = pairs[(pairs[:, 1] >= j) & (pairs[:, 1] <= j + 2 * footprint / path.h)]
        dist = np.linalg.norm(pts[run[:, 1]] - pts[run[:, 0]], axis=1)
        ci, cj = run[int(np.argmin(dist))]
        d = float(dist.min())
        ti = _unit(pts[min(ci + 1, len(pts) - 1)] - pts[max(ci - 1, 0)])
        tj = _unit(pts[min(cj + 1, len(pts) - 1)] - pts[max(cj - 1, 0)])
        if d < 0.25 * footprint and abs(float(ti @ tj)) < math.cos(math.radians(30.0)):
            crossings += 1
        revisits.append((time_at(j), time_at(i), d))
    return StrokeReport(reversals, tuple(revisits), crossings, footprint)


def split_strokes(
    t: np.ndarray,
    positions: np.ndarray,
    quaternions: np.ndarray,
    min_length: float = DEFAULT_MIN_STROKE,
    footprint: float = DEFAULT_FOOTPRINT,
    max_strokes: int = MAX_STROKES,
) -> np.ndarray:
    """Split a demo into strokes one pose DS each can follow.

    First at the reversals along the surface (strokes of at least ``min_length``), then
    each stroke that still revisits itself (a loop, a figure eight) at the middle, in arc,
    of its first revisit, until none does.

    Parameters
    ----------
    t, positions, quaternions : ndarray
        The demo (s; m and unit ``(w, x, y, z)`` in {B}).
    min_length : float
        Shortest stroke between reversals, m.
    footprint : float
        Tool footprint radius, m.
    max_strokes : int
        Most strokes.

    Returns
    -------
    ndarray of int, shape (S + 1,)
        Demo sample indices of the boundaries, from 0 to N − 1: stroke ``i`` holds samples
        ``b[i] … b[i+1]`` (neighbouring strokes share their boundary sample).

    Raises
    ------
    ValueError
        If the demo splits into more than ``max_strokes`` strokes.
    """
    t = np.asarray(t, dtype=np.float64)
    n = len(t)
    p = np.asarray(positions, dtype=np.float64)
    path = _resample(p, quaternions, None)
    apexes = _reversal_points(path, p, min_length, footprint)
    cuts = [0, *(a for a, _ in apexes), len(path.points) - 1]
    # the demo sample of each grid cut: a reversal's own (refined) sample, else the nearest
    sample = {a: i for a, i in apexes}
    done: list[int] = [cuts[0]]
    stack = list(zip(cuts[:-1], cuts[1:], strict=True))[::-1]
    while stack:
        a, b = stack.pop()
        events = _revisit_events(path, _revisit_pairs(path, a, b, footprint), footprint)
        if events:
            i, j = events[0]
            mid = (i + j) // 2
            stack += [(mid, b), (a, mid)]
            continue
        done.append(b)
        if len(done) - 1 > max_strokes:
            raise ValueError(f"the demo splits into more than {max_strokes} strokes")
    bounds = np.array([round(sample.get(k, float(path.index[k]))) for k in done], dtype=int)
    bounds[0], bounds[-1] = 0, n - 1
    return _distinct(bounds)


def _distinct(bounds: np.ndarray) -> np.ndarray:
    """Boundaries strictly increasing (a stroke holds at least two samples)."""
    out = [int(bounds[0])]
    for b in bounds[1:-1]:
        if b > out[-1] and b < bounds[-1]:
            out.append(int(b))
    out.append(int(bounds[-1]))
    return np.asarray(out)


def strokes_at_times(t: np.ndarray, times: Sequence[float]) -> np.ndarray:
    """Stroke boundaries at given times (``--strokes T1,T2,…``), s from the demo's start.

    Returns
    -------
    ndarray of int
        As :func:`split_strokes`: the demo samples nearest each time, with 0 and N − 1.

    Raises
    ------
    ValueError
        A time outside the demo (after its first sample, before its last), not increasing,
        or two times on the same sample.
    """
    t = np.asarray(t, dtype=np.float64)
    rel = t - t[0]
    out = [0]
    prev = 0.0
    for v in times:
        if not (math.isfinite(v) and 0.0 < v < rel[-1]):
            raise ValueError(f"stroke time {v:g} s is not inside the demo (0 … {rel[-1]:.3f} s)")
        if v <= prev:
            raise ValueError(f"stroke times must increase: {v:g} s after {prev:g} s")
        i = int(np.argmin(np.abs(rel - v)))
        if i <= out[-1] or i >= len(t) - 1:
            raise ValueError(f"stroke time {v:g} s leaves a stroke of fewer than two samples")
        out.append(i)
        prev = v
    out.append(len(t) - 1)
    return np.asarray(out)
