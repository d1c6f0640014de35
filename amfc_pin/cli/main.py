"""The ``amfc-pin`` command line: a thin layer over the study, the reports and the figures.

Exit codes: :class:`amfc_pin.errors.ExitCode` (the README's table lists them).
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any, TypeVar

import numpy as np

from .. import signals
from ..control import registry
from ..errors import AmfcPinError, ExitCode, SimulationDiverged
from ..paper import COMMANDS, LOADS_KG
from ..plant.simulator import DEFAULT_TS
from ..report.files import SERIES_FLOAT_FORMAT, prepare_outputs, protected, write_csv
from ..report.progress import Progress
from ..study.evaluate import PAYLOADS_KG, SPLIT_MOTION_COUNTS
from ..study.executor import (
    DEFAULT_WORKER_TIMEOUT_S,
    HANDSHAKE_TIMEOUT_S,
    SMALL_BATCH,
    Executor,
    available_cores,
    parse_address,
)
from ..study.paper_study import (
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
from ..study.spec import BELIEFS, DEFAULT_DURATION, RunSpec, build_controller, joint_metrics, run
from ..validate import choice, finite_number, short
from . import commands

T = TypeVar("T")
DEFAULT_OUT = Path("results")
DEFAULT_TUNE_OUT = Path("tune")
DEFAULT_EVALUATE_OUT = Path("evaluate")
TRAINING_RUNS = SPLIT_MOTION_COUNTS["train"] * len(PAYLOADS_KG)  # tune's runs per design (motions × payloads)
MIN_BUDGET = 10  # tune's smallest budget: one generation of study.tune.POPULATION designs
MAX_BUDGET = 100_000  # tune's largest: 600,000 closed-loop runs per controller
MAX_SEED = 2**32 - 1  # scipy's differential_evolution takes seeds below 2**32
MAX_WORKERS = 1_024  # processes of a pool or a local cluster
MAX_RUNS = 1_000_000  # runs of a sweep (study.sweep.MAX_RUNS)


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
    from ..plant.arms import CHAIN_SIZES, NAMED_ROBOTS, ROBOTS

    names = _items(text, "--robots", "puma600,ur5")
    for name in names:
        if name not in ROBOTS:
            raise AmfcPinError(
                f"unknown robot {name!r}; accepted: {', '.join(NAMED_ROBOTS)},"
                f" chain-N for N = {CHAIN_SIZES[0]} … {CHAIN_SIZES[-1]}"
            )
    return names


@_argument
def _arm_list(text: str) -> list[str]:
    return _items(text, "--robots", "puma600,ur5,panda")


@_argument
def _controller_list(text: str) -> list[str]:
    return [choice(name, "controller", registry.names()) for name in _items(text, "--controllers", "amfc,newton-euler")]


def _pair(name: str) -> Callable[[str], tuple[float, float]]:
    def parse(text: str) -> tuple[float, float]:
        one = _number(name)
        values = tuple(one(part.strip()) for part in text.split(","))
        if len(values) != 2:
            raise AmfcPinError(f"{name} takes two values, POS,VEL (e.g. 10,1), got {text!r}")
        return values  # type: ignore[return-value]

    return _argument(parse)


def _design_flags() -> dict[str, dataclasses.Field]:
    """Every registered controller's design options, flag → the first field that declares it."""
    flags: dict[str, dataclasses.Field] = {}
    for name in registry.names():
        for flag, field in registry.get(name).options().items():
            flags.setdefault(flag, field)
    return flags


def _add_design_options(p: argparse.ArgumentParser) -> None:
    """One option per design field that a registered controller declares (default: not given)."""
    for flag, field in _design_flags().items():
        meta = field.metadata
        kind = meta.get("kind", "number")
        takers = ", ".join(registry.takers(flag))
        help_text = f"{meta.get('help', field.name)} [{takers}]"
        if kind == "choice":
            p.add_argument(flag, dest=_dest(flag), default=None, help=help_text)
        elif kind == "pair":
            p.add_argument(flag, dest=_dest(flag), type=_pair(meta.get("label", flag)), default=None,
                           metavar=meta.get("metavar"), help=help_text)  # fmt: skip
        else:
            p.add_argument(flag, dest=_dest(flag), type=_number(meta.get("label", flag)), default=None, help=help_text)


def _dest(flag: str) -> str:
    return "design_" + flag.lstrip("-").replace("-", "_")


def _designs(
    args: argparse.Namespace, controllers: Sequence[str], base: dict[str, Any] | None = None
) -> dict[str, Any]:
    """Each controller's design with the options given; an option none of ``controllers`` takes is refused.

    ``base`` holds the designs to start from (``--designs``); a controller not in it starts from its default.
    A controller with neither a base design nor an option given maps to None (its default).
    """
    base = base or {}
    given = {flag: getattr(args, _dest(flag)) for flag in _design_flags() if getattr(args, _dest(flag)) is not None}
    for flag in given:
        if not any(flag in registry.get(c).options() for c in controllers):
            takers = registry.takers(flag)
            raise AmfcPinError(
                f"{flag} is an option of {', '.join(takers)} only; {', '.join(controllers)} does not take it"
            )
    designs = {}
    for name in controllers:
        entry = registry.get(name)
        options = entry.options()
        changes = {}
        for flag, value in given.items():
            if flag in options:
                field = options[flag]
                if field.metadata.get("kind") == "choice":
                    choice(value, f"{flag}", tuple(field.metadata["choices"]))
                changes[field.name] = value
        start = base.get(name)
        try:
            if changes:
                designs[name] = dataclasses.replace(start or entry.default_design(), **changes)
            else:
                designs[name] = start
        except AmfcPinError as exc:
            typed = {field.name: flag for flag, field in options.items() if flag in given}
            raise AmfcPinError(_as_typed(str(exc), typed)) from None
    return designs


def _as_typed(message: str, typed: dict[str, str]) -> str:
    """A design's message with its field names as the user typed them (``q_weights`` → ``--q``)."""
    import re

    named = False
    for field_name, flag in typed.items():
        message, count = re.subn(rf"(?<![\w-]){re.escape(field_name)}(?!\w)", flag, message)
        named = named or count > 0
    return message if named else f"{', '.join(typed.values())}: {message}"


def _add_run_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--ts", type=_number("Ts [s]", 0.0, True), default=DEFAULT_TS, help="sampling period [s] (1e-3)")
    p.add_argument("--duration", type=_number("duration [s]", 0.0, True), default=DEFAULT_DURATION,
                   help="run length [s] (4)")  # fmt: skip
    p.add_argument("--omega", type=_number("ω [rad/s]", 0.0, True), default=None,
                   help="reference-model ω [rad/s] (paper: 3 step, 5 ramp)")  # fmt: skip
    p.add_argument("--zeta", type=_number("ζ", 0.0, True), default=1.0, help="reference-model ζ (1)")
    p.add_argument("--belief", default="unloaded", help="model given to the controllers: unloaded|true (unloaded)")
    _add_plant_options(p, reproduce=p.prog.endswith("reproduce"))
    p.add_argument("--urdf", default=None, help="another PUMA 600 URDF for the plant and the believed models")
    _add_design_options(p)
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")


def _add_plant_options(p: argparse.ArgumentParser, reproduce: bool = False) -> None:
    """--torque-limit and --drive: the plant's conditions, unknown to every controller."""
    if reproduce:  # the paper's conditions: the bare arm, no limit
        return
    p.add_argument("--torque-limit", type=_torque_limit, default=None, metavar="none|rated|N1,…,Nn",
                   help="saturate the applied torque per joint [N·m]: none, rated (the PUMA's 97.6,186.4,89.4:"
                        " Armstrong, Khatib & Burdick 1986, Table 7; another arm's URDF effort limits) or one"
                        " number per joint (none)")  # fmt: skip
    p.add_argument("--drive", default="ideal", help="drive train: ideal|puma560 (ideal; puma560: Corke &"
                                                    " Armstrong-Hélouvry 1994 rotor inertia and friction)")  # fmt: skip


@_argument
def _torque_limit(text: str) -> tuple[float, ...] | str | None:
    if text == "none":
        return None
    if text == "rated":
        return "rated"  # the robot's: resolved by _resolve_torque_limit
    one = _number("torque limit [N·m]", 0.0, True)
    return tuple(one(part.strip()) for part in text.split(","))


def _resolve_torque_limit(limit: tuple[float, ...] | str | None, robot: str) -> tuple[float, ...] | None:
    """--torque-limit for ``robot``: ``rated`` is its effort limits; N1,…,Nn one per joint."""
    from ..plant.arms import cached_robot

    arm = cached_robot(robot)
    if limit == "rated":
        if arm.rated_torque is None:
            raise AmfcPinError(f"robot {robot!r} gives no effort limits, so --torque-limit rated has no meaning;"
                               f" give none or {arm.n} numbers N1,…,N{arm.n} [N·m]")  # fmt: skip
        return arm.rated_torque
    assert not isinstance(limit, str)
    if limit is not None and len(limit) != arm.n:
        raise AmfcPinError(f"--torque-limit takes none, rated or {arm.n} numbers [N·m] for {robot}"
                           f" (one per joint), got {len(limit)}")  # fmt: skip
    return limit


@_argument
def _pose(text: str) -> tuple[float, ...]:
    import math

    one = _number("pose entry [deg]")
    return tuple(math.radians(one(part.strip())) for part in text.split(","))


def _add_robot_options(p: argparse.ArgumentParser) -> None:
    """--robot, --payload-frame, --start, --goal: the arm and its motion."""
    p.add_argument("--robot", default="puma600", metavar="NAME|PATH",
                   help="the arm: puma600, an example-robot-data arm (ur5, panda, xarm7, …), chain-N (2 … 30)"
                        " or a URDF of revolute joints (puma600)")  # fmt: skip
    p.add_argument(
        "--payload-frame",
        default=None,
        metavar="FRAME",
        help="frame the payload hangs at (the body frame on the last joint farthest out, e.g. ur5's tool0;"
        " the PUMA's wrist centre)",
    )
    p.add_argument(
        "--start",
        type=_pose,
        default=None,
        metavar="DEG,…",
        help="start pose [deg], one per joint (the paper's on the PUMA; a seeded one elsewhere)",
    )
    p.add_argument("--goal", type=_pose, default=None, metavar="DEG,…", help="goal pose [deg], one per joint")


def _base_spec(args: argparse.Namespace) -> RunSpec:
    """The settings every run of the command shares, checked (controller and motion are placeholders)."""
    choice(args.belief, "believed model (--belief)", BELIEFS)
    robot = getattr(args, "robot", "puma600")
    if robot != "puma600" and args.urdf is not None:
        raise AmfcPinError("--urdf gives another PUMA 600 URDF; give another arm's URDF as --robot PATH")
    if args.urdf is not None:
        from ..plant.puma600 import load_puma600

        load_puma600(0.0, args.urdf)  # a bad URDF is named before anything else runs
    from ..plant.drive import DRIVES

    drive = getattr(args, "drive", "ideal")
    choice(drive, "drive (--drive)", DRIVES)
    _check_robot(robot)
    n = _arm_joints(robot)
    for flag in ("start", "goal"):
        pose = getattr(args, flag, None)
        if pose is not None and len(pose) != n:
            raise AmfcPinError(f"--{flag} takes one angle per joint [deg], {n} for {robot}; got {len(pose)}")
    limit = _resolve_torque_limit(getattr(args, "torque_limit", None), robot)
    return RunSpec(registry.names()[0], ts=args.ts, duration=args.duration, belief=args.belief, omega=args.omega,
                   zeta=args.zeta, urdf=args.urdf, torque_limit=limit, drive=drive, robot=robot,
                   payload_frame=getattr(args, "payload_frame", None), start=getattr(args, "start", None),
                   goal=getattr(args, "goal", None))  # fmt: skip


def _arm_joints(robot: str) -> int:
    from ..plant.arms import cached_robot

    return cached_robot(robot).n


def _check_robot(robot: str) -> None:
    """Load ``--robot`` once (a bad name or URDF is one line, before anything runs)."""
    from ..plant.arms import cached_robot

    try:
        cached_robot(robot)
    except AmfcPinError as exc:
        raise AmfcPinError(f"--robot: {exc}") from None


def _specs(args: argparse.Namespace, grid: list[tuple[str, str, float]]) -> list[RunSpec]:
    """One checked RunSpec per (controller, command, payload).

    Every bad setting is refused here, before any folder is made or any run starts.
    """
    base = _base_spec(args)
    chosen = _chosen_designs(args, base.robot)
    designs = _designs(args, list(dict.fromkeys(controller for controller, _, _ in grid)), chosen)
    specs = [
        base.replace(controller=controller, command=command, payload=payload, design=designs[controller])
        for controller, command, payload in grid
    ]
    _check_buildable(specs)
    return specs


def _chosen_designs(args: argparse.Namespace, robot: str) -> dict[str, Any]:
    """The designs ``--designs`` selects on ``robot`` (none for a command without the option)."""
    which = getattr(args, "designs", None)
    if which is None:
        return {}
    from ..study.evaluate import chosen_designs

    return chosen_designs(which, robot)[0]


def _add_designs_option(p: argparse.ArgumentParser, default: str | None, what: str) -> None:
    """``--designs default|tuned|FILE.json``: the designs the command's controllers run with."""
    p.add_argument("--designs", default=default, metavar="default|tuned|FILE.json",
                   help="the designs: default (each controller's own), tuned (the shipped tuned.json: what tune"
                        " shipped under rated limits, default or tuned by validation) or a JSON file in"
                        " tuned.json's format,"
                        ' {"designs": {controller: {field: value}}} (' + what + ")")  # fmt: skip


def _print_gains(specs: Sequence[RunSpec]) -> None:
    """One line per controller: the design it ran, resolved (per command where that changes it)."""
    from ..study.paper_study import design_text

    texts: dict[str, dict[str, str]] = {}
    for spec in specs:
        texts.setdefault(spec.controller, {}).setdefault(spec.command, design_text(spec))
    print("gains (every design field, resolved):")
    width = max(len(name) for name in texts)
    for name, by_command in texts.items():
        shown = list(dict.fromkeys(by_command.values()))
        text = shown[0] if len(shown) == 1 else "; ".join(f"{c}: {t}" for c, t in by_command.items())
        print(f"  {name:<{width}}  {text}")
    print()


def _check_buildable(specs: list[RunSpec]) -> None:
    """Build each distinct controller once: refuses ω·Ts too coarse, a bad Q or design, ... before any run."""
    built = set()
    for spec in specs:
        if (spec.controller, spec.command, spec.belief) not in built:
            try:
                build_controller(spec)
            except AmfcPinError as exc:
                typed = _typed_design_flags(spec)
                if not typed:
                    raise
                try:
                    build_controller(spec.replace(design=None))  # the default builds: the options given are at fault
                except AmfcPinError:
                    raise exc from None
                raise AmfcPinError(_as_typed(str(exc), typed)) from None
            built.add((spec.controller, spec.command, spec.belief))


def _typed_design_flags(spec: RunSpec) -> dict[str, str]:
    """Field name → flag of each design option that differs from the default in ``spec``'s design."""
    if spec.design is None:
        return {}
    entry = registry.get(spec.controller)
    default = entry.default_design()
    return {field.name: flag for flag, field in entry.options().items()
            if repr(getattr(spec.design, field.name)) != repr(getattr(default, field.name))}  # fmt: skip


def _add_executor_options(p: argparse.ArgumentParser) -> None:
    """--workers, --scheduler, --worker-timeout: where the command's runs go (:mod:`amfc_pin.study.executor`)."""
    p.add_argument("--workers", type=_count("--workers", 1, MAX_WORKERS), default=None,
                   help="worker processes of a local Dask cluster, at least 1 (one per core); 1, or a batch of"
                        f" fewer than {SMALL_BATCH} runs, runs in this process")  # fmt: skip
    p.add_argument("--scheduler", type=_argument(parse_address), default=None, metavar="ADDRESS",
                   help="run on the existing Dask cluster at ADDRESS (tcp://HOST:PORT) instead; it must answer"
                        f" within {HANDSHAKE_TIMEOUT_S:g} s")  # fmt: skip
    p.add_argument("--worker-timeout", type=_number("--worker-timeout [s]", 0.0, True),
                   default=DEFAULT_WORKER_TIMEOUT_S, metavar="SECONDS",
                   help=f"stop after this long without a live worker ({DEFAULT_WORKER_TIMEOUT_S:g} s)")  # fmt: skip


def _executor(args: argparse.Namespace) -> Executor:
    """The executor of ``--workers``/``--scheduler``, connected (a bad scheduler is refused before any output)."""
    if args.scheduler is not None and args.workers is not None:
        raise AmfcPinError("--scheduler runs on that cluster's workers; drop --workers")
    return Executor(args.workers or available_cores(), args.scheduler, args.worker_timeout).open()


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
    p.add_argument("--command", default="step", help="step|ramp (step)")
    p.add_argument("--payload", type=_number("payload [kg]", 0.0), default=0.0, help="true payload [kg] (0)")
    p.add_argument("--csv", default=None, help="write the time series to this CSV")
    p.add_argument("--plot", default=None, help="write a PNG of the run")
    _add_run_options(p)
    _add_robot_options(p)

    p = sub.add_parser("compare", help=commands.COMMANDS["compare"])
    p.add_argument("--controllers", "--controller", dest="controllers", type=_controller_list,
                   default=list(registry.names()), help=f"comma-separated ({','.join(registry.names())})")  # fmt: skip
    _add_designs_option(p, "default", "default: default")
    p.add_argument("--command", default="step", help="step|ramp (step)")
    p.add_argument("--payloads", type=_number_list("payload [kg]"), default=None,
                   help="comma-separated [kg] (0,2.5,5 on the PUMA; 0, half and all of another arm's rated"
                        " payload, or 0)")  # fmt: skip
    p.add_argument("--out", default=None, help="write the table (tracking.csv columns) to this CSV")
    _add_executor_options(p)
    _add_run_options(p)
    _add_robot_options(p)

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
    _add_executor_options(p)
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")

    p = sub.add_parser("evaluate", help=commands.COMMANDS["evaluate"])
    p.add_argument("--out", type=_folder("--out"), default=DEFAULT_EVALUATE_OUT,
                   help="output folder: evaluation.csv, evaluation.png, summary (evaluate/)")  # fmt: skip
    p.add_argument("--controllers", "--controller", dest="controllers", type=_controller_list, default=None,
                   help="comma-separated (every registered one)")  # fmt: skip
    _add_designs_option(p, "tuned", "default: tuned; an arm without a tuned file runs the defaults, scaled")
    p.add_argument("--drives", type=_drive_list, default=None,
                   help="comma-separated (ideal,puma560; ideal with --robots)")  # fmt: skip
    p.add_argument("--robots", type=_arm_list, default=None, metavar="NAME|PATH[,…]",
                   help="evaluate on each of these arms, one folder each in --out, and robots.csv (the PUMA alone,"
                        " its files in --out)")  # fmt: skip
    _add_executor_options(p)
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")

    p = sub.add_parser("sweep", help=commands.COMMANDS["sweep"])
    p.add_argument("spec", metavar="SPEC.toml", help="a sweep spec (TOML), or a shipped one by name:"
                   f" {', '.join(_shipped_specs())}")  # fmt: skip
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


def _shipped_specs() -> list[str]:
    """Names of the sweep specs shipped as package data (``amfc_pin/study/sweeps/*.toml``)."""
    import importlib.resources

    folder = importlib.resources.files("amfc_pin.study").joinpath("sweeps")
    return sorted(p.name.removesuffix(".toml") for p in folder.iterdir() if p.name.endswith(".toml"))


def _sweep_text(spec: str) -> str:
    """The TOML text of ``spec``: a file, or a shipped spec by name (with or without ``.toml``)."""
    import importlib.resources

    path = Path(spec)
    if path.is_file():  # read as bytes: the copy in --out keeps them, CRLF line ends included
        try:
            return path.read_bytes().decode("utf-8")
        except OSError as exc:
            raise AmfcPinError(f"cannot read sweep spec {spec!r}: {exc.strerror or exc}") from None
        except UnicodeDecodeError as exc:
            raise AmfcPinError(f"sweep spec {spec!r} is not UTF-8 text (byte {exc.start}); give a TOML file") from None
    name = path.name.removesuffix(".toml")
    if path.parent == Path(".") and name in _shipped_specs():
        shipped = importlib.resources.files("amfc_pin.study").joinpath("sweeps", f"{name}.toml")
        return shipped.read_bytes().decode("utf-8")
    raise AmfcPinError(
        f"no sweep spec file {spec!r}; give a TOML file or a shipped spec: {', '.join(_shipped_specs())}"
    )


def _folder(flag: str) -> Callable[[str], Path]:
    """An output folder: any path but the empty one (which would be the current folder, unasked)."""

    def parse(text: str) -> Path:
        if not text:
            raise AmfcPinError(f"{flag} is empty; give a folder name (. for the current folder)")
        return Path(text)

    return _argument(parse)


def _count(flag: str, minimum: int = 1, maximum: int | None = None) -> Callable[[str], int]:
    """A whole number from ``minimum`` to ``maximum`` (None: no bound)."""
    accepted = f"≥ {minimum}" if maximum is None else f"from {minimum} to {maximum:,}"

    def parse(text: str) -> int:
        try:
            value = int(text) if len(text) <= 40 else None
        except ValueError:
            value = None
        if value is None:
            raise AmfcPinError(f"{flag} takes a whole number {accepted}, got {short(text)}")
        if value < minimum or (maximum is not None and value > maximum):
            raise AmfcPinError(f"{flag} takes a whole number {accepted}, got {short(value)}")
        return value

    return _argument(parse)


@_argument
def _drive_list(text: str) -> list[str]:
    from ..plant.drive import DRIVES

    return [choice(name, "drive", DRIVES) for name in _items(text, "--drives", "ideal,puma560")]


def _cmd_reproduce(args: argparse.Namespace) -> int:
    specs = paper_study(_base_spec(args), {k: v for k, v in _designs(args, registry.names()).items() if v})
    _check_buildable(specs)
    names = ("tracking.csv", "table2.csv", "table3.csv", "table4.csv", "fig2.png", "fig3.png")
    with _executor(args) as executor:
        prepare_outputs([(f"--out {name}", os.path.join(args.out, name)) for name in names], _inputs(args))
        out = Path(args.out)
        progress = Progress("reproduce", quiet=args.quiet)
        cells = run_grid(specs, progress.update, keep_result=_keeps_result, workers=executor)
        progress.done()
    write_csv(out / "tracking.csv", TRACKING_COLUMNS, [row.fields() for row in tracking_rows(cells)])
    tables = {}
    titles = (
        ("step", "table2", "Table II: max position tracking error, step command"),
        ("ramp", "table3", "Table III: max position tracking error, ramp command"),
    )
    for command, name, title in titles:
        rows = paper_table_rows(cells, command)
        write_csv(out / f"{name}.csv", TABLE_COLUMNS, rows)
        tables[name] = format_paper_table(f"{title} (AMFC, ours vs paper)", rows)
    from ..opcount.count import count_table
    from ..opcount.table import COLUMNS as COUNT_COLUMNS
    from ..opcount.table import csv_rows
    from ..plant.arms import NAMED_ROBOTS
    from ..report.figures import paper_figure

    write_csv(out / "table4.csv", COUNT_COLUMNS, csv_rows(count_table(NAMED_ROBOTS)))

    paper_figure(amfc_results(cells, "step"), "Fig. 2: AMFC, step command, joint 2 (and ΔK_r of joint 3)",
                 out / "fig2.png")  # fmt: skip
    paper_figure(amfc_results(cells, "ramp"), "Fig. 3: AMFC, saturated ramp command, joint 2 (and ΔK_r of joint 3)",
                 out / "fig3.png")  # fmt: skip
    _print_gains(specs)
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


DRIVE_TEXT = {"ideal": "ideal (no friction, no rotor inertia)",
              "puma560": "puma560 (rotor inertia and friction: Corke & Armstrong-Hélouvry 1994)"}  # fmt: skip


def _keeps_result(spec: RunSpec) -> bool:
    """The reproduction keeps the AMFC's time series (Figs 2-3)."""
    return spec.controller == "amfc"


def _cmd_simulate(args: argparse.Namespace) -> int:
    if "," in args.controller:
        given = [choice(name, "controller", registry.names())
                 for name in _items(args.controller, "--controller", "amfc")]  # fmt: skip
        if len(given) > 1:
            raise AmfcPinError(f"simulate runs one controller, got {len(given)}: {', '.join(given)};"
                               " compare runs several")  # fmt: skip
        args.controller = given[0]
    choice(args.controller, "controller", registry.names())
    choice(args.command, "command", COMMANDS)
    (spec,) = _specs(args, [(args.controller, args.command, args.payload)])
    prepare_outputs([("--csv", args.csv), ("--plot", args.plot)], _inputs(args))
    diverged = None
    try:
        result = run(spec)
    except SimulationDiverged as exc:
        # The simulator keeps the run up to the last finite sample: it is summarized and written, marked.
        diverged, result = exc, exc.partial
        if result is None or len(result.t) == 0:
            print(f"amfc-pin: {spec.controller} at payload {spec.payload:g} kg: {exc}", file=sys.stderr)
            return ExitCode.DIVERGED
    limit_text = _limit_text(spec, getattr(args, "torque_limit", None))
    print(f"{spec.controller}, {spec.command} command, payload {spec.payload:g} kg (unknown to the controller"
          f"{'' if spec.belief == 'unloaded' else '; controller told the true model'}),"
          f" Ts = {spec.ts * 1e3:g} ms, {spec.duration:g} s" + _arm_text(spec))  # fmt: skip
    _print_saturation(spec, result, limit_text)
    if diverged is not None:
        print(f"diverged at t = {diverged.time:.4f} s (joint {diverged.joint}): the summary and the files hold the"
              f" run up to t = {float(result.t[-1]):.4f} s")  # fmt: skip
    if args.csv is not None:
        print(f"wrote {_write_run_csv(args.csv, result, diverged is not None)}")
    if args.plot is not None:
        from ..report.figures import run_figure

        title = f"{spec.controller}, {spec.command}, payload {spec.payload:g} kg"
        if spec.robot != "puma600":
            title += f", {spec.robot}"
        title += f"; drive {spec.drive}, torque limit {limit_text}"
        limit = None if spec.torque_limit is None else np.asarray(spec.torque_limit, dtype=float)
        mark = None if diverged is None else (diverged.time, diverged.joint)
        print(f"wrote {run_figure(result, title, args.plot, torque_limit=limit, diverged=mark)}")
    if diverged is not None:
        print(f"amfc-pin: {spec.controller} at payload {spec.payload:g} kg: {diverged}", file=sys.stderr)
        return ExitCode.DIVERGED
    return 0


def _limit_text(spec: RunSpec, given: object) -> str:
    """The torque limit as the summary and the plot name it, e.g. ``rated (97.6, 186.4, 89.4 N·m)`` or ``none``."""
    if spec.torque_limit is None:
        return "none"
    values = ", ".join(f"{v:g}" for v in spec.torque_limit)
    return f"rated ({values} N·m)" if given == "rated" else f"{values} N·m"


def _print_saturation(spec: RunSpec, result: Any, limit_text: str) -> None:
    """The per-joint table: errors, commanded and applied peaks [N·m], the limit and its saturated share."""
    metrics = joint_metrics(result)
    applied = result.u if result.applied is None else result.applied
    shared = f"; saturated in {100 * result.saturated_fraction:.1f} % of the samples (any joint)"
    print(f"drive {DRIVE_TEXT.get(spec.drive, spec.drive)}; torque limit {limit_text}"
          + (shared if spec.torque_limit is not None else " (applied = commanded)"))  # fmt: skip
    print(f"{'joint':>5} {'max |x-q| [deg]':>16} {'rms [deg]':>10} {'max |u| [N·m]':>14} {'applied [N·m]':>14}"
          f" {'limit [N·m]':>12} {'saturated [%]':>14}")  # fmt: skip
    for j, m in enumerate(metrics, start=1):
        peak = float(np.max(np.abs(applied[:, j - 1])))
        if spec.torque_limit is None:
            limit, share = "none", "—"
        else:
            bound = float(spec.torque_limit[j - 1])
            limit, share = f"{bound:g}", f"{100 * float(np.mean(np.abs(result.u[:, j - 1]) > bound)):.1f}"
        print(f"{j:>5} {m.max_error_deg:>16.4f} {m.rms_error_deg:>10.4f} {m.max_abs_torque_nm:>14.1f} {peak:>14.1f}"
              f" {limit:>12} {share:>14}")  # fmt: skip


def _write_run_csv(path: str, result: Any, diverged: bool) -> Path:
    """The run's time series (docs/csv.md), ``status`` ``ok`` on each row, ``diverged`` on a diverged run's last."""
    n = result.q.shape[1]
    series = (("q", "rad", result.q), ("qd", "rad_s", result.qd), ("u", "nm", result.u),
              ("x", "rad", result.logs["x"][:, :n]), ("r", "rad", result.logs["r"]),
              ("u_applied", "nm", result.u if result.applied is None else result.applied))  # fmt: skip
    columns = ["t_s"] + [f"{key}{i + 1}_{unit}" for key, unit, _ in series for i in range(n)] + ["status"]
    last = len(result.t) - 1
    rows = ((float(result.t[k]), *(float(v) for _, _, a in series for v in a[k]),
             "diverged" if diverged and k == last else "ok") for k in range(len(result.t)))  # fmt: skip
    return write_csv(path, columns, rows, SERIES_FLOAT_FORMAT)


def _default_payloads(robot: str) -> list[float]:
    """The payloads [kg] ``compare`` runs by default: the paper's on the PUMA; 0, ½ and 1 × another's rated (or 0)."""
    from ..plant.arms import cached_robot

    if robot == "puma600":
        return list(LOADS_KG)
    rated = cached_robot(robot).rated_payload
    return [0.0] if rated is None else [0.0, rated / 2, rated]


def _arm_text(spec: RunSpec) -> str:
    """On another arm than the PUMA: its name and the motion [deg] (the PUMA's line stays the paper's)."""
    if spec.robot == "puma600":
        return ""
    import numpy as np

    motion = spec.motion()

    def deg(pose: np.ndarray) -> str:
        return ",".join(f"{v:.1f}" for v in np.degrees(pose))

    return f", on {spec.robot} ({spec.arm.n} joints), from {deg(motion.start)} to {deg(motion.goal)} deg"


def _cmd_compare(args: argparse.Namespace) -> int:
    choice(args.command, "command", COMMANDS)
    _check_robot(args.robot)
    payloads = _default_payloads(args.robot) if args.payloads is None else args.payloads
    specs = _specs(args, [(c, args.command, p) for c in args.controllers for p in payloads])
    with _executor(args) as executor:
        prepare_outputs([("--out", args.out)], _inputs(args))
        progress = Progress("compare", quiet=args.quiet)
        cells = run_grid(specs, progress.update, workers=executor)
        progress.done()
    rows = tracking_rows(cells)
    _print_gains(specs)
    print(format_tracking(rows))
    if args.out is not None:
        print(f"wrote {write_csv(args.out, TRACKING_COLUMNS, [row.fields() for row in rows])}")
    return _grid_exit_code(cells, str(args.out) if args.out is not None else "the table")


def _grid_exit_code(cells: list, where: str) -> int:
    """0, or :attr:`ExitCode.DIVERGED` with one line on stderr if any cell of the grid diverged."""
    if any_diverged(cells):
        print(f"amfc-pin: some runs diverged; see the status column of {where}", file=sys.stderr)
        return ExitCode.DIVERGED
    return ExitCode.OK


def _inputs(args: argparse.Namespace) -> list[tuple[str, str | None]]:
    """The files a command reads, which no output may name."""
    from ..plant.arms import is_path

    robot = getattr(args, "robot", None)
    spec = getattr(args, "spec", None)
    designs = getattr(args, "designs", None)
    return [("--urdf", getattr(args, "urdf", None)),
            *([("--designs", designs)] if designs is not None and designs not in ("default", "tuned") else []),
            *([("--robot", robot)] if robot and is_path(robot) else []),
            *(("--robots", name) for name in getattr(args, "robots", None) or [] if is_path(name)),
            *([("SPEC.toml", spec)] if spec is not None and os.path.isfile(spec) else [])]  # fmt: skip


def _cmd_opcount(args: argparse.Namespace) -> int:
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


def _cmd_payload_estimate(args: argparse.Namespace) -> int:
    from ..study.payload import CONTROLLER, format_estimates, payload_runs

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
        from ..report.figures import payload_figure

        title = f"Slotine-Li's inferred payload, {args.command} command (point mass at the wrist centre)"
        print(f"wrote {payload_figure(estimates, title, args.out)}")
    return ExitCode.OK


def _cmd_bench(args: argparse.Namespace) -> int:
    from ..bench.runner import benchmarks_path, command, require_pytest

    require_pytest()  # one line naming the extra to install, before anything is made
    benchmarks_path()  # refuse a missing benchmarks folder before any output folder is made
    prepare_outputs([("--out", args.out)])

    return command(args.out, args.quiet, args.commands)


def _cmd_tune(args: argparse.Namespace) -> int:
    from ..plant.drive import DRIVES
    from ..report.figures import pareto_figure
    from ..report.files import atomic_write, save_figure
    from ..study.tune import DEFAULT_BUDGET, DEFAULT_SEED, TUNE_COLUMNS, VALIDATION_COLUMNS, plan

    choice(args.drive, "drive (--drive)", DRIVES)
    controllers = args.controller or list(registry.names())
    budget = args.budget or DEFAULT_BUDGET
    seed = DEFAULT_SEED if args.seed is None else args.seed
    _check_robot(args.robot)
    limit = _resolve_torque_limit(args.torque_limit, args.robot)
    base = RunSpec(controllers[0], torque_limit=limit, drive=args.drive, robot=args.robot)
    study = plan(controllers, base, budget, seed)  # scenarios and boxes: every refusal before any output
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
    text = result.tuned_json(study.command(limit_flag))
    atomic_write(paths[2], lambda handle: handle.write(text))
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
    _chosen_designs(args, "puma600")  # a bad --designs file is refused before anything is made
    if args.robots is None:
        with _executor(args) as executor:
            return _evaluate_puma(args, controllers, executor)
    robots = list(dict.fromkeys(args.robots))
    drives = args.drives or ["ideal"]
    from ..plant.arms import is_path

    for robot in robots:
        _check_robot(robot)
        if robot != "puma600" and drives != ["ideal"]:
            raise AmfcPinError(f"--drives: robot {robot!r} runs with the ideal drive only (puma560 is the PUMA's)")
        from ..study.evaluate import motions, rated_torque

        rated_torque(robot)  # refuses an arm without effort limits, before anything runs
        motions(robot)  # refuses limits too narrow for the motions (cached for the run)
    folders = {robot: Path(robot).stem if is_path(robot) else robot for robot in robots}
    if len(set(folders.values())) != len(folders):
        raise AmfcPinError(f"--robots {','.join(robots)}: two of them would share the folder of one name in --out"
                           " (a URDF's folder is its file name); rename one of the URDFs")  # fmt: skip
    outputs = [(f"--out {folder}/{name}", args.out / folder / name) for folder in folders.values()
               for name in ("evaluation.csv", "evaluation.png", "summary.csv")]  # fmt: skip
    outputs.append(("--out robots.csv", args.out / "robots.csv"))
    combined, code = [], ExitCode.OK
    with _executor(args) as executor:
        prepare_outputs(outputs, _inputs(args))
        for robot in robots:
            folder = args.out / folders[robot]
            folder.mkdir(parents=True, exist_ok=True)
            paths = [folder / name for name in ("evaluation.csv", "evaluation.png", "summary.csv")]
            summary, robot_code = _evaluate_robot(args, robot, controllers, drives, paths, executor)
            code = code or robot_code
            payloads = _payload_range(robot)
            combined.extend((robot, payloads, *dataclasses.astuple(s)) for s in summary)
    write_csv(args.out / "robots.csv", ("robot", "payloads_kg", *SUMMARY_COLUMNS), combined)
    print(f"wrote {', '.join(str(args.out / f) for f in folders.values())} (evaluation.csv, evaluation.png,"
          f" summary.csv each) and {args.out / 'robots.csv'}")  # fmt: skip
    return code


def _evaluate_puma(args: argparse.Namespace, controllers: list[str], executor: Executor) -> int:
    """The PUMA alone: the files in --out itself."""
    from ..plant.drive import DRIVES

    drives = args.drives or list(DRIVES)
    names = ("evaluation.csv", "evaluation.png", "summary.csv")
    paths = [args.out / name for name in names]
    prepare_outputs([(f"--out {name}", path) for name, path in zip(names, paths, strict=True)], _inputs(args))
    _, code = _evaluate_robot(args, "puma600", controllers, drives, paths, executor)
    print(f"wrote {paths[0]}, {paths[1].name}, {paths[2].name}")
    return code


def _payload_range(robot: str) -> str:
    """The held-out payloads of ``robot`` as text, e.g. ``1 4 7.5``."""
    from ..study.evaluate import held_out_payloads

    return " ".join(f"{p:g}" for p in held_out_payloads(robot))


def _evaluate_robot(args: argparse.Namespace, robot: str, controllers: list[str], drives: list[str],
                    paths: list[Path], executor: Executor) -> tuple[list[Any], int]:  # fmt: skip
    """Run and write the held-out evaluation of one robot: evaluation.csv, evaluation.png, summary.csv."""
    from ..report.figures import evaluation_figure
    from ..report.files import save_figure
    from ..study.evaluate import (
        EVALUATION_COLUMNS,
        SUMMARY_COLUMNS,
        chosen_designs,
        evaluate,
        format_summary,
        summarize,
    )

    designs, source = chosen_designs(args.designs, robot)
    progress = Progress("evaluate" if robot == "puma600" else f"evaluate {robot}", quiet=args.quiet)
    rows, cells, cases = evaluate(designs, controllers, drives, executor, progress.update, robot=robot)
    progress.done()
    write_csv(paths[0], EVALUATION_COLUMNS, [row.fields() for row in rows])
    summary = summarize(cells, cases, controllers)
    write_csv(paths[2], SUMMARY_COLUMNS, [dataclasses.astuple(s) for s in summary])
    errors: dict[tuple[str, str, bool], list[float]] = {}
    per = len(cases)
    for i, name in enumerate(controllers):
        for cell, case in zip(cells[i * per : (i + 1) * per], cases, strict=True):
            if cell.metrics is not None:
                errors.setdefault((name, case.drive, case.feasible), []).append(
                    max(m.max_error_deg for m in cell.metrics)
                )
    title = "held-out scenarios, rated torque limits, every controller believing the unloaded model"
    if robot != "puma600":
        title = f"{robot}: held-out scenarios (payloads {_payload_range(robot)} kg), rated limits, unloaded belief"
    save_figure(evaluation_figure(errors, controllers, drives, title), paths[1])
    untuned = [name for name in controllers if name not in designs]
    if robot != "puma600":
        from ..plant.arms import cached_robot

        print(f"{robot}: payloads {_payload_range(robot)} kg at {cached_robot(robot).tool_frame}, drive ideal")
    if args.designs == "tuned":  # the line names the command that tuned them (the report page reads it)
        shown = f"designs: {source}" if source else "designs: none tuned for this arm"
        print(shown + (f"; default (untuned) designs for {', '.join(untuned)}" if untuned and source else
                       " (the default designs, scaled by the inertia rule)" if not source else ""))  # fmt: skip
    else:
        scaled = "" if robot == "puma600" else ", scaled by the inertia rule"
        shown = "default (untuned) designs" if args.designs == "default" else f"--designs {source}"
        print(f"designs: {shown}" + (f"; default (untuned) designs for {', '.join(untuned)}" if untuned and designs
                                     else "") + scaled)  # fmt: skip
    print(format_summary(summary))
    return summary, _grid_exit_code(cells, str(paths[0]))


def _cmd_sweep(args: argparse.Namespace) -> int:
    from ..report.sweeps import run_sweep
    from ..study.evaluate import DESIGN_SETS, read_design_values
    from ..study.sweep import parse

    designs = args.designs
    override = designs if designs in (None, *DESIGN_SETS) else read_design_values(designs)
    spec = parse(_sweep_text(args.spec), limit=args.limit, samples=args.samples, designs=override)
    source = args.spec if os.path.isfile(args.spec) else None
    with _executor(args) as executor:
        report = run_sweep(spec, args.out, executor, resume=args.resume, quiet=args.quiet, source=source)
    where = f"the cluster at {args.scheduler}" if args.scheduler else f"{report.workers} worker(s)"
    print(f"{spec.name}: {report.total} runs ({report.ran} run now, {report.diverged} diverged) on {where}"
          f" in {report.wall_s:.1f} s")  # fmt: skip
    print("wrote " + ", ".join(str(p) for p in report.outputs))
    if report.diverged:
        print(f"amfc-pin: {report.diverged} of {report.total} runs diverged; see the status column of"
              f" {args.out / 'runs.csv'}", file=sys.stderr)  # fmt: skip
        return ExitCode.DIVERGED
    return ExitCode.OK


def _cmd_report(args: argparse.Namespace) -> int:
    from ..report.page import collect, files_read, write_page

    folders = collect(args.folder)  # a missing folder, or one with nothing to report, is refused before any file
    prepare_outputs([("--out", args.out)], [("DIR's", path) for path in files_read(args.folder, folders)])
    print(f"wrote {write_page(args.folder, args.out, folders)}")
    return ExitCode.OK


COMMAND_HANDLERS = {
    "reproduce": _cmd_reproduce,
    "simulate": _cmd_simulate,
    "compare": _cmd_compare,
    "opcount": _cmd_opcount,
    "bench": _cmd_bench,
    "tune": _cmd_tune,
    "evaluate": _cmd_evaluate,
    "payload-estimate": _cmd_payload_estimate,
    "sweep": _cmd_sweep,
    "report": _cmd_report,
}


def run_cli(argv: list[str] | None = None) -> int:
    """Parse ``argv`` and run the command; returns the exit code. Signals: see :mod:`amfc_pin.cli.entry`."""
    try:
        args = build_parser().parse_args(argv)
        with protected(_inputs(args)):
            return COMMAND_HANDLERS[args.command_name](args)
    except SimulationDiverged as exc:
        signals.check()
        print(f"amfc-pin: {exc}", file=sys.stderr)
        return ExitCode.DIVERGED
    except AmfcPinError as exc:
        signals.check()  # a signal's exception was turned into this one by some library: the signal wins
        message = " ".join(str(exc).split())
        print(f"amfc-pin: error: {message}", file=sys.stderr)
        return ExitCode.BAD_INPUT
