"""The compiled quaternion kernels and the per-period steps against the vectorised reference.

The numba kernels of the DS step (learning/pose_ds_step.py) and the orientation steps of the
control loop (control/motion.py ``integrate_pose``) and of the demo recorder
(stages/demo_record.py ``_rotvec_step``, both now
:func:`posedyn_cli.geometry.quaternion_jit.qexp_step`) must agree with
:mod:`posedyn_cli.geometry.quaternion` on seeded random inputs, including angles near 0 and
near π where the closed forms switch branches.
"""

from __future__ import annotations

import numpy as np
import pytest

from posedyn_cli.control.motion import integrate_pose
from posedyn_cli.geometry.quaternion import (
    quat_conj,
    quat_from_rotvec,
    quat_mul,
    rotvec_from_quat,
)
from posedyn_cli.learning import pose_ds_step as k
from posedyn_cli.stages.demo_record import _rotvec_step

RNG_SEED = 20240612
N = 400


def _unit(rng: np.random.Generator, n: int) -> np.ndarray:
    q = rng.normal(size=(n, 4))
    return q / np.linalg.norm(q, axis=1, keepdims=True)


def _rotvecs(rng: np.random.Generator, n: int) -> np.ndarray:
    """Rotation vectors with angles spread over [0, π), a few tiny ones included."""
    axis = rng.normal(size=(n, 3))
    axis /= np.linalg.norm(axis, axis=1, keepdims=True)
    ang = rng.uniform(0.0, np.pi * 0.999, size=n)
    ang[: n // 10] = 10.0 ** rng.uniform(-14, -6, size=n // 10)
    return axis * ang[:, None]


def _same_rotation(a: np.ndarray, b: np.ndarray, atol: float = 1e-12) -> None:
    """Equal as rotations (q and −q are the same rotation)."""
    sign = np.where(np.sum(a * b, axis=-1) < 0, -1.0, 1.0)[..., None]
    np.testing.assert_allclose(a, sign * b, atol=atol)


def test_qmul_and_qconj_kernels() -> None:
    rng = np.random.default_rng(RNG_SEED)
    a, b = _unit(rng, N), _unit(rng, N)
    out = np.empty(4)
    for i in range(N):
        k.qmul(a[i], b[i], out)
        np.testing.assert_allclose(out, quat_mul(a[i], b[i]), atol=1e-15)
        k.qconj(a[i], out)
        np.testing.assert_array_equal(out, quat_conj(a[i]))


def test_rotvec_kernels_round_trip() -> None:
    rng = np.random.default_rng(RNG_SEED + 1)
    r = _rotvecs(rng, N)
    q, back = np.empty(4), np.empty(3)
    ref = quat_from_rotvec(r)
    for i in range(N):
        k.q_from_rotvec(r[i, 0], r[i, 1], r[i, 2], q)
        np.testing.assert_allclose(q, ref[i], atol=1e-15)
        k.rotvec_of(q, back)
        np.testing.assert_allclose(back, rotvec_from_quat(ref[i]), atol=1e-12)
        np.testing.assert_allclose(back, r[i], atol=1e-12)
    # the kernel folds w < 0 to the shortest rotation, as the reference does
    for qi in _unit(rng, N):
        k.rotvec_of(qi, back)
        np.testing.assert_allclose(back, rotvec_from_quat(qi), atol=1e-12)


@pytest.mark.parametrize("dt", [0.002, 0.02, 0.5])
def test_integrate_pose_against_the_reference(dt: float) -> None:
    rng = np.random.default_rng(RNG_SEED + 2)
    q0 = _unit(rng, N)
    w = _rotvecs(rng, N) / dt  # up to nearly π per period
    v = rng.normal(size=(N, 3))
    p0 = rng.normal(size=(N, 3))
    for i in range(N):
        p, q = integrate_pose(p0[i], q0[i], v[i], w[i], dt)
        np.testing.assert_allclose(p, p0[i] + dt * v[i], atol=1e-15)
        ref = quat_mul(quat_from_rotvec(w[i] * dt), q0[i])
        _same_rotation(q, ref)


def test_demo_record_rotvec_step_against_the_reference() -> None:
    rng = np.random.default_rng(RNG_SEED + 3)
    q0 = _unit(rng, N)
    dt = 0.01
    w = _rotvecs(rng, N) / dt
    for i in range(N):
        _same_rotation(_rotvec_step(q0[i], w[i], dt), quat_mul(quat_from_rotvec(w[i] * dt), q0[i]))
