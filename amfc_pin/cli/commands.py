"""The command table and the light parser: ``amfc-pin --help`` and ``--version`` without numpy, Pinocchio or numba.

:func:`amfc_pin.cli.dispatch.run_cli` builds :mod:`amfc_pin.cli.main`'s full parser (which imports the
registry and so the controllers) only when a subcommand is named; the top-level help, ``--version``
and usage errors come from :func:`light_parser`, which has the same top-level options and
subcommands with the same help lines (``tests/test_cli.py`` checks that both print the same help).
"""

from __future__ import annotations

import argparse
import importlib.metadata

from .. import TYPE_CHECKING
from ..errors import AmfcPinError

if TYPE_CHECKING:  # typing costs ~4 ms at start-up
    from typing import Any

DESCRIPTION = "The ``amfc-pin`` command line: a thin layer over the study, the reports and the figures."
COMMANDS = {
    "reproduce": "the paper's study: tracking.csv, Tables II-IV, Figs 2-3",
    "simulate": "one closed-loop run with a printed summary",
    "compare": "controllers × payloads on one command, as one table",
    "opcount": "Table IV: operations per control step, counted by execution",
    "payload-estimate": "Slotine-Li's inferred payload (its link's Δm̂, Δĥ) at three loads (0, 2.5, 5 kg on the PUMA)",
    "bench": "pytest-benchmark step timings, as a CSV report",
    "tune": "one tuning procedure for every controller: seeded training scenarios, default or tuned by validation",
    "evaluate": "held-out scenarios under rated limits, every controller tuned",
    "sweep": "many runs from a TOML spec (grid or monte-carlo) on Dask: runs.csv, summary.csv, figures",
    "report": "one static HTML page of the tables, figures, designs and commands found in a folder",
}
EPILOG = """examples:
  amfc-pin reproduce                      # Tables II-IV and Figs 2-3 into results/
  amfc-pin simulate --controller amfc --command ramp --payload 5 --plot run.png
  amfc-pin compare --command step --payloads 0,2.5,5 --out compare.csv
  amfc-pin opcount --out opcount.csv --plot opcount.png
  amfc-pin bench --out bench.csv
  amfc-pin payload-estimate --out payload.png   # Slotine-Li's inferred payload, three loads
  amfc-pin sweep robustness --out robustness   # a shipped spec (sweeps/robustness.toml)
  amfc-pin report results --out results.html  # one page of what reproduce (or evaluate, tune, sweep) wrote
"""


class Parser(argparse.ArgumentParser):
    """argparse whose usage errors are one line and exit 2, like every other bad input.

    No abbreviations: ``tune --q=0,1`` would be taken for ``--quiet`` and refused in its name, and
    ``tune --q`` would quietly be ``--quiet``; an option is only ever the one typed.
    """

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        kwargs.setdefault("allow_abbrev", False)
        super().__init__(*args, **kwargs)

    def error(self, message: str) -> None:  # type: ignore[override]
        """Raise the usage error as :class:`AmfcPinError` (one line, exit 2)."""
        raise AmfcPinError(f"{message} (see '{self.prog} --help')")

    def parse_args(self, args: Any = None, namespace: Any = None) -> argparse.Namespace:  # type: ignore[override]
        """Parse ``args``; an argument no option takes is refused with the help of the command it was given to."""
        parsed, extras = self.parse_known_args(args, namespace)
        if extras:
            command = getattr(parsed, "command_name", None)
            prog = f"{self.prog} {command}" if command else self.prog
            raise AmfcPinError(f"unrecognized arguments: {' '.join(extras)} (see '{prog} --help')")
        return parsed


def version() -> str:
    """The installed version of amfc-pin."""
    try:
        return importlib.metadata.version("amfc-pin")
    except importlib.metadata.PackageNotFoundError:
        return "unknown (not installed)"


def top_parser() -> tuple[argparse.ArgumentParser, argparse._SubParsersAction]:
    """The top-level parser and its subcommand action (no subcommand added yet)."""
    parser = Parser(prog="amfc-pin", description=DESCRIPTION.splitlines()[0], epilog=EPILOG,
                    formatter_class=argparse.RawDescriptionHelpFormatter)  # fmt: skip
    parser.add_argument("--version", action="version", version=f"amfc-pin {version()}")
    sub = parser.add_subparsers(dest="command_name", metavar="COMMAND", required=True, parser_class=Parser)
    return parser, sub


def light_parser() -> argparse.ArgumentParser:
    """The top level only: every subcommand with its help line, none of their options."""
    parser, sub = top_parser()
    for name, text in COMMANDS.items():
        sub.add_parser(name, help=text)
    return parser
