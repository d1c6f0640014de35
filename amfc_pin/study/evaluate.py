"""Held-out evaluation: every registered controller, with its tuned design, on scenarios the tuner never saw.

Held-out payloads, seeded motions, two drives, a computation delay off and on, rated limits, scenario classes
and failed runs labelled; the summary's medians and worst cases with bootstrap intervals, and the AMFC paired
with each baseline (docs/architecture.md, docs/methods.md).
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
from ..plant.simulator import DEFAULT_TS
from .batch import run_many
from .executor import Executor
from .feasibility import SCENARIO_CLASSES, feasible, nominal_peak_torque, run_failed
from .feasibility import scenario_class as classify
from .result import RunResult
from .rows import AMFC, TRACKING_COLUMNS, TrackingRow
from .spec import DEFAULT_ROBOT, RunSpec
from .statistics import bootstrap_interval, paired_test

MOTION_SEED = 1986  # a choice: the seed of the held-out (test) motions (any fixed seed would do)
SPLITS = ("train", "validation", "test")
"""The scenario sets, drawn by one rule from disjoint seeds: ``tune`` trains on the first, picks each controller's
design on the second, and only ``evaluate`` runs the third."""
SPLIT_SEEDS = {"train": 1987, "validation": 1988, "test": MOTION_SEED}  # a choice: any distinct fixed seeds would do
SPLIT_MOTION_COUNTS = {"train": 5, "validation": 8}  # a choice: × 3 payloads, 15 runs per design keep `tune` of six
# controllers at budget 120 near a minute on 2 workers; choosing between two designs per controller is cheap, so the
# validation set is larger. The test split has the arm's own count (Robot.held_out_motions).
SPLIT_PREFIXES = {"train": "t", "validation": "v", "test": "m"}  # motion names: t01 …, v01 …, m01 …
OMEGA_CANDIDATES = (3.0, 2.5, 2.0, 1.5)  # [rad/s] the paper's step ω first, then slower
DURATION = 4.0  # [s] as the paper's cells
TUNED_DESIGNS = {DEFAULT_ROBOT: "tuned.json"}  # package data: the designs `tune` found under rated limits, by arm
# (tuned-ROBOT.json for any other arm)
DELAYS = (0, 1)  # [samples] a choice: no computation delay, and the one sample a real controller computes in
EVALUATION_COLUMNS = (*TRACKING_COLUMNS, "scenario", "nominal_peak_torque_nm", "feasible", "engine", "delay",
                      "scenario_class", "failed")  # fmt: skip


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
    """One held-out scenario: a motion, a payload, a drive and a computation delay, under rated limits.

    Attributes:
        motion: The motion.
        payload: True payload [kg].
        drive: ``ideal`` or ``puma560``.
        nominal_peak_torque_nm: What the true model needs along the reference, per joint [N·m].
        feasible: Whether that need is ≤ 80 % of rated on every joint.
        robot: The arm.
        delay: Computation delay [samples]: the law at sample k acts on the measurement of sample k - delay.
    """

    motion: Motion
    payload: float
    drive: str
    nominal_peak_torque_nm: tuple[float, ...]
    feasible: bool
    robot: str = DEFAULT_ROBOT
    delay: int = 0

    @property
    def name(self) -> str:
        """e.g. ``m07-4kg-puma560``, and ``m07-4kg-puma560-delay1`` with a delay."""
        name = f"{self.motion.name}-{self.payload:g}kg-{self.drive}"
        return name if self.delay == 0 else f"{name}-delay{self.delay}"

    @property
    def scenario_class(self) -> str:
        """``feasible``, ``marginal`` or ``infeasible``: the need against the rated torque (:func:`classify`)."""
        return classify(np.asarray(self.nominal_peak_torque_nm), rated_torque(self.robot))

    def spec(self, controller: str, design: Any = None) -> RunSpec:
        """The run of ``controller`` on this scenario."""
        return scenario_spec(self.motion, self.payload, self.drive, controller, design, self.robot, self.delay)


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
    """The payloads [kg] of ``robot``'s scenarios (every split): the arm's own (:attr:`Robot.study_payloads`)."""
    return cached_robot(robot).study_payloads


def scenario_spec(motion: Motion, payload: float, drive: str, controller: str = "amfc", design: Any = None,
                  robot: str = DEFAULT_ROBOT, delay: int = 0) -> RunSpec:  # fmt: skip
    """A held-out run: a step from ``motion.start`` to ``motion.goal``, rated limits, unloaded belief."""
    return RunSpec(controller, "step", payload, duration=DURATION, omega=motion.omega, design=design,
                   start=motion.start, goal=motion.goal, torque_limit=rated_torque(robot), drive=drive,
                   robot=robot, delay=delay)  # fmt: skip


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


def motions(robot: str = DEFAULT_ROBOT, split: str = "test") -> list[Motion]:
    """The seeded motions of ``robot`` in ``split`` (see the module docstring), drawn once per process.

    Every split is drawn by the same rule (box, distance, ω) from its own seed (:data:`SPLIT_SEEDS`); ``test``
    is the held-out set :func:`evaluate` runs.
    """
    return list(_motions(robot, check_split(split)))


def _motion_count(robot: str, split: str) -> int:
    if split == "test":
        return cached_robot(robot).held_out_motions
    return SPLIT_MOTION_COUNTS[split]


def _draw_motions(robot: str, split: str = "test") -> list[Motion]:
    """Seeded point-to-point motions in the arm's box, each with the fastest ω feasible under its last drive.

    The last of the arm's drives is its heaviest (the PUMA's ``puma560``, armature and friction; ``ideal``
    on an arm that has no other), so a motion's ω is feasible under every drive it runs with.
    """
    arm = cached_robot(robot)
    seed, count, prefix = SPLIT_SEEDS[split], _motion_count(robot, split), SPLIT_PREFIXES[split]
    pairs = point_to_point(arm, count, seed)
    return [
        _with_omega(f"{prefix}{i + 1:02d}", start, goal, robot, arm.drives[-1]) for i, (start, goal) in enumerate(pairs)
    ]


def scenarios(drives: Sequence[str] = DRIVES, robot: str = DEFAULT_ROBOT, split: str = "test") -> list[Scenario]:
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


def tuned_designs(robot: str = DEFAULT_ROBOT) -> tuple[dict[str, Any], str]:
    """The shipped tuned designs by controller (registered controllers only) and the command that made them.

    ``tuned.json`` for the PUMA, ``tuned-ROBOT.json`` for another arm. A registered controller without a
    tuned design (or an arm without a file) runs with its default design (scaled, on another arm).
    """
    name = TUNED_DESIGNS.get(robot, f"tuned-{robot}.json")
    resource = importlib.resources.files(__package__).joinpath(name)
    if not resource.is_file():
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


def chosen_designs(which: str, robot: str = DEFAULT_ROBOT) -> tuple[dict[str, Any], str]:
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
        delay: Computation delay [samples].
        scenario_class: ``feasible``, ``marginal`` or ``infeasible``
            (:func:`~amfc_pin.study.feasibility.scenario_class`).
        failed: Whether the run failed (:func:`result_failed`): the same on every joint's row of a run.
    """

    tracking: TrackingRow
    scenario: str
    nominal_peak_torque_nm: float
    feasible: bool
    engine: str = "pinocchio"
    delay: int = 0
    scenario_class: str = "feasible"
    failed: bool = False

    def fields(self) -> tuple[object, ...]:
        """The CSV fields (:data:`EVALUATION_COLUMNS`)."""
        return (*astuple(self.tracking), self.scenario, self.nominal_peak_torque_nm, str(self.feasible).lower(),
                self.engine, self.delay, self.scenario_class, str(self.failed).lower())  # fmt: skip


def max_error(result: RunResult) -> float | None:
    """The run's max tracking error over joints and samples [deg]; None if it diverged."""
    metrics = result.per_joint_metrics()
    return None if metrics is None else max(m.max_error_deg for m in metrics)


def result_failed(result: RunResult) -> bool:
    """Whether the run failed: it diverged, or passed the error or torque bound (:func:`run_failed`)."""
    metrics = result.per_joint_metrics()
    peak = None if metrics is None else np.array([m.max_abs_torque_nm for m in metrics])
    return run_failed(metrics is None, max_error(result), peak, result.spec.torque_limit)


def tracking(result: RunResult) -> list[TrackingRow]:
    """evaluation.csv's tracking fields of a run: its :meth:`~amfc_pin.study.result.RunResult.metrics`.

    A compiled run that diverged keeps the status evaluation.csv has always given it, ``diverged: simulation
    diverged at t = T s: joint J (compiled loop)``, where the metrics say what left the bound.
    """
    rows = result.metrics()
    if not (result.diverged and result.engine == "compiled"):
        return rows
    status = (f"diverged: simulation diverged at t = {result.diverged_time:.4f} s:"
              f" joint {result.diverged_joint} (compiled loop)")  # fmt: skip
    return [dataclasses.replace(row, status=status) for row in rows]


def check_delays(delays: Sequence[int], flag: str = "delays") -> tuple[int, ...]:
    """The delays [samples], each a whole number from 0 to below a held-out run's samples, none twice.

    Raises:
        AmfcPinError: one line naming the value and what is accepted.
    """
    steps = round(DURATION / DEFAULT_TS)  # a held-out run's samples (it runs at the default Ts)
    out = []
    for d in delays:
        if isinstance(d, bool) or not isinstance(d, (int, np.integer)) or not 0 <= d < steps:
            raise AmfcPinError(f"{flag} takes whole numbers of samples from 0 to {steps - 1:,}, e.g. 0,1; got {d!r}")
        out.append(int(d))
    if not out or len(set(out)) != len(out):
        raise AmfcPinError(f"{flag} takes at least one delay and none twice, e.g. 0,1; got {list(delays)!r}")
    return tuple(out)


def evaluate(
    designs: dict[str, Any],
    controllers: Sequence[str],
    drives: Sequence[str] = DRIVES,
    workers: int | Executor = 1,
    progress: Callable[[int, int, RunSpec], None] | None = None,
    robot: str = DEFAULT_ROBOT,
    delays: Sequence[int] = (0,),
) -> tuple[list[EvaluationRow], list[RunResult], list[Scenario]]:
    """Run every controller on every held-out scenario; the rows, the runs' results and the scenarios.

    The scenarios are :func:`scenarios` at each of ``delays`` [samples] (delay-major). The runs are one
    batch on ``workers`` (an :class:`~amfc_pin.study.executor.Executor`, or a worker count for a new one).

    Raises:
        AmfcPinError: for an unknown controller or drive, or a bad delay.
    """
    for name in controllers:
        registry.get(name)
    for drive in drives:
        if drive not in DRIVES:
            raise AmfcPinError(f"unknown drive {drive!r}; accepted: {', '.join(DRIVES)}")
    delays = check_delays(delays)
    drawn = scenarios(drives, robot)
    cases = [case if delay == case.delay else dataclasses.replace(case, delay=delay)
             for delay in delays for case in drawn]  # fmt: skip
    specs = [case.spec(name, designs.get(name)) for name in controllers for case in cases]
    owners = [case for _ in controllers for case in cases]
    results = run_many(specs, workers, "auto", progress=progress)
    rows = []
    for result, case in zip(results, owners, strict=True):
        failed, label = result_failed(result), case.scenario_class
        for row in tracking(result):
            need = case.nominal_peak_torque_nm[row.joint - 1]
            rows.append(EvaluationRow(row, case.name, need, case.feasible, result.engine, case.delay, label, failed))
    return rows, results, cases


@dataclass(frozen=True)
class Summary:
    """One line of the held-out table: a controller on one drive and delay, on one class of scenarios.

    The error and torque statistics cover the runs that did not fail (``scored`` of them); the failed
    ones are counted beside them, never averaged in (docs/methods.md, "Held-out verdict").

    Attributes:
        controller: Controller name.
        drive: Drive name.
        delay: Computation delay [samples].
        scenario_class: ``feasible``, ``marginal`` or ``infeasible``.
        runs: How many runs (one per scenario).
        failed: How many failed (:func:`result_failed`): diverged, or past the error or torque bound.
        diverged: How many of the failed ones diverged.
        scored: How many the statistics cover: ``runs - failed``.
        median_max_error_deg: Median over the scored runs of the max error over joints [deg].
        median_ci_low: Lower end of its bootstrap 95 % interval over scenarios [deg].
        median_ci_high: Upper end [deg].
        worst_max_error_deg: Worst over the scored runs of the max error over joints [deg].
        worst_ci_low: Lower end of its bootstrap 95 % interval [deg].
        worst_ci_high: Upper end [deg] (never beyond the worst observed).
        peak_torque_nm: Largest commanded |u| of the scored runs [N·m].
        saturating_share: Share of the scored runs with at least one saturated sample [-].
        mean_saturated_fraction: Mean over the scored runs of the share of samples saturated [-].
    """

    controller: str
    drive: str
    delay: int
    scenario_class: str
    runs: int
    failed: int
    diverged: int
    scored: int
    median_max_error_deg: float | None
    median_ci_low: float | None
    median_ci_high: float | None
    worst_max_error_deg: float | None
    worst_ci_low: float | None
    worst_ci_high: float | None
    peak_torque_nm: float | None
    saturating_share: float | None
    mean_saturated_fraction: float | None


SUMMARY_COLUMNS = tuple(f.name for f in dataclasses.fields(Summary))


def _groups(cases: list[Scenario]) -> list[tuple[str, int, str, list[int]]]:
    """(drive, delay, class, indices into ``cases``) of every non-empty group, in drive, delay, class order."""
    keys = [(c.drive, c.delay, c.scenario_class) for c in cases]
    out = []
    for drive in dict.fromkeys(case.drive for case in cases):
        for delay in dict.fromkeys(case.delay for case in cases):
            for label in SCENARIO_CLASSES:
                index = [i for i, key in enumerate(keys) if key == (drive, delay, label)]
                if index:
                    out.append((drive, delay, label, index))
    return out


def summarize(results: list[RunResult], cases: list[Scenario], controllers: Sequence[str]) -> list[Summary]:
    """The held-out table from :func:`evaluate`'s results (in its order: controller-major).

    One row per controller × drive × delay × scenario class that holds a scenario.
    """
    out = []
    per = len(cases)
    groups = _groups(cases)
    for i, name in enumerate(controllers):
        mine = results[i * per : (i + 1) * per]
        for drive, delay, label, index in groups:
            group = [mine[k] for k in index]
            scored = [r for r in group if not result_failed(r)]
            errors = [max_error(r) for r in scored]
            torques = [max(m.max_abs_torque_nm for m in r.per_joint_metrics()) for r in scored]
            saturation = [float(r.saturated_fraction or 0.0) for r in scored]
            median = bootstrap_interval(errors, "median") if errors else None
            worst = bootstrap_interval(errors, "worst") if errors else None
            out.append(Summary(
                name, drive, delay, label, len(group), len(group) - len(scored),
                sum(r.diverged for r in group), len(scored),
                *((median.estimate, median.low, median.high) if median else (None,) * 3),
                *((worst.estimate, worst.low, worst.high) if worst else (None,) * 3),
                max(torques) if torques else None,
                float(np.mean([f > 0.0 for f in saturation])) if saturation else None,
                float(np.mean(saturation)) if saturation else None,
            ))  # fmt: skip
    return out


@dataclass(frozen=True)
class Paired:
    """The AMFC against one baseline on the same scenarios of one drive, delay and class (paired.csv).

    Attributes:
        controller: The baseline.
        drive: Drive name.
        delay: Computation delay [samples].
        scenario_class: ``feasible``, ``marginal`` or ``infeasible``.
        scenarios: Scenarios in the group.
        pairs: Scenarios on which neither failed: what the test covers.
        amfc_only_failed: Scenarios on which the AMFC failed and the baseline did not.
        baseline_only_failed: Scenarios on which the baseline failed and the AMFC did not.
        both_failed: Scenarios on which both failed.
        amfc_better: Pairs on which the AMFC's max error is the smaller.
        median_difference_deg: Median over the pairs of the AMFC's max error minus the baseline's [deg]
            (negative: the AMFC tracks closer); None without a pair.
        p_value: Two-sided p-value of the Wilcoxon signed-rank test on those differences [-]; None
            without a pair.
    """

    controller: str
    drive: str
    delay: int
    scenario_class: str
    scenarios: int
    pairs: int
    amfc_only_failed: int
    baseline_only_failed: int
    both_failed: int
    amfc_better: int
    median_difference_deg: float | None
    p_value: float | None


PAIRED_COLUMNS = tuple(f.name for f in dataclasses.fields(Paired))


def paired(results: list[RunResult], cases: list[Scenario], controllers: Sequence[str]) -> list[Paired]:
    """The AMFC paired with every other controller (:func:`~amfc_pin.study.statistics.paired_test`).

    Empty when the AMFC is not among ``controllers``. Results in :func:`evaluate`'s order.
    """
    if AMFC not in controllers:
        return []
    per = len(cases)
    by_name = {name: results[i * per : (i + 1) * per] for i, name in enumerate(controllers)}
    out = []
    for name in controllers:
        if name == AMFC:
            continue
        for drive, delay, label, index in _groups(cases):
            a = [by_name[AMFC][k] for k in index]
            b = [by_name[name][k] for k in index]
            fail_a, fail_b = [result_failed(r) for r in a], [result_failed(r) for r in b]
            kept = [k for k in range(len(index)) if not (fail_a[k] or fail_b[k])]
            test = paired_test([max_error(a[k]) for k in kept], [max_error(b[k]) for k in kept]) if kept else None
            out.append(Paired(
                name, drive, delay, label, len(index), len(kept),
                sum(x and not y for x, y in zip(fail_a, fail_b, strict=True)),
                sum(y and not x for x, y in zip(fail_a, fail_b, strict=True)),
                sum(x and y for x, y in zip(fail_a, fail_b, strict=True)),
                test.first_better if test else 0,
                test.median_difference if test else None,
                test.p_value if test else None,
            ))  # fmt: skip
    return out


GroupKey = tuple[str, str, int, str]  # controller, drive, delay [samples], scenario class


def error_groups(results: list[RunResult], cases: list[Scenario], controllers: Sequence[str]
                 ) -> tuple[dict[GroupKey, list[float]], dict[GroupKey, int]]:  # fmt: skip
    """The figure's data: (controller, drive, delay, class) → each run's max error [deg], and → its failed runs.

    A failed run (:func:`result_failed`) is counted, not plotted. Results in :func:`evaluate`'s order.
    """
    errors: dict[GroupKey, list[float]] = {}
    failed: dict[GroupKey, int] = {}
    per = len(cases)
    for i, name in enumerate(controllers):
        for result, case in zip(results[i * per : (i + 1) * per], cases, strict=True):
            key = (name, case.drive, case.delay, case.scenario_class)
            if result_failed(result):
                failed[key] = failed.get(key, 0) + 1
            else:
                errors.setdefault(key, []).append(max_error(result))
    return errors, failed


def _num(v: float | None, digits: int) -> str:
    return "—" if v is None else f"{v:.{digits}f}"


def format_summary(rows: list[Summary]) -> str:
    """The held-out table as text: counts, median and worst [deg] with their 95 % intervals, saturation."""
    head = (f"{'controller':<16}{'drive':<9}{'delay':>5}  {'class':<11}{'runs':>5}{'failed':>7}"
            f"{'median [deg] (95 % CI)':>28}{'worst [deg] (95 % CI)':>28}{'peak |u| [N·m]':>16}"
            f"{'saturating':>12}{'mean sat.':>11}")  # fmt: skip
    lines = [head, "-" * len(head)]

    def ci(estimate: float | None, low: float | None, high: float | None) -> str:
        return "—" if estimate is None else f"{estimate:.3f} ({low:.3f}-{high:.3f})"

    for r in rows:
        lines.append(
            f"{r.controller:<16}{r.drive:<9}{r.delay:>5}  {r.scenario_class:<11}{r.runs:>5}{r.failed:>7}"
            f"{ci(r.median_max_error_deg, r.median_ci_low, r.median_ci_high):>28}"
            f"{ci(r.worst_max_error_deg, r.worst_ci_low, r.worst_ci_high):>28}{_num(r.peak_torque_nm, 0):>16}"
            f"{_num(r.saturating_share, 3):>12}{_num(r.mean_saturated_fraction, 3):>11}"
        )
    return "\n".join(lines)


def format_paired(rows: list[Paired]) -> str:
    """The paired tests as text: the AMFC minus each baseline, per drive, delay and class."""
    head = (f"{'AMFC against':<16}{'drive':<9}{'delay':>5}  {'class':<11}{'pairs':>6}{'AMFC better':>12}"
            f"{'median diff. [deg]':>20}{'p':>10}{'failed: AMFC only':>19}{'baseline only':>15}"
            f"{'both':>6}")  # fmt: skip
    lines = [head, "-" * len(head)]
    for r in rows:
        p = "—" if r.p_value is None else f"{r.p_value:.2g}"
        lines.append(
            f"{r.controller:<16}{r.drive:<9}{r.delay:>5}  {r.scenario_class:<11}{r.pairs:>6}{r.amfc_better:>12}"
            f"{_num(r.median_difference_deg, 3):>20}{p:>10}{r.amfc_only_failed:>19}{r.baseline_only_failed:>15}"
            f"{r.both_failed:>6}"
        )
    return "\n".join(lines)
