"""``amfc-pin payload-estimate``: Slotine-Li's inferred payload at the paper's three loads."""

from __future__ import annotations

import argparse

from ..errors import ExitCode
from ..paper import COMMANDS, LOADS_KG
from ..report.figures import payload_figure
from ..report.files import SERIES_FLOAT_FORMAT, prepare_outputs, write_csv
from ..study.payload import CONTROLLER, format_estimates, payload_runs
from ..validate import choice
from .options import _inputs, _specs


def command(args: argparse.Namespace) -> int:
    """Run Slotine-Li at the three loads, print its estimates, write the CSV and the figure; the exit code."""
    choice(args.command, "command", COMMANDS)
    specs = _specs(args, [(CONTROLLER, args.command, load) for load in LOADS_KG])
    prepare_outputs([("--out", args.out), ("--csv", args.csv)], _inputs(args))
    estimates = payload_runs(specs[0], LOADS_KG)
    print(f"Slotine-Li, {args.command} command: link 3's estimate against a point mass at the wrist centre"
          f" (Ts = {specs[0].ts * 1e3:g} ms, {specs[0].duration:g} s; fractions of the true change)")  # fmt: skip
    print(format_estimates(estimates))
    if args.csv is not None:
        columns = ["payload_kg", "t_s", "delta_mass_kg", "delta_hx_kg_m", "delta_hy_kg_m", "delta_hz_kg_m",
                   "true_delta_mass_kg", "true_delta_hx_kg_m", "true_delta_hy_kg_m", "true_delta_hz_kg_m"]  # fmt: skip
        rows = (
            (load, float(est.t[k]), float(est.delta_mass[k]), *map(float, est.delta_first_moment[k]),
             est.true_delta_mass, *map(float, est.true_delta_first_moment))
            for load, est in sorted(estimates.items())
            for k in range(len(est.t))
        )  # fmt: skip
        print(f"wrote {write_csv(args.csv, columns, rows, SERIES_FLOAT_FORMAT)}")
    if args.out is not None:
        title = f"Slotine-Li's inferred payload, {args.command} command (point mass at the wrist centre)"
        print(f"wrote {payload_figure(estimates, title, args.out)}")
    return ExitCode.OK
