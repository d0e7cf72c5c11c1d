"""The arm behind the emulated controller: the MuJoCo cell stepped once per 2 ms controller
period, moved by the UR's motion commands.

Frames and conventions (the same as a UR's, see ``docs/ursim.md``):

* The cell's base {B} is the robot base. The cell's flange {J} (the tool tip {E} moved
  back along the tool z axis by ``[cell].tip``; {J} and {E} share one orientation) is
  the UR tool flange.
* The **TCP** is ``setTcp``'s offset from the flange, ``[x, y, z, rx, ry, rz]`` (m,
  rotation vector in rad), the flange itself until a client sets it.
* Poses are ``[x, y, z, rx, ry, rz]``: the TCP's position in {B} and its orientation as
  a rotation vector (axis-angle) in {B}. Speeds are ``[vx, vy, vz, wx, wy, wz]`` in {B}.
* ``actual_TCP_force`` is the flange sensor S_in's reading (the external wrench on
  everything below the sensor, gravity-compensated: :mod:`posedyn_cli.interfaces.robot`)
  less the offset ``zeroFtSensor`` stored, with its force in {B} axes and its torque
  about the TCP point in {B} axes. A hand pulling the tool along +x_B reads
  ``fx > 0``; the tool pressed down onto the mold reads ``fz > 0`` (the mold pushes it
  up, along +z_B).

The motion model of each command, stepped every period on a reference TCP pose that the
cell's joint servos then follow (the cell's IK, joint-speed limit and servo):

* ``servoL``: the look-ahead tracker of :class:`posedyn_cli.sim.servo.LookaheadTracker`
  with the command's ``lookahead_time`` and ``gain``, run in Cartesian space towards the
  latest target (held until the next one).
* ``speedL``: the reference twist approaches the commanded one at the commanded
  acceleration (linear m/s², angular rad/s², as ``speedl`` with ``aRot = a``).
* ``moveL``: a straight line at a trapezoidal speed profile (``v``, ``a``), the
  orientation slerped in step with it.
* stops (``stopL``, ``servoStop``, ``speedStop``, a watchdog expiry): the reference twist
  decays to zero at the deceleration given.
* ``teachMode``: free drive as an admittance ``M v̇ + D v = w`` on the noise-free
  external wrench at the TCP (``[control.admittance_a]``'s mass and damping: the cell's
  model of an arm a hand moves), integrated from the measured pose.
* A protective stop holds the measured pose.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import Enum

import mujoco
import numpy as np

from posedyn_cli.errors import SimulationError
from posedyn_cli.geometry.quaternion import (
    quat_exp,
    quat_from_rotvec,
    quat_mul,
    quat_slerp,
    rotation_matrix,
    rotvec_between,
)
from posedyn_cli.sim.cell import Cell
from posedyn_cli.sim.servo import LookaheadTracker


class Mode(Enum):
    """What moves the reference."""

    HOLD = "hold"
    SERVO = "servo"
    SPEED = "speed"
    MOVE = "move"
    STOP = "stop"
    TEACH = "teach"


@dataclass(frozen=True)
class Freedrive:
    """The free-drive admittance: diagonal mass and damping ``[x, y, z, rx, ry, rz]``
    (kg, kg·m², N·s/m, N·m·s/rad)."""

    mass: tuple[float, ...]
    damping: tuple[float, ...]


def rotation_of(rotvec: np.ndarray) -> np.ndarray:
    """The rotation matrix of a rotation vector."""
    return rotation_matrix(quat_from_rotvec(np.asarray(rotvec, dtype=np.float64)))


def quat_of(m: np.ndarray) -> np.ndarray:
    """The unit quaternion ``(w, x, y, z)`` (w >= 0) of a rotation matrix (MuJoCo's
    conversion: the per-period path avoids SciPy's, 50 times slower for one matrix)."""
    q = np.empty(4)
    mujoco.mju_mat2Quat(q, np.ascontiguousarray(m, dtype=np.float64).ravel())
    return q if q[0] >= 0 else -q


def _trapezoid_time(distance: float, v: float, a: float) -> float:
    """Duration of a rest-to-rest move of ``distance`` at speed ``v``, acceleration ``a``."""
    if distance <= 0:
        return 0.0
    if distance < v * v / a:
        return 2.0 * math.sqrt(distance / a)
    return distance / v + v / a


def _trapezoid_at(t: float, distance: float, v: float, a: float) -> tuple[float, float]:
    """Distance covered and speed at ``t`` of that move."""
    total = _trapezoid_time(distance, v, a)
    if t >= total:
        return distance, 0.0
    vp = min(v, math.sqrt(distance * a))
    ta = vp / a
    if t < ta:
        return 0.5 * a * t * t, a * t
    if t > total - ta:
        r = total - t
        return distance - 0.5 * a * r * r, a * r
    return 0.5 * a * ta * ta + vp * (t - ta), vp


@dataclass
class _Move:
    p0: np.ndarray
    q0: np.ndarray
    p1: np.ndarray
    q1: np.ndarray
    length: float
    speed: float
    acceleration: float
    t: float = 0.0


class Arm:
    """The cell as a UR arm: TCP poses in, one controller period per :meth:`step`.

    Parameters
    ----------
    cell : Cell
        The cell, its control period the controller period (0.002 s), at its start pose.
    freedrive : Freedrive
        The teach mode's admittance.

    Attributes
    ----------
    mode : Mode
        What moves the reference now.
    fault : str or None
        The last :class:`~posedyn_cli.errors.SimulationError` of the cell (a protective
        stop's reason), cleared by :meth:`take_fault`.
    """

    def __init__(self, cell: Cell, freedrive: Freedrive) -> None:
        self.cell = cell
        self._tip_site = int(cell.model.site("tip").id)
        self.period = float(cell.control_period)
        self.freedrive = freedrive
        self._fd_mass = np.asarray(freedrive.mass, dtype=np.float64)
        self._fd_damp = np.asarray(freedrive.damping, dtype=np.float64)
        self.tcp = np.zeros(6)
        self._tcp_t = np.zeros(3)
        self._tcp_r = np.eye(3)
        self.mode = Mode.HOLD
        self.fault: str | None = None
        self._ft_offset = np.zeros(6)
        self._tracker: LookaheadTracker | None = None
        self._servo_target: tuple[np.ndarray, np.ndarray] | None = None
        self._speed_target = np.zeros(6)
        self._acc = (1.0, 1.0)
        self._move: _Move | None = None
        self._measure()
        self._prev = (self.p.copy(), self.q.copy())
        self.v_meas = np.zeros(6)
        self.p_ref, self.q_ref = self.p.copy(), self.q.copy()
        self.v_ref = np.zeros(6)

    # ------------------------------------------------------------------ frames
    def set_tcp(self, offset: np.ndarray) -> None:
        """``setTcp``: the TCP's offset from the flange (the reference stays where the
        arm is)."""
        self.tcp = np.asarray(offset, dtype=np.float64).copy()
        self._tcp_t = self.tcp[:3].copy()
        self._tcp_r = rotation_of(self.tcp[3:])
        self._measure()
        self._prev = (self.p.copy(), self.q.copy())
        self.p_ref, self.q_ref = self.p.copy(), self.q.copy()
        if self._servo_target is not None or self._move is not None:
            self.hold()

    def flange(self) -> tuple[np.ndarray, np.ndarray]:
        """Measured flange position (m) and rotation matrix in {B}."""
        return self._pj, self._rj

    def _measure(self) -> None:
        # the tool-tip site of the cell's present state (what its readings report; read
        # here rather than through read() so that a period the cell refused with a
        # SimulationError still shows where the arm is)
        d = self.cell.data
        rj = d.site_xmat[self._tip_site].reshape(3, 3).copy()
        pj = d.site_xpos[self._tip_site] - rj[:, 2] * self.cell.tool.tip
        self._pj, self._rj = pj, rj
        self.p = pj + rj @ self._tcp_t
        self.r = rj @ self._tcp_r
        self.q = quat_of(self.r)
        self._pose = self.pose_of(self.p, self.q)
        self._force: list[float] | None = None

    def _tip_of(self, p: np.ndarray, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The tool-tip pose the cell is commanded with for a TCP pose."""
        rj = rotation_matrix(q) @ self._tcp_r.T
        pj = p - rj @ self._tcp_t
        return pj + rj[:, 2] * self.cell.tool.tip, quat_of(rj)

    @staticmethod
    def pose_of(p: np.ndarray, q: np.ndarray) -> list[float]:
        """``[x, y, z, rx, ry, rz]`` of a position and unit quaternion (the shortest
        rotation vector, in plain floats: this runs every period)."""
        w, x, y, z = (float(v) for v in q)
        if w < 0:
            w, x, y, z = -w, -x, -y, -z
        s = math.sqrt(x * x + y * y + z * z)
        k = 2.0 * math.atan2(s, w) / s if s > 1e-12 else 2.0
        return [float(p[0]), float(p[1]), float(p[2]), k * x, k * y, k * z]

    def tcp_pose(self) -> list[float]:
        """``actual_TCP_pose``."""
        return self._pose

    def target_pose(self) -> list[float]:
        """``target_TCP_pose``: the reference."""
        return self.pose_of(self.p_ref, self.q_ref)

    def flange_pose(self) -> list[float]:
        """The flange's pose, as a UR's ``get_actual_tool_flange_pose``."""
        pj, rj = self.flange()
        return self.pose_of(pj, quat_of(rj))

    # ------------------------------------------------------------------ the sensor
    def raw_wrench(self) -> np.ndarray:
        """S_in's reading in its own frame about its origin (``ft_raw_wrench``)."""
        return np.asarray(self.cell.read().wrench_inner, dtype=np.float64)

    def zero_ft(self) -> None:
        """``zeroFtSensor``: the present reading becomes the offset."""
        self._ft_offset = self.raw_wrench().copy()
        self._force = None

    def _at_tcp(self, w_sensor: np.ndarray) -> np.ndarray:
        """A wrench in S_in's frame about its origin, in {B} axes about the TCP."""
        pj, rj = self.flange()
        f = rj @ w_sensor[:3]
        origin = pj + rj[:, 2] * self.cell.tool.inner_sensor
        tau = rj @ w_sensor[3:] + np.cross(origin - self.p, f)
        return np.concatenate([f, tau])

    def tcp_force(self) -> list[float]:
        """``actual_TCP_force`` (see the module docstring)."""
        if self._force is None:
            self._force = [float(x) for x in self._at_tcp(self.raw_wrench() - self._ft_offset)]
        return self._force

    # ------------------------------------------------------------------ commands
    def hold(self) -> None:
        """Stand still at the reference at once."""
        self.mode = Mode.HOLD
        self.v_ref[:] = 0.0
        self._servo_target = None
        self._move = None

    def hold_measured(self) -> None:
        """Stand still where the arm is (a protective stop, brakes)."""
        self.hold()
        self.p_ref, self.q_ref = self.p.copy(), self.q.copy()

    def servo(self, pose: np.ndarray, lookahead_time: float, gain: float) -> None:
        """``servoL``: a new target for the look-ahead tracker."""
        p = np.asarray(pose[:3], dtype=np.float64)
        q = quat_from_rotvec(np.asarray(pose[3:6], dtype=np.float64))
        tr = self._tracker
        if (
            self.mode != Mode.SERVO
            or tr is None
            or tr.lookahead_time != lookahead_time
            or tr.gain != gain
        ):
            tr = LookaheadTracker(lookahead_time, gain, self.period)
            tr.reset(np.zeros(6))
            tr.v = self.v_ref.copy() if self.mode in (Mode.SERVO, Mode.SPEED) else np.zeros(6)
            self._tracker = tr
        self.mode = Mode.SERVO
        self._servo_target = (p, q)

    def speed(self, twist: np.ndarray, acceleration: float) -> None:
        """``speedL``: approach this twist at this acceleration."""
        if self.mode not in (Mode.SPEED, Mode.SERVO, Mode.STOP):
            self.v_ref[:] = 0.0
        self.mode = Mode.SPEED
        self._speed_target = np.asarray(twist, dtype=np.float64).copy()
        self._acc = (float(acceleration), float(acceleration))

    def move(self, pose: np.ndarray, speed: float, acceleration: float) -> None:
        """``moveL``: a straight line from the reference to ``pose``."""
        p1 = np.asarray(pose[:3], dtype=np.float64)
        q1 = quat_from_rotvec(np.asarray(pose[3:6], dtype=np.float64))
        if float(q1 @ self.q_ref) < 0:
            q1 = -q1
        dist = float(np.linalg.norm(p1 - self.p_ref))
        angle = float(np.linalg.norm(rotvec_between(q1, self.q_ref)))
        # the profile of whichever part takes longer (speed and acceleration in rad/s
        # and rad/s² for the rotation)
        length = (
            dist
            if _trapezoid_time(dist, speed, acceleration)
            >= _trapezoid_time(angle, speed, acceleration)
            else angle
        )
        self._move = _Move(
            self.p_ref.copy(), self.q_ref.copy(), p1, q1, length, speed, acceleration
        )
        self.mode = Mode.MOVE
        self.v_ref[:] = 0.0

    def stop(self, deceleration: float) -> None:
        """Decelerate to rest at ``deceleration`` (m/s² and rad/s²)."""
        self._servo_target = None
        self._move = None
        if self.mode in (Mode.HOLD, Mode.TEACH) and not self.v_ref.any():
            self.mode = Mode.HOLD
            return
        self._acc = (float(deceleration), float(deceleration))
        self.mode = Mode.STOP

    def teach(self, on: bool) -> None:
        """``teachMode`` / ``endTeachMode``."""
        if on:
            self._servo_target = None
            self._move = None
            self.mode = Mode.TEACH
        elif self.mode == Mode.TEACH:
            self.hold_measured()

    @property
    def moving(self) -> bool:
        """The reference is moving (a move or a stop not yet finished)."""
        return self.mode in (Mode.MOVE, Mode.STOP)

    @property
    def steady(self) -> bool:
        """Measured and reference twists below 1 mm/s and 0.01 rad/s."""
        v = self.v_meas
        return bool(
            np.linalg.norm(v[:3]) < 1e-3 and np.linalg.norm(v[3:]) < 1e-2 and not self.v_ref.any()
        )

    # ------------------------------------------------------------------ one period
    def _integrate(self, v: np.ndarray) -> None:
        dt = self.period
        self.v_ref = v
        self.p_ref = self.p_ref + v[:3] * dt
        self.q_ref = quat_mul(quat_exp(0.5 * v[3:] * dt), self.q_ref)

    @staticmethod
    def _approach(v: np.ndarray, target: np.ndarray, a_lin: float, a_rot: float, dt: float):
        out = v.copy()
        for sl, a in ((slice(0, 3), a_lin), (slice(3, 6), a_rot)):
            d = target[sl] - v[sl]
            n = float(np.linalg.norm(d))
            step = a * dt
            out[sl] = target[sl] if n <= step else v[sl] + d * (step / n)
        return out

    def _reference(self) -> None:
        dt = self.period
        if self.mode == Mode.SERVO and self._servo_target is not None:
            assert self._tracker is not None
            p_t, q_t = self._servo_target
            err = np.empty(6)
            err[:3] = p_t - self.p_ref
            err[3:] = rotvec_between(q_t, self.q_ref)
            self._integrate(self._tracker.step(err).copy())
        elif self.mode == Mode.SPEED:
            self._integrate(self._approach(self.v_ref, self._speed_target, *self._acc, dt))
        elif self.mode == Mode.STOP:
            v = self._approach(self.v_ref, np.zeros(6), *self._acc, dt)
            self._integrate(v)
            if not v.any():
                self.mode = Mode.HOLD
        elif self.mode == Mode.MOVE and self._move is not None:
            mv = self._move
            mv.t += dt
            s, _ = _trapezoid_at(mv.t, mv.length, mv.speed, mv.acceleration)
            u = 1.0 if mv.length <= 0 else s / mv.length
            p_new = mv.p0 + u * (mv.p1 - mv.p0)
            q_new = quat_slerp(mv.q0, mv.q1, u)
            v = np.empty(6)
            v[:3] = (p_new - self.p_ref) / dt
            v[3:] = rotvec_between(q_new, self.q_ref) / dt
            self.p_ref, self.q_ref, self.v_ref = p_new, q_new, v
            if u >= 1.0:
                self.hold()
        elif self.mode == Mode.TEACH:
            w = self._at_tcp(self.cell.true_wrenches()[0])
            v = self.v_ref + (w - self._fd_damp * self.v_ref) / self._fd_mass * dt
            self.p_ref, self.q_ref = self.p.copy(), self.q.copy()
            self._integrate(v)
        else:
            self.v_ref = np.zeros(6)

    def step(self, can_move: bool) -> None:
        """One controller period: the reference (only if ``can_move``; else the arm holds
        still), the cell commanded with it and advanced, the measurements.

        A :class:`~posedyn_cli.errors.SimulationError` of the cell (runaway contact
        force, a joint limit, an unreachable pose) is kept in :attr:`fault` and the arm
        holds its measured pose.
        """
        if can_move:
            self._reference()
        elif self.mode != Mode.HOLD:
            self.hold_measured()
        try:
            self.cell.command(*self._tip_of(self.p_ref, self.q_ref))
        except SimulationError as exc:
            self.fault = str(exc)
        self._prev = (self.p, self.q)
        self._measure()
        dt = self.period
        self.v_meas = np.concatenate(
            [(self.p - self._prev[0]) / dt, rotvec_between(self.q, self._prev[1]) / dt]
        )
        if self.fault is not None:
            self.hold_measured()

    def take_fault(self) -> str | None:
        """The fault of the last periods (then cleared)."""
        f, self.fault = self.fault, None
        return f
