"""The ``amfc-pin`` console script: light to import, so Ctrl-C is handled even during start-up.

The heavy imports (numpy, Pinocchio, numba) happen inside :func:`main`, under its signal handling.
"""

from __future__ import annotations

import signal
import sys


class Terminated(BaseException):
    """SIGTERM, turned into an exception so that pending temporary files are cleaned up."""


def _on_sigterm(signum: int, frame: object) -> None:
    raise Terminated


def main(argv: list[str] | None = None) -> int:
    """Run ``amfc-pin``; returns the exit code (130 on Ctrl-C, 143 on SIGTERM)."""
    previous = signal.signal(signal.SIGTERM, _on_sigterm)
    try:
        from .cli import run_cli

        code = run_cli(argv)
    except KeyboardInterrupt:
        print("amfc-pin: interrupted", file=sys.stderr)
        code = 130
    except Terminated:
        print("amfc-pin: terminated", file=sys.stderr)
        code = 143
    finally:
        signal.signal(signal.SIGTERM, previous)
    return code


def console_main() -> int:
    """The console script: :func:`main`, then deaf to Ctrl-C and SIGTERM while the interpreter exits.

    The work is done (or abandoned with its files intact) by then: a signal arriving during the
    shutdown must not turn the exit code into a death by signal.
    """
    code = main()
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    return code


if __name__ == "__main__":
    sys.exit(console_main())
