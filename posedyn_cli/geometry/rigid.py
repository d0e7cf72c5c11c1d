"""Rigid transforms of {B}: a mold's placement and the move of a re-fixtured mold.

A mold pose is ``(p, r)``: the origin ``p`` of {M} in {B} (m) and the rotation vector ``r``
of {M}'s axes in {B} (rad), ``x_B = R(r) x_M + p``. When the same mold is fixtured again at
another pose, everything taught relative to it moves by ``T = T_new ∘ T_demo⁻¹`` (a
transform of {B} onto itself): tool-tip positions by ``x ↦ R x + t``, orientations by
``q ↦ q_R ⊗ q``, velocities and angular velocities by ``R``. Quantities in the tool frame
{E} (the contact wrench, the force along the tool axis) do not change.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from posedyn_cli.geometry.quaternion import (
    make_continuous,
    matrix_from_quat,
    quat_conj,
    quat_from_rotvec,
    quat_mul,
    quat_mul_one,
)


@dataclass(frozen=True)
class RigidTransform:
    """``x ↦ R x + t`` on {B}, with the rotation also as a unit quaternion.

    Attributes
    ----------
    rotation : ndarray, shape (3, 3)
        ``R``.
    quaternion : ndarray, shape (4,)
        ``R`` as a unit ``(w, x, y, z)`` quaternion.
    translation : ndarray, shape (3,)
        ``t``, m.
    """

    rotation: NDArray[np.float64]
    quaternion: NDArray[np.float64]
    translation: NDArray[np.float64]

    @classmethod
    def from_pose(cls, position: ArrayLike, rotvec: ArrayLike = (0.0, 0.0, 0.0)) -> RigidTransform:
        """The transform of a mold pose: ``x_M ↦ R(rotvec) x_M + position``."""
        q = quat_from_rotvec(np.asarray(rotvec, dtype=np.float64).reshape(3))
        return cls(matrix_from_quat(q), q, np.asarray(position, dtype=np.float64).reshape(3))

    @classmethod
    def identity(cls) -> RigidTransform:
        """The identity."""
        return cls.from_pose((0.0, 0.0, 0.0))

    @property
    def is_identity(self) -> bool:
        """Exactly the identity (no rotation, no translation)."""
        return bool(np.array_equal(self.rotation, np.eye(3)) and not np.any(self.translation))

    def inverse(self) -> RigidTransform:
        """``x ↦ Rᵀ (x − t)``."""
        rt = self.rotation.T
        return RigidTransform(rt, quat_conj(self.quaternion), -rt @ self.translation)

    def compose(self, other: RigidTransform) -> RigidTransform:
        """``self ∘ other``: ``other`` first."""
        return RigidTransform(
            self.rotation @ other.rotation,
            quat_mul(self.quaternion, other.quaternion),
            self.rotation @ other.translation + self.translation,
        )

    def point(self, p: ArrayLike) -> NDArray[np.float64]:
        """One point ``(3,)`` mapped, m."""
        return self.rotation @ np.asarray(p, dtype=np.float64) + self.translation

    def vector(self, v: ArrayLike) -> NDArray[np.float64]:
        """One free vector ``(3,)`` (a velocity) rotated."""
        return self.rotation @ np.asarray(v, dtype=np.float64)

    def orientation(self, q: ArrayLike) -> NDArray[np.float64]:
        """One unit quaternion ``(4,)`` ``(w, x, y, z)`` rotated: ``q_R ⊗ q`` (Hamilton)."""
        aw, ax, ay, az = self.quaternion.tolist()
        bw, bx, by, bz = np.asarray(q, dtype=np.float64).tolist()
        return np.array(quat_mul_one((aw, ax, ay, az), (bw, bx, by, bz)))

    def points(self, p: ArrayLike) -> NDArray[np.float64]:
        """Points ``(N, 3)`` mapped, m."""
        return np.asarray(p, dtype=np.float64) @ self.rotation.T + self.translation

    def orientations(self, q: ArrayLike) -> NDArray[np.float64]:
        """Unit quaternions ``(N, 4)`` rotated, kept hemisphere-continuous."""
        q = np.asarray(q, dtype=np.float64)
        return make_continuous(quat_mul(np.broadcast_to(self.quaternion, q.shape), q))


def refixture_transform(
    demo_pose: tuple[ArrayLike, ArrayLike], new_pose: tuple[ArrayLike, ArrayLike]
) -> RigidTransform:
    """``T_new ∘ T_demo⁻¹``: how a mold moved from ``demo_pose`` to ``new_pose``.

    Parameters
    ----------
    demo_pose, new_pose : (position, rotation vector)
        The mold pose in {B} when the demonstration was taught and now (m, rad).
    """
    return RigidTransform.from_pose(*new_pose).compose(
        RigidTransform.from_pose(*demo_pose).inverse()
    )
