"""Held-out evaluation: every registered controller, with its tuned design, on scenarios the tuner never saw.

Held-out payloads, seeded motions, two drives, rated limits, feasibility labelled (docs/architecture.md).
"""

from __future__ import annotations

import dataclasses
import functools
import importlib.resources
import json
from collections.abc import Callable, Sequence
from dataclasses import astuple, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..control import registry
from ..errors import AmfcPinError
from ..plant.arms import cached_robot, point_to_point
from ..plant.drive import DRIVES
from .executor import Executor
from .feasibility import feasible, nominal_peak_torque
from .paper_study import TRACKING_COLUMNS, Cell, TrackingRow, run_grid, tracking_rows
from .spec import PUMA, RunSpec

PAYLOADS_KG = (1.0, 4.0, 7.5)  # [kg] the held-out payloads (none is a training one)
ARM_PAYLOAD_FRACTIONS = (0.25, 0.75, 1.5)  # [-] of the rated payload, other arms: none is a training one
ARM_MOTION_COUNT = 12  # motions per other arm (a choice: half the PUMA's, to bound the run time)
MOTION_SEED = 1986  # a choice: the seed of the held-out (test) motions (any fixed seed would do)
MOTION_COUNT = 24  # motions (a choice: at least 20, with at least 20 feasible)
SPLITS = ("train", "validation", "test")
"""The scenario sets, drawn by one rule from disjoint seeds: ``tune`` trains on the first, picks each controller's
design on the second, and only ``evaluate`` runs the third."""
SPLIT_SEEDS = {"train": 1987, "validation": 1988, "test": MOTION_SEED}  # a choice: any distinct fixed seeds would do
SPLIT_MOTION_COUNTS = {"train": 5, "validation": 8}  # a choice: × 3 payloads, 15 runs per design keep `tune` of six
# controllers at budget 120 near a minute on 2 workers; choosing between two designs per controller is cheap, so the
# validation set is larger. The test split keeps MOTION_COUNT (ARM_MOTION_COUNT on another arm).
SPLIT_PREFIXES = {"train": "t", "validation": "v", "test": "m"}  # motion names: t01 …, v01 …, m01 …
MOTION_BOX_DEG = ((-150.0, -30.0), (-200.0, -110.0), (60.0, 160.0))  # [deg] joints 1-3, our choice
MIN_DISTANCE_DEG = 20.0  # [deg] goal - start on at least one joint
OMEGA_CANDIDATES = (3.0, 2.5, 2.0, 1.5)  # [rad/s] the paper's step ω first, then slower
DURATION = 4.0  # [s] as the paper's cells
TUNED_DESIGNS = "tuned.json"  # package data: the designs `tune` found under rated limits
EVALUATION_COLUMNS = (*TRACKING_COLUMNS, "scenario", "nominal_peak_torque_nm", "feasible", "engine")


@dataclass(frozen=True)
class Motion:
    """A held-out point-to-point motion.

    Attributes:
        name: ``m01`` … (in draw order).
        start: Start pose [rad].
        goal: Goal pose [rad].
        omega: Reference-model ω [rad/s].
    """

    name: str
    start: tuple[float, ...]
    goal: tuple[float, ...]
    omega: float


@dataclass(frozen=True)
class Scenario:
    """One held-out scenario: a motion, a payload and a drive, under rated limits.

    Attributes:
        motion: The motion.
        payload: True payload [kg].
        drive: ``ideal`` or ``puma560``.
        nominal_peak_torque_nm: What the true model needs along the reference, per joint [N·m].
        feasible: Whether that need is ≤ 80 % of rated on every joint.
    """

    motion: Motion
    payload: float
    drive: str
    nominal_peak_torque_nm: tuple[float, ...]
    feasible: bool
    robot: str = PUMA

    @property
    def name(self) -> str:
        """e.g. ``m07-4kg-puma560``."""
        return f"{self.motion.name}-{self.payload:g}kg-{self.drive}"

    def spec(self, controller: str, design: Any = None) -> RunSpec:
        """The run of ``controller`` on this scenario."""
        return scenario_spec(self.motion, self.payload, self.drive, controller, design, self.robot)


def rated_torque(robot: str) -> tuple[float, ...]:
    """The rated torque [N·m] held-out runs saturate at: the PUMA's Table 7, another arm's effort limits.

    Raises:
        AmfcPinError: for an arm whose model gives no effort limits.
    """
    limit = cached_robot(robot).rated_torque  # the PUMA's is RATED_TORQUE_NM (plant.arms.load_robot)
    if limit is None:
        raise AmfcPinError(f"robot {robot!r} gives no effort limits; the held-out scenarios run at rated torque")
    return limit


def held_out_payloads(robot: str) -> tuple[float, ...]:
    """The held-out payloads [kg] of ``robot``: :data:`PAYLOADS_KG` on the PUMA, fractions of another's rated."""
    if robot == PUMA:
        return PAYLOADS_KG
    rated = cached_robot(robot).rated_payload
    return tuple(f * (1.0 if rated is None else rated) for f in ARM_PAYLOAD_FRACTIONS)


def scenario_spec(motion: Motion, payload: float, drive: str, controller: str = "amfc", design: Any = None,
                  robot: str = PUMA) -> RunSpec:  # fmt: skip
    """A held-out run: a step from ``motion.start`` to ``motion.goal``, rated limits, unloaded belief."""
    return RunSpec(controller, "step", payload, duration=DURATION, omega=motion.omega, design=design,
                   start=motion.start, goal=motion.goal, torque_limit=rated_torque(robot), drive=drive,
                   robot=robot)  # fmt: skip


def _with_omega(name: str, start: np.ndarray, goal: np.ndarray, robot: str, drive: str) -> Motion:
    """The motion, with the largest ω of :data:`OMEGA_CANDIDATES` feasible at the heaviest payload (else the least)."""
    chosen = OMEGA_CANDIDATES[-1]
    for omega in OMEGA_CANDIDATES:
        trial = Motion(name, tuple(map(float, start)), tuple(map(float, goal)), omega)
        need = nominal_peak_torque(scenario_spec(trial, max(held_out_payloads(robot)), drive, robot=robot))
        if feasible(need, rated_torque(robot)):
            chosen = omega
            break
    return Motion(name, tuple(map(float, start)), tuple(map(float, goal)), chosen)


@functools.lru_cache(maxsize=16)
def _motions(robot: str, split: str) -> tuple[Motion, ...]:
    return tuple(_draw_motions(robot, split))


def check_split(split: object) -> str:
    """``split`` if it is one of :data:`SPLITS`.

    Raises:
        AmfcPinError: naming the value and the accepted ones.
    """
    if not isinstance(split, str) or split not in SPLITS:
        raise AmfcPinError(f"unknown scenario split {split!r}; accepted: {', '.join(SPLITS)}")
    return split


def motions(robot: str = PUMA, split: str = "test") -> list[Motion]:
    """The seeded motions of ``robot`` in ``split`` (see the module docstring), drawn once per process.

    Every split is drawn by the same rule (box, distance, ω) from its own seed (:data:`SPLIT_SEEDS`); ``test``
    is the held-out set :func:`evaluate` runs.
    """
    return list(_motions(robot, check_split(split)))


def _motion_count(robot: str, split: str) -> int:
    if split == "test":
        return MOTION_COUNT if robot == PUMA else ARM_MOTION_COUNT
    return SPLIT_MOTION_COUNTS[split]


def _draw_motions(robot: str, split: str = "test") -> list[Motion]:
    seed, count, prefix = SPLIT_SEEDS[split], _motion_count(robot, split), SPLIT_PREFIXES[split]
    if robot != PUMA:
        pairs = point_to_point(cached_robot(robot), count, seed)
        return [
            _with_omega(f"{prefix}{i + 1:02d}", start, goal, robot, "ideal") for i, (start, goal) in enumerate(pairs)
        ]
    rng = np.random.default_rng(seed)
    low, high = np.radians(np.array(MOTION_BOX_DEG)).T
    out: list[Motion] = []
    while len(out) < count:
        start, goal = rng.uniform(low, high), rng.uniform(low, high)
        if np.degrees(np.max(np.abs(goal - start))) < MIN_DISTANCE_DEG:
            continue
        out.append(_with_omega(f"{prefix}{len(out) + 1:02d}", start, goal, PUMA, "puma560"))
    return out


def scenarios(drives: Sequence[str] = DRIVES, robot: str = PUMA, split: str = "test") -> list[Scenario]:
    """Every scenario of ``split``: motions × payloads × ``drives``, with its feasibility label (``test``: held out)."""
    out = []
    limit = rated_torque(robot)
    cases = motions(robot, split)
    for drive in drives:
        for motion in cases:
            for payload in held_out_payloads(robot):
                need = nominal_peak_torque(scenario_spec(motion, payload, drive, robot=robot))
                out.append(Scenario(motion, payload, drive, tuple(map(float, need)), feasible(need, limit), robot))
    return out


def tuned_designs(robot: str = PUMA) -> tuple[dict[str, Any], str]:
    """The shipped tuned designs by controller (registered controllers only) and the command that made them.

    ``tuned.json`` for the PUMA, ``tuned-ROBOT.json`` for another arm. A registered controller without a
    tuned design (or an arm without a file) runs with its default design (scaled, on another arm).
    """
    name = TUNED_DESIGNS if robot == PUMA else f"tuned-{robot}.json"
    resource = importlib.resources.files(__package__).joinpath(name)
    if robot != PUMA and not resource.is_file():
        return {}, ""
    text = resource.read_text(encoding="utf-8")
    data = json.loads(text)
    designs = {}
    for name, values in data.get("designs", {}).items():
        if name in registry.names():
            designs[name] = dataclasses.replace(registry.get(name).default_design(), **values)
    return designs, data.get("command", "")


DESIGN_SETS = ("default", "tuned")  # --designs, besides a FILE.json in tuned.json's format


def read_design_values(path: str) -> dict[str, dict[str, Any]]:
    """Controller → {field: value} from ``path``, a JSON file in tuned.json's format (``{"designs": {...}}``).

    Every controller must be registered and every field one of its design's; the values are checked
    when the designs are made (:func:`designs_from`). Other top-level keys (``command``, ``status``) are
    ignored.

    Raises:
        AmfcPinError: one line naming the file and what is wrong: unreadable, not JSON, no ``designs``
            object, an unknown controller or field.
    """
    where = f"--designs {path}"
    try:
        text = Path(path).read_bytes().decode("utf-8")
    except OSError as exc:
        reason = exc.strerror or exc
        raise AmfcPinError(f"{where}: cannot read it ({reason}); give default, tuned or a JSON file") from None
    except UnicodeDecodeError as exc:
        raise AmfcPinError(f"{where}: not UTF-8 text (byte {exc.start}); give a JSON file") from None
    try:
        data = json.loads(text)
    except ValueError as exc:
        raise AmfcPinError(f"{where}: not JSON ({exc})") from None
    if not isinstance(data, dict) or not isinstance(data.get("designs"), dict):
        raise AmfcPinError(f'{where}: needs an object {{"designs": {{controller: {{field: value}}}}}}, as tuned.json')
    values: dict[str, dict[str, Any]] = {}
    for name, given in data["designs"].items():
        if name not in registry.names():
            raise AmfcPinError(f"{where}: unknown controller {name!r}; accepted: {', '.join(registry.names())}")
        if not isinstance(given, dict):
            raise AmfcPinError(f"{where}: {name}'s design must be an object {{field: value}}, got {given!r}")
        known = [f.name for f in dataclasses.fields(registry.get(name).design_type)]
        for field_name in given:
            if field_name not in known:
                raise AmfcPinError(
                    f"{where}: {name} has no design field {field_name!r}; its fields: {', '.join(known)}"
                )
        values[name] = {k: tuple(v) if isinstance(v, list) and k == "q_weights" else v for k, v in given.items()}
    designs_from(values, where)  # every value checked now, before any output
    return values


def designs_from(values: dict[str, dict[str, Any]], where: str = "--designs") -> dict[str, Any]:
    """The design of each controller of ``values``: its default with those fields replaced.

    Raises:
        AmfcPinError: naming ``where``, the controller and the design's own complaint.
    """
    designs = {}
    for name, given in values.items():
        try:
            designs[name] = dataclasses.replace(registry.get(name).default_design(), **given)
        except AmfcPinError as exc:
            raise AmfcPinError(f"{where}: {name}: {exc}") from None
        except (TypeError, ValueError) as exc:
            raise AmfcPinError(f"{where}: {name}: a value has the wrong type ({exc})") from None
    return designs


def chosen_designs(which: str, robot: str = PUMA) -> tuple[dict[str, Any], str]:
    """The designs of ``--designs``: ``default`` (none: every controller its own), ``tuned`` or a FILE.json.

    Returns the designs by controller and where they came from: for ``tuned`` the command that made them
    (empty for an arm without a tuned file), else ``which`` itself.
    """
    if which == "default":
        return {}, which
    if which == "tuned":
        return tuned_designs(robot)
    return designs_from(read_design_values(which), f"--designs {which}"), which


@dataclass(frozen=True)
class EvaluationRow:
    """A row of ``evaluation.csv``: the tracking.csv row of one joint, and its scenario.

    Attributes:
        tracking: The tracking.csv fields.
        scenario: The scenario's name.
        nominal_peak_torque_nm: What the true model needs on this joint along the reference [N·m].
        feasible: Whether the scenario is feasible (every joint's need ≤ 80 % of rated).
        engine: The closed loop that ran it: ``compiled`` or ``pinocchio``.
    """

    tracking: TrackingRow
    scenario: str
    nominal_peak_torque_nm: float
    feasible: bool
    engine: str = "pinocchio"

    def fields(self) -> tuple[object, ...]:
        """The CSV fields (:data:`EVALUATION_COLUMNS`)."""
        return (*astuple(self.tracking), self.scenario, self.nominal_peak_torque_nm, str(self.feasible).lower(),
                self.engine)  # fmt: skip


def evaluate(
    designs: dict[str, Any],
    controllers: Sequence[str],
    drives: Sequence[str] = DRIVES,
    workers: int | Executor = 1,
    progress: Callable[[int, int, RunSpec], None] | None = None,
    robot: str = PUMA,
) -> tuple[list[EvaluationRow], list[Cell], list[Scenario]]:
    """Run every controller on every held-out scenario; the rows, the cells and the scenarios.

    The runs are one batch on ``workers`` (an :class:`~amfc_pin.study.executor.Executor`, or a worker
    count for a new one).

    Raises:
        AmfcPinError: for an unknown controller or drive.
    """
    for name in controllers:
        registry.get(name)
    for drive in drives:
        if drive not in DRIVES:
            raise AmfcPinError(f"unknown drive {drive!r}; accepted: {', '.join(DRIVES)}")
    cases = scenarios(drives, robot)
    specs = [case.spec(name, designs.get(name)) for name in controllers for case in cases]
    owners = [case for _ in controllers for case in cases]
    cells = run_grid(specs, progress, workers=workers, engine="auto")
    rows = []
    for cell, case in zip(cells, owners, strict=True):
        for row in tracking_rows([cell]):
            need = case.nominal_peak_torque_nm[row.joint - 1]
            rows.append(EvaluationRow(row, case.name, need, case.feasible, cell.engine))
    return rows, cells, cases


@dataclass(frozen=True)
class Summary:
    """One line of the held-out table: a controller on one drive, feasible or infeasible scenarios.

    Attributes:
        controller: Controller name.
        drive: Drive name.
        feasible: Which scenarios.
        scenarios: How many.
        diverged: How many of them diverged.
        worst_max_error_deg: Worst, over the scenarios that completed, of the max error over joints [deg].
        median_max_error_deg: Its median [deg].
        peak_torque_nm: Largest commanded |u| [N·m].
        median_saturated_fraction: Median share of samples saturated [-].
    """

    controller: str
    drive: str
    feasible: bool
    scenarios: int
    diverged: int
    worst_max_error_deg: float | None
    median_max_error_deg: float | None
    peak_torque_nm: float | None
    median_saturated_fraction: float | None


SUMMARY_COLUMNS = tuple(f.name for f in dataclasses.fields(Summary))


def summarize(cells: list[Cell], cases: list[Scenario], controllers: Sequence[str]) -> list[Summary]:
    """The held-out table from :func:`evaluate`'s cells (in its order: controller-major)."""
    out = []
    per = len(cases)
    for i, name in enumerate(controllers):
        mine = list(zip(cells[i * per : (i + 1) * per], cases, strict=True))
        for drive in dict.fromkeys(case.drive for case in cases):
            for flag in (True, False):
                group = [c for c, case in mine if case.drive == drive and case.feasible == flag]
                done = [c for c in group if c.metrics is not None]
                errors = [max(m.max_error_deg for m in c.metrics) for c in done]
                torques = [max(m.max_abs_torque_nm for m in c.metrics) for c in done]
                saturation = [c.saturated_fraction for c in done]
                out.append(Summary(name, drive, flag, len(group), len(group) - len(done),
                                   max(errors) if errors else None,
                                   float(np.median(errors)) if errors else None,
                                   max(torques) if torques else None,
                                   float(np.median(saturation)) if saturation else None))  # fmt: skip
    return out


def format_summary(rows: list[Summary]) -> str:
    """The held-out table as text."""
    head = (f"{'controller':<16}{'drive':<9}{'scenarios':<12}{'n':>4}{'diverged':>9}{'worst [deg]':>13}"
            f"{'median [deg]':>14}{'peak |u| [N·m]':>16}{'median sat.':>13}")  # fmt: skip
    lines = [head, "-" * len(head)]

    def num(v: float | None, digits: int) -> str:
        return "—" if v is None else f"{v:.{digits}f}"

    for r in rows:
        if not r.scenarios:
            continue
        lines.append(
            f"{r.controller:<16}{r.drive:<9}{'feasible' if r.feasible else 'infeasible':<12}{r.scenarios:>4}"
            f"{r.diverged:>9}{num(r.worst_max_error_deg, 3):>13}{num(r.median_max_error_deg, 3):>14}"
            f"{num(r.peak_torque_nm, 0):>16}{num(r.median_saturated_fraction, 3):>13}"
        )
    return "\n".join(lines)
