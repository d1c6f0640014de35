"""``amfc-pin sweep``: a sweep spec run into a folder on the executor (:mod:`amfc_pin.report.sweeps`)."""

from __future__ import annotations

import argparse
import os
import sys

from ..errors import ExitCode
from ..report.sweeps import run_sweep
from ..study.sweep import parse, read_spec
from .options import _executor


def command(args: argparse.Namespace) -> int:
    """Read and check the spec, run the sweep, print what it did; the exit code."""
    from ..study.evaluate import DESIGN_SETS, read_design_values

    designs = args.designs
    override = designs if designs in (None, *DESIGN_SETS) else read_design_values(designs)
    spec = parse(read_spec(args.spec), limit=args.limit, samples=args.samples, designs=override)
    source = args.spec if os.path.isfile(args.spec) else None
    with _executor(args) as executor:
        report = run_sweep(spec, args.out, executor, resume=args.resume, quiet=args.quiet, source=source)
    where = f"the cluster at {args.scheduler}" if args.scheduler else f"{report.workers} worker(s)"
    speed = ""
    if report.ran and report.wall_s > 0:
        factor = report.simulated_s / report.wall_s
        speed = f": {factor:.0f}× real time, {factor / report.workers:.0f}× per worker"
    print(f"{spec.name}: {report.total} runs ({report.ran} run now, {report.diverged} diverged) on {where}"
          f" in {report.wall_s:.1f} s{speed}")  # fmt: skip
    print("wrote " + ", ".join(str(p) for p in report.outputs))
    if report.diverged:
        print(f"amfc-pin: {report.diverged} of {report.total} runs diverged; see the status column of"
              f" {args.out / 'runs.csv'}", file=sys.stderr)  # fmt: skip
        return ExitCode.DIVERGED
    return ExitCode.OK
