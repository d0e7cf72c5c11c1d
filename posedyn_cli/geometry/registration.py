"""Registering a mold to contact points: the pose of {M} in {B} from a recording.

The contact samples of a demonstration lie on the mold's surface. With the mesh given in
{M}, the mold's pose ``T = (R, p)`` (``x_B = R x_M + p``) is found by minimising the
squared distances of the points, mapped into {M} by ``T⁻¹``, to the surface:
point-to-plane Gauss–Newton (ICP with the exact nearest points of
:class:`~posedyn_cli.geometry.mold.MoldSurface`), Cauchy-weighted so that a bounce off the
surface, or the last samples of the approach, do not pull the fit.

A coarse search picks the start: the footprint centred under the points at yaw steps of
30° (or the caller's guess first), each lifted to the points' height; every start is
level (or the caller's pose).

The contact force's direction is evidence of the surface normal where the tool pressed
(:func:`force_evidence`): a still sample's force points along the inward normal, a sliding
sample's lies in the plane of the normal and the motion (friction leans it along the
motion by an unknown amount); each adds its residual against the mesh normal ``n(y)`` at
its nearest point. A press at one spot
pins only the height from its points — any tilt fits a few millimetres of samples — and
its forces pin the tilt; a stroke pins the tilt along its path from the points as well.
Both kinds of residual are weighted by their spread (the points' floored at
:data:`POINT_SD_FLOOR`, a normal's from the force against the sensor's noise
:data:`FORCE_NOISE`, floored at :data:`NORMAL_SD_FLOOR`) and Cauchy-weighted beyond their
thresholds.

Directions the evidence does not constrain (x, y and the yaw on a flat table) stay at the
start: with the rotation increments scaled by the mold's size (so that both kinds of
increment are metres), their eigenvalues of the information matrix are below
:data:`RANK_TOLERANCE` of the largest, and they are reported.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.spatial.transform import Rotation

from posedyn_cli.geometry.mold import MoldSurface
from posedyn_cli.geometry.path_derivative import local_velocity

#: Eigenvalues of the information matrix (rotations scaled by the mold's size) below this
#: share of the largest are directions the evidence leaves free.
RANK_TOLERANCE = 1e-6
#: The least spread assumed of a contact sample's distance to the surface, m: the arm's
#: calibration and compliance and the tip's wear keep it above this whatever the fit says.
POINT_SD_FLOOR = 3e-4
#: The least spread assumed of an observed normal (the force's direction), rad-like units
#: (|Rᵀu − n|), however large the force: the sensor's calibration and mounting.
NORMAL_SD_FLOOR = 0.02
#: Prior spread of the tilt about the (level) start, rad, and of the arm's compliance,
#: m/N, with force evidence: loose, they decide only what the data leaves open.
TILT_PRIOR = 0.03
COMPLIANCE_PRIOR = 2e-5
#: |cos| of the angle between the motion and the force below which the tool slides: a
#: sliding tool's force leans along the motion by atan(mu) plus noise (0.45 for mu = 0.5),
#: an approach or a retreat moves along the force's line (near 1).
SLIDING_LEAN = 0.8
#: The force sensor's noise, N: a force of F gives its direction to about FORCE_NOISE / F.
FORCE_NOISE = 2.0
#: The windows of the tip's velocity (``local_velocity``, a local quadratic fit), s: the
#: motion's direction over 0.1 s, and over 0.5 s whether the tool has settled.
VELOCITY_WINDOW = 0.1
SETTLED_WINDOW = 0.5
#: The noise of the 0.1 s velocity on a UR's encoders (~10 µm a sample), m/s, and the
#: largest friction coefficient assumed.
VELOCITY_NOISE = 1.5e-4
MU_MAX = 0.5
#: Normal residuals beyond this many spreads are down-weighted (Cauchy).
NORMAL_CAUCHY = 3.0
#: Names of the six increments, in the order of the Jacobian's columns.
DOF_NAMES = ("rx", "ry", "rz", "x", "y", "z")


@dataclass(frozen=True)
class Registration:
    """A registered mold pose and how well the points fit.

    Attributes
    ----------
    position : ndarray, shape (3,)
        Origin of {M} in {B}, m.
    rotation : ndarray, shape (3,)
        Rotation vector of {M} in {B}, rad.
    rms, max_abs : float
        RMS and largest absolute distance of the points to the surface, m.
    n_points : int
        Points used.
    unconstrained : tuple of str
        The increments the points do not constrain at all (see :data:`DOF_NAMES`).
    sd_position, sd_rotation : float
        Largest standard deviation of the constrained translations (m) and rotations (rad)
        from the fit's covariance ``rms² (JᵀJ)⁻¹``: how well the points pin the pose.
    iterations : int
        Gauss–Newton iterations of the final refinement.
    compliance : float
        How far the tip sank per newton of contact force, m/N, fitted with the pose when
        the forces were given (0 otherwise).
    """

    position: NDArray[np.float64]
    rotation: NDArray[np.float64]
    rms: float
    max_abs: float
    n_points: int
    unconstrained: tuple[str, ...]
    iterations: int
    sd_position: float = 0.0
    sd_rotation: float = 0.0
    compliance: float = 0.0

    @property
    def matrix(self) -> NDArray[np.float64]:
        """Rotation matrix of {M} in {B}."""
        return Rotation.from_rotvec(self.rotation).as_matrix()


def _residuals(
    mold: MoldSurface, pts_m: NDArray[np.float64]
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    res = mold.nearest(pts_m)
    return res.signed_distance, res.normal, res.closest


def _skew(v: NDArray[np.float64]) -> NDArray[np.float64]:
    """The cross-product matrices ``[v]×`` of the rows of ``v``, shape (N, 3, 3)."""
    out = np.zeros((len(v), 3, 3))
    out[:, 0, 1], out[:, 0, 2] = -v[:, 2], v[:, 1]
    out[:, 1, 0], out[:, 1, 2] = v[:, 2], -v[:, 0]
    out[:, 2, 0], out[:, 2, 1] = -v[:, 1], v[:, 0]
    return out


def _robust_sd(r: NDArray[np.float64], floor: float) -> float:
    return max(1.4826 * float(np.median(np.abs(r))), floor) if r.size else floor


def _information(
    mold: MoldSurface,
    pts: NDArray[np.float64],
    evidence: ForceEvidence | None,
    r_mat: NDArray[np.float64],
    pos: NDArray[np.float64],
    compliance: float,
    offset: float,
    huber: float,
    point_sd: float | None,
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """Information matrix, gradient and point residuals at a pose.

    The parameters are the six increments (:data:`DOF_NAMES`) and, with force evidence,
    the arm's compliance (m/N: the tip sinks by it times the force). ``point_sd`` None:
    the points' robust spread (floored) weights them against the force evidence; a
    number: that spread (the final covariance uses the fit's RMS).
    """
    y = (pts - pos) @ r_mat  # points in {M}
    d, n, _ = _residuals(mold, y)
    e = d - offset
    cols = [np.cross(y, n), n]  # y' = y + ω × y + τ: de/dω = y × n, de/dτ = n
    if evidence is not None:
        e = e + compliance * evidence.magnitude
        cols.append(evidence.magnitude[:, None])
    # Cauchy weights: a sample centimetres off (the approach's last samples read a force
    # already, a bounce) has next to no pull, where a Huber weight would keep pulling
    w = 1.0 / (1.0 + (e / huber) ** 2)
    jac = np.hstack(cols)
    sd_p = _robust_sd(e, POINT_SD_FLOOR) if point_sd is None else point_sd
    h = jac.T @ (w[:, None] * jac) / sd_p**2
    g = jac.T @ (w * e) / sd_p**2
    if evidence is not None:
        h_n, g_n = _force_terms(evidence, r_mat, n)
        h[:3, :3] += h_n
        g[:3] += g_n
    return h, g, e


def _solve(
    h: NDArray[np.float64],
    g: NDArray[np.float64],
    scale: NDArray[np.float64],
    tolerance: float = RANK_TOLERANCE,
) -> tuple[NDArray[np.float64], NDArray[np.bool_], NDArray[np.float64]]:
    """The Gauss–Newton step over the constrained directions, their mask and eigenvectors
    (all in the scaled coordinates ``x * scale``, metres)."""
    hs = h / np.outer(scale, scale)
    evals, evecs = np.linalg.eigh(hs)
    good = evals > tolerance * evals.max()
    step_s = -evecs[:, good] @ ((evecs[:, good].T @ (g / scale)) / evals[good])
    return step_s / scale, good, evecs


def _refine(
    mold: MoldSurface,
    pts: NDArray[np.float64],
    rot: NDArray[np.float64],
    pos: NDArray[np.float64],
    offset: float,
    huber: float,
    iters: int = 50,
    evidence: ForceEvidence | None = None,
    prior_rot: NDArray[np.float64] | None = None,
    compliance: float = 0.0,
) -> tuple[
    NDArray[np.float64],
    NDArray[np.float64],
    NDArray[np.float64],
    tuple[str, ...],
    int,
    NDArray[np.float64],
    float,
]:
    """Gauss–Newton from ``(rot, pos)``; returns pose, residuals, unconstrained, iterations,
    the pose covariance (rotation vector, then position; rad², m²) and the compliance.

    With force evidence the tilt (rx, ry) and the compliance carry priors about the start
    (:data:`TILT_PRIOR`, :data:`COMPLIANCE_PRIOR`) about ``prior_rot`` (default: the start)
    and no yield: where the data cannot tell a slope of
    the surface from the arm yielding under a growing force (a press that drifts), the
    slope goes to the yield and the surface keeps the start's tilt.
    """
    r_mat = Rotation.from_rotvec(rot).as_matrix()
    lo, hi = mold.bounds
    size = max(0.5 * float(np.linalg.norm(hi - lo)), 1e-3)
    scale = np.array([size, size, size, 1.0, 1.0, 1.0])  # rotations as metres at the edge
    prior = np.zeros(6)
    if evidence is not None:
        f_max = max(float(evidence.magnitude.max()), 1.0)
        scale = np.append(scale, f_max)  # the compliance as metres at the largest force
        prior = np.array([TILT_PRIOR**-2, TILT_PRIOR**-2, 0, 0, 0, 0, COMPLIANCE_PRIOR**-2])
    # the increments from the prior's centre: the rotation ``prior_rot`` (default: the
    # start) and no compliance; R = R_prior dRᵀ, so dR = Rᵀ R_prior
    deviation = np.zeros(len(scale))
    if prior_rot is not None:
        centre = Rotation.from_rotvec(prior_rot).as_matrix()
        deviation[:3] = Rotation.from_matrix(r_mat.T @ centre).as_rotvec()
    if len(deviation) > 6:
        deviation[6] = compliance
    unconstrained: tuple[str, ...] = ()
    k = 0
    for k in range(1, iters + 1):  # noqa: B007 (k is returned)
        h, g, _ = _information(mold, pts, evidence, r_mat, pos, compliance, offset, huber, None)
        _, good, evecs = _solve(h, g, scale)
        bad = evecs[:6, ~good]
        unconstrained = tuple(
            DOF_NAMES[i] for i in range(6) if bad.size and np.linalg.norm(bad[i]) > 0.5
        )
        # the priors are weak against the points: only a direction with no information
        # at all (x, y, yaw on a plane) is left out of the step
        tol = 1e-14 if prior.any() else RANK_TOLERANCE
        step, _, _ = _solve(h + np.diag(prior), g + prior * deviation, scale, tol)
        deviation += step
        dr = Rotation.from_rotvec(step[:3]).as_matrix()
        # T⁻¹ ← (dR, τ) ∘ T⁻¹:  y' = dR (Rᵀ(x − p)) + τ  ⇒  R' = R dRᵀ, p' = p − R' τ
        r_mat = r_mat @ dr.T
        pos = pos - r_mat @ step[3:6]
        if len(step) > 6:
            compliance += float(step[6])
        if np.linalg.norm(step[3:6]) < 1e-8 and np.linalg.norm(step[:3]) < 1e-8:
            break
    _, _, e = _information(mold, pts, evidence, r_mat, pos, compliance, offset, huber, 1.0)
    rms = max(float(np.sqrt(np.mean(e**2))), 1e-12)
    # the covariance with the points weighted by the fit's own RMS (no Huber weights):
    # rms² (JᵀJ)⁻¹ when there is no force evidence
    h, _, _ = _information(mold, pts, evidence, r_mat, pos, compliance, offset, np.inf, rms)
    hs = (h + np.diag(prior)) / np.outer(scale, scale)
    evals, evecs = np.linalg.eigh(hs)
    good = evals > (1e-14 if prior.any() else RANK_TOLERANCE) * evals.max()
    cov_s = (evecs[:, good] / evals[good]) @ evecs[:, good].T
    cov = (cov_s / np.outer(scale, scale))[:6, :6]
    rotvec = Rotation.from_matrix(r_mat).as_rotvec()
    return rotvec, pos, e, unconstrained, k, cov, compliance


@dataclass(frozen=True)
class ForceEvidence:
    """What the contact forces say of the surface normal at each contact sample ({B}).

    Attributes
    ----------
    force : ndarray, shape (N, 3)
        Unit direction of the tool's action on the mold; pressing, it points into the
        surface, so a still press gives the outward normal as ``-force``.
    motion : ndarray, shape (N, 3)
        Unit direction of the tool tip's velocity (zero where it stands still).
    sliding : ndarray of bool, shape (N,)
        Samples where the tool slides: friction leans their force along the motion by an
        unknown amount, so only the plane of force and motion is evidence (it holds the
        normal, whatever the friction and however the arm yields into the surface).
    still : ndarray of bool, shape (N,)
        Samples of a tool at rest for a while: their force is along the normal. A sample
        that is neither (the tool starting or stopping, or moving along the force's line
        in contact) gives no evidence of the normal.
    magnitude : ndarray, shape (N,)
        The force's size, N (the arm's yield under it is fitted with the pose).
    speed : ndarray, shape (N,)
        The tip's speed, m/s: a slow slide's motion direction is uncertain by the
        velocity's noise over it, and so is its plane.
    heading : ndarray, shape (N, 3)
        The motion's direction over a longer window (the axis about which a slide's plane
        pins the surface): its noise is nearly independent of ``motion``'s, so it does not
        pull the tilt along the motion.
    """

    force: NDArray[np.float64]
    motion: NDArray[np.float64]
    sliding: NDArray[np.bool_]
    still: NDArray[np.bool_]
    magnitude: NDArray[np.float64]
    speed: NDArray[np.float64]
    heading: NDArray[np.float64]

    def __len__(self) -> int:
        return len(self.force)

    @property
    def on_surface(self) -> NDArray[np.bool_]:
        """Samples resting or sliding on the surface; the others move along the force's
        line (the end of an approach, a retreat, a bounce) and are not on it yet."""
        return self.still | self.sliding

    def subset(self, keep: ArrayLike) -> ForceEvidence:
        """The evidence of the samples ``keep`` (a boolean mask or indices)."""
        k = np.asarray(keep)
        return ForceEvidence(
            self.force[k],
            self.motion[k],
            self.sliding[k],
            self.still[k],
            self.magnitude[k],
            self.speed[k],
            self.heading[k],
        )


def force_evidence(
    forces: ArrayLike,
    velocities: ArrayLike | None = None,
    min_speed: float = 5e-4,
    settled: ArrayLike | None = None,
) -> ForceEvidence:
    """The normal's evidence of contact forces and tip velocities, both in {B}.

    Parameters
    ----------
    forces : array_like, shape (N, 3)
        Contact forces (the tool's action on the mold), N; none may be zero.
    velocities : array_like, shape (N, 3), optional
        Tool-tip velocities, m/s, smooth ones (``local_velocity`` over
        :data:`VELOCITY_WINDOW`); None: all still.
    min_speed : float
        Speed below which the tool counts as at rest, m/s (Coulomb friction acts at any
        speed; 0.5 mm/s is about 3 sd of that velocity's noise on a UR's encoders).
        A moving sample slides when its motion is more than 37° off the force's line
        (:data:`SLIDING_LEAN`).
    settled : array_like, shape (N, 3), optional
        Tip velocities over a longer window (:data:`SETTLED_WINDOW`): a sample is
        still only when its speed is below ``min_speed`` too, so the friction that holds a
        tool that just stopped or is about to move is not taken for a tilt; and a slide's
        plane pins the turn about this direction (:attr:`ForceEvidence.heading`).

    Raises
    ------
    ValueError
        If a force is zero.
    """
    f = np.asarray(forces, dtype=np.float64).reshape(-1, 3)
    norm = np.linalg.norm(f, axis=1)
    if np.any(norm <= 0):
        raise ValueError("a contact force of zero gives no normal")
    fh = f / norm[:, None]
    if velocities is None:
        n = len(fh)
        zero = np.zeros_like(fh)
        return ForceEvidence(fh, zero, np.zeros(n, bool), np.ones(n, bool), norm, np.zeros(n), zero)
    v = np.asarray(velocities, dtype=np.float64).reshape(-1, 3)
    speed = np.linalg.norm(v, axis=1)
    vh = np.where(speed[:, None] > 0, v / np.maximum(speed, 1e-300)[:, None], 0.0)
    lean = np.abs(np.einsum("ij,ij->i", vh, fh))
    sliding = (speed > min_speed) & (lean < SLIDING_LEAN)
    still = speed <= min_speed
    heading = vh
    if settled is not None:
        slow = np.asarray(settled, dtype=np.float64).reshape(-1, 3)
        slow_speed = np.linalg.norm(slow, axis=1)
        still &= slow_speed <= min_speed
        heading = np.where(
            slow_speed[:, None] > 0, slow / np.maximum(slow_speed, 1e-300)[:, None], vh
        )
    return ForceEvidence(fh, vh, sliding, still, norm, speed, heading)


def _force_terms(
    ev: ForceEvidence, r_mat: NDArray[np.float64], n: NDArray[np.float64]
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Information (3×3, rotation) and gradient of the force evidence.

    A still sample: ``r = -Rᵀf − n`` (after the increment ``x' = x + ω × x``, so
    ``dr/dω = [Rᵀf]×``). A sliding one: ``ρ = n · (f × v) / |f × v|`` in {M}, zero when
    the normal lies in the plane of force and motion; ``dρ/dω = (c × n) / |c|`` with
    ``c = f × v`` (a rotation of both turns their cross product), kept along ``v``'s part
    along the surface only.
    """
    f = ev.force @ r_mat
    still = ev.still
    h = np.zeros((3, 3))
    g = np.zeros(3)
    sizes = np.zeros(len(f))
    parts = []
    if still.any():
        u = -f[still]
        r = u - n[still]
        jr = -_skew(u)
        parts.append((r, jr, still))
    if ev.sliding.any():
        m = ev.motion[ev.sliding] @ r_mat
        c = np.cross(f[ev.sliding], m)
        cn = np.maximum(np.linalg.norm(c, axis=1), 1e-12)
        rho = np.einsum("ij,ij->i", n[ev.sliding], c) / cn
        jrow = np.cross(c, n[ev.sliding]) / cn[:, None]
        # the plane pins the turn about the motion only; the rest of the row is the noise
        # of the measured motion, which would pull the tilt along it towards -atan(mu)
        ns = n[ev.sliding]
        hd = ev.heading[ev.sliding] @ r_mat
        mt = hd - np.einsum("ij,ij->i", hd, ns)[:, None] * ns  # the heading along the surface
        mt /= np.maximum(np.linalg.norm(mt, axis=1), 1e-12)[:, None]
        jrow = np.einsum("ij,ij->i", jrow, mt)[:, None] * mt
        parts.append((rho[:, None], jrow[:, None, :], ev.sliding))
    for r, _, mask in parts:
        sizes[mask] = np.linalg.norm(r, axis=1)
    used = still | ev.sliding
    if not used.any():
        return h, g
    # a sample's direction is as good as its force is large against the sensor's noise; a
    # slide's plane also as its motion is fast against the velocity's noise (friction up
    # to MU_MAX turns the plane with the motion's direction)
    sd = np.hypot(NORMAL_SD_FLOOR, FORCE_NOISE / ev.magnitude)
    slow = MU_MAX * VELOCITY_NOISE / np.maximum(ev.speed, 1e-12)
    sd = np.where(ev.sliding, np.hypot(sd, slow), sd)
    z = sizes / sd
    k = max(1.4826 * float(np.median(z[used])), 1.0)  # the spread the residuals show
    w = 1.0 / (1.0 + (z / (NORMAL_CAUCHY * k)) ** 2) / (k * sd) ** 2
    for r, jr, mask in parts:
        wm = w[mask]
        h += np.einsum("n,nki,nkj->ij", wm, jr, jr)
        g += np.einsum("n,nki,nk->i", wm, jr, r)
    return h, g


def path_evidence(
    t: ArrayLike, positions: ArrayLike, forces: ArrayLike, contact: ArrayLike | None = None
) -> ForceEvidence:
    """:func:`force_evidence` of a recorded path: its velocities over
    :data:`VELOCITY_WINDOW` and :data:`SETTLED_WINDOW`.

    Parameters
    ----------
    t : array_like, shape (N,)
        Sample times, s, increasing.
    positions : array_like, shape (N, 3)
        Tool-tip positions in {B}, m.
    forces : array_like, shape (N, 3)
        Contact forces (the tool's action on the mold) in {B}, N.
    contact : array_like of bool, shape (N,), optional
        The samples to keep (default: all); the velocities use the whole path.
    """
    p = np.asarray(positions, dtype=np.float64).reshape(-1, 3)
    keep = np.ones(len(p), bool) if contact is None else np.asarray(contact, bool)
    ts = np.asarray(t, dtype=np.float64).reshape(-1)
    v = local_velocity(ts, p, VELOCITY_WINDOW)
    settled = local_velocity(ts, p, SETTLED_WINDOW)
    f = np.asarray(forces, dtype=np.float64).reshape(-1, 3)
    return force_evidence(f[keep], v[keep], settled=settled[keep])


def register_mold(
    mold: MoldSurface,
    points: ArrayLike,
    guess: ArrayLike | None = None,
    offset: float = 0.0,
    huber: float = 1e-3,
    evidence: ForceEvidence | None = None,
) -> Registration:
    """Estimate the pose of the mold (mesh in {M}) from contact points in {B}.

    Parameters
    ----------
    mold : MoldSurface
        The mesh, placed at the identity (``position`` zero).
    points : array_like, shape (N, 3)
        Contact points (the tool tip in contact) in {B}, m.
    guess : array_like, optional
        ``x, y, z[, yaw]`` (m, rad): a start tried first; the coarse search still runs.
    offset : float
        Height of the points above the surface along its normal, m (0: the TCP is at the
        contact point; a ball tip's centre: its radius).
    huber : float
        Residual beyond which a point's weight falls off (Cauchy: ``1 / (1 + (e/huber)²)``),
        m.
    evidence : ForceEvidence, optional
        The contact forces' evidence of the normal at each point (:func:`force_evidence`);
        None: the points alone.
    """
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    obs = evidence
    if obs is not None and len(obs) != len(pts):
        raise ValueError(f"force evidence of {len(obs)} samples for {len(pts)} points")
    lo, hi = mold.bounds
    centre_m = 0.5 * (lo + hi)
    centroid = pts.mean(axis=0)
    starts: list[tuple[float, NDArray[np.float64]]] = []
    if guess is not None:
        g = np.asarray(guess, dtype=np.float64)
        starts.append((float(g[3]) if len(g) > 3 else 0.0, g[:3].copy()))
    for yaw in np.deg2rad(np.arange(0.0, 360.0, 30.0)):
        r = Rotation.from_rotvec([0.0, 0.0, yaw]).as_matrix()
        p = centroid - r @ centre_m
        starts.append((float(yaw), p))
    best = None
    for yaw, p in starts:
        r = Rotation.from_rotvec([0.0, 0.0, yaw]).as_matrix()
        y = (pts - p) @ r
        h = mold.height_at(y[:, :2])
        ok = np.isfinite(h)
        if ok.mean() < 0.5:
            continue
        # lift the mold so that the points sit on it (median: robust to bounces)
        p = p + r @ np.array([0.0, 0.0, float(np.median(y[ok, 2] - h[ok])) - offset])
        start_rot = np.array([0.0, 0.0, yaw])
        rot, pos, e, _, _, _, comp = _refine(
            mold, pts, start_rot, p, offset, huber, iters=8, evidence=obs
        )
        score = float(np.sqrt(np.mean(e**2)))
        # a start must be clearly better to replace an earlier one (a flat table ties)
        if best is None or score < 0.9 * best[0] - 1e-6:
            best = (score, rot, pos, start_rot, comp)
    start_rot, comp = np.zeros(3), 0.0
    if best is None:
        rot, pos = np.zeros(3), centroid - centre_m
    else:
        _, rot, pos, start_rot, comp = best
    rot, pos, e, unc, it, cov, compliance = _refine(
        mold, pts, rot, pos, offset, huber, evidence=obs, prior_rot=start_rot, compliance=comp
    )
    rms = float(np.sqrt(np.mean(e**2)))
    sd = np.sqrt(np.maximum(np.diag(cov), 0.0))
    return Registration(
        position=pos,
        rotation=rot,
        rms=rms,
        max_abs=float(np.abs(e).max()),
        n_points=len(pts),
        unconstrained=unc,
        iterations=it,
        sd_position=float(sd[3:].max()),
        sd_rotation=float(sd[:3].max()),
        compliance=compliance,
    )
