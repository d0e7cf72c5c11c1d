"""Moving wrenches between frames (paper eqs. 2 and 7).

A wrench ``w = [f, τ]`` measured in frame {S} (force and torque expressed in {S} axes, the
torque taken about the origin of {S}) is expressed in frame {T}, with {S} placed at
``p`` with rotation ``R`` in {T} (``v_T = R v_S + p``), by the 6×6 force transform::

    [f_T]   [ R      0 ] [f_S]
    [τ_T] = [ [p]× R R ] [τ_S]

which is the matrix of eqs. 2 and 7 with ``P_t = [p]×`` the skew matrix of the offset.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from posedyn_cli.geometry.frames import skew


def force_transform(rotation: ArrayLike, offset: ArrayLike) -> NDArray[np.float64]:
    """The 6×6 wrench transform from {S} to {T} of eqs. 2/7.

    Parameters
    ----------
    rotation : array_like, shape (..., 3, 3)
        Rotation of {S} in {T}.
    offset : array_like, shape (..., 3)
        Origin of {S} expressed in {T}, m.
    """
    r = np.asarray(rotation, dtype=np.float64)
    p = np.asarray(offset, dtype=np.float64)
    out = np.zeros(r.shape[:-2] + (6, 6))
    out[..., :3, :3] = r
    out[..., 3:, 3:] = r
    out[..., 3:, :3] = skew(p) @ r
    return out


def transform_wrench(
    wrench: ArrayLike, rotation: ArrayLike, offset: ArrayLike
) -> NDArray[np.float64]:
    """Express wrenches ``(..., 6)`` given in {S} in frame {T} (see module docstring)."""
    w = np.asarray(wrench, dtype=np.float64)
    r = np.asarray(rotation, dtype=np.float64)
    p = np.asarray(offset, dtype=np.float64)
    f = np.einsum("...ij,...j->...i", r, w[..., :3])
    tau = np.einsum("...ij,...j->...i", r, w[..., 3:]) + np.cross(p, f)
    return np.concatenate([f, tau], axis=-1)
