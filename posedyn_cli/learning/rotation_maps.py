"""Orientation maps of the pose DS by the iterative method (paper §2.2, eq. 10, as printed).

The paper fits both orientation maps, ``q_B = g1(x_A) ⊗ q_A`` and ``q_A = g2(x_C)``, "for
both position and orientation with the iterative method" of its ref. [35] (the matching of
h1, :mod:`posedyn_cli.learning.diffeo`). Here an orientation map of the latent position is
a composition of K locally weighted rotations,

    g(x) = exp(k_K(x) u_K) ⊗ … ⊗ exp(k_1(x) u_1),     k_j(x) = exp(−ρ_j² ‖x − c_j‖²),

(``exp`` of a rotation vector ``u_j``, rad), fitted to samples ``(x_i, q*_i)`` as h1 is: start
from the identity; at iteration j take the worst-matched sample i (largest angle of the
error ``e_i = log(q*_i ⊗ g(x_i)⁻¹)``), centre ``c_j = x_i``, rotation ``u_j = β e_i`` and the
width ``ρ_j`` by the same scan and golden-section search of the total squared error, here
its first-order form ``Σ ‖e_i − k_i u_j‖²`` (the error of every sample is recomputed
exactly after each map); halve the step when no width lowers it, stop when nothing does.

Unlike h1 a map of positions to orientations need not be invertible (Φ1 is inverted
through h1 alone, ``q_A = g1(x_A)⁻¹ ⊗ q_B``), so there is no diffeomorphism bound; the
width is bounded by the same expression as h1's, ``ρ_j ‖u_j‖ < rho_fraction · e^{1/2}/√2``
with ``u_j`` in rad and ``x`` in h1's scaled units, which bounds how fast one map turns the
tool along the latent position (at most about 0.9 rad per scaled unit at the default
fraction). Positions are h1's scaled latent positions (physical / h1's ``scale``), so the
step kernel evaluates the maps where it evaluates h1 (:func:`rotation_point`).

Away from the demo's latent line every ``k_j`` decays and g tends to the identity: that is
the printed form's behaviour, where the project's spline g1 and closed-form g2 depend on
the projected line parameter only and are constant across the line.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from posedyn_cli.geometry.quaternion_jit import qmul
from posedyn_cli.learning.diffeo import RHO_V_BOUND, _choose_bump, match_indices
from posedyn_cli.learning.diffeo_jit import njit_cached
from posedyn_cli.learning.pose_ds_step import q_from_rotvec, qconj, rotation_point, rotvec_of
from posedyn_cli.learning.settings import FitSettings

__all__ = ["ORIENTATION_TOLERANCE", "RotationMaps", "fit_rotation_maps"]

#: The fit stops early once every sample's orientation is matched within this angle, rad.
ORIENTATION_TOLERANCE = 1e-5


@njit_cached
def _fit_rotation_kernel(
    src: np.ndarray,
    tgt: np.ndarray,
    n_maps: int,
    beta: float,
    rho_fraction: float,
    n_scan: int,
    n_golden: int,
    bound: float,
    tol2: float,
) -> tuple[np.ndarray, np.ndarray]:
    n = src.shape[0]
    maps = np.zeros((n_maps, 7))
    z = np.zeros((n, 4))
    for i in range(n):
        z[i, 0] = 1.0
    e = np.empty((n, 3))
    d2 = np.empty(n)
    ev = np.empty(n)
    ev_b = np.empty(n)
    zc = np.empty(4)
    tmp = np.empty(4)
    r = np.empty(3)
    a = np.empty(4)
    m = 0
    for _ in range(n_maps):
        worst = 0
        worst_e = -1.0
        for i in range(n):
            qconj(z[i], zc)
            qmul(tgt[i], zc, tmp)
            rotvec_of(tmp, r)
            e[i, 0] = r[0]
            e[i, 1] = r[1]
            e[i, 2] = r[2]
            en = r[0] * r[0] + r[1] * r[1] + r[2] * r[2]
            if en > worst_e:
                worst_e = en
                worst = i
        if worst_e <= tol2:
            break
        c = src[worst].copy()
        b, rho, improved = _choose_bump(
            src, c, e, worst, worst_e, beta, bound, rho_fraction, n_scan, n_golden, d2, ev, ev_b
        )
        if not improved:
            break
        u0 = b * e[worst, 0]
        u1 = b * e[worst, 1]
        u2 = b * e[worst, 2]
        r2 = rho * rho
        for i in range(n):
            x = r2 * d2[i]
            if x < 745.0:
                k = math.exp(-x)
                q_from_rotvec(k * u0, k * u1, k * u2, a)
                qmul(a, z[i], tmp)
                for q in range(4):
                    z[i, q] = tmp[q]
        maps[m, 0] = c[0]
        maps[m, 1] = c[1]
        maps[m, 2] = c[2]
        maps[m, 3] = u0
        maps[m, 4] = u1
        maps[m, 5] = u2
        maps[m, 6] = rho
        m += 1
    return maps[:m].copy(), z


@njit_cached
def _rotation_many(x: np.ndarray, maps: np.ndarray) -> np.ndarray:
    out = np.empty((x.shape[0], 4))
    q = np.empty(4)
    for i in range(x.shape[0]):
        rotation_point(x[i], maps, q)
        for k in range(4):
            out[i, k] = q[k]
    return out


@dataclass(frozen=True)
class RotationMaps:
    """A fitted orientation map of the latent position (see the module docstring).

    Attributes
    ----------
    maps : ndarray, shape (K, 7)
        Per map: centre (3, scaled units), rotation vector (3, rad), ρ (1/scaled units).
    scale : float
        Physical length (m) of one scaled unit (h1's).
    stats : dict
        Fit statistics (time s, angles rad), empty when loaded without them.
    """

    maps: np.ndarray
    scale: float
    stats: dict[str, Any] = field(default_factory=dict, compare=False)

    def __post_init__(self) -> None:
        m = np.asarray(self.maps)
        if m.ndim != 2 or m.shape[1] != 7 or not np.all(np.isfinite(m)):
            raise ValueError("orientation maps must be a finite (K, 7) array")
        if m.shape[0] and not np.all(m[:, 6] > 0.0):
            raise ValueError("orientation maps have a width rho <= 0")
        if not (math.isfinite(self.scale) and self.scale > 0.0):
            raise ValueError(f"orientation maps' scale {self.scale} is not > 0")

    @property
    def n_maps(self) -> int:
        """K, the number of maps."""
        return int(self.maps.shape[0])

    def at(self, x: np.ndarray) -> np.ndarray:
        """``g(x)`` for latent positions ``x`` (m) of shape (3,) or (n, 3): unit quaternions."""
        x = np.asarray(x, dtype=np.float64)
        pts = np.ascontiguousarray(x.reshape(-1, 3) / self.scale)
        q = _rotation_many(pts, np.ascontiguousarray(self.maps, dtype=np.float64))
        return q.reshape(x.shape[:-1] + (4,))


def fit_rotation_maps(
    src: np.ndarray,
    tgt: np.ndarray,
    scale: float,
    settings: FitSettings | None = None,
) -> RotationMaps:
    """Fit ``g`` with ``g(src_i) ≈ tgt_i`` by the iterative method.

    Parameters
    ----------
    src : ndarray, shape (N, 3)
        Latent positions, m.
    tgt : ndarray, shape (N, 4)
        Unit quaternions ``(w, x, y, z)`` to match there.
    scale : float
        Length (m) of the scaled unit the maps work in (h1's ``scale``).
    settings : FitSettings, optional
        K, β, the width bound's fraction, the search effort and the sample thinning, as
        for h1; the early stop is :data:`ORIENTATION_TOLERANCE`.

    Returns
    -------
    RotationMaps
        With ``stats``: ``fit_time`` (s), ``rms_error``/``max_error`` (rad) over every
        sample, ``n_maps``.
    """
    settings = settings or FitSettings()
    src = np.asarray(src, dtype=np.float64)
    tgt = np.asarray(tgt, dtype=np.float64)
    if src.ndim != 2 or src.shape[1] != 3 or tgt.shape != (src.shape[0], 4):
        raise ValueError("src must have shape (N, 3) and tgt (N, 4)")
    if not scale > 0.0:
        raise ValueError(f"scale must be > 0, got {scale}")
    n = src.shape[0]
    used = match_indices(n, settings.max_samples, np.array([0, n - 1], dtype=np.int64))
    t0 = time.perf_counter()
    maps, _ = _fit_rotation_kernel(
        np.ascontiguousarray(src[used] / scale),
        np.ascontiguousarray(tgt[used]),
        settings.n_maps,
        settings.beta,
        settings.rho_fraction,
        settings.n_scan,
        settings.n_golden,
        RHO_V_BOUND,
        ORIENTATION_TOLERANCE**2,
    )
    fit_time = time.perf_counter() - t0
    g = RotationMaps(maps, float(scale))
    q = g.at(src)
    err = 2.0 * np.arccos(np.clip(np.abs(np.sum(q * tgt, axis=1)), 0.0, 1.0))
    stats = {
        "fit_time": fit_time,
        "rms_error": float(np.sqrt(np.mean(err**2))),
        "max_error": float(err.max()),
        "n_maps": g.n_maps,
    }
    return RotationMaps(g.maps, g.scale, stats)
