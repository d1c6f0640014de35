"""The ``amfc-pin`` command line: a thin layer over the study, the reports and the figures.

Exit codes: :class:`amfc_pin.errors.ExitCode` (the README's table lists them).
"""

from __future__ import annotations

import argparse
import dataclasses
import importlib
import sys
from pathlib import Path
from typing import Any

import numpy as np

from .. import signals
from ..control import registry
from ..errors import AmfcPinError, ExitCode, SimulationDiverged
from ..outputs import prepare_outputs, protected
from ..paper import COMMANDS
from ..plant.arms import PUMA_SCENARIO_PAYLOADS_KG, cached_robot
from ..report.files import write_csv
from ..report.progress import Progress
from ..report.runs import saturation_summary, write_run_csv
from ..study.batch import run_many
from ..study.evaluate import SPLIT_MOTION_COUNTS
from ..study.executor import Executor
from ..study.paper_study import TRACKING_COLUMNS, format_tracking
from ..study.result import run
from ..study.spec import DEFAULT_ROBOT, RunSpec
from ..study.sweep import shipped_specs
from ..validate import choice
from . import commands
from .opcount import opcount_command
from .options import (
    _add_designs_option,
    _add_executor_options,
    _add_robot_options,
    _add_run_options,
    _add_trajectory_option,
    _arm_list,
    _check_robot,
    _chosen_designs,
    _controller_list,
    _count,
    _delay_list,
    _drive_list,
    _executor,
    _folder,
    _grid_exit_code,
    _inputs,
    _items,
    _number,
    _number_list,
    _print_gains,
    _read_trajectory,
    _resolve_torque_limit,
    _robot_list,
    _specs,
    _torque_limit,
)

DEFAULT_OUT = Path("results")
DEFAULT_TUNE_OUT = Path("tune")
DEFAULT_EVALUATE_OUT = Path("evaluate")
TRAINING_RUNS = SPLIT_MOTION_COUNTS["train"] * len(PUMA_SCENARIO_PAYLOADS_KG)  # tune's runs per design on the PUMA
# (motions × payloads)
EVALUATE_FILES = ("evaluation.csv", "evaluation.png", "summary.csv", "paired.csv")  # what evaluate writes per arm
MIN_BUDGET = 10  # tune's smallest budget: one generation of study.tune.POPULATION designs
MAX_BUDGET = 100_000  # tune's largest: 600,000 closed-loop runs per controller
MAX_SEED = 2**32 - 1  # scipy's differential_evolution takes seeds below 2**32
MAX_RUNS = 1_000_000  # runs of a sweep (study.sweep.MAX_RUNS)


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``amfc-pin``."""
    parser, sub = commands.top_parser()

    p = sub.add_parser("reproduce", help=commands.COMMANDS["reproduce"])
    p.add_argument("--out", type=_folder("--out"), default=DEFAULT_OUT, help="output folder (results/)")
    _add_executor_options(p)
    _add_run_options(p)

    p = sub.add_parser("simulate", help=commands.COMMANDS["simulate"])
    p.add_argument("--controller", "--controllers", dest="controller", default="amfc",
                   help=f"one of {', '.join(registry.names())} (amfc); simulate runs one")  # fmt: skip
    p.add_argument("--command", default=None, help="step|ramp (step)")
    p.add_argument("--payload", type=_number("payload [kg]", 0.0), default=0.0, help="true payload [kg] (0)")
    p.add_argument("--csv", default=None, help="write the time series to this CSV")
    p.add_argument("--plot", default=None, help="write a PNG of the run")
    _add_run_options(p)
    _add_robot_options(p)
    _add_trajectory_option(p)

    p = sub.add_parser("compare", help=commands.COMMANDS["compare"])
    p.add_argument("--controllers", "--controller", dest="controllers", type=_controller_list,
                   default=list(registry.names()), help=f"comma-separated ({','.join(registry.names())})")  # fmt: skip
    _add_designs_option(p, "default", "default: default")
    p.add_argument("--command", default=None, help="step|ramp (step)")
    p.add_argument("--payloads", type=_number_list("payload [kg]"), default=None,
                   help="comma-separated [kg] (0,2.5,5 on the PUMA; 0, half and all of another arm's rated"
                        " payload, or 0)")  # fmt: skip
    p.add_argument("--out", default=None, help="write the table (tracking.csv columns) to this CSV")
    _add_executor_options(p)
    _add_run_options(p)
    _add_robot_options(p)
    _add_trajectory_option(p)

    p = sub.add_parser("opcount", help=commands.COMMANDS["opcount"])
    p.add_argument("--robots", type=_robot_list, default=None,
                   help="comma-separated robots (puma600,ur5,xarm7,chain-2 … chain-30)")  # fmt: skip
    p.add_argument("--out", default=None, help="write the counts to this CSV")
    p.add_argument("--plot", default=None, help="write a log-log PNG of cost against n")
    p.add_argument("--all", action="store_true",
                   help="print every robot's rows (by default the chains are summed up in a few lines; the CSV has"
                        " every row)")  # fmt: skip
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")

    p = sub.add_parser("payload-estimate", help=commands.COMMANDS["payload-estimate"])
    p.add_argument("--command", default="step", help="step|ramp (step)")
    p.add_argument("--out", default=None, help="write the figure (PNG) to this file")
    p.add_argument("--csv", default=None, help="write the time series to this CSV")
    _add_run_options(p)
    _add_robot_options(p)

    p = sub.add_parser("bench", help=commands.COMMANDS["bench"])
    p.add_argument("--out", default=None, help="write the report to this CSV")
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")
    p.add_argument("--commands", action="store_true",
                   help="also time tune (six controllers, budget 120) and evaluate as whole commands, on 2 workers,"
                        " and the 1620-run robustness sweep on 1 and 2 workers (about four minutes more)")  # fmt: skip

    p = sub.add_parser("tune", help=commands.COMMANDS["tune"])
    p.add_argument("--controllers", "--controller", dest="controller", type=_controller_list, default=None,
                   metavar="NAME[,NAME…]", help="controllers to tune (every registered one)")  # fmt: skip
    p.add_argument("--out", type=_folder("--out"), default=DEFAULT_TUNE_OUT, help="output folder: tune.csv, pareto.png,"
                   " tuned.json, validation.csv (tune/)")  # fmt: skip
    p.add_argument("--torque-limit", type=_torque_limit, default="rated", metavar="none|rated|N1,…,Nn",
                   help="applied-torque saturation during tuning (rated: the PUMA's 97.6,186.4,89.4 N·m, another"
                        " arm's URDF effort limits)")  # fmt: skip
    p.add_argument("--robot", default="puma600", metavar="NAME|PATH",
                   help="the arm to tune on (puma600; see simulate --help)")  # fmt: skip
    p.add_argument("--drive", default="ideal", help="drive train: ideal|puma560 (ideal)")
    p.add_argument("--budget", type=_count("--budget", MIN_BUDGET, MAX_BUDGET), default=None,
                   help=f"designs per controller, each on the {TRAINING_RUNS} training scenarios, at least {MIN_BUDGET}"
                        " (one generation) (120)")  # fmt: skip
    p.add_argument("--seed", type=_count("--seed", 0, MAX_SEED), default=None,
                   help=f"optimizer seed, a whole number from 0 to {MAX_SEED:,} (1983)")  # fmt: skip
    p.add_argument("--anti-windup", dest="anti_windup", default="off", metavar="off|conditional",
                   help="the variant the AMFC and Slotine-Li are tuned and validated in: off (the paper's law) or"
                        " conditional (adaptation paused while the command is saturated and pushing further out;"
                        " the controller then knows the torque limit) (off)")  # fmt: skip
    _add_executor_options(p)
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")

    p = sub.add_parser("evaluate", help=commands.COMMANDS["evaluate"])
    p.add_argument("--out", type=_folder("--out"), default=DEFAULT_EVALUATE_OUT,
                   help="output folder: evaluation.csv, evaluation.png, summary.csv, paired.csv"
                        " (evaluate/)")  # fmt: skip
    p.add_argument("--controllers", "--controller", dest="controllers", type=_controller_list, default=None,
                   help="comma-separated (every registered one)")  # fmt: skip
    _add_designs_option(p, "tuned", "default: tuned; an arm without a tuned file runs the defaults, scaled")
    p.add_argument("--drives", type=_drive_list, default=None,
                   help="comma-separated (ideal,puma560; ideal with --robots)")  # fmt: skip
    p.add_argument("--robots", type=_arm_list, default=None, metavar="NAME|PATH[,…]",
                   help="evaluate on each of these arms, one folder each in --out, and robots.csv (the PUMA alone,"
                        " its files in --out)")  # fmt: skip
    p.add_argument("--delays", type=_delay_list, default="0,1", metavar="D[,D…]",
                   help="computation delays [samples]: the law at sample k acts on the measurement of k - D"
                        " (0,1: off and one sample)")  # fmt: skip
    _add_executor_options(p)
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")

    p = sub.add_parser("sweep", help=commands.COMMANDS["sweep"])
    p.add_argument("spec", metavar="SPEC.toml", help="a sweep spec (TOML), or a shipped one by name:"
                   f" {', '.join(shipped_specs())}")  # fmt: skip
    p.add_argument("--out", type=_folder("--out"), required=True,
                   help="output folder: runs.csv, summary.csv, summary.png")  # fmt: skip
    _add_executor_options(p)
    p.add_argument("--resume", action="store_true", help="run only the runs missing from --out, then merge")
    _add_designs_option(p, None, "default: the spec's designs key, itself default when absent; --designs overrides it")
    p.add_argument("--limit", type=_count("--limit", 1, MAX_RUNS), default=None,
                   help="run only this many run ids (at least 1), spread evenly: a small-size check")  # fmt: skip
    p.add_argument("--samples", type=_count("--samples", 1, MAX_RUNS), default=None,
                   help="monte-carlo: this many samples instead, at least 1")  # fmt: skip
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")

    p = sub.add_parser("report", help=commands.COMMANDS["report"])
    p.add_argument("folder", metavar="DIR", help="a folder that reproduce, evaluate, tune or sweep wrote (or a parent)")
    p.add_argument("--out", default="report.html", metavar="FILE.html",
                   help="the page to write (report.html); it works opened from disk")  # fmt: skip
    return parser


def _cmd_simulate(args: argparse.Namespace) -> int:
    if "," in args.controller:
        given = [choice(name, "controller", registry.names())
                 for name in _items(args.controller, "--controller", "amfc")]  # fmt: skip
        if len(given) > 1:
            raise AmfcPinError(f"simulate runs one controller, got {len(given)}: {', '.join(given)};"
                               " compare runs several")  # fmt: skip
        args.controller = given[0]
    choice(args.controller, "controller", registry.names())
    _read_trajectory(args)
    choice(args.command, "command", COMMANDS)
    (spec,) = _specs(args, [(args.controller, args.command, args.payload)])
    prepare_outputs([("--csv", args.csv), ("--plot", args.plot)], _inputs(args))
    # A diverged run keeps its samples up to the last finite one: it is summarized and written, marked.
    result = run(spec, engine="pinocchio")
    if result.diverged and len(result.t) == 0:
        print(f"amfc-pin: {spec.controller} at payload {spec.payload:g} kg: {result.message}", file=sys.stderr)
        return ExitCode.DIVERGED
    limit_text = _limit_text(spec, getattr(args, "torque_limit", None))
    print(f"{spec.controller}, {_motion_text(spec)}, payload {spec.payload:g} kg (unknown to the controller"
          f"{'' if spec.belief == 'unloaded' else '; controller told the true model'}),"
          f" Ts = {spec.ts * 1e3:g} ms, {spec.duration:g} s" + _arm_text(spec))  # fmt: skip
    print(saturation_summary(result, limit_text))
    if result.diverged:
        print(f"diverged at t = {result.diverged_time:.4f} s (joint {result.diverged_joint}): the summary and the"
              f" files hold the run up to t = {float(result.t[-1]):.4f} s")  # fmt: skip
    if args.csv is not None:
        print(f"wrote {write_run_csv(args.csv, result)}")
    if args.plot is not None:
        from ..report.figures import run_figure

        motion = spec.command if spec.reference is None else f"trajectory {spec.reference.name}"
        title = f"{spec.controller}, {motion}, payload {spec.payload:g} kg"
        if spec.arm.in_titles:
            title += f", {spec.robot}"
        title += f"; drive {spec.drive}, torque limit {limit_text}"
        limit = None if spec.torque_limit is None else np.asarray(spec.torque_limit, dtype=float)
        mark = (result.diverged_time, result.diverged_joint) if result.diverged else None
        what = "reference model x" if spec.reference is None else f"trajectory x ({spec.reference.name})"
        print(f"wrote {run_figure(result, title, args.plot, torque_limit=limit, diverged=mark, reference=what)}")
    if result.diverged:
        print(f"amfc-pin: {spec.controller} at payload {spec.payload:g} kg: {result.message}", file=sys.stderr)
        return ExitCode.DIVERGED
    return 0


def _motion_text(spec: RunSpec) -> str:
    """The motion as the summary names it: ``step command``, or the trajectory, its samples and what was derived."""
    reference = spec.reference
    if reference is None:
        return f"{spec.command} command"
    derived = {"xd": "q̇", "xdd": "q̈"}
    text = f"trajectory {reference.name} ({reference.samples:,} samples"
    if reference.derived:
        text += f"; {' and '.join(derived[d] for d in reference.derived)} derived by second-order differences"
    return text + ")"


def _limit_text(spec: RunSpec, given: object) -> str:
    """The torque limit as the summary and the plot name it, e.g. ``rated (97.6, 186.4, 89.4 N·m)`` or ``none``."""
    if spec.torque_limit is None:
        return "none"
    values = ", ".join(f"{v:g}" for v in spec.torque_limit)
    return f"rated ({values} N·m)" if given == "rated" else f"{values} N·m"


def _arm_text(spec: RunSpec) -> str:
    """An arm that titles name: its name and the motion [deg] (the PUMA's line stays the paper's)."""
    if not spec.arm.in_titles:
        return ""
    if spec.reference is not None:
        return f", on {spec.robot} ({spec.arm.n} joints)"
    motion = spec.motion()

    def deg(pose: np.ndarray) -> str:
        return ",".join(f"{v:.1f}" for v in np.degrees(pose))

    return f", on {spec.robot} ({spec.arm.n} joints), from {deg(motion.start)} to {deg(motion.goal)} deg"


def _cmd_compare(args: argparse.Namespace) -> int:
    _read_trajectory(args)
    choice(args.command, "command", COMMANDS)
    _check_robot(args.robot)
    payloads = list(cached_robot(args.robot).default_payloads) if args.payloads is None else args.payloads
    specs = _specs(args, [(c, args.command, p) for c in args.controllers for p in payloads])
    with _executor(args) as executor:
        prepare_outputs([("--out", args.out)], _inputs(args))
        progress = Progress("compare", quiet=args.quiet)
        results = run_many(specs, executor, engine="pinocchio", progress=progress.update)
        progress.done()
    rows = [row for result in results for row in result.metrics()]
    _print_gains(specs)
    print(format_tracking(rows))
    if args.out is not None:
        print(f"wrote {write_csv(args.out, TRACKING_COLUMNS, [row.fields() for row in rows])}")
    return _grid_exit_code(results, str(args.out) if args.out is not None else "the table")


def _cmd_tune(args: argparse.Namespace) -> int:
    from ..plant.drive import DRIVES
    from ..report.figures import pareto_figure
    from ..report.files import save_figure
    from ..study.tune import DEFAULT_BUDGET, DEFAULT_SEED, TUNE_COLUMNS, VALIDATION_COLUMNS, plan

    choice(args.drive, "drive (--drive)", DRIVES)
    controllers = args.controller or list(registry.names())
    budget = args.budget or DEFAULT_BUDGET
    seed = DEFAULT_SEED if args.seed is None else args.seed
    _check_robot(args.robot)
    limit = _resolve_torque_limit(args.torque_limit, args.robot)
    base = RunSpec(controllers[0], torque_limit=limit, drive=args.drive, robot=args.robot)
    study = plan(controllers, base, budget, seed, args.anti_windup)  # every refusal before any output
    limit_flag = "rated" if args.torque_limit == "rated" else ",".join(f"{v:g}" for v in limit or ()) or "none"
    names = ("tune.csv", "pareto.png", "tuned.json", "validation.csv")
    paths = [args.out / name for name in names]
    shown: list[tuple[str, Progress]] = []  # one bar per controller, then the validation runs'

    def progress(label: str, i: int, total: int, what: object) -> None:
        if not shown or shown[-1][0] != label:
            if shown:
                shown[-1][1].done()
            shown.append((label, Progress(f"tune {label}", quiet=args.quiet)))
        shown[-1][1].update(i, total, what)

    with _executor(args) as executor:
        prepare_outputs([(f"--out {name}", path) for name, path in zip(names, paths, strict=True)], _inputs(args))
        result = study.run(executor, progress)
        if shown:
            shown[-1][1].done()
    write_csv(paths[0], TUNE_COLUMNS, result.tune_rows())
    fronts, clouds, failing = result.pareto()
    save_figure(pareto_figure(fronts, clouds, study.title(), failing), paths[1])
    result.write_tuned_json(paths[2], study.command(limit_flag))
    write_csv(paths[3], VALIDATION_COLUMNS, result.validation_rows())
    print(result.report())
    print(f"wrote {paths[0]}, {paths[1].name}, {paths[2].name}, {paths[3].name}")
    lost = result.all_diverged()
    if lost:
        print(f"amfc-pin: every design tried of {', '.join(lost)} diverged; see the status column of {paths[0]}",
              file=sys.stderr)  # fmt: skip
        return ExitCode.DIVERGED
    return ExitCode.OK


def _cmd_evaluate(args: argparse.Namespace) -> int:
    from ..study.evaluate import SUMMARY_COLUMNS

    controllers = args.controllers or list(registry.names())
    _chosen_designs(args, DEFAULT_ROBOT)  # a bad --designs file is refused before anything is made
    if args.robots is None:
        with _executor(args) as executor:
            return _evaluate_default(args, controllers, executor)
    robots = list(dict.fromkeys(args.robots))
    drives = args.drives or ["ideal"]
    from ..plant.arms import is_path

    for robot in robots:
        _check_robot(robot)
        taken = cached_robot(robot).drives
        if not set(drives) <= set(taken):
            raise AmfcPinError(f"--drives: robot {robot!r} takes the drives {', '.join(taken)}"
                               " (puma560 is the PUMA's)")  # fmt: skip
        from ..study.evaluate import motions, rated_torque

        rated_torque(robot)  # refuses an arm without effort limits, before anything runs
        motions(robot)  # refuses limits too narrow for the motions (cached for the run)
    folders = {robot: Path(robot).stem if is_path(robot) else robot for robot in robots}
    if len(set(folders.values())) != len(folders):
        raise AmfcPinError(f"--robots {','.join(robots)}: two of them would share the folder of one name in --out"
                           " (a URDF's folder is its file name); rename one of the URDFs")  # fmt: skip
    outputs = [(f"--out {folder}/{name}", args.out / folder / name) for folder in folders.values()
               for name in EVALUATE_FILES]  # fmt: skip
    outputs.append(("--out robots.csv", args.out / "robots.csv"))
    combined, code = [], ExitCode.OK
    with _executor(args) as executor:
        prepare_outputs(outputs, _inputs(args))
        for robot in robots:
            folder = args.out / folders[robot]
            folder.mkdir(parents=True, exist_ok=True)
            paths = [folder / name for name in EVALUATE_FILES]
            summary, robot_code = _evaluate_robot(args, robot, controllers, drives, paths, executor)
            code = code or robot_code
            payloads = _payload_range(robot)
            combined.extend((robot, payloads, *dataclasses.astuple(s)) for s in summary)
    write_csv(args.out / "robots.csv", ("robot", "payloads_kg", *SUMMARY_COLUMNS), combined)
    print(f"wrote {', '.join(str(args.out / f) for f in folders.values())} ({', '.join(EVALUATE_FILES)} each) and"
          f" {args.out / 'robots.csv'}")  # fmt: skip
    return code


def _evaluate_default(args: argparse.Namespace, controllers: list[str], executor: Executor) -> int:
    """The default arm alone (the PUMA), with every drive it takes: the files in --out itself."""
    drives = args.drives or list(cached_robot(DEFAULT_ROBOT).drives)
    paths = [args.out / name for name in EVALUATE_FILES]
    prepare_outputs([(f"--out {name}", path) for name, path in zip(EVALUATE_FILES, paths, strict=True)],
                    _inputs(args))  # fmt: skip
    _, code = _evaluate_robot(args, DEFAULT_ROBOT, controllers, drives, paths, executor)
    print(f"wrote {paths[0]}, {', '.join(path.name for path in paths[1:])}")
    return code


def _payload_range(robot: str) -> str:
    """The held-out payloads of ``robot`` as text, e.g. ``1 4 7.5``."""
    from ..study.evaluate import held_out_payloads

    return " ".join(f"{p:g}" for p in held_out_payloads(robot))


def _evaluate_robot(args: argparse.Namespace, robot: str, controllers: list[str], drives: list[str],
                    paths: list[Path], executor: Executor) -> tuple[list[Any], int]:  # fmt: skip
    """Run and write the held-out evaluation of one robot: the files of :data:`EVALUATE_FILES`, in that order."""
    from ..report.figures import evaluation_figure
    from ..report.files import save_figure
    from ..study.evaluate import (
        EVALUATION_COLUMNS,
        PAIRED_COLUMNS,
        SUMMARY_COLUMNS,
        chosen_designs,
        error_groups,
        evaluate,
        format_paired,
        format_summary,
        paired,
        summarize,
    )

    arm = cached_robot(robot)
    designs, source = chosen_designs(args.designs, robot)
    progress = Progress(f"evaluate {robot}" if arm.in_titles else "evaluate", quiet=args.quiet)
    rows, results, cases = evaluate(designs, controllers, drives, executor, progress.update, robot=robot,
                                  delays=args.delays)  # fmt: skip
    progress.done()
    write_csv(paths[0], EVALUATION_COLUMNS, [row.fields() for row in rows])
    summary = summarize(results, cases, controllers)
    write_csv(paths[2], SUMMARY_COLUMNS, [dataclasses.astuple(s) for s in summary])
    pairs = paired(results, cases, controllers)
    write_csv(paths[3], PAIRED_COLUMNS, [dataclasses.astuple(p) for p in pairs])
    errors, failed = error_groups(results, cases, controllers)
    title = "held-out scenarios, rated torque limits, every controller believing the unloaded model"
    if arm.in_titles:
        title = f"{robot}: held-out scenarios (payloads {_payload_range(robot)} kg), rated limits, unloaded belief"
    save_figure(evaluation_figure(errors, failed, controllers, drives, args.delays, title), paths[1])
    untuned = [name for name in controllers if name not in designs]
    if arm.in_titles:
        print(f"{robot}: payloads {_payload_range(robot)} kg at {arm.tool_frame}, drive {', '.join(drives)}")
    if args.designs == "tuned":  # the line names the command that tuned them (the report page reads it)
        shown = f"designs: {source}" if source else "designs: none tuned for this arm"
        print(shown + (f"; default (untuned) designs for {', '.join(untuned)}" if untuned and source else
                       " (the default designs, scaled by the inertia rule)" if not source else ""))  # fmt: skip
    else:
        scaled = "" if arm.design_reference else ", scaled by the inertia rule"
        shown = "default (untuned) designs" if args.designs == "default" else f"--designs {source}"
        print(f"designs: {shown}" + (f"; default (untuned) designs for {', '.join(untuned)}" if untuned and designs
                                     else "") + scaled)  # fmt: skip
    print(format_summary(summary))
    if pairs:
        print(format_paired(pairs))
    return summary, _grid_exit_code(results, str(paths[0]))


COMMAND_HANDLERS = {
    "simulate": _cmd_simulate,
    "compare": _cmd_compare,
    "tune": _cmd_tune,
    "evaluate": _cmd_evaluate,
}
COMMAND_MODULES = {"reproduce": "reproduce", "opcount": "opcount", "bench": "bench",
                   "payload-estimate": "payload", "sweep": "sweep", "report": "page"}  # fmt: skip
"""The commands that live in a module of their own (``amfc_pin.cli.NAME``), imported when run."""


def _handler(name: str) -> Any:
    if name in COMMAND_HANDLERS:
        return COMMAND_HANDLERS[name]
    return importlib.import_module(f"{__package__}.{COMMAND_MODULES[name]}").command


def run_cli(argv: list[str] | None = None) -> int:
    """Parse ``argv`` and run the command; returns the exit code. Signals: see :mod:`amfc_pin.cli.entry`."""
    try:
        args = build_parser().parse_args(argv)
        with protected(_inputs(args)):
            return _handler(args.command_name)(args)
    except SimulationDiverged as exc:
        signals.check()
        print(f"amfc-pin: {exc}", file=sys.stderr)
        return ExitCode.DIVERGED
    except AmfcPinError as exc:
        signals.check()  # a signal's exception was turned into this one by some library: the signal wins
        message = " ".join(str(exc).split())
        print(f"amfc-pin: error: {message}", file=sys.stderr)
        return ExitCode.BAD_INPUT


__all__ = ["COMMAND_HANDLERS", "COMMAND_MODULES", "build_parser", "opcount_command", "run_cli"]
