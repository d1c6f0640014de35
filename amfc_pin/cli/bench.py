"""``amfc-pin bench``: the pytest-benchmark step timings as a CSV report (:mod:`amfc_pin.bench.runner`)."""

from __future__ import annotations

import argparse

from ..bench.runner import benchmarks_path, require_pytest
from ..bench.runner import command as run_benchmarks
from ..outputs import prepare_outputs


def command(args: argparse.Namespace) -> int:
    """Run the benchmarks (in a subprocess) and write their report; the exit code."""
    require_pytest()  # one line naming the extra to install, before anything is made
    benchmarks_path()  # refuse a missing benchmarks folder before any output folder is made
    prepare_outputs([("--out", args.out)])
    return run_benchmarks(args.out, args.quiet, args.commands)
