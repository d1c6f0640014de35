"""The ``amfc-pin`` console script: light to import, so that signals are handled from the start.

It installs signal handling before the heavy imports and makes closed descriptors, unencodable text,
closed pipes and matplotlib safe; exit codes and guarantees: docs/architecture.md.
"""

from __future__ import annotations

import codecs
import os
import signal
import sys

from .. import TYPE_CHECKING, signals
from ..errors import AmfcPinError, ExitCode

if TYPE_CHECKING:  # typing costs ~5 ms at start-up, before the signal handling is in place
    from typing import Any, TextIO


# Characters of amfc-pin's output and what an ASCII-only stdout or stderr shows instead.
ASCII_FALLBACKS = {
    "·": "*", "×": "x", "µ": "u", "°": " deg", "—": "-", "–": "-", "…": "...", "≥": ">=", "≤": "<=",
    "±": "+/-", "≈": "~", "→": "->", "ω": "omega", "ζ": "zeta", "Δ": "D", "π": "pi", "²": "^2", "³": "^3",
    "⁻": "^-", "¹": "1", "ᵀ": "^T", "⁺": "^+", "\u0307": "'", "’": "'", "“": '"', "”": '"',
}  # fmt: skip
ASCII_ERRORS = "amfc-pin-ascii"  # the codecs error handler that writes them


def _ascii_fallback(exc: UnicodeError) -> tuple[str, int]:
    if not isinstance(exc, UnicodeEncodeError):
        raise exc
    return "".join(ASCII_FALLBACKS.get(ch, "?") for ch in exc.object[exc.start : exc.end]), exc.end


codecs.register_error(ASCII_ERRORS, _ascii_fallback)


class SafeStream:
    """A text stream that never raises: a write error is recorded and later writes are dropped.

    Args:
        stream: The stream written to (``sys.stdout`` or ``sys.stderr``).

    Attributes:
        broken: The reader closed the pipe (EPIPE).
        error: Any other write error (e.g. ENOSPC on ``/dev/full``), or None.
        lines: Complete lines written.
    """

    def __init__(self, stream: TextIO, quiet_after_signal: bool = False) -> None:
        self.stream = stream
        self.quiet_after_signal = quiet_after_signal
        """stderr: once a signal is recorded, only :func:`_say`'s line gets through (a traceback that a
        library prints for the signal's exception, bypassing every hook, would be a second line)."""
        self.broken = False
        self.error: OSError | None = None
        self.lines = 0
        reconfigure = getattr(stream, "reconfigure", None)
        if reconfigure is not None:
            reconfigure(errors=ASCII_ERRORS)

    @property
    def failed(self) -> bool:
        """Some output was lost."""
        return self.broken or self.error is not None

    def _guard(self, action: Any, *args: object) -> None:
        if self.failed:
            return
        try:
            action(*args)
        except BrokenPipeError:
            self.broken = True
        except OSError as exc:
            self.error = exc

    def write(self, text: str) -> int:
        """Write ``text``; returns its length whatever happened."""
        if self.quiet_after_signal and signals.received() is not None and not _SAYING:
            return len(text)
        self._guard(self.stream.write, text)
        self.lines += text.count("\n")
        return len(text)

    def flush(self) -> None:
        """Flush, recording any error."""
        self._guard(self.stream.flush)

    def __getattr__(self, name: str) -> Any:
        return getattr(self.stream, name)


def _open_standard_descriptors() -> None:
    """Open /dev/null on each of file descriptors 0, 1, 2 that is closed (``amfc-pin >&-``)."""
    for fd in (0, 1, 2):
        try:
            os.fstat(fd)
        except OSError:
            null = os.open(os.devnull, os.O_RDWR)
            if null != fd:
                os.dup2(null, fd)
                os.close(null)
    if sys.stdout is None:
        sys.stdout = open(1, "w", closefd=False)
    if sys.stderr is None:
        sys.stderr = open(2, "w", closefd=False)


def _quiet_stdout() -> None:
    """Point stdout at /dev/null, so that the interpreter's final flush into a closed pipe stays silent."""
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, 1)
    os.close(devnull)


def _unraisable(info: Any) -> None:
    """Stay silent about a signal's exception that a callback swallowed (the signal is recorded)."""
    if isinstance(info.exc_value, (KeyboardInterrupt, signals.Terminated)) and signals.received() is not None:
        return
    sys.__unraisablehook__(info)


_SAYING = False  # _say is writing: its line passes a quiet stderr


def _say(line: str) -> None:
    """Write ``line`` to stderr unless a line is there already (at most one line per run)."""
    global _SAYING
    stream = sys.stderr
    if isinstance(stream, SafeStream) and stream.lines:
        return
    _SAYING = True
    try:
        print(line, file=stream)
    finally:
        _SAYING = False


def _run(argv: list[str] | None) -> int:
    """The command; its exceptions as exit codes (a recorded signal is decided by :func:`main`)."""
    try:
        signals.check()  # a signal during the console script's set-up
        from .dispatch import run_cli

        signals.check()  # a signal swallowed during the imports ends the run here
        code = run_cli(argv)
        signals.check()
        signals.hold()
        return code
    except BaseException as exc:
        signals.hold()
        if signals.received() is not None:
            return ExitCode.OK  # replaced by the signal's code
        if isinstance(exc, SystemExit):  # --help, --version
            return exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 1)
        if isinstance(exc, AmfcPinError):  # raised while importing (e.g. a broken controller plug-in)
            print(f"amfc-pin: error: {' '.join(str(exc).split())}", file=sys.stderr)
            return ExitCode.BAD_INPUT
        if isinstance(exc, BrokenPipeError):
            _quiet_stdout()
            return ExitCode.BROKEN_PIPE
        raise


def main(argv: list[str] | None = None, console: bool = False) -> int:
    """Run ``amfc-pin``; returns the exit code.

    A signal received at any moment of the run decides the exit code (130 SIGINT, 143 SIGTERM,
    SIGINT's if both came before the result was decided), with the line ``amfc-pin: interrupted`` or
    ``amfc-pin: terminated``.

    Args:
        argv: Arguments, without the program name; None for ``sys.argv[1:]``.
        console: Called as the console script: after the run, a further Ctrl-C or SIGTERM is only
            recorded (never a death by signal), for :func:`console_main` to report at the exit.
            In-process callers (tests) leave it False and get their signal handlers back.
    """
    signals.install()
    try:
        try:
            code = _run(argv)
        except BaseException:
            if signals.received() is None:
                raise
            code = ExitCode.OK
        signum = signals.decide()
        if signum is not None:
            _say(f"amfc-pin: {signals.MESSAGES[signum]}")
            code = signals.EXIT_CODES[signum]
    finally:
        if console:
            signals.hold()
        else:
            signals.uninstall()
    return int(code)


def _exit_now(code: int) -> None:
    """End a run that a signal stopped: flush, then leave without the interpreter's clean-up.

    The reports are already decided (temporary files removed, nothing renamed after the signal). What
    is skipped is the teardown of modules and native libraries that the signal's exception may have
    interrupted half-way (an extension's initialization, an LLVM callback), where a crash would turn
    143 into a death by SIGSEGV.
    """
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except BaseException:  # a closed or full stream: the exit code already says so
            pass
    os._exit(int(code))


EXIT_PAUSE = "AMFC_PIN_TEST_EXIT_PAUSE"
"""For tests only: ``held:SECONDS`` or ``blocked:SECONDS`` holds a finished run in :func:`_leave`, before
SIGINT and SIGTERM are blocked (the handler only records them) or just after, until a signal comes or
SECONDS pass. The microseconds between the last output line and the exit become a window that a test's
signal is sure to hit; what follows the pause is the same code as without it."""


def _pause_for_tests(where: str) -> None:
    """Wait here as :data:`EXIT_PAUSE` says (nothing without it), until a signal is recorded or waits, pending."""
    value = os.environ.get(EXIT_PAUSE, "")
    if value.partition(":")[0] != where:
        return
    import time

    try:
        end = time.monotonic() + float(value.partition(":")[2])
    except ValueError:
        return
    waiting = False
    while time.monotonic() < end and signals.received() is None:
        pending = signals.pending() is not None
        if pending and waiting:  # pending at two looks: no thread takes it, so the check after the pause sees it
            return
        waiting = pending
        time.sleep(0.002)


def _leave(code: int) -> None:
    """End a finished run at once: its outputs are written, its cluster closed, stdout flushed.

    The interpreter's clean-up (modules, numba's and Pinocchio's native libraries) takes 0.2-0.4 s
    after the last output line and changes nothing on disk, and a signal ignored during it would end
    the run with exit 0 and no message. Here SIGINT and SIGTERM are blocked, as they are in the
    threads that native libraries started (:class:`amfc_pin.signals.deferred`), so that a signal sent
    from now on waits, pending; a signal recorded or pending until the check decides the exit code
    with its one line, and the process leaves with :func:`os._exit`. What is left is the few
    microseconds between the check and the exit.

    Args:
        code: The command's exit code.
    """
    _pause_for_tests("held")
    signal.pthread_sigmask(signal.SIG_BLOCK, signals.HANDLED)
    _pause_for_tests("blocked")
    signum = signals.arrived()
    if signum is not None:
        _say(f"amfc-pin: {signals.MESSAGES[signum]}")
        code = signals.EXIT_CODES[signum]
    _exit_now(code)


def console_main() -> int:
    """The console script ``amfc-pin`` (and ``python -m amfc_pin``): it never returns.

    It leaves with :func:`os._exit` once stdout and stderr are flushed, without the interpreter's
    clean-up (:func:`_leave`); the in-process entry :func:`main` does not.
    """
    stdout = None
    try:
        signals.install()  # first: a Ctrl-C from here on is one line, never a traceback
        _open_standard_descriptors()
        stdout = SafeStream(sys.stdout)
        sys.stdout = stdout
        sys.stderr = SafeStream(sys.stderr, quiet_after_signal=True)
        sys.unraisablehook = _unraisable
        os.environ["MPLBACKEND"] = "Agg"  # figures go to files; a bad MPLBACKEND must not matter
        import logging  # (after the signal handling: ~3 ms)

        # With a read-only HOME matplotlib warns, in two lines, that it caches its fonts in a temporary
        # folder; that costs it time, not correctness, and the README says so (set MPLCONFIGDIR).
        logging.getLogger("matplotlib").setLevel(logging.ERROR)
        code = main(console=True)  # from its return on, SIGINT and SIGTERM are ignored
    except BaseException as exc:  # a signal during the set-up above, before main() handles them
        signals.ignore()
        signum = signals.received()
        if signum is None and isinstance(exc, KeyboardInterrupt):  # before install(): Python's own handler
            signum = signal.SIGINT
        if signum is None:
            raise
        _say(f"amfc-pin: {signals.MESSAGES[signum]}")
        _exit_now(signals.EXIT_CODES[signum])
    stdout.flush()
    if signals.received() is not None:  # main() said its line, unless the signal came after its return
        _leave(code)
    if stdout.broken:
        _quiet_stdout()
        if code == ExitCode.OK:
            code = ExitCode.BROKEN_PIPE
    elif stdout.error is not None:
        _quiet_stdout()
        if code == ExitCode.OK:
            _say(f"amfc-pin: error: cannot write to stdout ({stdout.error.strerror}); the files asked for are written")
            code = ExitCode.STDOUT_FAILED
    _leave(int(code))
    return int(code)  # not reached


if __name__ == "__main__":
    sys.exit(console_main())
