"""The CLI's front door: the light parser for the top level, the full one (:mod:`amfc_pin.cli.main`) for a command."""

from __future__ import annotations

import sys
import warnings  # loaded by Python at start-up: costs nothing

from ..errors import AmfcPinError, ExitCode
from .commands import COMMANDS, light_parser


def names_a_command(argv: list[str]) -> bool:
    """Whether ``argv`` names a subcommand (then the full parser, and the package, are needed)."""
    return any(arg in COMMANDS for arg in argv if not arg.startswith("-"))


def environment_problem() -> str | None:
    """What is wrong with the environment numba reads when it is imported, or None.

    numba raises its own ValueError at import for a thread count it cannot use; this says it in one
    line, before numba (or anything heavy) is imported.
    """
    import os

    text = os.environ.get("NUMBA_NUM_THREADS")
    if text is None:
        return None
    stripped = text.strip()
    if not (stripped.isascii() and stripped.isdigit()) or int(stripped) < 1:
        return (f"NUMBA_NUM_THREADS={text!r}: numba takes a whole number of threads ≥ 1;"
                " give one (e.g. 1) or unset it")  # fmt: skip
    return None


_NUMBA_UNPARSED = r"Environment variable '\w+' is defined but its associated value"


def _unparsed(warning: str) -> str:
    """The warning numba gives of an environment variable it cannot parse, as one line."""
    import re

    found = re.match(r"Environment variable '(\w+)' is defined but its associated value '(.*?)' could not", warning)
    if found is None:
        return " ".join(warning.split("\n", 1)[0].split())
    return f"{found[1]}={found[2]!r}: numba cannot read this value; give one it accepts, or unset {found[1]}"


def run_cli(argv: list[str] | None = None) -> int:
    """Parse ``argv`` and run the command; returns the exit code (:func:`amfc_pin.cli.main.run_cli`).

    ``amfc-pin``, ``--help``, ``--version`` and a mistyped command are answered by the light parser,
    without importing numpy, Pinocchio or numba.
    """
    argv = sys.argv[1:] if argv is None else list(argv)
    if names_a_command(argv):
        problem = environment_problem()
        if problem is not None:
            print(f"amfc-pin: error: {problem}", file=sys.stderr)
            return ExitCode.BAD_INPUT
        from .. import signals

        # numpy, Pinocchio and numba load native code here; a signal's exception raised in the middle of
        # an extension's initialization can leave it half set up, and the interpreter's clean-up then
        # crashes (a SIGSEGV seen once in ~750 SIGTERMs). So a signal during these imports (~0.5 s) waits,
        # and is raised when they are done; numpy's BLAS threads, started here, never take one. (scipy and
        # the compiled kernels load later, at their first use, deferred the same way: signals.load,
        # jit.entry_point.)
        with signals.deferred(), warnings.catch_warnings():
            # numba warns, with a traceback, of a NUMBA_* variable it cannot parse, and goes on without it
            warnings.filterwarnings("error", message=_NUMBA_UNPARSED, category=RuntimeWarning)
            try:
                from .main import run_cli as full
            except RuntimeWarning as exc:
                print(f"amfc-pin: error: {_unparsed(str(exc))}", file=sys.stderr)
                return ExitCode.BAD_INPUT

        return full(argv)
    try:
        light_parser().parse_args(argv)
    except AmfcPinError as exc:
        print(f"amfc-pin: error: {' '.join(str(exc).split())}", file=sys.stderr)
        return ExitCode.BAD_INPUT
    return ExitCode.OK  # not reached: without a command argparse prints help, a version or an error
