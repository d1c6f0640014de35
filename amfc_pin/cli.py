"""The ``amfc-pin`` command line: a thin layer over the study, the reports and the figures.

Exit codes: 0 success; 2 bad input (one line ``amfc-pin: error: ...`` on stderr); 3 a run
diverged (``simulate``), or some cell did (``compare``, ``reproduce``: the reports are still
written, with the cell's ``status``); 1 a benchmark failed (``bench``); 130 interrupted by Ctrl-C;
141 stdout closed by its reader; 143 terminated by SIGTERM.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path
from typing import TypeVar

from . import __version__
from .commands import COMMANDS, DEFAULT_DURATION
from .controllers import CONTROLLER_NAMES
from .controllers.amfc import DEFAULT_DESIGN, FORMS, FULL_FORM_DESIGN, default_design
from .errors import AmfcPinError, SimulationDiverged
from .experiment import BELIEFS, RunSpec, joint_metrics, run
from .progress import Progress
from .report import SERIES_FLOAT_FORMAT, prepare_folder, write_csv
from .simulator import DEFAULT_TS
from .study import (
    TABLE_COLUMNS,
    TRACKING_COLUMNS,
    amfc_results,
    any_diverged,
    format_paper_table,
    format_tracking,
    paper_study,
    paper_table_rows,
    run_grid,
    tracking_rows,
)
from .validate import choice, finite_number

T = TypeVar("T")
EXIT_BAD_INPUT = 2
EXIT_DIVERGED = 3
DEFAULT_OUT = Path("results")

EPILOG = """examples:
  amfc-pin reproduce                      # Tables II-IV and Figs 2-3 into results/
  amfc-pin simulate --controller amfc --command ramp --payload 5 --plot run.png
  amfc-pin compare --command step --payloads 0,2.5,5 --out compare.csv
  amfc-pin opcount --out opcount.csv --plot opcount.png
  amfc-pin bench --out bench.csv
"""


class _Parser(argparse.ArgumentParser):
    """argparse whose usage errors are one line and exit 2, like every other bad input."""

    def error(self, message: str) -> None:  # type: ignore[override]
        raise AmfcPinError(f"{message} (see '{self.prog} --help')")


def _argument(parse: Callable[[str], T]) -> Callable[[str], T]:
    """Let argparse print our message: it replaces a ValueError's text with a generic one."""

    def wrapped(text: str) -> T:
        try:
            return parse(text)
        except AmfcPinError as exc:
            raise argparse.ArgumentTypeError(str(exc)) from None

    wrapped.__name__ = parse.__name__
    return wrapped


def _number(name: str, minimum: float | None = None, strict: bool = False) -> Callable[[str], float]:
    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            raise AmfcPinError(f"{name} must be a number, got {text!r}") from None
        return finite_number(value, name, minimum=minimum, strict=strict)

    return _argument(parse)


def _items(text: str, what: str, example: str) -> list[str]:
    """Comma-separated items: none empty, none twice."""
    parts = [part.strip() for part in text.split(",")]
    if not text.strip() or any(not part for part in parts):
        raise AmfcPinError(f"{what} takes a comma-separated list with no empty item, e.g. {example}; got {text!r}")
    if len(set(parts)) != len(parts):
        raise AmfcPinError(f"{what} lists an item twice: {text!r}")
    return parts


def _number_list(name: str) -> Callable[[str], list[float]]:
    def parse(text: str) -> list[float]:
        one = _number(name, minimum=0.0)
        values = [one(part) for part in _items(text, name, "0,2.5,5")]
        if len(set(values)) != len(values):
            raise AmfcPinError(f"{name} lists a value twice: {text!r}")
        return values

    return _argument(parse)


@_argument
def _robot_list(text: str) -> list[str]:
    from .robots import CHAIN_SIZES, NAMED_ROBOTS, ROBOTS

    names = _items(text, "--robots", "puma600,ur5")
    for name in names:
        if name not in ROBOTS:
            raise AmfcPinError(
                f"unknown robot {name!r}; accepted: {', '.join(NAMED_ROBOTS)},"
                f" chain-N for N = {CHAIN_SIZES[0]} … {CHAIN_SIZES[-1]}"
            )
    return names


@_argument
def _controller_list(text: str) -> list[str]:
    return [choice(name, "controller", CONTROLLER_NAMES) for name in _items(text, "--controllers", "amfc,newton-euler")]


def _add_run_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--ts", type=_number("Ts [s]", 0.0, True), default=DEFAULT_TS, help="sampling period [s] (1e-3)")
    p.add_argument("--duration", type=_number("duration [s]", 0.0, True), default=DEFAULT_DURATION,
                   help="run length [s] (4)")  # fmt: skip
    p.add_argument("--omega", type=_number("ω [rad/s]", 0.0, True), default=None,
                   help="reference-model ω [rad/s] (paper: 3 step, 5 ramp)")  # fmt: skip
    p.add_argument("--zeta", type=_number("ζ", 0.0, True), default=1.0, help="reference-model ζ (1)")
    p.add_argument("--belief", default="unloaded", help="model given to the baselines: unloaded|true")
    p.add_argument("--form", default="decoupled", help="AMFC form: decoupled|full (decoupled)")
    p.add_argument("--urdf", default=None, help="another PUMA 600 URDF for the plant and the believed models")
    for flag, field, sym in (("--f", "f", "F"), ("--f-prime", "f_prime", "F'"), ("--m", "m", "M"),
                             ("--m-prime", "m_prime", "M'")):  # fmt: skip
        p.add_argument(flag, type=_number(f"AMFC {sym}"), default=None,
                       help=f"AMFC design {sym}, every joint ({getattr(DEFAULT_DESIGN, field):g};"
                            f" {getattr(FULL_FORM_DESIGN, field):g} with --form full)")  # fmt: skip
    p.add_argument("--q", type=_number_list_signed("Q weight"), default=None, metavar="POS,VEL",
                   help="Q = diag(POS…, VEL…) of eq. (13) (10,1)")  # fmt: skip
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")


def _number_list_signed(name: str) -> Callable[[str], tuple[float, ...]]:
    def parse(text: str) -> tuple[float, ...]:
        one = _number(name)
        values = tuple(one(part.strip()) for part in text.split(","))
        if len(values) != 2:
            raise AmfcPinError(f"{name}s take two values, POS,VEL (e.g. 10,1), got {text!r}")
        return values

    return _argument(parse)


def _specs(args: argparse.Namespace, grid: list[tuple[str, str, float]]) -> list[RunSpec]:
    """One checked RunSpec per (controller, command, payload).

    Every bad setting is refused here, before any folder is made or any run starts.
    """
    choice(args.belief, "believed model (--belief)", BELIEFS)
    choice(args.form, "AMFC form (--form)", FORMS)
    overrides = {k: getattr(args, k) for k in ("f", "f_prime", "m", "m_prime") if getattr(args, k) is not None}
    design = replace(default_design(args.form), **overrides)
    if args.urdf is not None:
        from .robot import load_puma600

        load_puma600(0.0, args.urdf)  # a bad URDF is named before anything else runs
    specs = [
        RunSpec(
            controller,
            command,
            payload,
            ts=args.ts,
            duration=args.duration,
            belief=args.belief,
            omega=args.omega,
            zeta=args.zeta,
            design=design,
            form=args.form,
            urdf=args.urdf,
            q_weights=args.q if controller == "amfc" else None,
        )
        for controller, command, payload in grid
    ]
    _check_buildable(specs)
    return specs


def _check_buildable(specs: list[RunSpec]) -> None:
    """Build each distinct controller once: refuses ω·Ts too coarse, a bad Q or design, ... before any run."""
    from .experiment import build_controller

    built = set()
    for spec in specs:
        if (spec.controller, spec.command, spec.belief) not in built:
            build_controller(spec)
            built.add((spec.controller, spec.command, spec.belief))


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``amfc-pin``."""
    parser = _Parser(prog="amfc-pin", description=__doc__.splitlines()[0], epilog=EPILOG,
                     formatter_class=argparse.RawDescriptionHelpFormatter)  # fmt: skip
    parser.add_argument("--version", action="version", version=f"amfc-pin {__version__}")
    sub = parser.add_subparsers(dest="command_name", metavar="COMMAND", required=True, parser_class=_Parser)

    p = sub.add_parser("reproduce", help="the paper's study: tracking.csv, Tables II-IV, Figs 2-3")
    p.add_argument("--out", type=Path, default=DEFAULT_OUT, help="output folder (results/)")
    _add_run_options(p)

    p = sub.add_parser("simulate", help="one closed-loop run with a printed summary")
    p.add_argument("--controller", default="amfc", help=f"one of {', '.join(CONTROLLER_NAMES)} (amfc)")
    p.add_argument("--command", default="step", help="step|ramp (step)")
    p.add_argument("--payload", type=_number("payload [kg]", 0.0), default=0.0, help="true payload [kg] (0)")
    p.add_argument("--csv", type=Path, default=None, help="write the time series to this CSV")
    p.add_argument("--plot", type=Path, default=None, help="write a PNG of the run")
    _add_run_options(p)

    p = sub.add_parser("compare", help="controllers × payloads on one command, as one table")
    p.add_argument("--controllers", type=_controller_list, default=list(CONTROLLER_NAMES),
                   help="comma-separated (amfc,computed-torque,newton-euler)")  # fmt: skip
    p.add_argument("--command", default="step", help="step|ramp (step)")
    p.add_argument("--payloads", type=_number_list("payload [kg]"), default=[0.0, 2.5, 5.0],
                   help="comma-separated [kg] (0,2.5,5)")  # fmt: skip
    p.add_argument("--out", type=Path, default=None, help="write the table (tracking.csv columns) to this CSV")
    _add_run_options(p)

    p = sub.add_parser("opcount", help="Table IV: operations per control step, counted by execution")
    p.add_argument("--robots", type=_robot_list, default=None,
                   help="comma-separated robots (puma600,ur5,xarm7,chain-2 … chain-30)")  # fmt: skip
    p.add_argument("--out", type=Path, default=None, help="write the counts to this CSV")
    p.add_argument("--plot", type=Path, default=None, help="write a log-log PNG of cost against n")
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")

    p = sub.add_parser("bench", help="pytest-benchmark step timings, as a CSV report")
    p.add_argument("--out", type=Path, default=None, help="write the report to this CSV")
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")
    return parser


def _cmd_reproduce(args: argparse.Namespace) -> int:
    out: Path = args.out
    specs = paper_study(_specs(args, [("amfc", "step", 0.0)])[0])
    _check_buildable(specs)
    for name in ("tracking.csv", "table2.csv", "table3.csv", "table4.csv", "fig2.png", "fig3.png"):
        prepare_folder(out / name)
    progress = Progress("reproduce", quiet=args.quiet)
    cells = run_grid(specs, progress.update, keep_result=lambda spec: spec.controller == "amfc")
    progress.done()
    write_csv(out / "tracking.csv", TRACKING_COLUMNS, tracking_rows(cells))
    tables = {}
    titles = (
        ("step", "table2", "Table II: max position tracking error, step command"),
        ("ramp", "table3", "Table III: max position tracking error, ramp command"),
    )
    for command, name, title in titles:
        rows = paper_table_rows(cells, command)
        write_csv(out / f"{name}.csv", TABLE_COLUMNS, rows)
        tables[name] = format_paper_table(f"{title} (AMFC, ours vs paper)", rows)
    from .opcount import write_table4

    write_table4(out / "table4.csv")
    from .plots import paper_figure

    paper_figure(amfc_results(cells, "step"), "Fig. 2: AMFC, step command, joint 2 (and ΔK_r of joint 3)",
                 out / "fig2.png")  # fmt: skip
    paper_figure(amfc_results(cells, "ramp"), "Fig. 3: AMFC, saturated ramp command, joint 2 (and ΔK_r of joint 3)",
                 out / "fig3.png")  # fmt: skip
    print(tables["table2"], end="\n\n")
    print(tables["table3"], end="\n\n")
    peaks = [
        f"{c.spec.command} {c.spec.payload:g} kg {max(m.max_abs_torque_nm for m in c.metrics):.0f}"
        for c in cells
        if c.spec.controller == "amfc" and c.metrics is not None
    ]
    print("AMFC peak torque, max over joints [N·m]: " + ", ".join(peaks))
    print(f"wrote {out}/tracking.csv, table2.csv, table3.csv, table4.csv, fig2.png, fig3.png")
    return _grid_exit_code(cells, "tracking.csv")


def _cmd_simulate(args: argparse.Namespace) -> int:
    choice(args.controller, "controller", CONTROLLER_NAMES)
    choice(args.command, "command", COMMANDS)
    (spec,) = _specs(args, [(args.controller, args.command, args.payload)])
    _require_distinct(args.csv, args.plot, "--csv and --plot")
    for path in (args.csv, args.plot):
        if path is not None:
            prepare_folder(path)
    try:
        result = run(spec)
    except SimulationDiverged as exc:
        print(f"amfc-pin: {spec.controller} at payload {spec.payload:g} kg: {exc}", file=sys.stderr)
        return EXIT_DIVERGED
    metrics = joint_metrics(result)
    print(f"{spec.controller}, {spec.command} command, payload {spec.payload:g} kg (unknown to the controller"
          f"{'' if spec.controller == 'amfc' or spec.belief == 'unloaded' else '; baseline told the true model'}),"
          f" Ts = {spec.ts * 1e3:g} ms, {spec.duration:g} s")  # fmt: skip
    print(f"{'joint':>5} {'max |x-q| [deg]':>16} {'rms [deg]':>10} {'max |u| [N·m]':>14}")
    for j, m in enumerate(metrics, start=1):
        print(f"{j:>5} {m.max_error_deg:>16.4f} {m.rms_error_deg:>10.4f} {m.max_abs_torque_nm:>14.1f}")
    if args.csv is not None:
        n = result.q.shape[1]
        columns = ["t_s"] + [f"{k}{i + 1}_{u}" for k, u in (("q", "rad"), ("qd", "rad_s"), ("u", "nm"),
                                                             ("x", "rad"), ("r", "rad")) for i in range(n)]  # fmt: skip
        x, r = result.logs["x"], result.logs["r"]
        rows = (
            (float(result.t[k]), *map(float, result.q[k]), *map(float, result.qd[k]), *map(float, result.u[k]),
             *map(float, x[k, :n]), *map(float, r[k]))
            for k in range(len(result.t))
        )  # fmt: skip
        print(f"wrote {write_csv(args.csv, columns, rows, SERIES_FLOAT_FORMAT)}")
    if args.plot is not None:
        from .plots import run_figure

        title = f"{spec.controller}, {spec.command}, payload {spec.payload:g} kg"
        print(f"wrote {run_figure(result, title, args.plot)}")
    return 0


def _cmd_compare(args: argparse.Namespace) -> int:
    choice(args.command, "command", COMMANDS)
    specs = _specs(args, [(c, args.command, p) for c in args.controllers for p in args.payloads])
    if args.out is not None:
        prepare_folder(args.out)
    progress = Progress("compare", quiet=args.quiet)
    cells = run_grid(specs, progress.update)
    progress.done()
    rows = tracking_rows(cells)
    print(format_tracking(rows))
    if args.out is not None:
        print(f"wrote {write_csv(args.out, TRACKING_COLUMNS, rows)}")
    return _grid_exit_code(cells, str(args.out) if args.out is not None else "the table")


def _grid_exit_code(cells: list, where: str) -> int:
    """0, or :data:`EXIT_DIVERGED` with one line on stderr if any cell of the grid diverged."""
    if any_diverged(cells):
        print(f"amfc-pin: some runs diverged; see the status column of {where}", file=sys.stderr)
        return EXIT_DIVERGED
    return 0


def _require_distinct(a: Path | None, b: Path | None, flags: str) -> None:
    """Refuse two output options that name one file (the second write would replace the first)."""
    if a is not None and b is not None and a.resolve() == b.resolve():
        raise AmfcPinError(f"{flags} name the same file {str(a)!r}; give two names")


def _cmd_opcount(args: argparse.Namespace) -> int:
    _require_distinct(args.out, args.plot, "--out and --plot")
    for path in (args.out, args.plot):
        if path is not None:
            prepare_folder(path)
    from .opcount import command

    return command(args.out, args.plot, args.quiet, robots=args.robots)


def _cmd_bench(args: argparse.Namespace) -> int:
    from .bench import benchmarks_path, command

    benchmarks_path()  # refuse a missing benchmarks folder before any output folder is made
    if args.out is not None:
        prepare_folder(args.out)

    return command(args.out, args.quiet)


COMMAND_HANDLERS = {
    "reproduce": _cmd_reproduce,
    "simulate": _cmd_simulate,
    "compare": _cmd_compare,
    "opcount": _cmd_opcount,
    "bench": _cmd_bench,
}


def run_cli(argv: list[str] | None = None) -> int:
    """Parse ``argv`` and run the command; returns the exit code. Signals: see :mod:`amfc_pin.entry`."""
    try:
        args = build_parser().parse_args(argv)
        return COMMAND_HANDLERS[args.command_name](args)
    except SimulationDiverged as exc:
        print(f"amfc-pin: {exc}", file=sys.stderr)
        return EXIT_DIVERGED
    except AmfcPinError as exc:
        message = " ".join(str(exc).split())
        print(f"amfc-pin: error: {message}", file=sys.stderr)
        return EXIT_BAD_INPUT


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``amfc-pin`` (the console script calls :func:`amfc_pin.entry.main`)."""
    from .entry import main as entry_main

    return entry_main(argv)


if __name__ == "__main__":
    sys.exit(main())
