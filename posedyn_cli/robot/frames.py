"""The UR controller's poses and wrenches in the project's frames.

ur_rtde reports the TCP pose as ``[x, y, z, rx, ry, rz]`` in the robot base frame (m, an
axis-angle rotation vector in rad) and the TCP wrench ``actual_TCP_force`` as the external
wrench on the tool, in base axes, about the TCP, with the payload's weight compensated
(UR's RTDE guide). posedyn sets the TCP to the tool tip {E} (``setTcp([0, 0, tip, 0, 0, 0])``:
the tool stack is rigid along the flange z axis, :class:`~posedyn_cli.interfaces.robot.
ToolGeometry`), so the TCP pose *is* the tip pose in {B}, and {E}'s axes are the flange's.

A sensor reading of :class:`~posedyn_cli.interfaces.robot.RobotState` is the external wrench
on the parts below the sensor, in the sensor's frame about its origin. The UR's own sensor
sits at the flange, the place of S_in; its reading moved from the tip (about which UR reports
it) to a sensor origin ``o`` on the tool axis, in tool axes::

    f_s = Rᵀ f_B,    τ_s = Rᵀ τ_B + [0, 0, tip − o] × f_s

with ``R`` the tool's rotation in {B}. A command goes the other way: the tip pose in {B} as
UR's pose vector.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from posedyn_cli.geometry.quaternion import (
    quat_from_rotvec,
    rotation_matrix,
    rotvec_from_quat,
)
from posedyn_cli.interfaces.robot import ToolGeometry

__all__ = ["pose_from_ur", "pose_to_ur", "tcp_offset", "wrench_at_sensor"]


def tcp_offset(tool: ToolGeometry) -> list[float]:
    """The TCP offset that puts UR's TCP at the tool tip {E}: ``[0, 0, tip, 0, 0, 0]`` (m,
    rad), the argument of ``setTcp``."""
    return [0.0, 0.0, float(tool.tip), 0.0, 0.0, 0.0]


def pose_from_ur(pose: Sequence[float]) -> tuple[np.ndarray, np.ndarray]:
    """A UR pose vector ``[x, y, z, rx, ry, rz]`` as a position (m) and a unit quaternion
    ``(w, x, y, z)``.

    Raises
    ------
    ValueError
        If the vector does not hold six finite numbers.
    """
    v = np.asarray(pose, dtype=np.float64)
    if v.shape != (6,) or not np.all(np.isfinite(v)):
        raise ValueError(f"a UR pose is 6 finite numbers, got {list(np.ravel(v))}")
    q = quat_from_rotvec(v[3:])
    return v[:3].copy(), q / np.linalg.norm(q)


def pose_to_ur(position: np.ndarray, quaternion: np.ndarray) -> list[float]:
    """A position (m) and a unit quaternion ``(w, x, y, z)`` as a UR pose vector.

    The rotation vector is the shortest one (angle ≤ π), as UR writes it.
    """
    q = np.asarray(quaternion, dtype=np.float64)
    q = q / np.linalg.norm(q)
    if q[0] < 0:
        q = -q
    r = rotvec_from_quat(q)
    return [*np.asarray(position, dtype=np.float64).tolist(), *np.asarray(r).tolist()]


def wrench_at_sensor(
    wrench_base: Sequence[float], quaternion: np.ndarray, tip: float, origin: float
) -> np.ndarray:
    """UR's TCP wrench (external, {B} axes, about the tip) as the reading of a sensor on the
    tool axis at ``origin`` (m along the flange z), in tool axes about that origin.

    Parameters
    ----------
    wrench_base : sequence of 6 float
        ``actual_TCP_force``: ``[f, τ]`` in {B} axes about the TCP (the tip), N and N·m.
    quaternion : ndarray, shape (4,)
        The tool's orientation in {B}.
    tip, origin : float
        The tip's and the sensor's offsets along the flange z axis, m.
    """
    w = np.asarray(wrench_base, dtype=np.float64)
    if w.shape != (6,):
        raise ValueError(f"a UR wrench is 6 numbers, got {w.shape}")
    r_t = rotation_matrix(np.asarray(quaternion, dtype=np.float64)).T
    f = r_t @ w[:3]
    tau = r_t @ w[3:]
    d = float(tip) - float(origin)
    # [0, 0, d] × f = [-d f_y, d f_x, 0]
    return np.array([f[0], f[1], f[2], tau[0] - d * f[1], tau[1] + d * f[0], tau[2]])
