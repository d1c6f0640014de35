"""Compiled kernels: the one decorator every kernel uses, numba's types for their arrays, their entry points.

:func:`njit` is numba's ``njit(cache=True)``, compiling in memory where no cache can be written; hot
loops call each kernel's compiled entry point, which skips type resolution. An entry point is loaded
at its first use (:func:`lazy_entry_points`), from numba's cache when it holds it, without starting
numba's compiler. docs/architecture.md.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numba
from numba.core.dispatcher import Dispatcher
from numba.core.options import DefaultOptions

from . import signals

VEC = numba.float64[::1]  # a C-contiguous float64 vector
MAT = numba.float64[:, ::1]  # a C-contiguous float64 matrix
TENSOR = numba.float64[:, :, ::1]  # a C-contiguous float64 array of three dimensions

CANNOT_CACHE = "cannot cache function"  # numba's RuntimeError when no cache folder can be written
NO_RUNTIME = {"_nrt": False} if hasattr(DefaultOptions, "_nrt") else {}
"""numba's option compiling a function without its runtime (NRT: reference counts, allocation), where numba has it."""


def njit(function: Callable[..., Any] | None = None, *, runtime: bool = False, **options: Any) -> Any:
    """``numba.njit(cache=True, **options)(function)``, or compiled in memory if numba can write no cache.

    Use as ``@njit`` or ``@njit(inline="always")``. The result has ``py_func``, the uncompiled source
    (the operation counts run it), in every case, including ``NUMBA_DISABLE_JIT=1``, where the result
    is ``function`` itself.

    A kernel writes into arrays it is given and allocates nothing, so it is compiled without numba's
    runtime (:data:`NO_RUNTIME`): its machine code then calls none, and loading it from the cache needs
    none either (numba compiles its runtime's own functions when first readied, ~30 ms of a run's
    start here). ``runtime=True`` is for a function that allocates arrays (the compiled loop).
    """
    if function is None:
        return lambda f: njit(f, runtime=runtime, **options)
    if not runtime:
        options = {**NO_RUNTIME, **options}
    try:
        kernel = numba.njit(cache=True, **options)(function)
    except RuntimeError as exc:
        if CANNOT_CACHE not in str(exc):
            raise
        kernel = numba.njit(cache=False, **options)(function)
    if not isinstance(kernel, Dispatcher):  # NUMBA_DISABLE_JIT=1: the plain function
        kernel.py_func = function
    return kernel


def _cached_entry_point(kernel: Dispatcher, types: tuple[numba.types.Type, ...]) -> Callable[..., Any] | None:
    """The entry point of ``kernel`` for ``types`` read from numba's cache, or None where it holds none.

    ``Dispatcher.compile`` first readies numba's whole compiler (its typing and lowering registries,
    and with them scipy.linalg, which numba's linear algebra imports): ~0.3 s of a run's start, that
    running cached machine code never needs. This reads the cache as ``compile`` does (the same index,
    keyed by the source's stamp and the CPU, so a stale entry is never used) after readying only what
    the code calls into: numba's C helpers (``numba_*``, installed with the target context), and its
    runtime (``NRT_*``) only for machine code that calls it (:func:`_calls_runtime`). Any failure, or
    a numba without these internals, leaves it to ``compile``.
    """
    from numba.core.caching import FunctionCache

    cache = getattr(kernel, "_cache", None)
    if not isinstance(cache, FunctionCache):  # compiled in memory: nothing to read
        return None
    try:
        from numba.core.compiler_lock import global_compiler_lock
        from numba.core.runtime import nrt

        with global_compiler_lock:
            context = kernel.targetctx
            data = cache._cache_file.load(cache._index_key(types, context.codegen()))
            if data is None:
                return None
            if _calls_runtime(data):
                nrt.rtsys.initialize(context)
            result = cache._impl.rebuild(context, data)
            # as numba's own cache hit does: the dispatcher then holds this overload, so a function-pointer
            # argument (the compiled loop's step) or a later compilation of a caller finds it without compiling
            context.insert_user_function(result.entry_point, result.fndesc, [result.library])
            kernel.add_overload(result)
    except Exception:  # an internal that moved in another numba: its own compile() path instead
        return None
    return result.entry_point


def _calls_runtime(data: Any) -> bool:
    """Whether a cached compile result's machine code calls numba's runtime (or cannot be told apart).

    Its object code names every symbol it calls; the runtime's all begin ``NRT_``. Loading code that
    calls one before the runtime exists would end the process (LLVM: "Symbol not found").
    """
    try:
        _name, kind, (object_code, _bitcode) = data[0]
    except (TypeError, ValueError, IndexError):
        return True
    return kind != "object" or not isinstance(object_code, bytes) or b"NRT_" in object_code


def entry_point(kernel: Any, *types: numba.types.Type) -> Callable[..., Any]:
    """The numba ``kernel``'s compiled entry point for exactly ``types``: from the cache, else compiled.

    Signals are deferred while it loads (:func:`amfc_pin.signals.deferred`): numba's and LLVM's state
    is never left half set up. Under ``NUMBA_DISABLE_JIT=1`` the kernel is a plain function, returned
    as it is.
    """
    if not isinstance(kernel, Dispatcher):
        return kernel
    if types in kernel.overloads:  # loaded or compiled before in this process
        return kernel.overloads[types].entry_point
    with signals.deferred():
        found = _cached_entry_point(kernel, types)
        if found is not None:
            return found
        kernel.compile(types)
        return kernel.overloads[types].entry_point


def lazy_entry_points(namespace: dict[str, Any], kernels: dict[str, tuple[Any, ...]]) -> Callable[[str], Any]:
    """A module ``__getattr__`` giving each name of ``kernels`` its :func:`entry_point`, made at first use.

    Args:
        namespace: The module's ``globals()``: each entry point is stored there once made, so later
            lookups find it directly.
        kernels: Name → (kernel, type, type, …): the kernel and its one signature.
    """

    def __getattr__(name: str) -> Any:
        if name not in kernels:
            raise AttributeError(f"module {namespace['__name__']!r} has no attribute {name!r}")
        kernel, *types = kernels[name]
        made = namespace[name] = entry_point(kernel, *types)
        return made

    return __getattr__
