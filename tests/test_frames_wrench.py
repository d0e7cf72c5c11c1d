"""Frame construction and the wrench transform of eqs. 2 and 7."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from posedyn_cli.geometry.frames import frame_from_z_and_y_hint, skew, tangent_component
from posedyn_cli.geometry.wrench import force_transform, transform_wrench


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(11)


def test_frame_from_z_and_y_hint_is_right_handed_and_orthonormal(
    rng: np.random.Generator,
) -> None:
    z = rng.normal(size=(200, 3))
    hint = rng.normal(size=(200, 3))
    r = frame_from_z_and_y_hint(z, hint)
    assert np.abs(np.einsum("nji,njk->nik", r, r) - np.eye(3)).max() < 1e-12
    assert np.allclose(np.linalg.det(r), 1.0, atol=1e-12)
    x, y, zz = r[..., 0], r[..., 1], r[..., 2]
    assert np.allclose(zz, z / np.linalg.norm(z, axis=1, keepdims=True), atol=1e-12)
    assert np.allclose(np.cross(x, y), zz, atol=1e-12)
    assert np.allclose(x, np.cross(y, zz), atol=1e-12)
    # y is the hint's component orthogonal to z, normalised: y · hint > 0 and y ⟂ z
    assert (np.sum(y * hint, axis=1) > 0).all()
    y_expected = tangent_component(hint, zz)
    y_expected /= np.linalg.norm(y_expected, axis=1, keepdims=True)
    assert np.allclose(y, y_expected, atol=1e-12)


def test_frame_hand_worked_and_parallel_hint() -> None:
    # tool pressing straight down (z = −z_B) while moving along +x_B: y = x_B, x = y × z = y_B
    r = frame_from_z_and_y_hint([0.0, 0.0, -1.0], [1.0, 0.0, 0.5])
    assert np.allclose(r, [[0, 1, 0], [1, 0, 0], [0, 0, -1]], atol=1e-15)
    with pytest.raises(ValueError, match="parallel"):
        frame_from_z_and_y_hint([0.0, 0.0, 1.0], [0.0, 0.0, -2.0])


def test_skew_matches_cross(rng: np.random.Generator) -> None:
    a, b = rng.normal(size=(2, 10, 3))
    assert np.allclose(np.einsum("nij,nj->ni", skew(a), b), np.cross(a, b), atol=1e-12)


def test_pure_force_at_an_offset_gives_p_cross_f() -> None:
    # a 10 N push down at 0.1 m along x: torque about the origin p × f = (0, 1, 0) N·m
    w = transform_wrench([0.0, 0.0, -10.0, 0.0, 0.0, 0.0], np.eye(3), [0.1, 0.0, 0.0])
    assert np.allclose(w, [0, 0, -10, 0, 1, 0], atol=1e-15)
    # a torque alone does not depend on where it is measured
    w = transform_wrench([0.0, 0.0, 0.0, 0.5, 0.0, 0.0], np.eye(3), [3.0, -2.0, 1.0])
    assert np.allclose(w, [0, 0, 0, 0.5, 0, 0], atol=1e-15)


def test_rotated_sensor_hand_worked() -> None:
    # sensor turned 90° about z_T and placed at p = (0, 0, 0.2): its x axis is y_T
    rz = Rotation.from_euler("z", 90, degrees=True).as_matrix()
    w = transform_wrench([2.0, 0.0, 0.0, 0.0, 0.0, 0.3], rz, [0.0, 0.0, 0.2])
    # f_T = R f_S = (0, 2, 0); τ_T = R τ_S + p × f_T = (0, 0, 0.3) + (−0.4, 0, 0)
    assert np.allclose(w, [0, 2, 0, -0.4, 0, 0.3], atol=1e-15)


def test_vector_form_matches_6x6_matrix_and_composes(rng: np.random.Generator) -> None:
    rot = Rotation.random(50, random_state=rng).as_matrix()
    p = rng.normal(size=(50, 3))
    w = rng.normal(size=(50, 6))
    big = force_transform(rot, p)
    assert big.shape == (50, 6, 6)
    assert np.allclose(transform_wrench(w, rot, p), np.einsum("nij,nj->ni", big, w), atol=1e-12)
    assert np.allclose(big[:, 3:, :3], np.einsum("nij,njk->nik", skew(p), rot), atol=1e-12)
    # S -> T -> U equals S -> U with the composed placement
    r2 = Rotation.random(random_state=rng).as_matrix()
    p2 = rng.normal(size=3)
    via = transform_wrench(transform_wrench(w, rot, p), r2, p2)
    direct = transform_wrench(w, np.einsum("ij,njk->nik", r2, rot), p @ r2.T + p2)
    assert np.allclose(via, direct, atol=1e-12)
    # the force's magnitude does not depend on the frame
    f_t = transform_wrench(w, rot, p)
    assert np.allclose(np.linalg.norm(f_t[:, :3], axis=1), np.linalg.norm(w[:, :3], axis=1))
