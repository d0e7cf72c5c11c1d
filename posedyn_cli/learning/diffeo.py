"""Iterative diffeomorphic matching (Perrin & Schlehuber-Caissier, Syst. Control Lett. 96, 2016).

A diffeomorphism ``h`` of R^3 is built as a composition of K locally weighted translations

    ψ_j(x) = x + exp(−ρ_j² ‖x − c_j‖²) v_j,        h = ψ_K ∘ … ∘ ψ_1,

that carries source points ``src_i`` (here the latent line of space A) onto target points
``tgt_i`` (the demonstration in space B). Iteration j takes the worst-matched sample i as
centre ``c_j = z_i`` (its current image), the step ``v_j = β (tgt_i − z_i)`` and the width
``ρ_j`` by a bounded 1-D search minimising the total squared matching error: a log-spaced
scan of ρ followed by a golden-section search in log ρ around the best scan point (the scan
avoids the local minima a plain golden search falls into). When no admissible ρ lowers the
total error — the bound makes a long step's bump so wide that it drags dense, well-matched
neighbours along — the step is halved (a shorter v admits a narrower bump) up to 16 times;
the fit stops when even that fails. Without this the fit stalls: LASA GShape demo 1 stayed
at 6.1 mm RMS with 150 maps (5.4 mm with 1000; the C++ reference 6.8 mm), with it 0.06 mm.

Each ψ_j is a diffeomorphism iff ``ρ_j ‖v_j‖ < e^{1/2}/√2`` (then ``det Dψ_j > 0``
everywhere); the search is bounded by ``rho_fraction`` times that bound and the bound is
asserted for every map, including the pinning maps. Two pinning maps are appended: one
that makes ``h(src_0) = tgt_0`` (the start point sits at the edge of the data, where a
small residual would become a latent offset that never decays) and a final one that makes
``h(src_last) = tgt_last`` exactly — for the pose DS that is the origin, ``h(0) = 0``.

Points are scaled to unit size (divided by ``scale``, the largest norm of the source and
target points) before fitting; :class:`Diffeomorphism` applies the scale on the way in and
out, so all its public methods take and return physical units (m).

The hot loops are numba-compiled with ``cache=True`` (see :mod:`posedyn_cli.learning.diffeo_jit`).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from posedyn_cli.learning.diffeo_jit import njit_cached
from posedyn_cli.learning.settings import FitSettings

__all__ = [
    "RHO_V_BOUND",
    "Diffeomorphism",
    "DiffeomorphismBoundError",
    "FitSettings",
    "check_bound",
    "fit_diffeomorphism",
    "forward_point",
    "inverse_point",
    "jacobian_point",
    "match_indices",
]

#: The diffeomorphism bound on ``ρ‖v‖`` (Perrin & Schlehuber-Caissier, 2016).
RHO_V_BOUND = math.exp(0.5) / math.sqrt(2.0)


@njit_cached
def _objective(rho: float, d2: np.ndarray, ev: np.ndarray, vn2: float) -> float:
    # Σ‖e_i − k_i v‖² − Σ‖e_i‖² = Σ k_i (k_i ‖v‖² − 2 e_i·v)
    r2 = rho * rho
    acc = 0.0
    for i in range(d2.shape[0]):
        a = r2 * d2[i]
        if a < 700.0:
            k = math.exp(-a)
            acc += k * (k * vn2 - 2.0 * ev[i])
    return acc


@njit_cached
def _search_rho(
    d2: np.ndarray, ev: np.ndarray, vn2: float, rho_max: float, n_scan: int, n_golden: int
) -> tuple[float, float]:
    lo = math.log(rho_max) - math.log(1e4)
    hi = math.log(rho_max)
    step = (hi - lo) / (n_scan - 1)
    best = 0
    best_f = np.inf
    for s in range(n_scan):
        f = _objective(math.exp(lo + s * step), d2, ev, vn2)
        if f < best_f:
            best_f = f
            best = s
    a = lo + max(best - 1, 0) * step
    b = lo + min(best + 1, n_scan - 1) * step
    g = (math.sqrt(5.0) - 1.0) / 2.0
    x1 = b - g * (b - a)
    x2 = a + g * (b - a)
    f1 = _objective(math.exp(x1), d2, ev, vn2)
    f2 = _objective(math.exp(x2), d2, ev, vn2)
    for _ in range(n_golden):
        if f1 < f2:
            b = x2
            x2 = x1
            f2 = f1
            x1 = b - g * (b - a)
            f1 = _objective(math.exp(x1), d2, ev, vn2)
        else:
            a = x1
            x1 = x2
            f1 = f2
            x2 = a + g * (b - a)
            f2 = _objective(math.exp(x2), d2, ev, vn2)
    x_best = x1 if f1 < f2 else x2
    f_best = min(f1, f2)
    if best_f < f_best:
        x_best = lo + best * step
        f_best = best_f
    return min(math.exp(x_best), rho_max), f_best


@njit_cached
def _apply_map(z: np.ndarray, c: np.ndarray, v: np.ndarray, rho: float) -> None:
    r2 = rho * rho
    for i in range(z.shape[0]):
        d0 = z[i, 0] - c[0]
        d1 = z[i, 1] - c[1]
        d2 = z[i, 2] - c[2]
        a = r2 * (d0 * d0 + d1 * d1 + d2 * d2)
        if a < 700.0:
            k = math.exp(-a)
            z[i, 0] += k * v[0]
            z[i, 1] += k * v[1]
            z[i, 2] += k * v[2]


@njit_cached
def _choose_bump(
    points: np.ndarray,
    c: np.ndarray,
    e: np.ndarray,
    worst: int,
    worst_e: float,
    beta: float,
    bound: float,
    rho_fraction: float,
    n_scan: int,
    n_golden: int,
    d2: np.ndarray,
    ev: np.ndarray,
    ev_b: np.ndarray,
) -> tuple[float, float, bool]:
    """The step factor ``b`` and width ``rho`` of one greedy map centred at ``c`` that moves
    the worst-matched sample by ``b e[worst]``, and whether any lowers the total error.

    Fills ``d2`` (squared distances of ``points`` to ``c``) and ``ev`` (each error's dot
    product with the worst one). When no admissible width lowers the total error (the bound
    forces a bump wide enough to drag dense, well-matched neighbours along), the step is
    halved: a shorter step admits a narrower bump. Shared by the position maps here and the
    orientation maps of :mod:`posedyn_cli.learning.rotation_maps`.
    """
    n = points.shape[0]
    for i in range(n):
        q0 = points[i, 0] - c[0]
        q1 = points[i, 1] - c[1]
        q2 = points[i, 2] - c[2]
        d2[i] = q0 * q0 + q1 * q1 + q2 * q2
        ev[i] = e[i, 0] * e[worst, 0] + e[i, 1] * e[worst, 1] + e[i, 2] * e[worst, 2]
    b = beta
    rho = 0.0
    for _ in range(16):
        vn2 = b * b * worst_e
        rho_max = rho_fraction * bound / math.sqrt(vn2)
        for i in range(n):
            ev_b[i] = b * ev[i]
        rho, f_best = _search_rho(d2, ev_b, vn2, rho_max, n_scan, n_golden)
        if f_best < 0.0:
            return b, rho, True
        b *= 0.5
    return b, rho, False


@njit_cached
def _fit_kernel(
    src: np.ndarray,
    tgt: np.ndarray,
    n_maps: int,
    beta: float,
    rho_fraction: float,
    n_scan: int,
    n_golden: int,
    pin: np.ndarray,
    bound: float,
    tol2: float,
):
    n = src.shape[0]
    n_total = n_maps + pin.shape[0]
    centers = np.zeros((n_total, 3))
    vectors = np.zeros((n_total, 3))
    rhos = np.zeros(n_total)
    z = src.copy()
    d2 = np.empty(n)
    ev = np.empty(n)
    ev_b = np.empty(n)
    e = np.empty((n, 3))
    m = 0
    for _ in range(n_maps):
        worst = 0
        worst_e = -1.0
        for i in range(n):
            e0 = tgt[i, 0] - z[i, 0]
            e1 = tgt[i, 1] - z[i, 1]
            e2 = tgt[i, 2] - z[i, 2]
            e[i, 0] = e0
            e[i, 1] = e1
            e[i, 2] = e2
            en = e0 * e0 + e1 * e1 + e2 * e2
            if en > worst_e:
                worst_e = en
                worst = i
        if worst_e <= tol2:
            break
        c = z[worst].copy()
        # v = b (y - z), b = beta halved until some width helps; stop when nothing helps
        b, rho, improved = _choose_bump(
            z, c, e, worst, worst_e, beta, bound, rho_fraction, n_scan, n_golden, d2, ev, ev_b
        )
        if not improved:
            break
        v = b * e[worst]
        _apply_map(z, c, v, rho)
        centers[m] = c
        vectors[m] = v
        rhos[m] = rho
        m += 1
    for p in range(pin.shape[0]):
        i = pin[p]
        v = tgt[i] - z[i]
        vn = math.sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2])
        if vn == 0.0:
            continue
        c = z[i].copy()
        rho = rho_fraction * bound / vn
        _apply_map(z, c, v, rho)
        z[i] = tgt[i]  # exact: k = 1 at the centre, up to one rounding
        centers[m] = c
        vectors[m] = v
        rhos[m] = rho
        m += 1
    return centers[:m], vectors[:m], rhos[:m], z


@njit_cached
def forward_point(
    x: np.ndarray, centers: np.ndarray, vectors: np.ndarray, rhos: np.ndarray, out: np.ndarray
) -> None:
    """Apply the maps in order to one scaled point ``x`` (shape 3), writing ``out``."""
    y0 = x[0]
    y1 = x[1]
    y2 = x[2]
    for j in range(rhos.shape[0]):
        d0 = y0 - centers[j, 0]
        d1 = y1 - centers[j, 1]
        d2 = y2 - centers[j, 2]
        a = rhos[j] * rhos[j] * (d0 * d0 + d1 * d1 + d2 * d2)
        if a < 745.0:
            k = math.exp(-a)
            y0 += k * vectors[j, 0]
            y1 += k * vectors[j, 1]
            y2 += k * vectors[j, 2]
    out[0] = y0
    out[1] = y1
    out[2] = y2


@njit_cached
def jacobian_point(
    x: np.ndarray, centers: np.ndarray, vectors: np.ndarray, rhos: np.ndarray, jac: np.ndarray
) -> None:
    """Jacobian of the composition at one scaled point (chain rule), written to ``jac`` (3×3)."""
    y = x.copy()
    for r in range(3):
        for s in range(3):
            jac[r, s] = 1.0 if r == s else 0.0
    g = np.empty(3)
    tmp = np.empty((3, 3))
    for j in range(rhos.shape[0]):
        r2 = rhos[j] * rhos[j]
        d = y - centers[j]
        a = r2 * (d[0] * d[0] + d[1] * d[1] + d[2] * d[2])
        if a >= 745.0:
            continue
        k = math.exp(-a)
        for s in range(3):
            g[s] = -2.0 * r2 * k * d[s]
        # J_j = I + v gᵀ ; jac <- J_j @ jac
        for r in range(3):
            for s in range(3):
                tmp[r, s] = jac[r, s] + vectors[j, r] * (
                    g[0] * jac[0, s] + g[1] * jac[1, s] + g[2] * jac[2, s]
                )
        for r in range(3):
            for s in range(3):
                jac[r, s] = tmp[r, s]
        for s in range(3):
            y[s] += k * vectors[j, s]


@njit_cached
def inverse_point(
    y: np.ndarray,
    centers: np.ndarray,
    vectors: np.ndarray,
    rhos: np.ndarray,
    lam: np.ndarray,
    out: np.ndarray,
) -> int:
    """Invert the composition at one scaled point, maps in reverse order.

    Each map is the scalar equation ``λ = exp(−ρ²‖y − λ v − c‖²)`` on [0, 1] (then
    ``x = y − λ v``), solved by Newton safeguarded by bisection, warm-started from ``lam[j]``
    (updated in place). Returns the total number of Newton iterations.
    """
    x0 = y[0]
    x1 = y[1]
    x2 = y[2]
    iters = 0
    for j in range(rhos.shape[0] - 1, -1, -1):
        r2 = rhos[j] * rhos[j]
        a0 = x0 - centers[j, 0]
        a1 = x1 - centers[j, 1]
        a2 = x2 - centers[j, 2]
        v0 = vectors[j, 0]
        v1 = vectors[j, 1]
        v2 = vectors[j, 2]
        aa = a0 * a0 + a1 * a1 + a2 * a2
        av = a0 * v0 + a1 * v1 + a2 * v2
        vv = v0 * v0 + v1 * v1 + v2 * v2
        # ‖a − λv‖ ≥ ‖a‖ − ‖v‖ for λ in [0, 1]: far from the bump the solution is λ = 0
        gap = math.sqrt(aa) - math.sqrt(vv)
        if gap > 0.0 and r2 * gap * gap > 745.0:
            lam[j] = 0.0
            continue
        lo = 0.0
        hi = 1.0
        t = min(max(lam[j], 0.0), 1.0)
        for _ in range(60):
            iters += 1
            g = aa - 2.0 * t * av + t * t * vv
            k = math.exp(-r2 * g)
            f = t - k
            if f == 0.0:
                break
            if f < 0.0:
                lo = t
            else:
                hi = t
            df = 1.0 + r2 * k * (2.0 * t * vv - 2.0 * av)
            tn = t - f / df
            if tn <= lo or tn >= hi:
                tn = 0.5 * (lo + hi)
            if abs(tn - t) < 1e-15:
                t = tn
                break
            t = tn
        lam[j] = t
        x0 -= t * v0
        x1 -= t * v1
        x2 -= t * v2
    out[0] = x0
    out[1] = x1
    out[2] = x2
    return iters


@njit_cached
def _forward_many(x, centers, vectors, rhos):
    out = np.empty_like(x)
    for i in range(x.shape[0]):
        forward_point(x[i], centers, vectors, rhos, out[i])
    return out


@njit_cached
def _inverse_many(y, centers, vectors, rhos):
    out = np.empty_like(y)
    lam = np.zeros(rhos.shape[0])
    for i in range(y.shape[0]):
        inverse_point(y[i], centers, vectors, rhos, lam, out[i])
    return out


@njit_cached
def _jacobian_many(x, centers, vectors, rhos):
    out = np.empty((x.shape[0], 3, 3))
    for i in range(x.shape[0]):
        jacobian_point(x[i], centers, vectors, rhos, out[i])
    return out


@dataclass(frozen=True)
class Diffeomorphism:
    """A fitted composition of locally weighted translations, in physical units.

    Attributes
    ----------
    centers : ndarray, shape (K, 3)
        Map centres ``c_j`` in scaled units.
    vectors : ndarray, shape (K, 3)
        Translations ``v_j`` in scaled units.
    rhos : ndarray, shape (K,)
        Inverse widths ``ρ_j`` in 1/scaled units.
    scale : float
        Physical length (m) of one scaled unit.
    stats : dict
        Fit statistics (time, residuals in m), empty when loaded without them.
    """

    centers: np.ndarray
    vectors: np.ndarray
    rhos: np.ndarray
    scale: float
    stats: dict[str, Any] = field(default_factory=dict, compare=False)

    def __post_init__(self) -> None:
        check_bound(self.vectors, self.rhos)

    @property
    def n_maps(self) -> int:
        """Total number of maps (iterative plus pinning)."""
        return int(self.rhos.shape[0])

    def forward(self, x: np.ndarray) -> np.ndarray:
        """``h(x)`` for points ``x`` of shape (3,) or (n, 3), m."""
        x = np.asarray(x, dtype=np.float64)
        pts = np.ascontiguousarray(x.reshape(-1, 3) / self.scale)
        y = _forward_many(pts, self.centers, self.vectors, self.rhos) * self.scale
        return y.reshape(x.shape)

    def inverse(self, y: np.ndarray) -> np.ndarray:
        """``h⁻¹(y)`` for points of shape (3,) or (n, 3), m (each point warm-starts the next)."""
        y = np.asarray(y, dtype=np.float64)
        pts = np.ascontiguousarray(y.reshape(-1, 3) / self.scale)
        x = _inverse_many(pts, self.centers, self.vectors, self.rhos) * self.scale
        return x.reshape(y.shape)

    def jacobian(self, x: np.ndarray) -> np.ndarray:
        """``Dh(x)`` (dimensionless), shape (3, 3) or (n, 3, 3)."""
        x = np.asarray(x, dtype=np.float64)
        pts = np.ascontiguousarray(x.reshape(-1, 3) / self.scale)
        jac = _jacobian_many(pts, self.centers, self.vectors, self.rhos)
        return jac.reshape(x.shape[:-1] + (3, 3))

    def to_arrays(self, prefix: str = "h1_") -> dict[str, np.ndarray]:
        """Arrays for a model file."""
        return {
            f"{prefix}centers": self.centers,
            f"{prefix}vectors": self.vectors,
            f"{prefix}rhos": self.rhos,
            f"{prefix}scale": np.array(self.scale),
        }

    @classmethod
    def from_arrays(cls, arrays: dict[str, np.ndarray], prefix: str = "h1_") -> Diffeomorphism:
        """Rebuild from model-file arrays (checks shapes and the bound)."""
        centers = np.ascontiguousarray(arrays[f"{prefix}centers"], dtype=np.float64)
        vectors = np.ascontiguousarray(arrays[f"{prefix}vectors"], dtype=np.float64)
        rhos = np.ascontiguousarray(arrays[f"{prefix}rhos"], dtype=np.float64)
        scale = float(arrays[f"{prefix}scale"])
        k = rhos.shape[0]
        if centers.shape != (k, 3) or vectors.shape != (k, 3) or not scale > 0.0:
            raise ValueError("inconsistent diffeomorphism arrays")
        return cls(centers, vectors, rhos, scale)


class DiffeomorphismBoundError(ValueError):
    """The maps break ``ρ_j ‖v_j‖ < e^{1/2}/√2`` (or are not finite): h is not invertible."""


def check_bound(vectors: np.ndarray, rhos: np.ndarray) -> None:
    """Check ``ρ_j ‖v_j‖ < e^{1/2}/√2`` for every map (each ψ_j is then a diffeomorphism).

    A real check, not an ``assert`` (which ``python -O`` skips): a model file edited to
    break the bound is refused when it is loaded.

    Raises
    ------
    DiffeomorphismBoundError
        If a product is not finite or not below the bound, or ``ρ_j`` is not positive.
    """
    rhos = np.asarray(rhos, dtype=np.float64)
    with np.errstate(over="ignore", invalid="ignore"):  # an overflow is inf: refused below
        prod = rhos * np.linalg.norm(np.asarray(vectors, dtype=np.float64), axis=1)
    if not (np.all(np.isfinite(prod)) and np.all(prod < RHO_V_BOUND) and np.all(rhos > 0)):
        worst = float(np.max(np.where(np.isfinite(prod), prod, np.inf))) if prod.size else 0.0
        raise DiffeomorphismBoundError(
            f"diffeomorphism bound violated: max rho*|v| = {worst:.6g} (bound "
            f"{RHO_V_BOUND:.6g}) or rho <= 0"
        )


def match_indices(n: int, max_samples: int, keep: np.ndarray) -> np.ndarray:
    """The samples the matching uses: all ``n`` if ``n <= max_samples``, else about
    ``max_samples`` evenly spaced in index plus the ``keep`` (pinned) ones, sorted.

    Dense samples of a smooth curve add terms of nearly the same value to the matching's
    total error (a finer sum of the same integral), so thinning a 500 Hz recording to
    ``max_samples`` leaves the fit nearly unchanged while its cost, linear in the number
    of samples, drops by the same factor.
    """
    if n <= max_samples:
        return np.arange(n, dtype=np.int64)
    grid = np.round(np.linspace(0.0, n - 1.0, max_samples)).astype(np.int64)
    return np.union1d(grid, np.asarray(keep, dtype=np.int64))


def fit_diffeomorphism(
    src: np.ndarray,
    tgt: np.ndarray,
    settings: FitSettings | None = None,
    pin: tuple[int, ...] = (0, -1),
) -> Diffeomorphism:
    """Fit ``h`` with ``h(src_i) ≈ tgt_i`` by the iterative method.

    Beyond ``settings.max_samples`` samples the maps are fitted on a thinned set
    (:func:`match_indices`); the errors in ``stats`` are over every sample.

    Parameters
    ----------
    src, tgt : ndarray, shape (N, 3)
        Source and target points, m (any frame, the same for both).
    settings : FitSettings, optional
        K, β, the ρ bound fraction and the search effort.
    pin : tuple of int
        Samples matched exactly by one extra map each, in this order (default: first, then
        last; the last map is exact).

    Returns
    -------
    Diffeomorphism
        With ``stats``: ``fit_time`` (s), ``rms_error``/``max_error`` (m) over the samples,
        ``pin_errors`` (m), ``n_maps``, ``matched_samples`` (samples the maps were fitted
        on).
    """
    settings = settings or FitSettings()
    src = np.asarray(src, dtype=np.float64)
    tgt = np.asarray(tgt, dtype=np.float64)
    if src.shape != tgt.shape or src.ndim != 2 or src.shape[1] != 3:
        raise ValueError("src and tgt must both have shape (N, 3)")
    n = src.shape[0]
    scale = float(max(np.linalg.norm(src, axis=1).max(), np.linalg.norm(tgt, axis=1).max()))
    if not scale > 0.0:
        raise ValueError("points are all at the origin")
    pin_idx = np.array([p % n for p in pin], dtype=np.int64)
    used = match_indices(n, settings.max_samples, pin_idx)
    t0 = time.perf_counter()
    centers, vectors, rhos, z = _fit_kernel(
        np.ascontiguousarray(src[used] / scale),
        np.ascontiguousarray(tgt[used] / scale),
        settings.n_maps,
        settings.beta,
        settings.rho_fraction,
        settings.n_scan,
        settings.n_golden,
        np.searchsorted(used, pin_idx).astype(np.int64),
        RHO_V_BOUND,
        (settings.tolerance / scale) ** 2,
    )
    fit_time = time.perf_counter() - t0
    check_bound(vectors, rhos)
    h = Diffeomorphism(centers.copy(), vectors.copy(), rhos.copy(), scale)
    err = np.linalg.norm(h.forward(src) - tgt, axis=1)
    stats = {
        "fit_time": fit_time,
        "rms_error": float(np.sqrt(np.mean(err**2))),
        "max_error": float(err.max()),
        "pin_errors": [float(err[i]) for i in pin_idx],
        "n_maps": h.n_maps,
        "scale": scale,
        "matched_samples": int(used.shape[0]),
    }
    return Diffeomorphism(h.centers, h.vectors, h.rhos, scale, stats)
