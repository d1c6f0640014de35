"""scipy.linalg's matrix exponential and Lyapunov solver, each result kept on disk, bit for bit.

A design needs both (the reference model's discretization, the AMFC's P), and importing scipy.linalg
costs about 0.14 s of a run's start here. A result met before, for the same input bytes, numpy, scipy
and CPU, is read back instead, so such a run never imports scipy.linalg. The folder: ``AMFC_PIN_CACHE_DIR``
(empty: none), else ``$XDG_CACHE_HOME/amfc-pin`` or ``~/.cache/amfc-pin``; where it cannot be written,
each result is computed. docs/architecture.md.
"""

from __future__ import annotations

import contextlib
import functools
import hashlib
import importlib.util
import os
import stat
from collections.abc import Callable
from pathlib import Path
from types import ModuleType

import numpy as np

from .. import signals

CACHE_ENV = "AMFC_PIN_CACHE_DIR"
MAX_ENTRIES = 10_000  # results on disk at most (~0.2-3 kB each); past it, a new result is computed each time
_MEMORY: dict[str, np.ndarray] = {}
_MEMORY_LIMIT = 1024  # results kept in this process


def cache_folder() -> Path | None:
    """Where results are kept: ``AMFC_PIN_CACHE_DIR``, else the user's cache folder; None when it is set empty."""
    given = os.environ.get(CACHE_ENV)
    if given is not None:
        return Path(given) if given else None
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "amfc-pin"


def expm(a: np.ndarray) -> np.ndarray:
    """``scipy.linalg.expm(a)``: the matrix exponential of the square float matrix ``a``."""
    return _kept("expm", lambda: _scipy().expm(a), a)


def solve_continuous_lyapunov(a: np.ndarray, q: np.ndarray) -> np.ndarray:
    """``scipy.linalg.solve_continuous_lyapunov(a, q)``: X with A X + X Aᴴ = Q."""
    return _kept("solve_continuous_lyapunov", lambda: _scipy().solve_continuous_lyapunov(a, q), a, q)


def _scipy() -> ModuleType:
    """scipy.linalg, imported at its first use inside :func:`amfc_pin.signals.load`: its threads take no signal."""
    return signals.load("scipy.linalg")


@functools.cache
def _stamp() -> bytes:
    """What a result depends on beyond its inputs: numpy's version, scipy's version file, the CPU's name."""
    parts = [np.__version__]
    try:
        spec = importlib.util.find_spec("scipy")
        parts.append(Path(spec.origin).with_name("version.py").read_text(encoding="utf-8"))  # type: ignore[union-attr, arg-type]
    except (ImportError, AttributeError, TypeError, OSError, ValueError):
        parts.append("scipy: unknown")
    try:
        import llvmlite.binding  # numba's: already loaded

        parts.append(llvmlite.binding.get_host_cpu_name())
    except Exception:  # no name: the machine's kind only
        parts.append(os.uname().machine if hasattr(os, "uname") else "cpu: unknown")
    return "\n".join(parts).encode()


def _kept(kind: str, compute: Callable[[], np.ndarray], *inputs: np.ndarray) -> np.ndarray:
    """``compute()``'s result for ``inputs``: from this process, else from disk, else computed and kept (a copy)."""
    digest = hashlib.sha256(kind.encode() + b"\n" + _stamp())
    for a in inputs:
        a = np.ascontiguousarray(a, dtype=np.float64)
        digest.update(repr(a.shape).encode() + a.tobytes())
    key = digest.hexdigest()
    shape = np.shape(inputs[0])
    found = _MEMORY.get(key)
    if found is None:
        found = _read(key, shape)
        if found is None:
            found = np.asarray(compute(), dtype=np.float64)
            _write(key, found)
        if len(_MEMORY) >= _MEMORY_LIMIT:
            _MEMORY.clear()
        _MEMORY[key] = found
    return found.copy()


def _own(st: os.stat_result) -> bool:
    """Whether a folder or file is this user's and no one else may write it (else it could have been planted)."""
    return st.st_uid == os.getuid() and not st.st_mode & (stat.S_IWGRP | stat.S_IWOTH)


def _trusted_folder() -> Path | None:
    """The cache folder if it is a folder (not a link) of this user's that no one else may write, else None."""
    folder = cache_folder()
    if folder is None:
        return None
    try:
        st = os.lstat(folder)
    except OSError:
        return None
    return folder if stat.S_ISDIR(st.st_mode) and _own(st) else None


def _read(key: str, shape: tuple[int, ...]) -> np.ndarray | None:
    """The kept result ``key``, or None: none kept, not a plain file of this user's, or not float64 of ``shape``."""
    folder = _trusted_folder()
    if folder is None:
        return None
    try:
        fd = os.open(folder / f"{key}.npy", os.O_RDONLY | os.O_NOFOLLOW | os.O_NONBLOCK)  # no link, no FIFO wait
    except OSError:
        return None
    try:
        with os.fdopen(fd, "rb") as f:
            st = os.fstat(f.fileno())
            if not (stat.S_ISREG(st.st_mode) and _own(st)):
                return None
            found = np.load(f, allow_pickle=False)
    except (OSError, ValueError, EOFError):
        return None
    return found if found.dtype == np.float64 and found.shape == shape else None


def _write(key: str, value: np.ndarray) -> None:
    """Keep ``value`` as ``key``, whole or not at all (a temporary file renamed); silently not where it cannot."""
    folder = cache_folder()
    if folder is None:
        return
    import tempfile

    with contextlib.suppress(OSError):
        folder.mkdir(mode=0o700, parents=True, exist_ok=True)
        if _trusted_folder() is None:
            return
        with os.scandir(folder) as entries:
            if sum(1 for _ in entries) >= MAX_ENTRIES:
                return
        fd, temporary = tempfile.mkstemp(dir=folder, prefix=".", suffix=".tmp")
        try:
            with os.fdopen(fd, "wb") as f:
                np.save(f, value, allow_pickle=False)
            os.replace(temporary, folder / f"{key}.npy")
        except BaseException:
            with contextlib.suppress(OSError):
                os.unlink(temporary)
            raise


__all__ = ["CACHE_ENV", "cache_folder", "expm", "solve_continuous_lyapunov"]
