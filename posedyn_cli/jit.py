"""numba's on-disk cache from an installed package, for every compiled kernel of posedyn.

``@njit(cache=True)`` stores compiled code beside the source (``__pycache__``) when that
directory is writable, else in the user-wide cache (``~/.cache/numba``), or first in
``$NUMBA_CACHE_DIR`` when set; numba probes each by writing a temporary file. When none is
writable (a read-only site-packages and no writable home, e.g. a locked-down container)
numba refuses to decorate at import time. :func:`ensure_cache_dir` detects that case and
points numba at a per-user directory under the system temp directory instead, so the
package always imports and still caches. :func:`njit_cached` is the decorator of the
kernels of the DS (``learning``), the cell (``sim``) and the controllers (``control``).
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar

import numba
from numba import njit

F = TypeVar("F", bound=Callable[..., Any])


def is_writable_dir(path: Path) -> bool:
    """Whether ``path`` can be created (if missing) and written to, as numba checks it."""
    try:
        path.mkdir(parents=True, exist_ok=True)
        tempfile.TemporaryFile(dir=path).close()
    except OSError:
        return False
    return True


def choose_cache_dir(source_dir: Path, user_dir: Path, env_dir: str | None) -> Path | None:
    """The directory to force as numba's cache, or None when numba finds one on its own.

    Parameters
    ----------
    source_dir : Path
        The package's ``__pycache__`` directory (numba's in-tree cache).
    user_dir : Path
        numba's user-wide cache directory.
    env_dir : str or None
        The value of ``NUMBA_CACHE_DIR``.
    """
    if env_dir and is_writable_dir(Path(env_dir)):
        return None
    if is_writable_dir(source_dir) or is_writable_dir(user_dir):
        return None
    uid = os.getuid() if hasattr(os, "getuid") else 0
    return Path(tempfile.gettempdir()) / f"posedyn-numba-cache-{uid}"


def ensure_cache_dir() -> Path | None:
    """Make sure numba has a writable cache directory; return the one forced, if any."""
    from numba.misc import appdirs

    user_dir = Path(appdirs.AppDirs(appname="numba", appauthor=False).user_cache_dir)
    source_dir = Path(__file__).resolve().parent / "__pycache__"
    forced = choose_cache_dir(source_dir, user_dir, os.environ.get("NUMBA_CACHE_DIR"))
    if forced is not None:
        forced.mkdir(parents=True, exist_ok=True)
        numba.config.CACHE_DIR = str(forced)
    return forced


ensure_cache_dir()


def njit_cached(func: F) -> F:
    """``numba.njit(cache=True)`` with a guaranteed writable cache directory."""
    return njit(cache=True)(func)


def cache_place() -> str:
    """Where numba caches the kernels, in words."""
    forced = numba.config.CACHE_DIR
    return f"in {forced}" if forced else "beside the package sources or in the user cache"
