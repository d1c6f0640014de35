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

        return run_cli(argv)
    except KeyboardInterrupt:
        print("amfc-pin: interrupted", file=sys.stderr)
        return 130
    except Terminated:
        print("amfc-pin: terminated", file=sys.stderr)
        return 143
    finally:
        signal.signal(signal.SIGTERM, previous)


if __name__ == "__main__":
    sys.exit(main())
