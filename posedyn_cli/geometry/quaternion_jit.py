"""Compiled quaternion helpers shared by the numba kernels (the DS step, the cell).

Quaternions scalar-first ``(w, x, y, z)``, Hamilton product, as in
:mod:`posedyn_cli.geometry.quaternion` (whose functions are the numpy forms).
"""

from __future__ import annotations

import numpy as np

from posedyn_cli.jit import njit_cached


@njit_cached
def qmul(a: np.ndarray, b: np.ndarray, out: np.ndarray) -> None:
    """Hamilton product ``a ⊗ b`` into ``out``."""
    w = a[0] * b[0] - a[1] * b[1] - a[2] * b[2] - a[3] * b[3]
    x = a[0] * b[1] + a[1] * b[0] + a[2] * b[3] - a[3] * b[2]
    y = a[0] * b[2] - a[1] * b[3] + a[2] * b[0] + a[3] * b[1]
    z = a[0] * b[3] + a[1] * b[2] - a[2] * b[1] + a[3] * b[0]
    out[0] = w
    out[1] = x
    out[2] = y
    out[3] = z
