"""Scalar helpers on single small vectors, for code that runs every control period."""

from __future__ import annotations

import math

import numpy as np


def norm(v: np.ndarray) -> float:
    """Euclidean norm of one float vector, rounded as ``np.linalg.norm`` rounds it.

    ``np.linalg.norm`` of a 1-D float array is ``sqrt(x.dot(x))``; the dot product is the
    BLAS one (its own summation order), so this calls it too rather than summing squares
    in Python, and skips ``norm``'s argument handling (~0.6 µs a call instead of ~0.9 µs).
    """
    return math.sqrt(float(v.dot(v)))
