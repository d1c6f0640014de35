"""The ``amfc-pin`` console script: light to import, so Ctrl-C is handled even during start-up.

The heavy imports (numpy, Pinocchio, numba) happen inside :func:`main`, under its signal handling.
Exit codes beyond the CLI's own: 130 Ctrl-C, 143 SIGTERM, 141 stdout closed by its reader (a pipe
into ``head``), each with at most one line on stderr.
"""

from __future__ import annotations

import os
import signal
import sys

from ..errors import AmfcPinError, ExitCode


class Terminated(BaseException):
    """SIGTERM, turned into an exception so that pending temporary files are cleaned up."""


def _on_sigterm(signum: int, frame: object) -> None:
    raise Terminated


def _deaf() -> None:
    """Ignore Ctrl-C and SIGTERM from now on (the run is over; only the exit is left)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_IGN)


def _quiet_stdout() -> None:
    """Point stdout at /dev/null, so that the interpreter's final flush into a closed pipe stays silent."""
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, sys.stdout.fileno())
    os.close(devnull)


def main(argv: list[str] | None = None, console: bool = False) -> int:
    """Run ``amfc-pin``; returns the exit code.

    Args:
        argv: Arguments, without the program name; None for ``sys.argv[1:]``.
        console: Called as the console script: after the run, ignore further Ctrl-C and SIGTERM
            so that a late signal cannot turn the exit code into a death by signal. In-process
            callers (tests) leave it False and get their signal handlers back.
    """
    previous = signal.signal(signal.SIGTERM, _on_sigterm)
    try:
        from .dispatch import run_cli

        code = run_cli(argv)
    except AmfcPinError as exc:  # raised while importing (e.g. a broken controller plug-in)
        print(f"amfc-pin: error: {' '.join(str(exc).split())}", file=sys.stderr)
        code = ExitCode.BAD_INPUT
    except KeyboardInterrupt:
        if console:
            _deaf()
        print("amfc-pin: interrupted", file=sys.stderr)
        code = ExitCode.INTERRUPTED
    except Terminated:
        if console:
            _deaf()
        print("amfc-pin: terminated", file=sys.stderr)
        code = ExitCode.TERMINATED
    except BrokenPipeError:
        _quiet_stdout()
        code = ExitCode.BROKEN_PIPE
    finally:
        if console:
            _deaf()
        else:
            signal.signal(signal.SIGTERM, previous)
    return int(code)


def console_main() -> int:
    """The console script ``amfc-pin``."""
    code = main(console=True)
    try:
        sys.stdout.flush()
    except BrokenPipeError:
        _quiet_stdout()
        code = ExitCode.BROKEN_PIPE
    return int(code)


if __name__ == "__main__":
    sys.exit(console_main())
