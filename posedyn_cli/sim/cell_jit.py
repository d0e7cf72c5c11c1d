"""Compiled per-period kernels of the cell: serial-chain kinematics, DLS IK, sensor wrenches.

At the UR's 2 ms control period the cell's own Python around MuJoCo (the IK iterations,
the contact forces, the two sensor readings, the state checks) cost several times the
physics. These kernels do that work in one numba call each, on arrays extracted once from
the model (:class:`SerialChain`) or read from ``MjData`` without copies.

Conventions (as MuJoCo's): quaternions ``[w, x, y, z]``, Hamilton product, a body's frame
in the world is ``x_parent ∘ (body_pos, body_quat) ∘ joint rotations``; a hinge turns about
its axis through its anchor by ``qpos − qpos0``. All positions in m, angles in rad, forces N.

The kinematics agree with ``mj_kinematics`` / ``mj_jacSite`` to rounding (about 1e-16 m;
``tests/test_cell_jit.py``); the results are not bit-for-bit MuJoCo's, because the
operations are grouped differently.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np

from posedyn_cli.geometry.quaternion_jit import qmul
from posedyn_cli.jit import njit_cached


@dataclass(frozen=True)
class SerialChain:
    """The bodies from the world down to one site, each with at most one hinge.

    Attributes
    ----------
    body_pos, body_quat : np.ndarray
        (n, 3) offsets and (n, 4) rotations of each body in its parent (root first).
    joint : np.ndarray
        (n,) index into the IK's joint vector of each body's hinge, -1 for a rigid body.
    axis, anchor : np.ndarray
        (n, 3) hinge axis and anchor in the body frame (unused where ``joint`` is -1).
    qpos0 : np.ndarray
        (n,) reference angle of each hinge (the angle at which ``body_quat`` holds).
    site_pos, site_quat : np.ndarray
        (3,) and (4,) the site in the last body's frame.
    """

    body_pos: np.ndarray
    body_quat: np.ndarray
    joint: np.ndarray
    axis: np.ndarray
    anchor: np.ndarray
    qpos0: np.ndarray
    site_pos: np.ndarray
    site_quat: np.ndarray

    @property
    def packed(self) -> np.ndarray:
        """The bodies as one (n, 15) array, the kernels' argument: per row ``body_pos``,
        ``body_quat``, ``axis``, ``anchor``, ``qpos0`` and ``joint`` (as a float, -1 rigid)."""
        return np.ascontiguousarray(
            np.column_stack(
                [self.body_pos, self.body_quat, self.axis, self.anchor, self.qpos0, self.joint]
            ),
            dtype=np.float64,
        )

    @property
    def site(self) -> np.ndarray:
        """The site in the last body as one (7,) array: ``site_pos`` then ``site_quat``."""
        return np.concatenate([self.site_pos, self.site_quat])

    @classmethod
    def from_model(cls, model: mujoco.MjModel, site: int, n_joints: int) -> SerialChain:
        """The chain of ``site`` in ``model``, whose hinges are among its first ``n_joints``.

        Raises
        ------
        ValueError
            If a body on the chain has a joint other than one hinge of the first
            ``n_joints`` (the kernels handle only that), or is a mocap body.
        """
        bodies = []
        b = int(model.site_bodyid[site])
        while b != 0:
            bodies.append(b)
            b = int(model.body_parentid[b])
        bodies.reverse()
        n = len(bodies)
        joint = np.full(n, -1, dtype=np.int64)
        axis = np.zeros((n, 3))
        anchor = np.zeros((n, 3))
        qpos0 = np.zeros(n)
        for i, body in enumerate(bodies):
            if model.body_mocapid[body] >= 0:
                raise ValueError(f"body {body} on the IK chain is a mocap body")
            count = int(model.body_jntnum[body])
            if count == 0:
                continue
            j = int(model.body_jntadr[body])
            adr = int(model.jnt_qposadr[j])
            if count > 1 or model.jnt_type[j] != mujoco.mjtJoint.mjJNT_HINGE or adr >= n_joints:
                raise ValueError(
                    f"body {body} on the IK chain has a joint other than one hinge of the "
                    f"first {n_joints} joints"
                )
            joint[i] = adr
            axis[i] = model.jnt_axis[j]
            anchor[i] = model.jnt_pos[j]
            qpos0[i] = model.qpos0[adr]
        return cls(
            body_pos=np.ascontiguousarray(model.body_pos[bodies], dtype=np.float64),
            body_quat=np.ascontiguousarray(model.body_quat[bodies], dtype=np.float64),
            joint=joint,
            axis=axis,
            anchor=anchor,
            qpos0=qpos0,
            site_pos=np.array(model.site_pos[site], dtype=np.float64),
            site_quat=np.array(model.site_quat[site], dtype=np.float64),
        )


# ---------------------------------------------------------------- small quaternion helpers
@njit_cached
def _qrot(q: np.ndarray, v: np.ndarray, out: np.ndarray) -> None:
    """``out = R(q) v`` for a unit quaternion ``q`` (may not alias ``v``)."""
    w, x, y, z = q[0], q[1], q[2], q[3]
    # t = 2 (q_vec × v); R v = v + w t + q_vec × t
    tx = 2.0 * (y * v[2] - z * v[1])
    ty = 2.0 * (z * v[0] - x * v[2])
    tz = 2.0 * (x * v[1] - y * v[0])
    out[0] = v[0] + w * tx + (y * tz - z * ty)
    out[1] = v[1] + w * ty + (z * tx - x * tz)
    out[2] = v[2] + w * tz + (x * ty - y * tx)


@njit_cached
def _normalize4(q: np.ndarray) -> None:
    n = math.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])
    if n > 0.0:
        q[0] /= n
        q[1] /= n
        q[2] /= n
        q[3] /= n


# ---------------------------------------------------------------- kinematics
@njit_cached
def site_kinematics(
    q: np.ndarray,
    chain: np.ndarray,
    site: np.ndarray,
    jac: np.ndarray,
    site_xpos: np.ndarray,
    site_xquat: np.ndarray,
) -> None:
    """Site pose and site Jacobian of the chain at joint angles ``q``.

    ``chain`` and ``site`` are :attr:`SerialChain.packed` and :attr:`SerialChain.site`.
    Writes ``site_xpos`` (3,), the unit ``site_xquat`` (4,) and ``jac`` (6, len(q)): the
    linear rows (m/rad) then the angular rows, in the world frame, as ``mj_jacSite``.
    """
    body_pos, body_quat = chain[:, 0:3], chain[:, 3:7]
    axis, anchor, qpos0 = chain[:, 7:10], chain[:, 10:13], chain[:, 13]
    site_pos, site_quat = site[0:3], site[3:7]
    n = chain.shape[0]
    pos = np.zeros(3)
    quat = np.array([1.0, 0.0, 0.0, 0.0])
    tmp3 = np.empty(3)
    tmp4 = np.empty(4)
    loc = np.empty(4)
    axes = np.zeros((n, 3))
    anchors = np.zeros((n, 3))
    for i in range(n):
        _qrot(quat, body_pos[i], tmp3)
        pos += tmp3
        qmul(quat, body_quat[i], tmp4)
        quat[:] = tmp4
        _normalize4(quat)
        j = int(chain[i, 14])
        if j >= 0:
            _qrot(quat, anchor[i], tmp3)
            anchor_w = pos + tmp3
            _qrot(quat, axis[i], axes[i])
            anchors[i] = anchor_w
            half = 0.5 * (q[j] - qpos0[i])
            s = math.sin(half)
            an = math.sqrt(axis[i, 0] ** 2 + axis[i, 1] ** 2 + axis[i, 2] ** 2)
            loc[0] = math.cos(half)
            loc[1] = s * axis[i, 0] / an
            loc[2] = s * axis[i, 1] / an
            loc[3] = s * axis[i, 2] / an
            qmul(quat, loc, tmp4)
            quat[:] = tmp4
            _normalize4(quat)
            # rotation about the anchor, not the body origin
            _qrot(quat, anchor[i], tmp3)
            pos[:] = anchor_w - tmp3
    _qrot(quat, site_pos, tmp3)
    site_xpos[:] = pos + tmp3
    qmul(quat, site_quat, site_xquat)
    _normalize4(site_xquat)
    jac[:, :] = 0.0
    for i in range(n):
        j = int(chain[i, 14])
        if j < 0:
            continue
        a = axes[i]
        r0 = site_xpos[0] - anchors[i, 0]
        r1 = site_xpos[1] - anchors[i, 1]
        r2 = site_xpos[2] - anchors[i, 2]
        jac[0, j] += a[1] * r2 - a[2] * r1
        jac[1, j] += a[2] * r0 - a[0] * r2
        jac[2, j] += a[0] * r1 - a[1] * r0
        jac[3, j] += a[0]
        jac[4, j] += a[1]
        jac[5, j] += a[2]


@njit_cached
def _pose_error(
    position: np.ndarray,
    quaternion: np.ndarray,
    site_xpos: np.ndarray,
    site_xquat: np.ndarray,
    err: np.ndarray,
) -> None:
    """``err = [p* − p, log(q* ⊗ q⁻¹)]`` (m, rad in the world frame), as ``mju_quat2Vel``."""
    err[0] = position[0] - site_xpos[0]
    err[1] = position[1] - site_xpos[1]
    err[2] = position[2] - site_xpos[2]
    inv = np.empty(4)
    inv[0] = site_xquat[0]
    inv[1] = -site_xquat[1]
    inv[2] = -site_xquat[2]
    inv[3] = -site_xquat[3]
    dq = np.empty(4)
    qmul(quaternion, inv, dq)
    s = math.sqrt(dq[1] * dq[1] + dq[2] * dq[2] + dq[3] * dq[3])
    if s < 1e-15:
        err[3] = err[4] = err[5] = 0.0
        return
    angle = 2.0 * math.atan2(s, dq[0])
    if angle > math.pi:  # the shorter way round
        angle -= 2.0 * math.pi
    err[3] = dq[1] / s * angle
    err[4] = dq[2] / s * angle
    err[5] = dq[3] / s * angle


@njit_cached
def _solve_spd6(a: np.ndarray, b: np.ndarray, out: np.ndarray) -> None:
    """``out = a⁻¹ b`` for a symmetric positive definite ``a`` (Cholesky; ``a`` is overwritten)."""
    n = a.shape[0]
    for j in range(n):
        d = a[j, j]
        for k in range(j):
            d -= a[j, k] * a[j, k]
        d = math.sqrt(d)
        a[j, j] = d
        for i in range(j + 1, n):
            s = a[i, j]
            for k in range(j):
                s -= a[i, k] * a[j, k]
            a[i, j] = s / d
    for i in range(n):  # L y = b
        s = b[i]
        for k in range(i):
            s -= a[i, k] * out[k]
        out[i] = s / a[i, i]
    for i in range(n - 1, -1, -1):  # Lᵀ x = y
        s = out[i]
        for k in range(i + 1, n):
            s -= a[k, i] * out[k]
        out[i] = s / a[i, i]


@njit_cached
def dls_solve(
    q0: np.ndarray,
    position: np.ndarray,
    quaternion: np.ndarray,
    lam2: float,
    lo: np.ndarray,
    hi: np.ndarray,
    max_iter: int,
    tol_position: float,
    tol_rotation: float,
    chain: np.ndarray,
    site: np.ndarray,
    q_out: np.ndarray,
) -> tuple[float, float]:
    """Damped-least-squares IK from ``q0``: writes ``q_out``, returns the remaining errors.

    Each iteration steps ``Δq = Jᵀ (J Jᵀ + λ² I)⁻¹ e`` and clamps to ``[lo, hi]``; it stops
    when ``|e_p| < tol_position`` and ``|e_r| < tol_rotation`` or after ``max_iter`` steps.
    Returns the position (m) and rotation (rad) error norms at ``q_out``. ``chain`` and
    ``site`` are :attr:`SerialChain.packed` and :attr:`SerialChain.site`.
    """
    n = q0.shape[0]
    q_out[:] = q0
    jac = np.empty((6, n))
    xpos = np.empty(3)
    xquat = np.empty(4)
    err = np.empty(6)
    a = np.empty((6, 6))
    y = np.empty(6)
    site_kinematics(q_out, chain, site, jac, xpos, xquat)
    _pose_error(position, quaternion, xpos, xquat, err)
    for _ in range(max_iter):
        ep = err[0] * err[0] + err[1] * err[1] + err[2] * err[2]
        er = err[3] * err[3] + err[4] * err[4] + err[5] * err[5]
        if ep < tol_position * tol_position and er < tol_rotation * tol_rotation:
            break
        for r in range(6):
            for c in range(r + 1):
                s = 0.0
                for k in range(n):
                    s += jac[r, k] * jac[c, k]
                a[r, c] = s
                a[c, r] = s
            a[r, r] += lam2
        _solve_spd6(a, err, y)
        for k in range(n):
            s = 0.0
            for r in range(6):
                s += jac[r, k] * y[r]
            q_out[k] = min(max(q_out[k] + s, lo[k]), hi[k])
        site_kinematics(q_out, chain, site, jac, xpos, xquat)
        _pose_error(position, quaternion, xpos, xquat, err)
    ep = math.sqrt(err[0] * err[0] + err[1] * err[1] + err[2] * err[2])
    er = math.sqrt(err[3] * err[3] + err[4] * err[4] + err[5] * err[5])
    return ep, er


# ---------------------------------------------------------------- servo set-points
@njit_cached
def servo_setpoints(
    q_ref: np.ndarray,
    q_target: np.ndarray,
    max_step: float,
    lead: np.ndarray,
    period: float,
    q1: np.ndarray,
    ctrl: np.ndarray,
) -> None:
    """One control period's joint set-points: the rate-limited target and the ramp to it.

    Writes ``q1 = q_ref + clip(q_target − q_ref, ±max_step)`` (rad) and, for each of the
    ``n = len(ctrl)`` physics steps ``k``, ``ctrl[k] = q_ref + Δq (k + 1)/n + lead Δq/period``:
    the linear ramp with the velocity feed-forward through the set-point (``lead = kv/kp``,
    s). The same IEEE operations in the same order as the element-wise numpy expressions.
    """
    n = ctrl.shape[0]
    for j in range(q_ref.shape[0]):
        inc = min(max(q_target[j] - q_ref[j], -max_step), max_step)
        q1[j] = q_ref[j] + inc
        dq = q1[j] - q_ref[j]
        ff = lead[j] * (dq / period)
        for k in range(n):
            ctrl[k, j] = q_ref[j] + dq * ((k + 1) / n) + ff


# ---------------------------------------------------------------- sensor wrenches
#: Codes of :func:`state_code`.
STATE_OK = 0
STATE_NON_FINITE = 1
STATE_WARNING = 2
STATE_PAD_BOTTOMED = 3
STATE_JOINT_LIMIT = 10  # + the joint's index


@njit_cached
def state_code(
    qpos: np.ndarray,
    qvel: np.ndarray,
    warning_number: np.ndarray,
    instability: np.ndarray,
    q_lo: np.ndarray,
    q_hi: np.ndarray,
    pad_floor: float,
) -> int:
    """Whether the cell's state is in its valid range, as a code (``STATE_OK`` when it is).

    Checked in this order: every ``qpos`` and ``qvel`` finite (``STATE_NON_FINITE``); none of
    the MuJoCo warnings ``instability`` (indices into ``MjData.warning``'s counts) raised
    (``STATE_WARNING``); the arm's joints ``qpos[:len(q_lo)]`` strictly inside
    ``(q_lo, q_hi)`` (``STATE_JOINT_LIMIT + j`` for the first joint ``j`` outside); the pad
    slide ``qpos[len(q_lo)]`` above ``pad_floor`` (``STATE_PAD_BOTTOMED``).
    """
    for v in qpos:
        if not math.isfinite(v):
            return STATE_NON_FINITE
    for v in qvel:
        if not math.isfinite(v):
            return STATE_NON_FINITE
    for w in instability:
        if warning_number[w] > 0:
            return STATE_WARNING
    n = q_lo.shape[0]
    for j in range(n):
        if qpos[j] < q_lo[j] or qpos[j] > q_hi[j]:
            return STATE_JOINT_LIMIT + j
    if qpos[n] <= pad_floor:
        return STATE_PAD_BOTTOMED
    return STATE_OK


@njit_cached
def period_readings(
    efc_force: np.ndarray,
    efc_address: np.ndarray,
    geom1: np.ndarray,
    geom2: np.ndarray,
    frame: np.ndarray,
    point: np.ndarray,
    tip: int,
    in_xpos: np.ndarray,
    in_xmat: np.ndarray,
    out_xpos: np.ndarray,
    out_xmat: np.ndarray,
    hand_wrench: np.ndarray,
    hand_point: np.ndarray,
    with_hand: bool,
    qpos: np.ndarray,
    qvel: np.ndarray,
    warning_number: np.ndarray,
    instability: np.ndarray,
    q_lo: np.ndarray,
    q_hi: np.ndarray,
    pad_floor: float,
    noisy: bool,
    noise: np.ndarray,
    sigma: np.ndarray,
    wrenches: np.ndarray,
    reading: np.ndarray,
) -> tuple[int, int]:
    """The sensors of a control period in one call: the wrenches, the state check, the noise.

    Parameters
    ----------
    efc_force : np.ndarray
        ``MjData.efc_force``; a contact's force in its own frame (normal, two tangents)
        starts at its ``efc_address`` (elliptic cones; -1: the contact is excluded).
    efc_address, geom1, geom2, frame, point : np.ndarray
        The contacts' fields of ``MjData.contact`` (frame (k, 9): rows normal, tangents).
    tip : int
        Geom id of the tip: only its contacts count; the force geom1 exerts on geom2 is
        reversed where the tip is geom1.
    in_xpos, in_xmat, out_xpos, out_xmat : np.ndarray
        S_in and S_out site positions (3,) and rotation matrices (9,) in {B}.
    hand_wrench, hand_point : np.ndarray
        The hand's ``[f, τ]`` in {B} and the point where the force acts (the handle's
        centre of mass); counted on S_in only when ``with_hand``.
    qpos, qvel, warning_number, instability, q_lo, q_hi, pad_floor
        The state checked, as :func:`state_code` takes them.
    noisy : bool
        Whether the readings carry noise: ``noise`` (12 standard normal draws, S_in's six
        then S_out's) times ``sigma`` (their standard deviations).
    wrenches : np.ndarray
        (15,) written: S_in's noise-free wrench (sensor frame, about its origin), S_out's,
        and the total contact force in {B}.
    reading : np.ndarray
        (12,) written: the two sensors' readings, ``wrenches[:12] + noise * sigma`` when
        ``noisy``, else ``wrenches[:12]`` as they are.

    Returns
    -------
    tuple of int
        The :func:`state_code` and the number of tip contacts.
    """
    fx = fy = fz = 0.0
    tin0 = tin1 = tin2 = 0.0
    tout0 = tout1 = tout2 = 0.0
    count = 0
    for i in range(geom1.shape[0]):
        if geom1[i] != tip and geom2[i] != tip:
            continue
        count += 1
        adr = efc_address[i]
        if adr < 0:
            continue
        sign = -1.0 if geom1[i] == tip else 1.0
        l0, l1, l2 = efc_force[adr], efc_force[adr + 1], efc_force[adr + 2]
        f0 = sign * (frame[i, 0] * l0 + frame[i, 3] * l1 + frame[i, 6] * l2)
        f1 = sign * (frame[i, 1] * l0 + frame[i, 4] * l1 + frame[i, 7] * l2)
        f2 = sign * (frame[i, 2] * l0 + frame[i, 5] * l1 + frame[i, 8] * l2)
        fx += f0
        fy += f1
        fz += f2
        r0, r1, r2 = point[i, 0] - in_xpos[0], point[i, 1] - in_xpos[1], point[i, 2] - in_xpos[2]
        tin0 += r1 * f2 - r2 * f1
        tin1 += r2 * f0 - r0 * f2
        tin2 += r0 * f1 - r1 * f0
        r0, r1, r2 = point[i, 0] - out_xpos[0], point[i, 1] - out_xpos[1], point[i, 2] - out_xpos[2]
        tout0 += r1 * f2 - r2 * f1
        tout1 += r2 * f0 - r0 * f2
        tout2 += r0 * f1 - r1 * f0
    gx, gy, gz = fx, fy, fz
    if with_hand:
        hx, hy, hz = hand_wrench[0], hand_wrench[1], hand_wrench[2]
        r0 = hand_point[0] - in_xpos[0]
        r1 = hand_point[1] - in_xpos[1]
        r2 = hand_point[2] - in_xpos[2]
        gx += hx
        gy += hy
        gz += hz
        tin0 += hand_wrench[3] + (r1 * hz - r2 * hy)
        tin1 += hand_wrench[4] + (r2 * hx - r0 * hz)
        tin2 += hand_wrench[5] + (r0 * hy - r1 * hx)
    # Rᵀ v: the sensor frame's axes are the matrix columns
    for c in range(3):
        wrenches[c] = in_xmat[c] * gx + in_xmat[3 + c] * gy + in_xmat[6 + c] * gz
        wrenches[3 + c] = in_xmat[c] * tin0 + in_xmat[3 + c] * tin1 + in_xmat[6 + c] * tin2
        wrenches[6 + c] = out_xmat[c] * fx + out_xmat[3 + c] * fy + out_xmat[6 + c] * fz
        wrenches[9 + c] = out_xmat[c] * tout0 + out_xmat[3 + c] * tout1 + out_xmat[6 + c] * tout2
    wrenches[12] = fx
    wrenches[13] = fy
    wrenches[14] = fz
    code = state_code(qpos, qvel, warning_number, instability, q_lo, q_hi, pad_floor)
    for i in range(12):
        reading[i] = wrenches[i] + noise[i] * sigma[i] if noisy else wrenches[i]
    return code, count


def _strided(shape: tuple[int, ...], dtype: type, fill: float = 0) -> np.ndarray:
    """An array with the layout of an ``MjData`` struct field (non-contiguous)."""
    return np.full((*shape[:-1], 2 * shape[-1]), fill, dtype=dtype)[..., : shape[-1]]


def warm_up() -> float:
    """Compile (or load from numba's cache) the cell's kernels; the seconds it took.

    Called with the argument types the cell passes (``MjData``'s contact and warning
    fields are strided views), so that a run compiles nothing more.
    """
    import time

    tic = time.perf_counter()
    unit = np.array([1.0, 0.0, 0.0, 0.0])
    q = np.zeros(1)
    chain = np.zeros((1, 15))
    chain[0, 3] = chain[0, 9] = 1.0  # identity rotation, hinge about z
    dls_solve(
        q, np.zeros(3), unit.copy(), 1e-4, q - 1.0, q + 1.0, 2, 1e-6, 1e-5, chain,
        np.array([0.1, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0]), np.empty(1),
    )  # fmt: skip
    servo_setpoints(np.zeros(6), np.zeros(6), 0.1, np.ones(6), 0.002, np.empty(6), np.empty((1, 6)))
    # with two or more contacts the fields are strided views, with fewer contiguous (the
    # two contacts of the first call are not the tip's: geom -1); state_code is compiled as
    # a part of this one
    warnings = _strided((8, 1), np.int32)[:, 0]
    for ints, frame, point in (
        (_strided((2, 1), np.int32, -1)[:, 0], _strided((2, 9), float), _strided((2, 3), float)),
        (np.zeros(0, dtype=np.int32), np.zeros((0, 9)), np.zeros((0, 3))),
    ):
        period_readings(
            np.zeros(0), ints, ints, ints, frame, point, 0, np.zeros(3), np.eye(3).ravel(),
            np.zeros(3), np.eye(3).ravel(), np.zeros(6), np.zeros(3), True, np.zeros(7),
            np.zeros(7), warnings, np.zeros(1, dtype=np.int64), -np.ones(6), np.ones(6), -1.0,
            True, np.zeros(12), np.zeros(12), np.empty(15), np.empty(12),
        )  # fmt: skip
    return time.perf_counter() - tic


if __name__ == "__main__":  # ``python -m posedyn_cli.sim.cell_jit``: ``make``'s warm step
    # through the imported module: numba caches the kernels under the module's name, and
    # kernels compiled here as ``__main__`` would not be the ones the cell loads
    from posedyn_cli.sim import cell_jit

    print(f"cell kernels ready in {cell_jit.warm_up():.2f} s")
