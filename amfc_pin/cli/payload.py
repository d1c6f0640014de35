"""``amfc-pin payload-estimate``: Slotine-Li's inferred payload at the arm's three loads (the paper's on the PUMA)."""

from __future__ import annotations

import argparse

from ..errors import ExitCode
from ..outputs import prepare_outputs
from ..paper import COMMANDS
from ..plant.puma600 import WRIST_CENTRE_FRAME
from ..report.figures import payload_figure
from ..report.files import SERIES_FLOAT_FORMAT, write_csv
from ..study.payload import CONTROLLER, carrying_link, format_estimates, payload_runs
from ..validate import choice
from .options import _inputs, _specs


def command(args: argparse.Namespace) -> int:
    """Run Slotine-Li at the three loads, print its estimates, write the CSV and the figure; the exit code."""
    choice(args.command, "command", COMMANDS)
    loads = _loads(args)
    specs = _specs(args, [(CONTROLLER, args.command, load) for load in loads])
    prepare_outputs([("--out", args.out), ("--csv", args.csv)], _inputs(args))
    base = specs[0]
    frame = base.payload_frame or base.arm.tool_frame
    where = "the wrist centre" if frame == WRIST_CENTRE_FRAME else frame
    on = f"{base.robot}, " if base.arm.in_titles else ""
    estimates = payload_runs(base, loads)
    print(f"Slotine-Li, {on}{args.command} command: link {carrying_link(base.arm.model, frame)}'s estimate against a"
          f" point mass at {where} (Ts = {base.ts * 1e3:g} ms, {base.duration:g} s; fractions of the true"
          " change)")  # fmt: skip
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
        title = f"Slotine-Li's inferred payload, {on}{args.command} command (point mass at {where})"
        print(f"wrote {payload_figure(estimates, title, args.out)}")
    return ExitCode.OK


def _loads(args: argparse.Namespace) -> tuple[float, ...]:
    """The true payloads [kg]: the arm's default ones (the paper's 0, 2.5, 5 kg on the PUMA)."""
    from ..plant.arms import cached_robot

    return cached_robot(args.robot).default_payloads
