"""Vectorised unit-quaternion operations (the NumPy backend of the project's pose maths).

Conventions
-----------
- Quaternions are scalar-first ``(w, x, y, z)`` arrays of shape ``(..., 4)``.
- The product is Hamilton's (``i² = j² = k² = ijk = −1``): ``quat_mul(a, b) = a ⊗ b``
  applies ``b`` first, then ``a``. The Hamilton product is written out once here
  (:func:`_hamilton`, behind :func:`quat_mul` and :func:`quat_mul_one`) and once for the
  numba kernels (:func:`posedyn_cli.geometry.quaternion_jit.qmul`), with the same
  operations in the same order.
- ``quat_log`` returns the *quaternion* logarithm ``(θ/2)·n`` (half the rotation vector),
  ``quat_exp`` is its inverse. ``rotvec_from_quat`` / ``quat_from_rotvec`` work with the
  full rotation vector ``θ·n``.
- A rotation matrix ``R = matrix_from_quat(q)`` maps vectors of the rotated frame into the
  reference frame: ``v_ref = R @ v_body``; likewise ``quat_rotate(q, v)``.
- Angular velocities are vectors of the reference frame ({B}, the world), so an
  orientation advances by left multiplication: ``q ← exp(ω dt / 2) ⊗ q``
  (:func:`quat_exp_step`; its numba form is
  :func:`posedyn_cli.geometry.quaternion_jit.qexp_step`).
- All functions broadcast over leading axes.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.spatial.transform import Rotation

_EPS = 1e-12


def _arr(q: ArrayLike) -> NDArray[np.float64]:
    return np.asarray(q, dtype=np.float64)


def quat_normalize(q: ArrayLike) -> NDArray[np.float64]:
    """Return ``q / ‖q‖`` along the last axis."""
    q = _arr(q)
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def quat_conj(q: ArrayLike) -> NDArray[np.float64]:
    """Conjugate ``(w, -x, -y, -z)``; the inverse of a unit quaternion."""
    q = _arr(q)
    return q * np.array([1.0, -1.0, -1.0, -1.0])


def _hamilton(
    aw: Any, ax: Any, ay: Any, az: Any, bw: Any, bx: Any, by: Any, bz: Any
) -> tuple[Any, Any, Any, Any]:
    """The parts ``(w, x, y, z)`` of ``a ⊗ b`` from the parts of ``a`` and ``b``.

    Element-wise: the parts may be arrays (one product per element) or plain floats (one
    product); both round alike, one IEEE operation after the other, left to right.
    """
    return (
        aw * bw - ax * bx - ay * by - az * bz,
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
    )


def quat_mul(a: ArrayLike, b: ArrayLike) -> NDArray[np.float64]:
    """Hamilton product ``a ⊗ b`` (apply ``b`` first, then ``a``).

    Parameters
    ----------
    a, b : array_like, shape (..., 4)
        Quaternions ``(w, x, y, z)``; the leading axes broadcast.

    Returns
    -------
    ndarray, shape (..., 4)
        ``a ⊗ b``; not renormalised.
    """
    aw, ax, ay, az = np.moveaxis(_arr(a), -1, 0)
    bw, bx, by, bz = np.moveaxis(_arr(b), -1, 0)
    return np.stack(_hamilton(aw, ax, ay, az, bw, bx, by, bz), axis=-1)


def quat_exp_step(q: ArrayLike, omega: ArrayLike, dt: float) -> NDArray[np.float64]:
    """Orientations advanced by constant angular velocities: ``exp(ω dt / 2) ⊗ q``, unit.

    Parameters
    ----------
    q : array_like, shape (..., 4)
        Start orientations ``(w, x, y, z)`` in the reference frame {B}.
    omega : array_like, shape (..., 3)
        Angular velocities ω, vectors of {B} (world frame), rad/s.
    dt : float
        Period, s.

    Returns
    -------
    ndarray, shape (..., 4)
        ``exp(ω dt / 2) ⊗ q`` normalised to unit length.

    Notes
    -----
    The NumPy form of :func:`posedyn_cli.geometry.quaternion_jit.qexp_step`: the same
    half-angle vector ``(0.5 dt) ω`` and small-angle series (:func:`quat_exp`), but NumPy's
    ``sin``/``cos`` and its norm reduction, so the two agree to rounding (~1e-16), not
    necessarily to the bit.
    """
    return quat_normalize(quat_mul(quat_exp((0.5 * dt) * _arr(omega)), q))


def quat_rotate(q: ArrayLike, v: ArrayLike) -> NDArray[np.float64]:
    """Rotate vectors ``v`` (``(..., 3)``) by unit quaternions ``q``: ``q ⊗ v ⊗ q*``."""
    q = _arr(q)
    v = _arr(v)
    w = q[..., :1]
    u = q[..., 1:]
    t = 2.0 * np.cross(u, v)
    return v + w * t + np.cross(u, t)


def quat_log(q: ArrayLike) -> NDArray[np.float64]:
    """Quaternion logarithm of unit quaternions: the pure part ``(θ/2)·n``, shape ``(..., 3)``.

    The result is taken on the hemisphere ``w ≥ 0`` so that ``‖log q‖ ≤ π/2``, i.e. the
    shortest rotation.
    """
    q = _arr(q)
    q = np.where(q[..., :1] < 0.0, -q, q)
    w = np.clip(q[..., 0], -1.0, 1.0)
    u = q[..., 1:]
    s = np.linalg.norm(u, axis=-1)
    half = np.arctan2(s, w)
    # sinc-safe factor half/s -> 1 for s -> 0
    fac = np.where(s > _EPS, half / np.maximum(s, _EPS), 1.0 / np.maximum(w, _EPS))
    return u * fac[..., None]


def quat_exp(u: ArrayLike) -> NDArray[np.float64]:
    """Quaternion exponential of pure quaternions ``u`` (``(..., 3)``): ``(cos‖u‖, sin‖u‖ û)``."""
    u = _arr(u)
    with np.errstate(over="ignore", invalid="ignore"):
        a = np.linalg.norm(u, axis=-1)
        fac = np.where(a > _EPS, np.sin(a) / np.maximum(a, _EPS), 1.0 - a * a / 6.0)
        out = np.concatenate([np.cos(a)[..., None], u * fac[..., None]], axis=-1)
    over = ~np.isfinite(a) & np.all(np.isfinite(u), axis=-1)
    if np.any(over):
        # ‖u‖ overflowed (a component beyond ~1e154): the direction from the scaled
        # vector, the angle reduced mod 2π (all precision in it is gone, but the result is
        # a unit quaternion, not NaN)
        flat, rows = out.reshape(-1, 4), u.reshape(-1, 3)[over.reshape(-1)]
        big = np.max(np.abs(rows), axis=-1, keepdims=True)
        v = rows / big
        n = np.linalg.norm(v, axis=-1, keepdims=True)
        with np.errstate(over="ignore"):
            ang = np.mod(np.minimum(big * n, np.finfo(np.float64).max), 2.0 * np.pi)
        flat[over.reshape(-1)] = np.concatenate([np.cos(ang), np.sin(ang) * v / n], axis=-1)
        out = flat.reshape(out.shape)
    return out


def rotvec_from_quat(q: ArrayLike) -> NDArray[np.float64]:
    """Rotation vector ``θ·n`` (rad) of unit quaternions, shortest rotation."""
    return 2.0 * quat_log(q)


def quat_from_rotvec(r: ArrayLike) -> NDArray[np.float64]:
    """Unit quaternion of rotation vectors ``θ·n`` (rad)."""
    return quat_exp(0.5 * _arr(r))


def quat_power(q: ArrayLike, t: ArrayLike) -> NDArray[np.float64]:
    """``q^t = exp(t · log q)``: the rotation scaled by ``t`` along its shortest path."""
    t = _arr(t)
    return quat_exp(quat_log(q) * t[..., None] if t.ndim else quat_log(q) * t)


def quat_slerp(q0: ArrayLike, q1: ArrayLike, t: ArrayLike) -> NDArray[np.float64]:
    """Spherical linear interpolation from ``q0`` (t=0) to ``q1`` (t=1) on the short arc."""
    q0 = _arr(q0)
    rel = quat_mul(quat_conj(q0), q1)
    return quat_mul(q0, quat_power(rel, t))


def angular_distance(a: ArrayLike, b: ArrayLike) -> NDArray[np.float64]:
    """Rotation angle (rad, in ``[0, π]``) between unit quaternions ``a`` and ``b``."""
    rel = quat_mul(quat_conj(a), b)
    return 2.0 * np.arctan2(np.linalg.norm(rel[..., 1:], axis=-1), np.abs(rel[..., 0]))


def make_continuous(q: ArrayLike) -> NDArray[np.float64]:
    """Flip signs along axis 0 so that consecutive quaternions satisfy ``q_i · q_{i-1} ≥ 0``."""
    out = _arr(q).copy()
    if out.shape[0] < 2:
        return out
    dots = np.einsum("ij,ij->i", out[1:], out[:-1])
    # cumulative parity of sign flips
    flips = np.cumprod(np.where(dots < 0.0, -1.0, 1.0))
    out[1:] *= flips[:, None]
    return out


def matrix_from_quat(q: ArrayLike) -> NDArray[np.float64]:
    """Rotation matrices ``(..., 3, 3)`` of unit quaternions (via SciPy)."""
    q = _arr(q)
    flat = q.reshape(-1, 4)
    m = Rotation.from_quat(flat, scalar_first=True).as_matrix()
    return m.reshape(q.shape[:-1] + (3, 3))


def quat_from_matrix(m: ArrayLike) -> NDArray[np.float64]:
    """Unit quaternions (``w ≥ 0``) of rotation matrices ``(..., 3, 3)`` (via SciPy)."""
    m = _arr(m)
    flat = m.reshape(-1, 3, 3)
    q = Rotation.from_matrix(flat).as_quat(scalar_first=True, canonical=True)
    return q.reshape(m.shape[:-2] + (4,))


def rotation_matrix(q: np.ndarray) -> np.ndarray:
    """Rotation matrix of one unit quaternion ``(w, x, y, z)`` (closed form, for control loops;
    no SciPy call overhead)."""
    w, x, y, z = np.asarray(q, float).tolist()
    return np.array(
        [
            1 - 2 * (y * y + z * z),
            2 * (x * y - w * z),
            2 * (x * z + w * y),
            2 * (x * y + w * z),
            1 - 2 * (x * x + z * z),
            2 * (y * z - w * x),
            2 * (x * z - w * y),
            2 * (y * z + w * x),
            1 - 2 * (x * x + y * y),
        ]
    ).reshape(3, 3)


def tool_axis(q: np.ndarray) -> tuple[float, float, float]:
    """The third column of :func:`rotation_matrix` (the z axis of the rotated frame), as
    plain floats with the same rounding; for control loops that need that axis alone."""
    w, x, y, z = np.asarray(q, float).tolist()
    return 2 * (x * z + w * y), 2 * (y * z - w * x), 1 - 2 * (x * x + y * y)


def rotvec_between(q1: np.ndarray, q0: np.ndarray) -> NDArray[np.float64]:
    """Rotation vector (rad, world frame) of ``q1 ⊗ q0*`` for single unit quaternions.

    The shortest rotation that takes ``q0`` to ``q1``. Scalar code for control loops: the
    vectorised functions above cost ~50 µs per call on one pose.
    """
    aw, ax, ay, az = (float(c) for c in q1)
    bw, bx, by, bz = (float(c) for c in q0)
    # q1 ⊗ conj(q0) (negating a factor rounds exactly as the folded signs did)
    w, x, y, z = _hamilton(aw, ax, ay, az, bw, -bx, -by, -bz)
    if w < 0.0:
        w, x, y, z = -w, -x, -y, -z
    s = math.sqrt(x * x + y * y + z * z)
    fac = 2.0 * math.atan2(s, w) / s if s > 1e-12 else 2.0 / max(w, 1e-12)
    return np.array([x * fac, y * fac, z * fac])


# --------------------------------------------------------------------------------------
# One quaternion in plain floats, for per-period code: the same operations in the same
# order as the vectorized functions above (so the same results to the last bit), without
# their ~10-50 µs of numpy calls on a single 4-vector. Quaternions are 4-tuples of floats.

Quat = tuple[float, float, float, float]


def _norm_sq3(x: float, y: float, z: float) -> float:
    """``x² + y² + z²`` summed as ``np.linalg.norm(..., axis=-1)`` sums it (in order)."""
    return x * x + y * y + z * z


def quat_mul_one(a: Quat, b: Quat) -> Quat:
    """:func:`quat_mul` of two single quaternions ``(w, x, y, z)``: ``a ⊗ b`` (Hamilton)."""
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return _hamilton(aw, ax, ay, az, bw, bx, by, bz)


def quat_normalize_one(q: Quat) -> Quat:
    """:func:`quat_normalize` of a single quaternion."""
    w, x, y, z = q
    n = math.sqrt(w * w + x * x + y * y + z * z)
    return (w / n, x / n, y / n, z / n)


def quat_exp_one(x: float, y: float, z: float) -> Quat:
    """:func:`quat_exp` of a single pure quaternion (finite norm; see :func:`quat_exp`)."""
    a = math.sqrt(_norm_sq3(x, y, z))
    if not math.isfinite(a):
        w, qx, qy, qz = quat_exp(np.array([x, y, z])).tolist()
        return (w, qx, qy, qz)
    fac = math.sin(a) / max(a, _EPS) if a > _EPS else 1.0 - a * a / 6.0
    return (math.cos(a), x * fac, y * fac, z * fac)


def quat_log_one(q: Quat) -> tuple[float, float, float]:
    """:func:`quat_log` of a single unit quaternion."""
    w, x, y, z = q
    if w < 0.0:
        w, x, y, z = -w, -x, -y, -z
    w = min(max(w, -1.0), 1.0)
    s = math.sqrt(_norm_sq3(x, y, z))
    # numpy's arctan2 (not math.atan2: the two differ in the last bit for some inputs)
    half = float(np.arctan2(s, w))
    fac = half / max(s, _EPS) if s > _EPS else 1.0 / max(w, _EPS)
    return (x * fac, y * fac, z * fac)


def quat_slerp_one(q0: Quat, q1: Quat, t: float) -> Quat:
    """:func:`quat_slerp` of two single quaternions at one ``t``."""
    w0, x0, y0, z0 = q0
    rel = quat_mul_one((w0, -x0, -y0, -z0), q1)
    lx, ly, lz = quat_log_one(rel)
    return quat_mul_one(q0, quat_exp_one(lx * t, ly * t, lz * t))


def quat_from_rotvec_one(x: float, y: float, z: float) -> Quat:
    """:func:`quat_from_rotvec` of a single rotation vector."""
    return quat_exp_one(0.5 * x, 0.5 * y, 0.5 * z)
