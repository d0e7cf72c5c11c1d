"""One Hamilton product and one exp-map step per backend, and the two backends agree.

The NumPy backend (:mod:`posedyn_cli.geometry.quaternion`: ``quat_mul`` for batches,
``quat_mul_one`` for plain floats, ``quat_exp_step``) and the numba backend
(:mod:`posedyn_cli.geometry.quaternion_jit`: ``qmul``, ``qexp_step``) against each other
and against slow oracles written here (products as correctly rounded sums, the step from
the axis and angle). The Hamilton product does the same operations in the same order in
every backend, so it is compared bit for bit; the exp-map steps differ in NumPy's own
``sin``/``cos`` and norm reduction, so they are compared to 1e-15. The callers that step
an orientation (the control kernel, ``integrate_pose``, the demo recorder, the rigid
transforms) are checked to be those functions, bit for bit.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from posedyn_cli.control.kernels import CMD_QUATERNION, command_kernel
from posedyn_cli.control.motion import integrate_pose
from posedyn_cli.geometry import quaternion as Q
from posedyn_cli.geometry import quaternion_jit as J
from posedyn_cli.geometry.rigid import RigidTransform
from posedyn_cli.stages.demo_record import _rotvec_step

TOL = 1e-15
N = 600


# -- oracles ---------------------------------------------------------------------------


def oracle_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``a ⊗ b`` as ``L(a) b`` (the left-multiplication matrix), each part a correctly
    rounded sum (``math.fsum``)."""
    w, x, y, z = (float(c) for c in a)
    left = ((w, -x, -y, -z), (x, w, -z, y), (y, z, w, -x), (z, -y, x, w))
    return np.array([math.fsum(r * float(c) for r, c in zip(row, b, strict=True)) for row in left])


def oracle_step(q: np.ndarray, omega: np.ndarray, dt: float) -> np.ndarray:
    """``exp(ω dt / 2) ⊗ q`` from the rotation's axis and angle, normalised."""
    r = [float(c) * dt for c in omega]
    angle = math.hypot(*r)
    if angle == 0.0:
        a = np.array([1.0, 0.0, 0.0, 0.0])
    else:
        s = math.sin(0.5 * angle)
        a = np.array([math.cos(0.5 * angle)] + [s * c / angle for c in r])
    out = oracle_mul(a, q)
    return out / math.sqrt(math.fsum(c * c for c in out))


# -- inputs ----------------------------------------------------------------------------


def _unit(rng: np.random.Generator, n: int) -> np.ndarray:
    q = rng.normal(size=(n, 4))
    return q / np.linalg.norm(q, axis=1, keepdims=True)


def _pairs(rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Random unit pairs; also near-identity, near each other, antipodal, exact identity."""
    a, b = _unit(rng, N), _unit(rng, N)
    k = N // 6
    b[:k] = Q.quat_from_rotvec(rng.normal(size=(k, 3)) * 1e-9)  # near the identity
    a[k : 2 * k] = Q.quat_from_rotvec(rng.normal(size=(k, 3)) * 1e-13)
    b[2 * k : 3 * k] = Q.quat_normalize(a[2 * k : 3 * k] + rng.normal(size=(k, 4)) * 1e-10)
    b[3 * k : 4 * k] = Q.quat_normalize(-a[3 * k : 4 * k] + rng.normal(size=(k, 4)) * 1e-10)
    b[4 * k] = (1.0, 0.0, 0.0, 0.0)
    b[4 * k + 1] = (-1.0, 0.0, 0.0, 0.0)
    a[4 * k + 2], b[4 * k + 2] = a[4 * k + 3], -a[4 * k + 3]  # exactly antipodal
    return a, b


def _steps(rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Orientations, angular velocities and periods: angles per step from 0 through the
    series branch (< 2e-12 rad) to well beyond π."""
    q = _unit(rng, N)
    dt = np.array([0.002, 0.008, 0.1])[rng.integers(0, 3, N)]
    angle = np.concatenate(
        [
            np.zeros(5),
            10.0 ** rng.uniform(-15, -11, N // 5),
            rng.uniform(0.0, 0.05, N // 5),
            rng.uniform(np.pi - 1e-6, np.pi + 1e-6, N // 10),
        ]
    )
    angle = np.concatenate([angle, rng.uniform(0.0, 10.0, N - angle.size)])
    axis = rng.normal(size=(N, 3))
    axis /= np.linalg.norm(axis, axis=1, keepdims=True)
    # an antipodal-ish start as well: q and −q are one orientation
    q[N // 2 :: 7] *= -1.0
    return q, axis * (angle / dt)[:, None], dt


def _jit_step(q: np.ndarray, omega: np.ndarray, dt: float) -> np.ndarray:
    out = np.empty(4)
    J.qexp_step(q, omega, dt, out)
    return out


# -- the Hamilton product ----------------------------------------------------------------


def test_hamilton_product_backends_are_bit_identical_and_match_the_oracle() -> None:
    a, b = _pairs(np.random.default_rng(5))
    batch = Q.quat_mul(a, b)
    out = np.empty(4)
    for i in range(N):
        ref = oracle_mul(a[i], b[i])
        np.testing.assert_allclose(batch[i], ref, rtol=0, atol=TOL)
        one = np.array(Q.quat_mul_one(tuple(a[i].tolist()), tuple(b[i].tolist())))
        J.qmul(a[i], b[i], out)
        np.testing.assert_array_equal(one, batch[i])
        np.testing.assert_array_equal(out, batch[i])
        np.testing.assert_array_equal(Q.quat_mul(a[i], b[i]), batch[i])


def test_hamilton_convention() -> None:
    """``i j = k`` (Hamilton, not JPL), scalar first, and ``a ⊗ b`` applies ``b`` first."""
    i, j, k = np.eye(4)[1], np.eye(4)[2], np.eye(4)[3]
    np.testing.assert_array_equal(Q.quat_mul(i, j), k)
    np.testing.assert_array_equal(Q.quat_mul(j, i), -k)
    out = np.empty(4)
    J.qmul(i, j, out)
    np.testing.assert_array_equal(out, k)
    qa, qb = Q.quat_from_rotvec([0.3, -0.2, 0.9]), Q.quat_from_rotvec([-1.1, 0.4, 0.2])
    np.testing.assert_allclose(
        Q.matrix_from_quat(Q.quat_mul(qa, qb)),
        Q.matrix_from_quat(qa) @ Q.matrix_from_quat(qb),
        atol=1e-15,
    )


def test_qmul_may_write_into_an_operand() -> None:
    a, b = _pairs(np.random.default_rng(6))
    for i in range(0, N, 17):
        x, y = a[i].copy(), b[i].copy()
        J.qmul(x, y, x)
        np.testing.assert_array_equal(x, Q.quat_mul(a[i], b[i]))
        x = a[i].copy()
        J.qmul(x, y, y)
        np.testing.assert_array_equal(y, Q.quat_mul(a[i], b[i]))


def test_batch_product_broadcasts() -> None:
    a, b = _pairs(np.random.default_rng(7))
    got = Q.quat_mul(a[0], b[:10].reshape(2, 5, 4))
    want = np.array([Q.quat_mul(a[0], bi) for bi in b[:10]]).reshape(2, 5, 4)
    np.testing.assert_array_equal(got, want)


# -- the exp-map step --------------------------------------------------------------------


def test_exp_step_backends_agree_with_the_oracle_and_stay_unit() -> None:
    q, omega, dt = _steps(np.random.default_rng(8))
    batch = np.array([Q.quat_exp_step(q[i], omega[i], dt[i]) for i in range(N)])
    for i in range(N):
        jit = _jit_step(q[i], omega[i], dt[i])
        ref = oracle_step(q[i], omega[i], dt[i])
        np.testing.assert_allclose(jit, ref, rtol=0, atol=TOL)
        np.testing.assert_allclose(batch[i], ref, rtol=0, atol=TOL)
        np.testing.assert_allclose(jit, batch[i], rtol=0, atol=TOL)
        assert abs(math.sqrt(float(jit @ jit)) - 1.0) <= 4e-16
        assert abs(math.sqrt(float(batch[i] @ batch[i])) - 1.0) <= 4e-16
    # the batch form on the whole batch at one period is the same as row by row
    np.testing.assert_array_equal(
        Q.quat_exp_step(q, omega, 0.002), [Q.quat_exp_step(q[i], omega[i], 0.002) for i in range(N)]
    )


def test_exp_step_stays_unit_over_many_steps() -> None:
    rng = np.random.default_rng(9)
    q = _unit(rng, 1)[0]
    qb = q.copy()
    for _ in range(5000):
        omega = rng.normal(size=3) * 2.0
        J.qexp_step(q, omega, 0.002, q)  # in place
        qb = Q.quat_exp_step(qb, omega, 0.002)
    assert abs(math.sqrt(float(q @ q)) - 1.0) <= 4e-16
    assert abs(float(np.linalg.norm(qb)) - 1.0) <= 4e-16
    np.testing.assert_allclose(q, qb, atol=1e-12)


def test_exp_step_small_angles_and_zero() -> None:
    q = Q.quat_normalize([0.3, -0.5, 0.1, 0.8])
    # no rotation: q itself, renormalised
    np.testing.assert_array_equal(_jit_step(q, np.zeros(3), 0.002), q / math.sqrt(q @ q))
    # the series branch (half-angle below 1e-12) rotates by the first-order step
    omega = np.array([0.0, 0.0, 5e-10])
    got = _jit_step(q, omega, 0.002)
    np.testing.assert_allclose(got, oracle_step(q, omega, 0.002), rtol=0, atol=TOL)
    assert not np.array_equal(got, q)


# -- the callers -----------------------------------------------------------------------


def test_callers_step_with_the_shared_functions_bit_for_bit() -> None:
    q, omega, dt = _steps(np.random.default_rng(10))
    rng = np.random.default_rng(11)
    inf = math.inf
    for i in range(N):
        want = _jit_step(q[i], omega[i], dt[i])
        p0, v = rng.normal(size=3), rng.normal(size=3)
        p, got = integrate_pose(p0, q[i], v, omega[i], dt[i])
        np.testing.assert_array_equal(got, want)
        np.testing.assert_array_equal(p, p0 + dt[i] * v)
        cmd = command_kernel(p0, q[i], v, omega[i], 0.0, False, inf, inf, dt[i])
        np.testing.assert_array_equal(cmd[CMD_QUATERNION], want)
        r = omega[i] * dt[i]
        if math.sqrt(float(r @ r)) < 1e-12:
            # the demo recorder keeps q unchanged (not renormalised) below 1e-12 rad
            np.testing.assert_array_equal(_rotvec_step(q[i], omega[i], dt[i]), q[i])
        else:
            np.testing.assert_array_equal(_rotvec_step(q[i], omega[i], dt[i]), want)


@pytest.mark.parametrize("seed", [0, 1])
def test_rigid_transform_orientations_use_the_product(seed: int) -> None:
    rng = np.random.default_rng(seed)
    t = RigidTransform.from_pose(rng.normal(size=3), rng.normal(size=3))
    qs = _unit(rng, 50)
    for qi in qs:
        np.testing.assert_array_equal(t.orientation(qi), Q.quat_mul(t.quaternion, qi))
    np.testing.assert_array_equal(t.compose(t).quaternion, Q.quat_mul(t.quaternion, t.quaternion))


def test_rotvec_between_is_the_product_with_the_conjugate() -> None:
    a, b = _pairs(np.random.default_rng(12))
    for i in range(N):
        want = Q.rotvec_from_quat(Q.quat_mul(a[i], Q.quat_conj(b[i])))
        np.testing.assert_allclose(Q.rotvec_between(a[i], b[i]), want, rtol=0, atol=1e-12)
