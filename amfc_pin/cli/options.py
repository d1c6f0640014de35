"""The CLI's shared options: argument types, option groups, and the checked specs and executor they build.

A command runs these checks before any output exists (before :func:`~amfc_pin.outputs.prepare_outputs`).
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any, TypeVar

from ..control import registry
from ..errors import AmfcPinError, ExitCode
from ..paper import OMEGA, ZETA
from ..plant.arms import cached_robot, is_path
from ..plant.drive import DRIVES
from ..plant.puma600 import load_puma600
from ..plant.simulator import DEFAULT_TS
from ..study.executor import (
    DEFAULT_WORKER_TIMEOUT_S,
    HANDSHAKE_TIMEOUT_S,
    SMALL_BATCH,
    Executor,
    available_cores,
    parse_address,
)
from ..study.rows import design_text
from ..study.spec import BELIEFS, DEFAULT_DURATION, DEFAULT_ROBOT, RunSpec, build_controller
from ..validate import choice, finite_number, short

if TYPE_CHECKING:
    from ..study.result import RunResult

T = TypeVar("T")
MAX_WORKERS = 1_024  # processes of a pool or a local cluster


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
    p.add_argument("--robot", default=DEFAULT_ROBOT, metavar="NAME|PATH",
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


TRAJECTORY_CONFLICTS = (("command", "--command"), ("omega", "--omega"), ("zeta", "--zeta"), ("start", "--start"),
                        ("goal", "--goal"), ("duration", "--duration"))  # fmt: skip
"""(dest, flag) of the options a --trajectory replaces: it is the motion, and its length is the run's."""


def _add_trajectory_option(p: argparse.ArgumentParser) -> None:
    """--trajectory FILE.csv (simulate, compare): a user's trajectory instead of the step or ramp command."""
    from ..study.trajectory import MAX_TRAJECTORY_SAMPLES, MIN_SAMPLES, TIME_TOLERANCE

    replaced = ", ".join(flag for _, flag in TRAJECTORY_CONFLICTS)
    p.add_argument("--trajectory", default=None, metavar="FILE.csv",
                   help="track this trajectory instead of a command: a CSV with the header t,q1,…,qn [s, rad] and"
                        " optionally qd1,…,qdn [rad/s] and qdd1,…,qddn [rad/s²] (derived by second-order differences"
                        f" when absent), one row per sample at t = k·Ts from 0 (to {TIME_TOLERANCE:g} Ts),"
                        f" {MIN_SAMPLES} to {MAX_TRAJECTORY_SAMPLES:,} rows, finite, inside the joint limits"
                        f" (docs/csv.md). The run lasts as long, from the first sample; its reference model is the"
                        f" step's (ω = {OMEGA['step']:g} rad/s, ζ = {ZETA:g}). Not with {replaced}")  # fmt: skip
    p.set_defaults(duration=None, zeta=None)  # not given: the trajectory's length, the paper's ζ (refused with it)


def _read_trajectory(args: argparse.Namespace) -> None:
    """``args.reference`` from --trajectory (None without it), refusing the options it replaces."""
    path = getattr(args, "trajectory", None)
    args.reference = None
    if path is None:
        args.command = "step" if args.command is None else args.command
        return
    given = [flag for dest, flag in TRAJECTORY_CONFLICTS if getattr(args, dest, None) is not None]
    if given:
        model = f"ω = {OMEGA['step']:g} rad/s, ζ = {ZETA:g}"
        raise AmfcPinError(f"--trajectory is the motion and sets the run's length; drop {', '.join(given)} (with a"
                           f" trajectory the reference model is the step's, {model})")  # fmt: skip
    from ..study.trajectory import Trajectory

    args.command = "step"
    try:
        args.reference = Trajectory.from_csv(path)
    except AmfcPinError as exc:
        raise AmfcPinError(_trajectory_message(str(exc), path)) from None


def _trajectory_message(message: str, path: str) -> str:
    """A reference's message as the CLI names it: ``--trajectory FILE: ...``."""
    return f"--trajectory {path}: {message.removeprefix('reference: ')}"


def _base_spec(args: argparse.Namespace) -> RunSpec:
    """The settings every run of the command shares, checked (controller and motion are placeholders)."""
    choice(args.belief, "believed model (--belief)", BELIEFS)
    robot = getattr(args, "robot", DEFAULT_ROBOT)
    _check_robot(robot)
    arm = cached_robot(robot)
    if args.urdf is not None:
        if not arm.replaceable_urdf:
            raise AmfcPinError("--urdf gives another PUMA 600 URDF; give another arm's URDF as --robot PATH")
        load_puma600(0.0, args.urdf)  # a bad URDF is named before anything else runs
    drive = getattr(args, "drive", "ideal")
    choice(drive, "drive (--drive)", DRIVES)
    n = arm.n
    for flag in ("start", "goal"):
        pose = getattr(args, flag, None)
        if pose is not None and len(pose) != n:
            raise AmfcPinError(f"--{flag} takes one angle per joint [deg], {n} for {robot}; got {len(pose)}")
    limit = _resolve_torque_limit(getattr(args, "torque_limit", None), robot)
    reference = getattr(args, "reference", None)
    try:
        return RunSpec(registry.names()[0], ts=args.ts, duration=args.duration, belief=args.belief, omega=args.omega,
                       zeta=ZETA if args.zeta is None else args.zeta, urdf=args.urdf, torque_limit=limit, drive=drive,
                       robot=robot, payload_frame=getattr(args, "payload_frame", None),
                       start=getattr(args, "start", None), goal=getattr(args, "goal", None),
                       reference=reference)  # fmt: skip
    except AmfcPinError as exc:
        if reference is None or not str(exc).startswith("reference: "):
            raise
        raise AmfcPinError(_trajectory_message(str(exc), args.trajectory)) from None


def _check_robot(robot: str) -> None:
    """Load ``--robot`` once (a bad name or URDF is one line, before anything runs)."""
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
    return Executor(
        args.workers or available_cores(), args.scheduler, args.worker_timeout, automatic=args.workers is None
    ).open()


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
def _delay_list(text: str) -> list[int]:
    from ..study.evaluate import check_delays

    values = []
    for part in _items(text, "--delays", "0,1"):
        try:
            values.append(int(part) if len(part) <= 40 else None)
        except ValueError:
            values.append(part)
    return list(check_delays(values, "--delays"))


@_argument
def _drive_list(text: str) -> list[str]:
    return [choice(name, "drive", DRIVES) for name in _items(text, "--drives", "ideal,puma560")]


def _grid_exit_code(results: Sequence[RunResult], where: str) -> int:
    """0, or :attr:`ExitCode.DIVERGED` with one line on stderr if a run of the grid diverged."""
    if any(r.diverged for r in results):
        print(f"amfc-pin: some runs diverged; see the status column of {where}", file=sys.stderr)
        return ExitCode.DIVERGED
    return ExitCode.OK


INPUT_FILES = {"--urdf": "a URDF file", "--trajectory": "a CSV file", "--designs": "default, tuned or a JSON file",
               "--robot": "a robot's name or a URDF file", "--robots": "robots' names or URDF files",
               "SPEC.toml": "a TOML file or a shipped spec's name"}  # fmt: skip
"""Each input option and what it accepts, as a refusal of its path says."""


def _check_input_path(flag: str, text: str) -> None:
    """Refuse an input path that is empty or ends in ``/`` (a folder's), before anything reads it.

    ``pathlib`` would read ``arm.urdf/`` as ``arm.urdf`` and ``""`` as ``.``: neither is what was typed.
    """
    if not text:
        raise AmfcPinError(f"{flag} is empty; give {INPUT_FILES[flag]}")
    if text.endswith(("/", os.sep)):
        raise AmfcPinError(f"{flag} {text!r} ends in '/', so it names a folder; give {INPUT_FILES[flag]}"
                           " (without the trailing '/')")  # fmt: skip


def _inputs(args: argparse.Namespace) -> list[tuple[str, str | None]]:
    """The files a command reads, which no output may name; an empty path or one ending in ``/`` is refused."""
    robot = getattr(args, "robot", None)
    spec = getattr(args, "spec", None)
    designs = getattr(args, "designs", None)
    for flag, text in (("--urdf", getattr(args, "urdf", None)), ("--trajectory", getattr(args, "trajectory", None)),
                       ("--designs", designs), ("SPEC.toml", spec),
                       ("--robot", robot if robot and is_path(robot) else None),
                       *(("--robots", name) for name in getattr(args, "robots", None) or [])):  # fmt: skip
        if text is not None:
            _check_input_path(flag, text)
    return [("--urdf", getattr(args, "urdf", None)), ("--trajectory", getattr(args, "trajectory", None)),
            *([("--designs", designs)] if designs is not None and designs not in ("default", "tuned") else []),
            *([("--robot", robot)] if robot and is_path(robot) else []),
            *(("--robots", name) for name in getattr(args, "robots", None) or [] if is_path(name)),
            *([("SPEC.toml", spec)] if spec is not None and os.path.isfile(spec) else [])]  # fmt: skip
