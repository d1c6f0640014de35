"""Compiled kernels: the one decorator every kernel uses, numba's types for their arrays, their entry points.

:func:`njit` is numba's ``njit(cache=True)``, compiling in memory where no cache can be written; hot
loops call each kernel's compiled entry point, which skips type resolution. docs/architecture.md.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numba
from numba.core.dispatcher import Dispatcher

VEC = numba.float64[::1]  # a C-contiguous float64 vector
MAT = numba.float64[:, ::1]  # a C-contiguous float64 matrix

CANNOT_CACHE = "cannot cache function"  # numba's RuntimeError when no cache folder can be written


def njit(function: Callable[..., Any] | None = None, **options: Any) -> Any:
    """``numba.njit(cache=True, **options)(function)``, or compiled in memory if numba can write no cache.

    Use as ``@njit`` or ``@njit(inline="always")``. The result has ``py_func``, the uncompiled source
    (the operation counts run it), in every case, including ``NUMBA_DISABLE_JIT=1``, where the result
    is ``function`` itself.
    """
    if function is None:
        return lambda f: njit(f, **options)
    try:
        kernel = numba.njit(cache=True, **options)(function)
    except RuntimeError as exc:
        if CANNOT_CACHE not in str(exc):
            raise
        kernel = numba.njit(cache=False, **options)(function)
    if not isinstance(kernel, Dispatcher):  # NUMBA_DISABLE_JIT=1: the plain function
        kernel.py_func = function
    return kernel


def entry_point(kernel: Any, *types: numba.types.Type) -> Callable[..., Any]:
    """Compile the numba ``kernel`` for exactly ``types`` and return that compilation's entry point.

    Under ``NUMBA_DISABLE_JIT=1`` the kernel is a plain function, returned as it is.
    """
    if not isinstance(kernel, Dispatcher):
        return kernel
    kernel.compile(types)
    return kernel.overloads[types].entry_point
