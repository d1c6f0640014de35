"""``amfc-pin opcount``: Table IV by execution on each robot, printed, and written as a CSV and a plot."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from ..errors import ExitCode
from ..outputs import prepare_outputs
from ..report.files import write_csv
from .options import _inputs


def command(args: argparse.Namespace) -> int:
    """Count, print and write the table (:func:`opcount_command`); the exit code."""
    prepare_outputs([("--out", args.out), ("--plot", args.plot)], _inputs(args))
    return opcount_command(args.out, args.plot, args.quiet, robots=args.robots, every_row=args.all)


def opcount_command(
    out: str | Path | None,
    plot: str | Path | None,
    quiet: bool,
    robots: Sequence[str] | None = None,
    every_row: bool = False,
) -> int:
    """Count every step on each robot, print the table, write the CSV and the plot.

    Without ``robots`` the default robots are counted (the named arms and chain-2 … chain-30); the
    table then shows the named arms' rows and the chains in brief (:func:`_chain_summary`), unless
    ``every_row``. Robots asked for by name are printed in full. The CSV always has every row.
    """
    from ..opcount.count import count_table
    from ..opcount.table import COLUMNS as COUNT_COLUMNS
    from ..opcount.table import csv_rows, format_table
    from ..plant.arms import ROBOTS, load_robot

    names = ROBOTS if robots is None else tuple(robots)
    for name in names:
        if name not in ROBOTS:
            load_robot(name)  # raises, listing the accepted names
    show = not quiet and sys.stderr.isatty()

    def progress(name: str) -> None:
        sys.stderr.write(f"\rcounting operations on {name:<10}")
        sys.stderr.flush()

    rows = count_table(names, progress if show else None)
    if show:
        sys.stderr.write("\r" + " " * 40 + "\r")
        sys.stderr.flush()
    chains = [row for row in rows if row.robot.startswith("chain-")]
    if robots is None and not every_row and chains:
        sys.stdout.write(format_table([row for row in rows if not row.robot.startswith("chain-")]))
        sys.stdout.write(_chain_summary(chains, out))
    else:
        sys.stdout.write(format_table(rows))
    if out is not None:
        write_csv(out, COUNT_COLUMNS, csv_rows(rows))
    if plot is not None:
        from ..report.figures import plot_counts
        from ..report.files import save_figure

        save_figure(plot_counts(rows), plot)
    return ExitCode.OK


def _chain_summary(chains: Sequence[Any], out: str | Path | None) -> str:
    """The chains' counts in brief: per controller, multiplications / additions at the smallest, 12 and largest n."""
    sizes = sorted({row.n for row in chains})
    shown = list(dict.fromkeys(n for n in (sizes[0], 12, sizes[-1]) if n in sizes))
    names = list(dict.fromkeys(row.controller for row in chains))
    counts = {(row.controller, row.n): row.ops for row in chains}
    every = f"every row: --all, or the CSV ({out})" if out is not None else "every row: --all, or --out FILE.csv"
    lines = [f"\nchain-{sizes[0]} … chain-{sizes[-1]} ({len(sizes)} generated chains), mult. / add. per step"
             f" ({every}):",
             f"  {'controller':<22}" + "".join(f"{f'n = {n}':>16}" for n in shown)]  # fmt: skip
    for name in names:
        cells = [counts.get((name, n)) for n in shown]
        lines.append(f"  {name:<22}" + "".join(f"{'—' if c is None else f'{c.multiplications} / {c.additions}':>16}"
                                              for c in cells))  # fmt: skip
    return "\n".join(lines) + "\n"
