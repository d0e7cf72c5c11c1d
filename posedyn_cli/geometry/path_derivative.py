"""Derivatives of sampled paths."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray


def local_velocity(
    t: NDArray[np.float64], positions: NDArray[np.float64], window: float
) -> NDArray[np.float64]:
    """Velocities from a local quadratic least-squares fit over a centred time window.

    The fit at sample ``i`` uses the samples with ``|t_j − t_i| ≤ window / 2`` (at least the
    neighbours, and at least three samples), so it is a Savitzky–Golay derivative that
    also works for uneven sampling; near the ends the window keeps its length and slides
    inwards, and the derivative is that of the fit at ``t_i``.

    Parameters
    ----------
    t : ndarray, shape (N,)
        Strictly increasing times, s (N ≥ 2).
    positions : ndarray, shape (N, D)
        Positions (any unit).
    window : float
        Window length, s.

    Returns
    -------
    ndarray, shape (N, D)
        Velocities, position unit per second.
    """
    t = np.asarray(t, dtype=np.float64)
    x = np.asarray(positions, dtype=np.float64)
    n = len(t)
    if n < 3:
        v = (x[-1] - x[0]) / (t[-1] - t[0])
        return np.tile(v, (n, 1))
    idx = np.arange(n)
    half = 0.5 * window
    # near the ends the window slides inwards instead of shrinking (like savgol's "interp")
    start = np.clip(t - half, t[0], max(t[-1] - window, t[0]))
    stop = np.clip(t + half, min(t[0] + window, t[-1]), t[-1])
    lo = np.minimum(np.searchsorted(t, start, side="left"), np.maximum(idx - 1, 0))
    hi = np.maximum(np.searchsorted(t, stop, side="right"), np.minimum(idx + 2, n))
    short = hi - lo < 3
    hi = np.where(short, np.minimum(lo + 3, n), hi)
    lo = np.where(short, hi - 3, lo)
    reach = int(max((hi - 1 - idx).max(), (idx - lo).max()))
    # time unit of the fit: the window scale keeps the 3x3 systems well conditioned
    scale = max(float(np.median(t[hi - 1] - t[lo])), 1e-12)
    moments = np.zeros((5, n))
    rhs = np.zeros((3, n, x.shape[1]))
    for j in range(-reach, reach + 1):
        k = idx + j
        w = ((k >= lo) & (k < hi)).astype(np.float64)
        k = np.clip(k, 0, n - 1)
        tau = (t[k] - t) / scale
        p = w
        for m in range(5):
            moments[m] += p
            if m < 3:
                rhs[m] += p[:, None] * x[k]
            p = p * tau
    gram = np.moveaxis(moments[[[0, 1, 2], [1, 2, 3], [2, 3, 4]]], -1, 0)
    rhs = np.moveaxis(rhs, 0, 1)
    coef = np.linalg.solve(gram, rhs)
    return np.asarray(coef[:, 1, :] / scale, dtype=np.float64)
