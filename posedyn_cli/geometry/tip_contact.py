"""Surface points and normals from a ball tip's poses and contact forces.

The model
---------
The tool ends in a ball of radius ``r``. The recorded TCP ``p`` (the tool tip {E}, in {B})
lies on the tool axis ``z_E`` (the third column of the orientation, pointing into the
surface): at the ball's end (``tcp="end"``, posedyn's {E}: the point that touches when
the tool stands along the normal) or at its centre (``tcp="centre"``). The ball may ride
on a compliant pad that gives along the tool axis by ``compliance · f_z`` (m/N times the
normal force ``f_z`` of F_e in {E}; posedyn's simulated cell has one, 1 / [cell]
pad_stiffness). The ball's centre is then

    c = p − (a + compliance · f_z) · z_E,    a = r ("end") or 0 ("centre"),

and the surface point is the ball's point along the contact normal,

    s = c − r · n,    n = −R f / |f|,

where ``f`` is the contact force of F_e in {E} (the force the tool presses with,
``f_z > 0`` pressing) and ``R`` the tool's orientation in {B}: the surface pushes back
along its outward normal ``n``. Friction tilts ``f`` along the motion by up to
``atan(μ)`` (6° at μ = 0.1); that moves ``s`` along the ball, off the surface by only
``r (1 − cos 6°)`` (0.05 mm for r = 10 mm).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from posedyn_cli.geometry.quaternion import matrix_from_quat

TcpOnBall = Literal["end", "centre"]


@dataclass(frozen=True)
class BallTip:
    """The tool's ball tip.

    Attributes
    ----------
    radius : float
        Ball radius, m.
    compliance : float
        Give of the tip along the tool axis per newton of normal force, m/N (0: rigid).
    tcp : {"end", "centre"}
        Where the recorded TCP lies on the ball (see the module docstring).
    """

    radius: float
    compliance: float = 0.0
    tcp: TcpOnBall = "end"


def contact_surface(
    positions: ArrayLike, quaternions: ArrayLike, forces: ArrayLike, tip: BallTip
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Surface points and outward unit normals touched by the ball tip.

    Parameters
    ----------
    positions : array_like, shape (N, 3)
        Recorded TCP positions in {B}, m.
    quaternions : array_like, shape (N, 4)
        Tool orientations in {B}, unit ``(w, x, y, z)``.
    forces : array_like, shape (N, 3)
        Contact forces ``fx fy fz`` of F_e in {E}, N (non-zero).
    tip : BallTip
        The ball tip.

    Returns
    -------
    points : ndarray, shape (N, 3)
        Surface points in {B}, m.
    normals : ndarray, shape (N, 3)
        Outward unit normals in {B} (the contact force's direction, reversed).
    """
    p = np.asarray(positions, dtype=np.float64).reshape(-1, 3)
    rot = matrix_from_quat(np.asarray(quaternions, dtype=np.float64).reshape(-1, 4))
    f = np.asarray(forces, dtype=np.float64).reshape(-1, 3)
    f_b = np.einsum("nij,nj->ni", rot, f)
    normals = -f_b / np.linalg.norm(f_b, axis=1, keepdims=True)
    along = (tip.radius if tip.tcp == "end" else 0.0) + tip.compliance * np.maximum(f[:, 2], 0.0)
    centres = p - along[:, None] * rot[:, :, 2]
    return centres - tip.radius * normals, normals
