"""``amfc-pin reproduce``: the paper's study, run on Pinocchio, written as tracking.csv, Tables II-IV, Figs 2-3."""

from __future__ import annotations

import argparse
from pathlib import Path

from ..control import registry
from ..outputs import prepare_outputs
from ..report.paper import OUTPUTS, write_reproduction
from ..report.progress import Progress
from ..study.paper_study import paper_study, reproduce
from .options import _base_spec, _check_buildable, _designs, _executor, _grid_exit_code, _inputs, _print_gains


def command(args: argparse.Namespace) -> int:
    """Check the options, run the study, write its files and print its tables; the exit code."""
    specs = paper_study(_base_spec(args), {k: v for k, v in _designs(args, registry.names()).items() if v})
    _check_buildable(specs)
    out = Path(args.out)
    with _executor(args) as executor:
        prepare_outputs([(f"--out {name}", out / name) for name in OUTPUTS], _inputs(args))
        progress = Progress("reproduce", quiet=args.quiet)
        study = reproduce(specs, executor, progress.update)
        progress.done()
    tables = write_reproduction(study, out)
    _print_gains(specs)
    print(tables["table2"], end="\n\n")
    print(tables["table3"], end="\n\n")
    peaks = [f"{command} {payload:g} kg {peak:.0f}" for command, payload, peak in study.amfc_peaks()]
    print("AMFC peak torque, max over joints [N·m]: " + ", ".join(peaks))
    print(f"wrote {out}/tracking.csv, table2.csv, table3.csv, table4.csv, fig2.png, fig3.png")
    return _grid_exit_code(study.results, "tracking.csv")
