"""Compiled quaternion helpers shared by the numba kernels (the DS step, the cell, control).

The numba backend of the project's pose maths, one quaternion at a time; the NumPy backend
(batches, and the plain-float helpers of per-period Python code) is
:mod:`posedyn_cli.geometry.quaternion`. Both follow the same conventions:

- quaternions are scalar-first ``(w, x, y, z)`` float64 arrays of shape ``(4,)``;
- the product is Hamilton's (``i² = j² = k² = ijk = −1``): ``a ⊗ b`` applies ``b`` first,
  then ``a``;
- angular velocities are world-frame ({B}) vectors, so an orientation advances by left
  multiplication, ``q ← exp(ω dt / 2) ⊗ q``.

The functions write into a caller-owned ``out`` array (no allocation inside a kernel's
loop). numba inlines them into the kernels that call them; with numba's default (strict)
floating point the inlined code rounds exactly as the written-out arithmetic it replaced.
They also run as plain Python under ``NUMBA_DISABLE_JIT=1``.
"""

from __future__ import annotations

import math

import numpy as np

from posedyn_cli.jit import njit_cached

#: Below this half-angle (rad) :func:`qexp_step` uses the series ``sin h / h ≈ 1 − h²/6``
#: (as :func:`posedyn_cli.geometry.quaternion.quat_exp`).
SMALL_HALF_ANGLE = 1e-12


@njit_cached
def qmul(a: np.ndarray, b: np.ndarray, out: np.ndarray) -> None:
    """Hamilton product ``a ⊗ b`` into ``out``.

    Parameters
    ----------
    a, b : ndarray, shape (4,)
        Quaternions ``(w, x, y, z)``; ``b`` is applied first.
    out : ndarray, shape (4,)
        Receives ``a ⊗ b``; may be ``a`` or ``b`` (all four parts are formed before any
        is written).

    Notes
    -----
    The same operations in the same order as
    :func:`posedyn_cli.geometry.quaternion.quat_mul`, so the same result to the last bit.
    """
    w = a[0] * b[0] - a[1] * b[1] - a[2] * b[2] - a[3] * b[3]
    x = a[0] * b[1] + a[1] * b[0] + a[2] * b[3] - a[3] * b[2]
    y = a[0] * b[2] - a[1] * b[3] + a[2] * b[0] + a[3] * b[1]
    z = a[0] * b[3] + a[1] * b[2] - a[2] * b[1] + a[3] * b[0]
    out[0] = w
    out[1] = x
    out[2] = y
    out[3] = z


@njit_cached
def qexp_step(q: np.ndarray, omega: np.ndarray, dt: float, out: np.ndarray) -> None:
    """One period of rotation at a constant angular velocity: ``exp(ω dt / 2) ⊗ q``, unit.

    Parameters
    ----------
    q : ndarray, shape (4,)
        Start orientation ``(w, x, y, z)`` in {B}.
    omega : ndarray, shape (3,)
        Angular velocity ω, a world-frame ({B}) vector, rad/s.
    dt : float
        Period, s.
    out : ndarray, shape (4,)
        Receives the new orientation, normalised to unit length; may be ``q``.

    Notes
    -----
    The half-angle vector is ``(0.5 dt) ω``, its norm ``h`` is summed in order
    (``x² + y² + z²``); below ``h = 1e-12`` the factor ``sin h / h`` is its series
    ``1 − h²/6``. The product is normalised by ``sqrt`` of the BLAS dot product (``np.dot``:
    the dot the NumPy forms of the control loop use). The control loop's compiled command
    (:func:`posedyn_cli.control.kernels.command_kernel`) and
    :func:`posedyn_cli.control.motion.integrate_pose` both step the pose with this.
    """
    wx = 0.5 * dt * omega[0]
    wy = 0.5 * dt * omega[1]
    wz = 0.5 * dt * omega[2]
    half = math.sqrt(wx * wx + wy * wy + wz * wz)
    k = math.sin(half) / half if half > SMALL_HALF_ANGLE else 1.0 - half * half / 6.0
    a = np.empty(4)
    a[0] = math.cos(half)
    a[1] = k * wx
    a[2] = k * wy
    a[3] = k * wz
    qmul(a, q, out)
    n = math.sqrt(np.dot(out, out))
    for i in range(4):
        out[i] = out[i] / n
