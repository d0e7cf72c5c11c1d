"""Synthetic many-stroke demonstrations for tests/test_strokes.py.

Each is a path of tool-tip positions in {B} with a tool-down orientation (tool z axis
pointing down, tilted by a few degrees that vary smoothly), sampled at 100–500 Hz, with a
smooth (minimum-jerk) speed profile on every segment: the tool stops at each reversal and
each raster corner, and moves at about 5 cm/s in between. ``reversals`` are the times where
the motion turns back (the apex of a reversal, the middle of a raster's lane change),
known from the construction.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from posedyn_cli.geometry.quaternion import quat_from_rotvec, quat_mul
from tests.surface_fixtures import mold_height_function

#: The shipped mold's origin {M} in {B} (pipelines/layup.toml [mold] position), m.
MOLD_ORIGIN = np.array([0.5, 0.0, 0.0])
#: Tool down: 180 deg about x ({B} z up, tool z down).
TOOL_DOWN = np.array([0.0, 1.0, 0.0, 0.0])
SPEED = 0.05


@dataclass(frozen=True)
class SyntheticDemo:
    """A synthetic demo: times (s), positions (m, {B}), quaternions, the reversal times (s)."""

    name: str
    t: np.ndarray
    positions: np.ndarray
    quaternions: np.ndarray
    reversals: tuple[float, ...]

    @property
    def length(self) -> float:
        """Path length, m."""
        return float(np.linalg.norm(np.diff(self.positions, axis=0), axis=1).sum())


def _min_jerk(n: int) -> np.ndarray:
    tau = np.linspace(0.0, 1.0, n)
    return 10 * tau**3 - 15 * tau**4 + 6 * tau**5


def _orientations(t: np.ndarray) -> np.ndarray:
    """Tool down, tilted by up to 4 deg about a slowly turning horizontal axis."""
    phase = 2 * np.pi * t / max(t[-1], 1e-9)
    rv = np.stack([0.07 * np.sin(phase), 0.05 * np.cos(0.5 * phase), 0 * t], axis=1)
    return quat_mul(quat_from_rotvec(rv), np.broadcast_to(TOOL_DOWN, (len(t), 4)))


def _polyline(corners: np.ndarray, rate: float) -> tuple[np.ndarray, np.ndarray, list[float]]:
    """Min-jerk segments between corners (stopping at each); times of the corners."""
    pieces = []
    times = [0.0]
    for a, b in zip(corners[:-1], corners[1:], strict=True):
        dur = max(float(np.linalg.norm(b - a)) / SPEED * 1.875, 0.2)  # 1.875: min-jerk peak
        n = max(int(round(dur * rate)), 2)
        s = _min_jerk(n + 1)[:-1]
        pieces.append(a + s[:, None] * (b - a))
        times.append(times[-1] + n / rate)
    xy = np.concatenate([*pieces, corners[-1:]])
    t = np.arange(len(xy)) / rate
    return t, xy, times


def _on_mold(xy: np.ndarray) -> np.ndarray:
    h = mold_height_function()
    z = h(xy[:, 0] - MOLD_ORIGIN[0], xy[:, 1] - MOLD_ORIGIN[1]) + MOLD_ORIGIN[2]
    return np.column_stack([xy, z])


def back_and_forth(rate: float = 200.0) -> SyntheticDemo:
    """Five 12 cm strokes along a line on a tilted plane (4 reversals)."""
    ends = np.array([[0.45, -0.06], [0.45, 0.06]])
    corners = np.array([ends[i % 2] for i in range(6)])
    t, xy, times = _polyline(corners, rate)
    z = 0.15 + 0.1 * (xy[:, 0] - 0.45) + 0.05 * xy[:, 1]
    p = np.column_stack([xy, z])
    return SyntheticDemo("back-and-forth", t, p, _orientations(t), tuple(times[1:-1]))


def raster(rate: float = 100.0) -> SyntheticDemo:
    """A zig-zag raster over the shipped mold: five 12 cm lanes 2 cm apart (4 reversals)."""
    corners = []
    for lane in range(5):
        y = -0.04 + 0.02 * lane
        xs = (0.44, 0.56) if lane % 2 == 0 else (0.56, 0.44)
        corners += [[xs[0], y], [xs[1], y]]
    t, xy, times = _polyline(np.array(corners), rate)
    # the reversals: the middle of each lane change (from corner 2k - 1 to corner 2k)
    rev = tuple(0.5 * (times[2 * k - 1] + times[2 * k]) for k in range(1, 5))
    return SyntheticDemo("raster", t, _on_mold(xy), _orientations(t), rev)


def _curve(f, length_hint: float, rate: float) -> tuple[np.ndarray, np.ndarray]:
    """A parametric curve ``f(u)``, u in [0, 1], travelled with one min-jerk profile."""
    u = np.linspace(0.0, 1.0, 20_001)
    pts = f(u)
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(pts, axis=0), axis=1))])
    dur = s[-1] / SPEED * 1.875 * 0.8
    n = int(round(dur * rate)) + 1
    target = _min_jerk(n) * s[-1]
    uu = np.interp(target, s, u)
    return np.arange(n) / rate, f(uu)


def loop(rate: float = 250.0) -> SyntheticDemo:
    """A straight run, one loop that crosses itself, a straight run (a cursive 'l').

    The loop is one arch of a prolate cycloid ``x = c θ − r sin θ``, ``y = r (1 − cos θ)``
    (r = 3 cm, c = 1 cm, θ in [−π, π]), which crosses itself where ``c θ = r sin θ``; the
    runs are 5 cm along +x, at the arch's ends (u in [0, 0.25] and [0.75, 1]).
    """
    r, c, lead = 0.03, 0.01, 0.05

    def f(u: np.ndarray) -> np.ndarray:
        s = u
        th = np.clip((s - 0.25) / 0.5, 0.0, 1.0) * 2 * np.pi - np.pi
        x = 0.45 + c * th - r * np.sin(th)
        y = r * (1 - np.cos(th))
        x = x + np.where(s < 0.25, (s - 0.25) / 0.25 * lead, 0.0)
        x = x + np.where(s > 0.75, (s - 0.75) / 0.25 * lead, 0.0)
        return np.column_stack([x, y, 0.14 + 0 * u])

    t, p = _curve(f, 0.4, rate)
    return SyntheticDemo("loop", t, p, _orientations(t), ())


def figure_eight(rate: float = 500.0) -> SyntheticDemo:
    """A figure eight over the shipped mold (lobes 5 cm long), from a lobe's tip, 0.9 of a turn
    (it passes the crossing twice)."""

    def f(u: np.ndarray) -> np.ndarray:
        th = 2 * np.pi * 0.9 * u + 0.5 * np.pi
        x = 0.50 + 0.05 * np.sin(th)
        y = 0.05 * np.sin(th) * np.cos(th)
        return _on_mold(np.column_stack([x, y]))

    t, p = _curve(f, 0.35, rate)
    return SyntheticDemo("figure-eight", t, p, _orientations(t), ())


ALL = (back_and_forth, raster, loop, figure_eight)
