"""The numba kernel of one online pose-DS step (paper eqs. 8–12), and its quaternion helpers.

Everything here works on plain arrays so that one step is a single compiled call; the
model and planner classes in :mod:`posedyn_cli.learning.pose_ds` own the arrays.

Conventions: quaternions scalar-first ``(w, x, y, z)``; angular velocities in the world
frame ({B} for the physical pose, the latent frame for space A): ``q̇ = ½ ω ⊗ q``. Latent
positions are in the scaled units of ``h1`` (physical length / ``scale``).
"""

from __future__ import annotations

import math

import numpy as np

from posedyn_cli.geometry.quaternion_jit import qmul
from posedyn_cli.learning.diffeo import forward_point, inverse_point
from posedyn_cli.learning.diffeo_jit import njit_cached

#: Layout of the kernel's output vector.
OUT_V = slice(0, 3)
OUT_W = slice(3, 6)
OUT_POS = slice(6, 9)
OUT_QUAT = slice(9, 13)
OUT_INDEX = 13
OUT_XA = slice(14, 17)
OUT_QA = slice(17, 21)
OUT_CAPPED = 21
OUT_SIZE = 22


@njit_cached
def qconj(a: np.ndarray, out: np.ndarray) -> None:
    """Conjugate (inverse of a unit quaternion) into ``out``."""
    out[0] = a[0]
    out[1] = -a[1]
    out[2] = -a[2]
    out[3] = -a[3]


@njit_cached
def q_from_rotvec(r0: float, r1: float, r2: float, out: np.ndarray) -> None:
    """Unit quaternion of the rotation vector ``(r0, r1, r2)`` (rad) into ``out``."""
    th = math.sqrt(r0 * r0 + r1 * r1 + r2 * r2)
    h = 0.5 * th
    f = math.sin(h) / th if th > 1e-12 else 0.5 - th * th / 48.0
    out[0] = math.cos(h)
    out[1] = r0 * f
    out[2] = r1 * f
    out[3] = r2 * f


@njit_cached
def rotvec_of(q: np.ndarray, out: np.ndarray) -> None:
    """Rotation vector (rad) of the shortest rotation equal to ``q`` into ``out`` (3)."""
    s = 1.0 if q[0] >= 0.0 else -1.0
    w = s * q[0]
    n = math.sqrt(q[1] * q[1] + q[2] * q[2] + q[3] * q[3])
    f = 2.0 * math.atan2(n, w) / n if n > 1e-12 else 2.0 / max(w, 1e-12)
    out[0] = s * q[1] * f
    out[1] = s * q[2] * f
    out[2] = s * q[3] * f


@njit_cached
def g1_rotvec(t: float, coef: np.ndarray, out: np.ndarray) -> None:
    """Evaluate the g1 spline (rotation vector, rad) at latent line parameter ``t`` in [0, 1].

    ``coef`` has shape (4, N−1, 3): cubic pieces over the sample index ``(N−1)(1−t)``,
    highest power first (SciPy ``PPoly`` layout, unit breakpoint spacing).
    """
    m = coef.shape[1]
    u = (1.0 - t) * m
    i = int(u)
    if i > m - 1:
        i = m - 1
    if i < 0:
        i = 0
    du = u - i
    for k in range(3):
        out[k] = ((coef[0, i, k] * du + coef[1, i, k]) * du + coef[2, i, k]) * du + coef[3, i, k]


@njit_cached
def rotation_point(x: np.ndarray, maps: np.ndarray, out: np.ndarray) -> None:
    """An iteratively fitted orientation map at one scaled latent point ``x`` (shape 3).

    ``g(x) = exp(k_K(x) u_K) ⊗ … ⊗ exp(k_1(x) u_1)``, ``k_j(x) = exp(−ρ_j² ‖x − c_j‖²)``;
    ``maps`` has one row per map: centre ``c_j`` (3, scaled units), rotation vector ``u_j``
    (3, rad), ``ρ_j`` (:mod:`posedyn_cli.learning.rotation_maps`). Writes the unit
    quaternion to ``out``.
    """
    out[0] = 1.0
    out[1] = 0.0
    out[2] = 0.0
    out[3] = 0.0
    a = np.empty(4)
    tmp = np.empty(4)
    for j in range(maps.shape[0]):
        d0 = x[0] - maps[j, 0]
        d1 = x[1] - maps[j, 1]
        d2 = x[2] - maps[j, 2]
        e = maps[j, 6] * maps[j, 6] * (d0 * d0 + d1 * d1 + d2 * d2)
        if e < 745.0:
            k = math.exp(-e)
            q_from_rotvec(k * maps[j, 3], k * maps[j, 4], k * maps[j, 5], a)
            qmul(a, out, tmp)
            for i in range(4):
                out[i] = tmp[i]


@njit_cached
def step_kernel(
    pos: np.ndarray,
    quat: np.ndarray,
    dt: float,
    centers: np.ndarray,
    vectors: np.ndarray,
    rhos: np.ndarray,
    lam: np.ndarray,
    scale: float,
    x_end: np.ndarray,
    q_end: np.ndarray,
    u_dir: np.ndarray,
    x1_norm: float,
    p_ratio: float,
    v0: float,
    demo_dt: float,
    rot_b1: np.ndarray,
    g1_coef: np.ndarray,
    beta: float,
    gate: float,
    v_max: float,
    w_max: float,
    floor: float,
    out: np.ndarray,
    n_div: float,
    n_pieces: float,
    g_mode: float,
    g1_maps: np.ndarray,
    g2_maps: np.ndarray,
) -> None:
    """One closed-loop DS step from the measured pose (see ``PoseDSPlanner.step``).

    ``lam`` holds the warm starts of the inverse map and is updated in place; the result is
    written to ``out`` (layout ``OUT_*``). ``gate`` is the resume gate ``d0`` in latent
    (scaled) units: the progress along the line is multiplied by ``1 / (1 + (d/d0)⁴)``, ``d``
    the latent off-line distance (0 disables it; see ``PoseDSSettings.resume_gate``).
    ``floor`` bounds the per-period contraction of the latent error from below: no part of
    it shrinks to less than ``floor`` times itself in one step (0: no bound; see
    ``PoseDSPlanner``'s ``max_rate``). ``n_div`` is the count of eq. 12 (N − 1 or N: γ1's
    radius ``x1_norm / n_div``; the speed ``v0`` comes with it), ``n_pieces`` = N − 1 the
    demo index range. ``g_mode`` 0: g1 is the spline ``g1_coef`` over the projected line
    parameter and g2 the closed form ``q_B,1^t``; 1: both are the iteratively fitted maps
    ``g1_maps``/``g2_maps`` of the 3-D latent position (:func:`rotation_point`).
    """
    qa = np.empty(4)
    qb = np.empty(4)
    tmp = np.empty(4)
    tmp2 = np.empty(4)
    g = np.empty(4)
    r = np.empty(3)
    xb = np.empty(3)
    xa = np.empty(3)
    # physical pose -> space B (eq. 8), scaled
    for k in range(3):
        xb[k] = (pos[k] - x_end[k]) / scale
    qconj(q_end, tmp)
    qmul(tmp, quat, qb)
    # B -> A: x_A = h1^-1(x_B), q_A = g1(x_A)^-1 ⊗ q_B
    inverse_point(xb, centers, vectors, rhos, lam, xa)
    s = xa[0] * u_dir[0] + xa[1] * u_dir[1] + xa[2] * u_dir[2]
    t = min(max(s / x1_norm, 0.0), 1.0)
    if g_mode == 0.0:
        g1_rotvec(t, g1_coef, r)
        q_from_rotvec(-r[0], -r[1], -r[2], g)
    else:
        rotation_point(xa, g1_maps, tmp)
        qconj(tmp, g)
    qmul(g, qb, qa)
    # latent position DS: x' = gamma1(x) P x, P = R diag(-1, -a, -a) R^T with R e1 = u
    w0 = xa[0] - s * u_dir[0]
    w1 = xa[1] - s * u_dir[1]
    w2 = xa[2] - s * u_dir[2]
    ww = w0 * w0 + w1 * w1 + w2 * w2
    nx = math.sqrt(s * s + ww)
    # resume gate: return first, then resume (sigma = 1 on the line, -> 0 far off it)
    sigma = 1.0 / (1.0 + (ww / (gate * gate)) ** 2) if gate > 0.0 else 1.0
    if nx >= x1_norm / n_div:
        # gamma1 = v0 / |x|: speed v0 on the line, off-line points return a times faster
        c = v0 / nx * dt
        ratio = max(1.0 - c, 0.0)  # Euler along u: exact constant speed on the line
        ratio_s = max(1.0 - sigma * c, 0.0)
    else:
        ratio = math.exp(-dt / demo_dt)
        ratio_s = math.exp(-sigma * dt / demo_dt)
    # off-line part: ungated, so the return is as fast as without the gate (without the gate
    # it follows the exact path w ∝ s^a of the linear DS)
    wr = ratio**p_ratio
    if floor > 0.0:
        # loop-gain bound: with a delayed arm the DS is a feedback law whose gain must
        # stay inside the loop's phase margin (a gamma1 grows as 1/|x| at the attractor)
        wr = max(wr, floor)
        ratio_s = max(ratio_s, floor)
    s_new = s * ratio_s
    xa_new = np.empty(3)
    xa_new[0] = s_new * u_dir[0] + w0 * wr
    xa_new[1] = s_new * u_dir[1] + w1 * wr
    xa_new[2] = s_new * u_dir[2] + w2 * wr
    t_new = min(max(s_new / x1_norm, 0.0), 1.0)
    # latent orientation DS: error e = q ⊗ g2(x)^-1 decays as exp(beta dt); the feed-forward
    # is exact because the new orientation is built on g2(x_new) (g2(x) = q_B1^t(x)).
    if g_mode == 0.0:
        q_from_rotvec(rot_b1[0] * t, rot_b1[1] * t, rot_b1[2] * t, g)
    else:
        rotation_point(xa, g2_maps, g)
    qconj(g, tmp)
    qmul(qa, tmp, tmp2)
    rotvec_of(tmp2, r)
    f = math.exp(beta * dt)
    q_from_rotvec(r[0] * f, r[1] * f, r[2] * f, tmp)
    if g_mode == 0.0:
        q_from_rotvec(rot_b1[0] * t_new, rot_b1[1] * t_new, rot_b1[2] * t_new, g)
    else:
        rotation_point(xa_new, g2_maps, g)
    qa_new = np.empty(4)
    qmul(tmp, g, qa_new)
    # A -> B -> physical
    xb_new = np.empty(3)
    forward_point(xa_new, centers, vectors, rhos, xb_new)
    if g_mode == 0.0:
        g1_rotvec(t_new, g1_coef, r)
        q_from_rotvec(r[0], r[1], r[2], g)
    else:
        rotation_point(xa_new, g1_maps, g)
    qmul(g, qa_new, tmp)
    q_next = np.empty(4)
    qmul(q_end, tmp, q_next)
    dot = q_next[0] * quat[0] + q_next[1] * quat[1] + q_next[2] * quat[2] + q_next[3] * quat[3]
    if dot < 0.0:
        for k in range(4):
            q_next[k] = -q_next[k]
    capped = 0.0
    vn2 = 0.0
    for k in range(3):
        out[6 + k] = x_end[k] + scale * xb_new[k]
        out[k] = (out[6 + k] - pos[k]) / dt
        vn2 += out[k] * out[k]
    vn = math.sqrt(vn2)
    if vn > v_max:
        capped = 1.0
        for k in range(3):
            out[k] *= v_max / vn
            out[6 + k] = pos[k] + out[k] * dt
    qconj(quat, tmp)
    qmul(q_next, tmp, tmp2)
    rotvec_of(tmp2, r)
    wn = math.sqrt(r[0] * r[0] + r[1] * r[1] + r[2] * r[2]) / dt
    if wn > w_max:
        capped += 2.0
        c = w_max / wn
        q_from_rotvec(r[0] * c, r[1] * c, r[2] * c, tmp)
        qmul(tmp, quat, q_next)
        for k in range(3):
            r[k] *= c
    for k in range(3):
        out[3 + k] = r[k] / dt
    for k in range(4):
        out[9 + k] = q_next[k]
    out[OUT_INDEX] = (1.0 - t) * n_pieces
    for k in range(3):
        out[14 + k] = xa[k] * scale
    for k in range(4):
        out[17 + k] = qa[k]
    out[OUT_CAPPED] = capped


#: Layout of the model constants of :func:`planner_step` (``PoseDSPlanner`` packs them once).
C_X_END = slice(0, 3)
C_Q_END = slice(3, 7)
C_U = slice(7, 10)
C_ROT_B1 = slice(10, 13)
C_SCALE = 13
C_X1_NORM = 14
C_P_RATIO = 15
C_V0 = 16
C_DEMO_DT = 17
C_BETA = 18
C_GATE = 19
C_N_DIV = 20
C_N_PIECES = 21
C_G_MODE = 22
C_SIZE = 23
#: The planner step's output: ``OUT_*`` of :func:`step_kernel`, then the done flag.
OUT_DONE = OUT_SIZE
PLANNER_OUT_SIZE = OUT_SIZE + 1


@njit_cached
def planner_step(
    pos: np.ndarray,
    quat: np.ndarray,
    dt: float,
    floor: float,
    centers: np.ndarray,
    vectors: np.ndarray,
    rhos: np.ndarray,
    lam: np.ndarray,
    g1_coef: np.ndarray,
    consts: np.ndarray,
    v_max: float,
    w_max: float,
    done_tolerance: float,
    done_angle: float,
    g1_maps: np.ndarray,
    g2_maps: np.ndarray,
) -> np.ndarray:
    """:func:`step_kernel` with the model's constants packed (``C_*``), and the done test.

    One call per control period with 16 arguments instead of 28 (numba's dispatch cost
    grows with each); ``g1_maps``/``g2_maps`` are the iterative orientation maps (empty
    (0, 7) arrays for the spline form). Returns a new array (layout ``OUT_*``,
    ``OUT_DONE`` 1.0 when the measured pose is within ``done_tolerance`` (m) and
    ``done_angle`` (rad) of the end pose). The done test is ``PoseDSPlanner``'s: a norm
    and an angle from BLAS dot products, as its numpy form computed them.
    """
    x_end = consts[C_X_END].copy()
    q_end = consts[C_Q_END].copy()
    out = np.empty(PLANNER_OUT_SIZE)
    step_kernel(
        pos,
        quat,
        dt,
        centers,
        vectors,
        rhos,
        lam,
        consts[C_SCALE],
        x_end,
        q_end,
        consts[C_U].copy(),
        consts[C_X1_NORM],
        consts[C_P_RATIO],
        consts[C_V0],
        consts[C_DEMO_DT],
        consts[C_ROT_B1].copy(),
        g1_coef,
        consts[C_BETA],
        consts[C_GATE],
        v_max,
        w_max,
        floor,
        out,
        consts[C_N_DIV],
        consts[C_N_PIECES],
        consts[C_G_MODE],
        g1_maps,
        g2_maps,
    )
    d = np.empty(3)
    for k in range(3):
        d[k] = pos[k] - x_end[k]
    done = 0.0
    if math.sqrt(np.dot(d, d)) < done_tolerance:
        c = min(abs(np.dot(quat, q_end)) / math.sqrt(np.dot(quat, quat)), 1.0)
        if 2.0 * math.acos(c) < done_angle:
            done = 1.0
    out[OUT_DONE] = done
    return out
