"""Compiled kernels: numba's types for the kernels' arrays and their compiled entry points.

Hot loops call each kernel through the compiled entry point of its one signature (float64,
C-contiguous arrays). It skips the dispatcher's type resolution, which costs about 40 ns per array
argument on every call and would otherwise be most of a sub-microsecond step. Every kernel gets
the same treatment, so the comparison stays fair. An entry point does not check its arguments: the
callers pass only their own C-contiguous float64 buffers.
"""

from __future__ import annotations

from collections.abc import Callable

import numba

VEC = numba.float64[::1]  # a C-contiguous float64 vector
MAT = numba.float64[:, ::1]  # a C-contiguous float64 matrix


def entry_point(kernel: numba.core.dispatcher.Dispatcher, *types: numba.types.Type) -> Callable[..., None]:
    """Compile the numba ``kernel`` for exactly ``types`` and return that compilation's entry point."""
    kernel.compile(types)
    return kernel.overloads[types].entry_point
