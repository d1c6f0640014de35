"""SIGINT and SIGTERM, recorded so that none is lost: the CLI's handler and the checks at safe points.

The handler records a signal, then raises; :func:`check` raises a recorded signal again at each safe
point, and :func:`deferred` holds signals back. Why and where: docs/architecture.md.
"""

from __future__ import annotations

import _thread
import importlib
import signal
from types import ModuleType


class Terminated(BaseException):
    """SIGTERM, turned into an exception so that pending temporary files are cleaned up."""


HANDLED = (signal.SIGINT, signal.SIGTERM)  # SIGINT's handler is installed first (tests read the order)
_EXCEPTIONS: dict[int, type[BaseException]] = {signal.SIGINT: KeyboardInterrupt, signal.SIGTERM: Terminated}
EXIT_CODES = {signal.SIGINT: 130, signal.SIGTERM: 143}  # 128 + the signal's number, as a shell reports it
MESSAGES = {signal.SIGINT: "interrupted", signal.SIGTERM: "terminated"}

_received: int | None = None  # the signal recorded since install(): the first, or a SIGINT after a SIGTERM
_decided = False  # decide() ran: the record stands from now on
_raised = False  # the handler has raised once
_depth = 0  # nesting of deferred()
_previous: dict[int, object] = {}
_installed = False
_main_thread: int | None = None  # the thread that installed the handler (Python runs handlers only there)
_mask: set[int] | None = None  # the main thread's signal mask before the outermost deferred block


def _handler(signum: int, frame: object) -> None:
    global _received, _raised
    if _received is None or (signum == signal.SIGINT and not _decided):  # two at once come in no set order
        _received = signum
    if _raised or _depth:
        return
    _raised = True
    raise _EXCEPTIONS[_received]()


def install() -> None:
    """Handle SIGINT and SIGTERM from now on (a signal the parent set to be ignored stays ignored).

    Installing again before :func:`uninstall` changes nothing (and forgets no recorded signal).
    """
    global _received, _decided, _raised, _depth, _main_thread
    if _installed:
        return
    _received, _decided, _raised, _depth, _main_thread = None, False, False, 0, _thread.get_ident()
    for signum in HANDLED:
        previous = signal.getsignal(signum)
        if previous is signal.SIG_IGN:  # e.g. SIGINT of a background job of a non-interactive shell
            continue
        _previous[signum] = previous
        signal.signal(signum, _handler)
    _set_installed(True)


def _set_installed(value: bool) -> None:
    global _installed
    _installed = value


def uninstall() -> None:
    """Restore the handlers that :func:`install` replaced and forget the record (in-process callers, tests).

    From now on :func:`check` does nothing, as in a process that never installed them.
    """
    global _received, _decided, _raised
    for signum, previous in _previous.items():
        signal.signal(signum, previous)  # type: ignore[arg-type]
    _previous.clear()
    _received, _decided, _raised = None, False, False
    _set_installed(False)


def hold() -> None:
    """From now on a signal is only recorded, never raised (the run's result is being decided)."""
    global _raised
    _raised = True


def ignore() -> None:
    """Ignore SIGINT and SIGTERM from now on: the run is over, only the exit is left.

    A signal recorded until now still decides the exit code (:func:`received`).
    """
    hold()  # a signal arriving before the next line is recorded, not raised
    for signum in HANDLED:
        signal.signal(signum, signal.SIG_IGN)


def received() -> int | None:
    """The signal recorded since :func:`install` (SIGINT if both came before :func:`decide`), or None."""
    return _received


def decide() -> int | None:
    """:func:`received`, which stands from now on: the run's exit code and its one line are made from it.

    Until this, a SIGINT replaces a recorded SIGTERM; afterwards a signal is recorded only if none was.
    """
    global _decided
    _decided = True
    return _received


def arrived() -> int | None:
    """:func:`received`, else a signal that waits, blocked, for this thread (SIGINT first), else None.

    The handler of a signal that another thread caught runs here first, if it has not yet.
    """
    if not _installed:
        return _received
    signal.pthread_sigmask(signal.SIG_BLOCK, ())  # changes nothing; Python runs the handlers due on return
    return _received if _received is not None else pending()


def pending() -> int | None:
    """SIGINT or SIGTERM waiting, blocked, for this thread or the process (SIGINT first), or None."""
    waiting = signal.sigpending()
    return next((signum for signum in HANDLED if signum in waiting), None)


def check() -> None:
    """A safe point: raise the recorded signal's exception, if a signal arrived (even one swallowed)."""
    if _received is not None:
        raise _EXCEPTIONS[_received]()


class deferred:
    """Hold signals back inside the block; raise the one that came when it ends.

    In the main thread, once :func:`install` ran, SIGINT and SIGTERM are blocked inside: they wait,
    pending, and any thread started meanwhile (the pool a native library starts as it loads, as
    OpenBLAS does with numpy and scipy) keeps them blocked for good, so that it never takes one. A
    signal another thread still catches is only recorded. Code inside must look at :func:`arrived`
    before it commits anything (a rename), and must be short: a signal waits for the block's end.
    (A class, not ``contextlib``: this module is imported at start-up, before the signal handling
    exists, and stays small.)
    """

    def __enter__(self) -> None:
        global _depth, _mask
        # Only the handler's thread counts: the handler runs there alone, and no other can be interrupted.
        self._counted = _thread.get_ident() == _main_thread
        if not self._counted:
            return
        _depth += 1
        if _depth == 1 and _installed:
            _mask = signal.pthread_sigmask(signal.SIG_BLOCK, HANDLED)

    def __exit__(self, *exc_info: object) -> None:
        global _depth, _mask
        if self._counted:
            try:
                if _depth == 1 and _mask is not None:
                    mask, _mask = _mask, None
                    signal.pthread_sigmask(signal.SIG_SETMASK, mask)  # a signal that waited is recorded here
            finally:  # (another library's handler may raise as the mask lifts)
                _depth -= 1
            if _depth:
                return
        check()


def load(module: str) -> ModuleType:
    """Import ``module`` inside :class:`deferred`: the threads its native code starts never take a signal."""
    with deferred():
        return importlib.import_module(module)
