"""Damped-least-squares inverse kinematics of a site (the tool tip) on a MuJoCo model.

One step solves ``Δq = Jᵀ (J Jᵀ + λ² I)⁻¹ e`` with ``J`` the 6×n site Jacobian in {B}
(linear rows, then angular rows, as ``mj_jacSite``) and ``e = [p* − p, log(q* ⊗ q⁻¹)]`` the
position error (m) and the rotation-vector error (rad) in {B}. Joint limits clamp each
iterate. The iterations run in one compiled call on the kinematic chain of the site,
extracted from the model once (:mod:`posedyn_cli.sim.cell_jit`), so the simulation's
``MjData`` is never touched.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from posedyn_cli.sim.cell_jit import SerialChain, dls_solve


@dataclass(frozen=True)
class IkResult:
    """Outcome of one solve: joints, and the remaining position (m) / rotation (rad) error."""

    q: np.ndarray
    position_error: float
    rotation_error: float


class DlsIk:
    """Damped-least-squares IK of one site.

    Parameters
    ----------
    model : mujoco.MjModel
        The model; its first ``n_joints`` dofs (qpos = qvel entries) are the arm's hinges,
        and every joint between the world and the site is one of them.
    site : str
        Name of the site to place.
    damping : float
        λ of the damped least squares.
    n_joints : int
        Number of leading joints the IK moves (the rest do not move the site).
    """

    def __init__(self, model: mujoco.MjModel, site: str, damping: float, n_joints: int = 6) -> None:
        self.model = model
        self.site = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, site)
        self.lam2 = float(damping) ** 2
        self.n = n_joints
        self.lo = model.jnt_range[:n_joints, 0].copy()
        self.hi = model.jnt_range[:n_joints, 1].copy()
        self.chain = SerialChain.from_model(model, self.site, n_joints)
        self._packed, self._site = self.chain.packed, self.chain.site

    def solve(
        self,
        q0: np.ndarray,
        position: np.ndarray,
        quaternion: np.ndarray,
        max_iter: int = 8,
        tol_position: float = 1e-6,
        tol_rotation: float = 1e-5,
    ) -> IkResult:
        """Joint angles (rad) placing the site at ``position`` (m, {B}) / ``quaternion``.

        Starts from ``q0`` (warm start from the previous solution) and stops when both
        errors are below the tolerances or after ``max_iter`` iterations.
        """
        # fresh C-ordered float arrays: one compiled signature whatever the callers pass
        quaternion = np.array(quaternion, dtype=np.float64)
        if quaternion[0] < 0:
            quaternion = -quaternion
        q = np.empty(self.n)
        ep, er = dls_solve(
            np.array(q0[: self.n], dtype=np.float64),
            np.array(position, dtype=np.float64),
            quaternion,
            self.lam2,
            self.lo,
            self.hi,
            int(max_iter),
            float(tol_position),
            float(tol_rotation),
            self._packed,
            self._site,
            q,
        )
        return IkResult(q=q, position_error=ep, rotation_error=er)
