"""The single-quaternion plain-float helpers agree with the vectorized quaternion functions.

They do the same operations in the same order, so they match to the last bit where NumPy's
sin/cos are the C library's (as on the project machine); the tolerance (a few ulp) keeps
the test valid where NumPy uses its own SIMD versions, while a wrong sign, order of a
product, hemisphere or small-angle branch fails it by far more.
"""

from __future__ import annotations

import numpy as np

from posedyn_cli.geometry import quaternion as Q

ATOL = 4e-16


def _unit(rng: np.random.Generator) -> np.ndarray:
    q = rng.normal(size=4)
    return q / np.linalg.norm(q)


def _t(a: np.ndarray) -> tuple[float, float, float, float]:
    w, x, y, z = np.asarray(a, float).tolist()
    return (w, x, y, z)


def _close(a: object, b: object) -> None:
    np.testing.assert_allclose(np.asarray(a, float), np.asarray(b, float), rtol=0, atol=ATOL)


def test_one_quaternion_helpers_equal_the_vectorized_functions() -> None:
    rng = np.random.default_rng(21)
    for i in range(500):
        a, b = _unit(rng), _unit(rng)
        if i % 2:  # neighbouring samples of a trajectory: a tiny relative rotation
            b = a + rng.normal(size=4) * 1e-5
            b /= np.linalg.norm(b)
        t = float(rng.uniform(0.0, 1.0))
        r = rng.normal(size=3) * 10 ** rng.uniform(-13, 0.5)  # through the small-angle branch
        _close(Q.quat_mul_one(_t(a), _t(b)), Q.quat_mul(a, b))
        _close(Q.quat_normalize_one(_t(1.3 * a)), Q.quat_normalize(1.3 * a))
        _close(Q.quat_exp_one(*r.tolist()), Q.quat_exp(r))
        _close(Q.quat_log_one(_t(a)), Q.quat_log(a))
        _close(Q.quat_log_one(_t(-a)), Q.quat_log(-a))
        _close(Q.quat_slerp_one(_t(a), _t(b), t), Q.quat_slerp(a, b, t))
        _close(Q.quat_from_rotvec_one(*r.tolist()), Q.quat_from_rotvec(r))


def test_slerp_one_ends_and_midpoint() -> None:
    a = Q.quat_from_rotvec([0.0, 0.0, 0.0])
    b = Q.quat_from_rotvec([0.0, 0.0, 1.0])
    _close(Q.quat_slerp_one(_t(a), _t(b), 0.0), a)
    _close(Q.quat_slerp_one(_t(a), _t(b), 1.0), b)
    # halfway: half the angle about the same axis
    _close(Q.quat_slerp_one(_t(a), _t(b), 0.5), Q.quat_from_rotvec([0.0, 0.0, 0.5]))
    # the short arc: -b is the same rotation and gives the same midpoint
    _close(Q.quat_slerp_one(_t(a), _t(-b), 0.5), Q.quat_from_rotvec([0.0, 0.0, 0.5]))


def test_exp_one_of_an_overflowing_vector_is_a_unit_quaternion() -> None:
    q = Q.quat_exp_one(1e200, 1e200, 0.0)
    assert np.isclose(np.linalg.norm(q), 1.0)
    _close(q, Q.quat_exp(np.array([1e200, 1e200, 0.0])))
