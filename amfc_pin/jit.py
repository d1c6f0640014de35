"""Compiled kernels: the one decorator every kernel uses, numba's types for their arrays, their entry points.

Every kernel is decorated with :func:`njit`: numba's ``njit(cache=True)``, so the compiled code is
stored beside the source (or in the user's cache) and later runs start fast. Where numba can write
no cache at all (a read-only installation whose user has a read-only home, as on shared and cluster
machines), numba refuses ``cache=True`` with "cannot cache function"; :func:`njit` then compiles the
kernel in memory instead: the start is slower (each run compiles again), and nothing fails. It does
not point numba at a temporary folder instead: a cache in a shared ``/tmp`` could be planted by
another user (numba's cache files are pickles), and a private one would outlive the run.

Hot loops call each kernel through the compiled entry point of its one signature (float64,
C-contiguous arrays). It skips the dispatcher's type resolution, which costs about 40 ns per array
argument on every call and would otherwise be most of a sub-microsecond step. Every kernel gets
the same treatment, so the comparison stays fair. An entry point does not check its arguments: the
callers pass only their own C-contiguous float64 buffers.

With ``NUMBA_DISABLE_JIT=1`` (numba's debugging switch) nothing is compiled: a kernel is its plain
Python function and its entry point is that function, giving the same numbers, only slower.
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
