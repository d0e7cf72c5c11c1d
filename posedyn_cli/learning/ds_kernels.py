"""The DS hot loops' kernels: whether numba's cache holds them, and the warm-up.

A cold compile of all DS kernels takes ~6 s on the project machine, loading them from the
cache ~1 s: :func:`warm_up` measures it so that callers can report it apart from the fit
and step times. The kernels themselves are listed in
:data:`posedyn_cli.learning.diffeo_jit.KERNELS` as their modules are imported.
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable

import numba

from posedyn_cli.learning import diffeo_jit
from posedyn_cli.learning.diffeo_jit import cache_place

__all__ = ["is_cached", "warm_up"]


def _kernel_modules() -> None:
    """Import the modules that define the DS kernels (so :data:`KERNELS` is complete)."""
    import posedyn_cli.learning.diffeo  # noqa: F401
    import posedyn_cli.learning.pose_ds_step  # noqa: F401
    import posedyn_cli.learning.rotation_maps  # noqa: F401


def is_cached(names: tuple[str, ...] | None = None) -> bool:
    """Whether numba's cache holds an index, newer than its source, for every DS kernel.

    Parameters
    ----------
    names : tuple of str, optional
        Check only the kernels of these function names (e.g. ``("step_kernel",)``).

    Notes
    -----
    False means the next :func:`warm_up` compiles (seconds; see the module docstring).
    Under ``NUMBA_DISABLE_JIT=1`` nothing is compiled and this is True.
    """
    _kernel_modules()
    if numba.config.DISABLE_JIT:
        return True
    for kernel in diffeo_jit.KERNELS:
        if names is not None and kernel.py_func.__name__ not in names:
            continue
        cache = getattr(kernel, "_cache", None)
        index = getattr(getattr(cache, "_cache_file", None), "_index_path", None)
        source = getattr(kernel, "py_func", None)
        if index is None or source is None:
            return False
        try:
            if os.path.getmtime(index) < os.path.getmtime(source.__code__.co_filename):
                return False
        except OSError:
            return False
    return True


def warm_up(announce: Callable[[str], None] | None = None) -> float:
    """Compile or load every DS kernel once on a tiny problem; return the seconds it took.

    Parameters
    ----------
    announce : callable, optional
        Called with a one-line message before the kernels are compiled, when numba's
        cache does not hold them yet (not when they are merely loaded from it).
    """
    import numpy as np

    from posedyn_cli.learning.diffeo import FitSettings, fit_diffeomorphism
    from posedyn_cli.learning.pose_ds import PoseDSSettings, fit_pose_ds

    if announce is not None and not is_cached():
        announce(f"compiling the DS kernels with numba (once, then cached {cache_place()}) ...")
    tic = time.perf_counter()
    n = 12
    s = np.linspace(0.0, 1.0, n)
    pos = np.stack([0.1 * s, 0.02 * np.sin(3 * s), np.zeros(n)], 1)
    quat = np.tile([1.0, 0.0, 0.0, 0.0], (n, 1))
    h = fit_diffeomorphism(pos[::-1] - pos[-1], pos - pos[-1], FitSettings(n_maps=3))
    h.jacobian(pos)
    h.inverse(pos)
    model = fit_pose_ds(s, pos, quat)
    model.planner().step(pos[0], quat[0], 0.02)
    # the iterative orientation maps (the paper's form of g1 and g2)
    tiny = PoseDSSettings(matching=FitSettings(n_maps=3), orientation_maps="iterative")
    model = fit_pose_ds(s, pos, quat, settings=tiny)
    model.planner().step(pos[0], quat[0], 0.02)
    return time.perf_counter() - tic


if __name__ == "__main__":  # ``python -m posedyn_cli.learning.ds_kernels``: ``make``'s warm step
    seconds = warm_up(announce=print)
    print(f"DS kernels ready in {seconds:.2f} s (cached {cache_place()})")
