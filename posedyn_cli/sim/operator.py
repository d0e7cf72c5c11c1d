"""The simulated operator: a hand gripping the handle C0 as a spring-damper.

A :class:`Grip` turns a :class:`HandScript` (where the hand wants the grip point, how it
holds the orientation, what force it adds) into the wrench applied to the handle body
(``xfrc_applied``, {B}, at C0), evaluated once per control period (see
:mod:`posedyn_cli.sim.cell`)::

    f = K (p* − p) + D (v* − v) + f_ff         (K, D diagonal in {B}; zero K leaves an axis free)
    τ = k_r log(q* ⊗ q⁻¹) − d_r ω

clipped to ``max_force``. Scripts:

* :class:`StrokeScript` — demonstration 1: the tip follows a smoothed way-point path over
  the mold with a human-like speed variation and tremor, pressing lightly along −z_B.
* :class:`PushScript` — demonstration 2: a pressing force along a given axis (the tool's),
  no positioning.
* :class:`RelativeScript` — interactions (``reproduce``): grab the handle at ``t_grab``
  where it is, move it by offsets in {B} relative to that pose (key frames, linear in
  between), then let go.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np
from scipy.interpolate import PchipInterpolator

from posedyn_cli.geometry.quaternion import rotvec_between
from posedyn_cli.sim.config import OperatorConfig


@dataclass(frozen=True)
class HandTarget:
    """What the hand wants at one instant.

    Attributes
    ----------
    engaged : bool
        Whether the hand touches the handle at all (False: zero wrench).
    position : ndarray (3,) or None
        Target of the grip point C0 in {B}, m (None: no positioning spring).
    quaternion : ndarray (4,) or None
        Target orientation of the tool in {B} (None: no rotational spring).
    force : ndarray (3,)
        Feed-forward force in {B}, N.
    stiffness_mask : ndarray (3,)
        Per-axis ({B}) factor on the translational stiffness (1 = full, 0 = free axis).
    velocity : ndarray (3,)
        Velocity of the target, m/s ({B}): the hand damps relative to its own motion.
    """

    engaged: bool
    position: np.ndarray | None = None
    quaternion: np.ndarray | None = None
    force: np.ndarray = field(default_factory=lambda: np.zeros(3))
    stiffness_mask: np.ndarray = field(default_factory=lambda: np.ones(3))
    velocity: np.ndarray = field(default_factory=lambda: np.zeros(3))


#: The hand off the handle (shared: a script returns it between grabs, every period).
RELEASED = HandTarget(False)


class HandScript(Protocol):
    """A time script for the hand."""

    def target(self, t: float, position: np.ndarray, quaternion: np.ndarray) -> HandTarget:
        """The target at time ``t`` (s); the grip pose is given for scripts that anchor to it."""
        ...


class Grip:
    """The hand: a spring-damper on the handle following a :class:`HandScript`.

    Implements :class:`posedyn_cli.sim.cell.HandModel`; attach with ``cell.set_hand(grip)``.

    Parameters
    ----------
    config : OperatorConfig
        Stiffness, damping and force limit of the hand.
    script : HandScript
        What the hand does over time.
    """

    def __init__(self, config: OperatorConfig, script: HandScript) -> None:
        self.config = config
        self.script = script
        self.last_target: HandTarget | None = None

    def wrench(
        self,
        t: float,
        position: np.ndarray,
        quaternion: np.ndarray,
        linear_velocity: np.ndarray,
        angular_velocity: np.ndarray,
    ) -> np.ndarray:
        """Force and torque in {B} at C0 (N, N·m); see the module docstring."""
        c = self.config
        tg = self.script.target(t, position, quaternion)
        self.last_target = tg
        out = np.zeros(6)
        if not tg.engaged:
            return out
        # per axis in plain floats, the operations of the vector form in the same order:
        # f = force + mask (k (p* − p) + d (v* − v)) − (1 − mask) d_axial v
        fx, fy, fz = (float(v) for v in tg.force)
        mx, my, mz = (float(v) for v in tg.stiffness_mask)
        vx, vy, vz = (float(v) for v in linear_velocity)
        if tg.position is not None:
            k, b = c.stiffness, c.damping
            px, py, pz = (float(v) for v in position)
            tx, ty, tz = (float(v) for v in tg.position)
            wx, wy, wz = (float(v) for v in tg.velocity)
            fx += mx * (k * (tx - px) + b * (wx - vx))
            fy += my * (k * (ty - py) + b * (wy - vy))
            fz += mz * (k * (tz - pz) + b * (wz - vz))
        ax = c.axial_damping
        fx -= (1.0 - mx) * ax * vx
        fy -= (1.0 - my) * ax * vy
        fz -= (1.0 - mz) * ax * vz
        f = np.array([fx, fy, fz])
        n = math.sqrt(f.dot(f))  # as np.linalg.norm computes it
        if n > c.max_force:
            f *= c.max_force / n
        out[:3] = f
        if tg.quaternion is not None:
            q = np.asarray(quaternion, dtype=np.float64)
            qt = np.asarray(tg.quaternion, dtype=np.float64)
            if np.dot(q, qt) < 0:
                qt = -qt
            err = rotvec_between(qt, q)
            out[3:] = c.rot_stiffness * err - c.rot_damping * angular_velocity
        return out


def smooth_noise(
    rng: np.random.Generator, t: np.ndarray, rms: float, frequency: float, dims: int = 1
) -> np.ndarray:
    """Band-limited Gaussian noise of RMS ``rms`` around ``frequency`` (Hz) on times ``t``.

    A sum of 12 random-phase sines with frequencies spread over ±50 % of ``frequency``.
    Returns shape ``(len(t), dims)``.
    """
    t = np.asarray(t, dtype=np.float64)
    out = np.zeros((len(t), dims))
    if rms == 0:
        return out
    k = 12
    for d in range(dims):
        f = frequency * rng.uniform(0.5, 1.5, k)
        ph = rng.uniform(0, 2 * np.pi, k)
        a = rng.normal(0, 1, k)
        s = (a[None, :] * np.sin(2 * np.pi * f[None, :] * t[:, None] + ph[None, :])).sum(axis=1)
        out[:, d] = s * rms / np.sqrt(0.5 * np.sum(a * a))
    return out


def smooth_path(points: np.ndarray, spacing: float = 0.002, rounds: int = 4) -> np.ndarray:
    """A polyline through ``points`` (k, 2) with corners cut (Chaikin), resampled evenly.

    The end points are kept; the result has about one point every ``spacing`` m.
    """
    p = np.asarray(points, dtype=np.float64)
    for _ in range(rounds):
        q = 0.75 * p[:-1] + 0.25 * p[1:]
        r = 0.25 * p[:-1] + 0.75 * p[1:]
        mid = np.empty((2 * len(q), p.shape[1]))
        mid[0::2] = q
        mid[1::2] = r
        p = np.vstack([p[:1], mid, p[-1:]])
    seg = np.linalg.norm(np.diff(p, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    n = max(2, int(np.ceil(s[-1] / spacing)) + 1)
    si = np.linspace(0.0, s[-1], n)
    return np.column_stack([np.interp(si, s, p[:, i]) for i in range(p.shape[1])])


def turn_speed_limit(
    path_xy: np.ndarray, arc: np.ndarray, speed: float, acceleration: float
) -> np.ndarray:
    """The hand's speed limit along a path from its turns, m/s, one value per path point.

    In a turn of radius r the hand moves at most ``sqrt(acceleration · r)`` (its sideways
    acceleration stays below ``acceleration``), and it brakes into the turn and speeds up
    out of it at ``acceleration`` along the path. The radius is measured over a 1 cm
    window (the turning of the path across it), so the 2 mm resampling adds no noise.
    A reversal on the spot reads as a turn of radius 5 mm / π, about 1.6 mm (9 mm/s at
    0.05 m/s²), and the limit never drops below 10 % of ``speed``: a cusp is passed
    slowly, not stopped at.

    Parameters
    ----------
    path_xy : ndarray, shape (k, 2)
        Evenly resampled path, m.
    arc : ndarray, shape (k,)
        Arc length at each point, m.
    speed : float
        The hand's mean speed, m/s (the limit is at most this).
    acceleration : float
        Largest acceleration, m/s², > 0.
    """
    k = len(path_xy)
    limit = np.full(k, float(speed))
    if k < 3:
        return limit
    step = float(arc[-1]) / (k - 1)
    half = max(1, int(round(0.005 / step)))
    idx = np.arange(k)
    lo, hi = np.maximum(idx - half, 0), np.minimum(idx + half, k - 1)
    inner = (idx - lo > 0) & (hi - idx > 0)
    a = path_xy[idx] - path_xy[lo]
    b = path_xy[hi] - path_xy[idx]
    na, nb = np.linalg.norm(a, axis=1), np.linalg.norm(b, axis=1)
    ok = inner & (na > 1e-12) & (nb > 1e-12)
    cos = np.ones(k)
    cos[ok] = np.einsum("ij,ij->i", a[ok], b[ok]) / (na[ok] * nb[ok])
    # the chords before and after a point of a circle differ in direction by the arc
    # angle between their middles: half the window's arc over the radius
    turn = np.arccos(np.clip(cos, -1.0, 1.0))
    half_window = 0.5 * (arc[hi] - arc[lo])
    curvature = np.divide(turn, half_window, out=np.zeros(k), where=half_window > 0)
    with np.errstate(divide="ignore"):
        limit = np.minimum(limit, np.sqrt(acceleration / np.maximum(curvature, 1e-12)))
    limit = np.maximum(limit, 0.1 * speed)
    ds = np.diff(arc)
    for i in range(1, k):  # speeding up out of a turn
        limit[i] = min(limit[i], math.sqrt(limit[i - 1] ** 2 + 2 * acceleration * ds[i - 1]))
    for i in range(k - 2, -1, -1):  # braking into it
        limit[i] = min(limit[i], math.sqrt(limit[i + 1] ** 2 + 2 * acceleration * ds[i]))
    return limit


class StrokeScript:
    """Demonstration 1: move the tool tip along an xy path over the mold, pressing lightly.

    Parameters
    ----------
    path_xy : ndarray, shape (k, 2)
        The tip path in {B}, m (evenly resampled; see :func:`smooth_path`).
    height : callable
        Mold height z (m, {B}) at points ``(..., 2)``.
    quaternion : ndarray (4,)
        The tool orientation the hand holds.
    grip_offset : float
        Distance from the tip {E} up the tool axis to the grip point C0, m.
    speed : float
        Mean tip speed, m/s.
    press_force : float
        Feed-forward press along −z_B, N.
    t_start : float
        Time the hand starts moving (after landing), s.
    config : OperatorConfig
        Tremor and speed variation.
    rng : numpy Generator
        Seeded randomness for the variation.
    turn_acceleration : float
        Largest sideways acceleration in turns, m/s² (0: no slowing in turns); see
        :func:`turn_speed_limit`.
    """

    def __init__(
        self,
        path_xy: np.ndarray,
        height: Callable[[np.ndarray], np.ndarray],
        quaternion: np.ndarray,
        grip_offset: float,
        speed: float,
        press_force: float,
        t_start: float,
        config: OperatorConfig,
        rng: np.random.Generator,
        turn_acceleration: float = 0.0,
    ) -> None:
        self.quaternion = np.asarray(quaternion, dtype=np.float64)
        self.press = float(press_force)
        self.t_start = float(t_start)
        seg = np.linalg.norm(np.diff(path_xy, axis=0), axis=1)
        s = np.concatenate([[0.0], np.cumsum(seg)])
        length = float(s[-1])
        # time grid at 100 Hz: speed = mean · (1 + variation) with soft start and stop
        dt = 0.01
        ramp = min(0.6, 0.25 * length / speed)
        limit = None
        slow_time = 0.0
        if turn_acceleration > 0:
            limit = turn_speed_limit(path_xy, s, speed, turn_acceleration)
            # the time the slowed parts add to the schedule (the grid must reach the end)
            mid = 0.5 * (limit[1:] + limit[:-1])
            slow_time = float(np.sum(seg / np.maximum(np.minimum(mid, 0.7 * speed), 1e-9)))
            slow_time = max(0.0, slow_time - length / speed)
        n_max = int(np.ceil((length / speed + 4 * ramp + 1.5 * slow_time) / dt)) + 2
        t_grid = np.arange(n_max) * dt
        var = 1.0 + smooth_noise(rng, t_grid, config.speed_variation, 0.25)[:, 0]
        wanted = speed * np.clip(var, 0.3, None) * np.clip(t_grid / ramp, 0, 1)
        decel = speed / ramp  # m/s²: a soft stop, v ≤ sqrt(2 a · remaining)
        arc_list = [0.0]
        for k in range(1, n_max):
            left = length - arc_list[-1]
            if left <= 1e-6:
                break
            v = min(wanted[k], math.sqrt(2.0 * decel * left) + 0.02 * speed)
            if limit is not None:
                v = min(v, float(np.interp(arc_list[-1], s, limit)))
            arc_list.append(min(length, arc_list[-1] + v * dt))
        arc = np.array(arc_list)
        tt = t_grid[: len(arc)]
        self.duration = float(tt[-1])
        self.length = length
        self._t = tt
        self._arc = arc
        xy = np.column_stack([np.interp(arc, s, path_xy[:, i]) for i in range(2)])
        self.tip_xy = xy  # the scripted tip path, no tremor
        tremor = smooth_noise(rng, tt, config.tremor_amplitude, config.tremor_frequency, 2)
        hxy = xy + tremor
        self._hx, self._hy = hxy[:, 0], hxy[:, 1]
        self._vx, self._vy = np.gradient(hxy[:, 0], dt), np.gradient(hxy[:, 1], dt)
        self._z = np.asarray(height(xy)) + grip_offset  # the grip sits above the tip
        self._mask = np.array([1.0, 1.0, 0.0])
        self._force = np.array([0.0, 0.0, -self.press])

    def scripted_arc(self, t: float) -> float:
        """Scripted distance along the path at stroke time ``t`` (s from ``t_start``), m."""
        return float(np.interp(t, self._t, self._arc))

    def scripted_tip(self, t: np.ndarray) -> np.ndarray:
        """The scripted (tremor-free) tip xy at stroke times ``t`` (s from ``t_start``)."""
        return np.column_stack([np.interp(t, self._t, self.tip_xy[:, i]) for i in range(2)])

    def target(self, t: float, position: np.ndarray, quaternion: np.ndarray) -> HandTarget:
        """The hand target at time ``t``."""
        u = t - self.t_start
        p = np.array(
            [
                np.interp(u, self._t, self._hx),
                np.interp(u, self._t, self._hy),
                np.interp(u, self._t, self._z),
            ]
        )
        v = np.array([np.interp(u, self._t, self._vx), np.interp(u, self._t, self._vy), 0.0])
        return HandTarget(True, p, self.quaternion, self._force, self._mask, v)


class PushScript:
    """Demonstration 2: push along the tool z axis with a force profile; no positioning.

    Parameters
    ----------
    times : ndarray
        Times of the force samples, s.
    forces : ndarray
        Pressing force at those times, N (> 0 pushes along the tool's +z, into the mold).
    """

    def __init__(self, times: np.ndarray, forces: np.ndarray) -> None:
        self._t = np.asarray(times, dtype=np.float64)
        self._f = np.asarray(forces, dtype=np.float64)

    def push(self, t: float) -> float:
        """The scripted push at time ``t``, N."""
        return float(np.interp(t, self._t, self._f))

    def target(self, t: float, position: np.ndarray, quaternion: np.ndarray) -> HandTarget:
        """The hand target at time ``t``: force along the tool z axis, every axis free."""
        w, x, y, z = quaternion
        axis = np.array([2 * (x * z + w * y), 2 * (y * z - w * x), 1 - 2 * (x * x + y * y)])
        return HandTarget(True, None, None, self.push(t) * axis, _FREE)


_FREE = np.zeros(3)


def force_profile(
    knots: list[tuple[float, float]],
    duration: float,
    times: np.ndarray,
    jitter: float,
    jitter_frequency: float,
    rng: np.random.Generator,
) -> np.ndarray:
    """The demo-2 push at ``times`` (s, 0..duration): monotone cubic through the knots
    (fractions of ``duration``) plus band-limited jitter, never below 0.5 N."""
    k = np.asarray(knots, dtype=np.float64)
    base = PchipInterpolator(k[:, 0] * duration, k[:, 1])(np.clip(times, 0, duration))
    noise = smooth_noise(rng, times, jitter, jitter_frequency)[:, 0]
    return np.maximum(base + noise, 0.5)


class RelativeScript:
    """Grab the handle at ``t_grab`` where it is and move it by offsets, then let go.

    Parameters
    ----------
    t_grab : float
        Time the hand closes on the handle, s.
    keyframes : sequence of (float, array_like (3,))
        ``(time after t_grab s, offset m in {B})`` of the grip point from where it was at
        ``t_grab``; linear in between, starting from ``(0, 0)`` implicitly. The hand keeps
        the orientation it found. It lets go after the last key frame.
    """

    def __init__(self, t_grab: float, keyframes: list[tuple[float, np.ndarray]]) -> None:
        if not keyframes:
            raise ValueError("keyframes must not be empty")
        times = [0.0] + [float(k[0]) for k in keyframes]
        if any(b <= a for a, b in zip(times, times[1:], strict=False)):
            raise ValueError("keyframe times must increase from 0")
        self.t_grab = float(t_grab)
        self._t = np.array(times)
        self._off = np.vstack([np.zeros(3)] + [np.asarray(k[1], float) for k in keyframes])
        self.t_release = self.t_grab + float(self._t[-1])
        self._anchor: tuple[np.ndarray, np.ndarray] | None = None

    def target(self, t: float, position: np.ndarray, quaternion: np.ndarray) -> HandTarget:
        """The hand target at time ``t`` (disengaged outside the grab)."""
        if t < self.t_grab or t > self.t_release:
            return RELEASED
        if self._anchor is None:
            self._anchor = (np.array(position, float), np.array(quaternion, float))
        u = t - self.t_grab
        off = np.array([np.interp(u, self._t, self._off[:, i]) for i in range(3)])
        return HandTarget(True, self._anchor[0] + off, self._anchor[1])


class ConstantWrench:
    """A fixed wrench on the handle ({B}, at C0): for tests of the sensor model."""

    def __init__(self, wrench: np.ndarray) -> None:
        self._w = np.asarray(wrench, dtype=np.float64).copy()

    def wrench(
        self,
        t: float,
        position: np.ndarray,
        quaternion: np.ndarray,
        linear_velocity: np.ndarray,
        angular_velocity: np.ndarray,
    ) -> np.ndarray:
        """The fixed wrench."""
        return self._w.copy()
