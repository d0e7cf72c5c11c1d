"""Domain checks of what a model file holds: the demo's sample period, times, quaternions.

The file's structure (which arrays, their shapes and dtypes) is checked by
:mod:`posedyn_cli.io.model_codecs` and :func:`posedyn_cli.io.model_file.load_model`; these
checks are about the values, raise ``ValueError`` and are shared by the DS and the DMP.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from posedyn_cli.learning.settings import DT_RANGE, MAX_DT, MIN_DT

__all__ = ["MAX_DT", "MIN_DT", "check_demo_times", "check_dt", "check_unit_quaternions"]
#: Tolerance on the norm of a stored unit quaternion.
UNIT_TOLERANCE = 1e-6


def check_dt(value: Any, what: str = "dt") -> float:
    """The model's demo period as a float in ``DT_RANGE`` (raises ValueError).

    A number or a numeric string; a bool (which ``float`` would read as 0 or 1) is refused.
    """
    expected = f"expected a sample period in {DT_RANGE.describe()}"
    try:
        if isinstance(value, bool):
            raise TypeError
        dt = float(value)
    except (TypeError, ValueError):
        raise ValueError(
            f"{what} is {value!r}, expected a number of seconds in {DT_RANGE.describe()}"
        ) from None
    if not DT_RANGE.contains(dt):
        raise ValueError(f"{what} is {dt!r} s, {expected}")
    return dt


def check_unit_quaternions(q: np.ndarray, name: str) -> None:
    """Raise ValueError unless every row of ``q`` (…, 4) is a unit quaternion."""
    with np.errstate(over="ignore"):  # a huge component gives an inf norm, refused below
        norms = np.linalg.norm(np.asarray(q, dtype=np.float64).reshape(-1, 4), axis=1)
    bad = np.flatnonzero(np.abs(norms - 1.0) > UNIT_TOLERANCE)
    if bad.size:
        raise ValueError(
            f"{name} holds a quaternion of norm {norms[bad[0]]:.6g} (row "
            f"{int(bad[0])}), expected unit quaternions"
        )


def check_demo_times(t: np.ndarray) -> None:
    """Raise ValueError unless the demo times rise strictly (at least 2 samples)."""
    t = np.asarray(t, dtype=np.float64)
    if t.shape[0] < 2:
        raise ValueError(f"demo_t holds {t.shape[0]} sample(s), expected at least 2")
    step = np.diff(t)
    if not np.all(step > 0):
        i = int(np.argmax(~(step > 0))) + 1
        raise ValueError(f"demo_t does not rise strictly at sample {i}")
