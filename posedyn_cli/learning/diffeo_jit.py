"""The decorator of the DS hot loops' kernels, and the list of them.

The kernels are compiled with :func:`posedyn_cli.jit.njit_cached` (the on-disk cache that
works from an installed package; its helpers are re-exported here) and listed in
:data:`KERNELS`. Whether numba's cache holds them and the warm-up are
:mod:`posedyn_cli.learning.ds_kernels` (which imports the kernel modules: this module
imports none, so the kernel modules can import it without a circle).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, TypeVar

from posedyn_cli.jit import (
    cache_place,
    choose_cache_dir,
    ensure_cache_dir,
    is_writable_dir,
)
from posedyn_cli.jit import njit_cached as _njit_cached

__all__ = [
    "KERNELS",
    "cache_place",
    "choose_cache_dir",
    "ensure_cache_dir",
    "is_writable_dir",
    "njit_cached",
]

F = TypeVar("F", bound=Callable[..., Any])


#: Every kernel decorated by :func:`njit_cached` (to tell whether the cache holds them).
KERNELS: list[Any] = []


def njit_cached(func: F) -> F:
    """:func:`posedyn_cli.jit.njit_cached`, the kernel also listed in :data:`KERNELS`."""
    kernel = _njit_cached(func)
    KERNELS.append(kernel)
    return kernel
