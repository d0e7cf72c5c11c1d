"""Compiled per-period kernels of the control stack: the tip wrenches and the commanded pose.

At the UR's 2 ms control period each small numpy call on a 3-, 4- or 6-vector costs about
as much as the arithmetic of a whole controller; these kernels do one controller's
arithmetic in one numba call each. They compute what the numpy code they replace computed,
with the same rounding: element-wise steps in the same order, and every reduction the numpy
code did through BLAS (``np.linalg.norm`` of a vector is ``sqrt(x.dot(x))``, ``R @ v`` a
gemv) done through BLAS here too (``np.dot`` in numba calls the BLAS that SciPy ships).
The callers are :func:`posedyn_cli.control.sensing.tip_wrenches` and the motion controllers
of :mod:`posedyn_cli.control.motion`.
"""

from __future__ import annotations

import math

import numpy as np

from posedyn_cli.geometry.quaternion_jit import qexp_step
from posedyn_cli.jit import njit_cached

#: Layout of :func:`tip_wrenches_kernel`'s output: ``F_e`` in {E}, the operator's wrench in
#: {B} and in {E} (6 each).
TIP_CONTACT = slice(0, 6)
TIP_OPERATOR_B = slice(6, 12)
TIP_OPERATOR_E = slice(12, 18)
TIP_SIZE = 18

#: Layout of :func:`command_kernel`'s output: position, quaternion, linear and angular
#: velocity, and the admittance-C correction twist.
CMD_POSITION = slice(0, 3)
CMD_QUATERNION = slice(3, 7)
CMD_LINEAR = slice(7, 10)
CMD_ANGULAR = slice(10, 13)
CMD_CORRECTION = slice(13, 19)
CMD_SIZE = 19


@njit_cached
def _rotation(q: np.ndarray) -> np.ndarray:
    """Rotation matrix of a unit quaternion (as ``geometry.quaternion.rotation_matrix``)."""
    w, x, y, z = q[0], q[1], q[2], q[3]
    r = np.empty((3, 3))
    r[0, 0] = 1 - 2 * (y * y + z * z)
    r[0, 1] = 2 * (x * y - w * z)
    r[0, 2] = 2 * (x * z + w * y)
    r[1, 0] = 2 * (x * y + w * z)
    r[1, 1] = 1 - 2 * (x * x + z * z)
    r[1, 2] = 2 * (y * z - w * x)
    r[2, 0] = 2 * (x * z - w * y)
    r[2, 1] = 2 * (y * z + w * x)
    r[2, 2] = 1 - 2 * (x * x + y * y)
    return r


@njit_cached
def _to_tip(w: np.ndarray, d: float, out: np.ndarray) -> None:
    """A reading moved from its sensor origin to the tip, in tool axes (``τ + [0, 0, d] × f``)."""
    out[0] = w[0]
    out[1] = w[1]
    out[2] = w[2]
    out[3] = w[3] - d * w[1]
    out[4] = w[4] + d * w[0]
    out[5] = w[5]


@njit_cached
def tip_wrenches_kernel(
    w_inner: np.ndarray, w_outer: np.ndarray, quaternion: np.ndarray, d_inner: float, d_outer: float
) -> np.ndarray:
    """The contact wrench and the operator's wrench in {B} and {E} (layout ``TIP_*``).

    ``d_inner`` and ``d_outer`` are each sensor's origin less the tip offset along the tool
    axis. Each reading is moved to the tip, rotated to {B} part by part (force, torque: one
    gemv each), and only then subtracted: ``R a − R b``, as the numpy form computed it.
    """
    a = np.empty(6)
    b = np.empty(6)
    _to_tip(w_inner, d_inner, a)
    _to_tip(w_outer, d_outer, b)
    rot = _rotation(quaternion)
    a_f = np.dot(rot, a[0:3].copy())
    a_t = np.dot(rot, a[3:6].copy())
    b_f = np.dot(rot, b[0:3].copy())
    b_t = np.dot(rot, b[3:6].copy())
    out = np.empty(TIP_SIZE)
    for k in range(6):
        out[k] = -b[k]
        out[12 + k] = a[k] - b[k]
    for k in range(3):
        out[6 + k] = a_f[k] - b_f[k]
        out[9 + k] = a_t[k] - b_t[k]
    return out


@njit_cached
def _norm(v: np.ndarray) -> float:
    """``np.linalg.norm`` of a vector: ``sqrt`` of the BLAS dot."""
    return math.sqrt(np.dot(v, v))


@njit_cached
def command_kernel(
    position: np.ndarray,
    quaternion: np.ndarray,
    linear: np.ndarray,
    angular: np.ndarray,
    correction_rate: float,
    add_correction: bool,
    max_linear: float,
    max_angular: float,
    dt: float,
) -> np.ndarray:
    """Speed caps and one period of integration of a commanded twist (layout ``CMD_*``).

    With ``add_correction`` the admittance-C correction ``correction_rate · z_E`` (z_E the
    tool axis of ``quaternion``) is added to ``linear`` first (eq. 14); the correction twist
    is returned either way (zero without). The caps scale each part down to its cap
    (``SpeedLimits.apply``; ``inf`` caps nothing); the pose is advanced by
    :func:`posedyn_cli.geometry.quaternion_jit.qexp_step` (as
    :func:`posedyn_cli.control.motion.integrate_pose` does).
    """
    out = np.empty(CMD_SIZE)
    v = np.empty(3)
    w = np.empty(3)
    w0, w1, w2, w3 = quaternion[0], quaternion[1], quaternion[2], quaternion[3]
    if add_correction:
        # the third column of the rotation matrix: the tool axis z_E
        z = (2 * (w1 * w3 + w0 * w2), 2 * (w2 * w3 - w0 * w1), 1 - 2 * (w1 * w1 + w2 * w2))
        for k in range(3):
            c = correction_rate * z[k]
            out[13 + k] = c
            v[k] = linear[k] + c
    else:
        for k in range(3):
            out[13 + k] = 0.0
            v[k] = linear[k]
    for k in range(3):
        out[16 + k] = 0.0
        w[k] = angular[k]
    nv, nw = _norm(v), _norm(w)
    if nv > max_linear:
        s = max_linear / nv
        for k in range(3):
            v[k] = v[k] * s
    if nw > max_angular:
        s = max_angular / nw
        for k in range(3):
            w[k] = w[k] * s
    for k in range(3):
        out[k] = position[k] + dt * v[k]
        out[7 + k] = v[k]
        out[10 + k] = w[k]
    # exp(ω dt / 2) ⊗ q, unit
    q = np.empty(4)
    qexp_step(quaternion, w, dt, q)
    for k in range(4):
        out[3 + k] = q[k]
    return out


def warm_up() -> None:
    """Compile (or load from numba's cache) every kernel here, on dummy values.

    Called before a control loop starts its clock, so that the first period does not pay
    the compilation (seconds on a cold cache, a few ms from the cache).
    """
    z3, q = np.zeros(3), np.array([1.0, 0.0, 0.0, 0.0])
    tip_wrenches_kernel(np.zeros(6), np.zeros(6), q, 0.0, 0.0)
    command_kernel(z3, q, z3, z3, 0.0, True, math.inf, math.inf, 0.002)
